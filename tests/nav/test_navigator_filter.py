"""
The navigator with the Kalman filter (start: align), without ROS: the batch run's solution,
and the covariances of the messages from the filter's P.
"""

import dataclasses
from functools import cache

import numpy as np
import pytest

from rins_bringup.run_config import RunOptions, build_run_config, effective_parameters
from rins_core.aiding import SimulatedAiding
from rins_core.batch import BatchRun, OutputChunk, RunConfig
from rins_core.compensation import vehicle_rate_b
from rins_core.earth import earth_rate_n, radii_of_curvature, transport_rate_n
from rins_core.filter_nav import POSITION_FIX, Aiding
from rins_core.ins_filter import DLAT, DLON, PHI
from rins_core.nav_covariance import error_maps, gyro_error_map
from rins_core.params import ConfigError
from rins_core.rep103 import C_BASELINK_B
from rins_core.rotation import dcm_from_rotvec, skew
from rins_core.rotation import rotvec_from_dcm as rotvec
from rins_core.turntable import C_p_b
from rins_nav.messages import solution_messages, waiting_fix_messages
from rins_nav.navigator import Navigator, NavSolution, navigator_from_params

PERIOD_NS = 10_000_000  # 100 Hz
ALIGN_MINUTES = 3.0  # coarse 120 s (the default), fine 60 s: short, every phase present
HOURS = 60.0 / 3600.0


def options(seed: int = 1, error_draw: str = 'fixed') -> RunOptions:
    return RunOptions(mount='body_diagonal', hours=HOURS, start='align',
                      align_minutes=ALIGN_MINUTES, seed=seed, error_draw=error_draw)


FIX_PERIOD_S = 10.0
FIX_SIGMA_M = 5.0


@cache
def batch(seed: int = 1, error_draw: str = 'fixed', fixes: bool = False
          ) -> tuple[RunConfig, tuple[OutputChunk, ...]]:
    """
    A batch run that aligns, then navigates a minute; every sample's inputs kept.

    With ``fixes``, a position fix every FIX_PERIOD_S after the alignment (configured).
    """
    config = build_run_config(None, options(seed, error_draw))
    if fixes:
        assert config.nav_filter is not None
        config = dataclasses.replace(config, nav_filter=dataclasses.replace(
            config.nav_filter, aiding=(Aiding(POSITION_FIX, FIX_PERIOD_S, FIX_SIGMA_M),)))
    run = BatchRun(config, keep_imu=True)
    return run.config, tuple(run.chunks(7000))


def navigate(seed: int = 1, error_draw: str = 'fixed', fixes: bool = False
             ) -> tuple[Navigator, list[NavSolution], list[int]]:
    """
    The batch run's inputs through the navigator, in steps of ~1000 messages.

    With ``fixes`` the batch's configured fixes come in through :meth:`Navigator.add_aiding`
    (as from the aiding topic), half a second before their epoch, with the same values.
    """
    config, chunks = batch(seed, error_draw, fixes)
    params = effective_parameters(None, options(seed, error_draw))['nav_node']
    params.update(measurement_seed=seed)
    nav = navigator_from_params(params)
    fix_source = None
    if fixes:
        assert config.nav_filter is not None
        fix_source = SimulatedAiding(config.scenario, config.nav_filter, config.rate_hz,
                                     config.seed)
    fix_every = int(FIX_PERIOD_S * config.rate_hz)
    k_align = int(ALIGN_MINUTES * 60 * config.rate_hz)
    coarse_end = int(120 * config.rate_hz)
    solutions, waiting = [], []
    for out in chunks:
        assert out.joint_sample is not None and out.imu_sample is not None
        assert out.imu_dtheta_m is not None and out.imu_dv_m is not None
        joints = dict(zip(out.joint_sample.tolist(), zip(
            out.joint_alpha, out.joint_beta, out.joint_alpha_rate,  # type: ignore[arg-type]
            out.joint_beta_rate, strict=True), strict=True))
        imu = dict(zip(out.imu_sample.tolist(), range(len(out.imu_sample)), strict=True))
        for k in sorted(joints):
            due = k + 50  # the fix of epoch k + 50 arrives now
            if fix_source is not None and due > k_align and (due - coarse_end) % fix_every == 0:
                value = fix_source(POSITION_FIX, due)
                assert nav.add_aiding(POSITION_FIX, due * PERIOD_NS, value,
                                      [FIX_SIGMA_M, FIX_SIGMA_M]) == due * PERIOD_NS
            if k in imu:
                j = imu[k]
                nav.add_imu(k * PERIOD_NS, out.imu_dtheta_m[j] * config.rate_hz,
                            out.imu_dv_m[j] * config.rate_hz)
            nav.add_joint_state(k * PERIOD_NS, *joints[k])
            if k % 500 == 0:
                solutions.append(nav.step())
                waiting += nav.take_waiting()
    solutions.append(nav.step())
    waiting += nav.take_waiting()
    assert nav.take_issues() == [] and not nav.halted
    return nav, solutions, waiting


def concatenate(solutions: list[NavSolution]) -> NavSolution:
    return NavSolution(**{name: np.concatenate([getattr(s, name) for s in solutions])
                          for name in NavSolution.__dataclass_fields__})


def test_the_solution_with_alignment_is_the_batch_runs() -> None:
    config, chunks = batch()
    nav, solutions, waiting = navigate()
    solution = concatenate(solutions).outputs()
    sample = np.concatenate([c.sample for c in chunks])
    np.testing.assert_array_equal(solution.sample, sample)
    assert solution.sample[0] == ALIGN_MINUTES * 60 * config.rate_hz  # from the alignment end
    # Before it, every output sample is listed as waiting (no fix yet).
    every = config.output_every
    np.testing.assert_array_equal(waiting, np.arange(every, sample[0], every) * PERIOD_NS)
    # Same code and inputs; the increments are rate * dt of the batch's dtheta / dt (~1 ulp),
    # so the states agree to round-off. The heading is ill-conditioned in the alignment: the
    # batch's own FilterNavigator fed its increments changed by 1 ulp (rate * (1 / rate))
    # moves by 1.0e-10 rad of heading, 6e-13 rad of level and 1e-15 rad of latitude
    # (measured), hence 1e-9 rad (2e-4 arcsec), 1e-11 rad and 1e-12 rad (6 um) here; a
    # gimbal rate step or a filter epoch missed is thousands of times larger.
    lat = np.concatenate([c.nav_latitude for c in chunks])
    np.testing.assert_allclose(solution.latitude, lat, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(solution.longitude, np.concatenate(
        [c.nav_longitude for c in chunks]), rtol=0.0, atol=1e-12)
    C = np.concatenate([c.nav_C_b_n for c in chunks])
    difference = np.abs(rotvec(solution.C_b_n @ np.swapaxes(C, -1, -2)))
    assert np.max(difference[:, :2]) < 1e-11 and np.max(difference[:, 2]) < 1e-9
    # The same 1-ulp experiment: 2.5e-10 m/s of velocity.
    np.testing.assert_allclose(solution.v_n, np.concatenate([c.nav_v_n for c in chunks]),
                               rtol=0.0, atol=1e-9)
    # The filter ran: its sensor-error estimates are fed back into the strapdown.
    assert nav.filter is not None and np.any(nav.filter.calibration.gyro_bias != 0.0)


def test_published_covariances_are_the_filters_p_transformed() -> None:
    config, _ = batch()
    nav, solutions, _ = navigate()
    solution = concatenate(solutions).outputs()
    assert nav.filter is not None and nav.origin is not None
    layout = nav.filter.layout
    # P of the last filter epoch at or before each output: epochs every second (100
    # samples), outputs every second too, so always that very sample.
    np.testing.assert_array_equal(solution.P_sample, solution.sample)
    messages = solution_messages(nav, solution)
    lat0, _, h0 = nav.origin
    R_M0, R_N0 = radii_of_curvature(lat0)
    for i in (0, len(solution) // 2, len(solution) - 1):
        P = solution.P[i]
        _, odometry, fix = messages[i]
        pose = np.array(odometry.pose.covariance).reshape(6, 6)
        # Independent of the module: position rows from latitude and longitude at the
        # origin's radii, the orientation error theta = -phi.
        T = np.zeros((6, layout.size))
        T[0, DLON] = (R_N0 + h0) * np.cos(lat0)
        T[1, DLAT] = R_M0 + h0
        T[3:, PHI] = -np.eye(3)
        expected = T @ P @ T.T
        expected[2, 2] += 1.0  # held_height_sigma_m default 1 m
        # Same numbers through the same few products: a few ulp of the largest entry.
        np.testing.assert_allclose(pose, expected, rtol=1e-12, atol=1e-12 * np.max(expected))
        assert fix.position_covariance_type == fix.COVARIANCE_TYPE_KNOWN
        assert fix.status.status == fix.status.STATUS_FIX
        cov = np.array(fix.position_covariance).reshape(3, 3)
        R_M, R_N = radii_of_curvature(solution.latitude[i])
        J = np.array([[0.0, (R_N + h0) * np.cos(solution.latitude[i])], [R_M + h0, 0.0]])
        P_pos = P[DLAT:DLON + 1, DLAT:DLON + 1]
        np.testing.assert_allclose(cov[:2, :2], J @ P_pos @ J.T, rtol=1e-12)
        assert cov[2, 2] == 1.0 and np.all(np.diagonal(cov) > 0.0)
        twist = np.array(odometry.twist.covariance).reshape(6, 6)
        assert np.all(np.diagonal(pose) > 0.0) and np.all(np.diagonal(twist) > 0.0)
        np.testing.assert_array_equal(twist, twist.T)  # symmetrised to the bit
        # The linear block: the v_b error C_n_b (dv - [v x] phi) in base_link, plus the
        # held vertical velocity's variance along up.
        C_n_b = solution.C_b_n[i].T
        L = np.zeros((3, layout.size))
        L[:, 3:5] = C_n_b[:, :2]
        L[:, PHI] = -C_n_b @ skew(solution.v_n[i])
        L = C_BASELINK_B.T @ L
        up = C_BASELINK_B.T @ C_n_b[:, 2]
        np.testing.assert_allclose(twist[:3, :3], L @ P @ L.T + 0.01**2 * np.outer(up, up),
                                   rtol=1e-10, atol=1e-14 * 0.01**2)


def test_covariance_module_matches_a_finite_difference_of_the_angular_rate() -> None:
    """The angular rows of the twist map: the rate's change under small error states."""
    config, _ = batch()
    nav, _, _ = navigate()
    assert nav.filter is not None
    layout = nav.filter.layout
    rng = np.random.default_rng(5)
    C_m_p = config.C_m_p
    alpha, beta, alpha_rate, beta_rate = 0.7, -1.1, 0.1, 0.0
    C_m_b = C_p_b(alpha, beta) @ C_m_p
    C_b_n = dcm_from_rotvec(rng.normal(size=3) * 0.1)
    lat, h = 0.53, 0.0
    v = np.array([0.3, -0.2, 0.0])
    w_im_m = rng.normal(size=3) * 0.1

    def rate(x: np.ndarray) -> np.ndarray:
        # The navigated rate when the navigation errs by x (nav = true + error): the
        # attitude C_nav = exp(-[phi x]) C_true, v and L shifted; the measured rate is the
        # true one plus G x.
        C_nav = dcm_from_rotvec(-x[PHI]) @ C_b_n
        v_nav = v + np.array([x[3], x[4], 0.0])
        lat_nav = lat + x[DLAT]
        w_in = earth_rate_n(lat_nav) + transport_rate_n(lat_nav, h, v_nav)
        w_meas = w_im_m + gyro_error_map(layout, w_im_m) @ x
        return vehicle_rate_b(w_meas, C_nav @ C_m_b, w_in, alpha, beta, alpha_rate, beta_rate,
                              C_m_p)

    step = 1e-7
    J = np.zeros((3, layout.size))
    for j in range(layout.size):
        e = np.zeros(layout.size)
        e[j] = step
        J[:, j] = (rate(e) - rate(-e)) / (2 * step)
    _, T_twist, _ = error_maps(layout, latitude=lat, height=h, origin=(lat, 0.0, h),
                               C_b_n=C_b_n, v_n=v, C_m_b=C_m_b, w_im_m=w_im_m)
    # Central differences at 1e-7 of a smooth map: truncation ~1e-14 relative, round-off
    # ~1e-16 * 0.1 rad/s / 1e-7 = 1e-10 rad/s per unit state; the module leaves out the
    # radii's change with latitude, ~v dR/dL / R^2 ~ 2e-15 rad/s per rad of latitude.
    np.testing.assert_allclose(T_twist[3:], C_BASELINK_B.T @ J, rtol=1e-7, atol=1e-9)
    # The same for the linear velocity rows.
    def velocity(x: np.ndarray) -> np.ndarray:
        C_nav = dcm_from_rotvec(-x[PHI]) @ C_b_n
        return C_BASELINK_B.T @ C_nav.T @ (v + np.array([x[3], x[4], 0.0]))

    J_v = np.zeros((3, layout.size))
    for j in range(layout.size):
        e = np.zeros(layout.size)
        e[j] = step
        J_v[:, j] = (velocity(e) - velocity(-e)) / (2 * step)
    np.testing.assert_allclose(T_twist[:3], J_v, rtol=1e-7, atol=1e-9)


def test_waiting_fix_is_no_fix_with_unknown_covariance() -> None:
    nav, _, waiting = navigate()
    fixes = waiting_fix_messages(nav, waiting[:2])
    assert [f.status.status for f in fixes] == [fixes[0].status.STATUS_NO_FIX] * 2
    assert {f.position_covariance_type for f in fixes} == {fixes[0].COVARIANCE_TYPE_UNKNOWN}
    status = nav.filter_status()
    assert status['phase'] == 'navigation'
    assert len(status['gyro_bias_deg_per_h']) == 3  # type: ignore[arg-type]
    sigma = np.array(status['gyro_bias_sigma_deg_per_h'])
    # After a minute of fine alignment the bias is partly observed: below its prior
    # (0.001 deg/h) and above zero.
    assert np.all(sigma > 0.0) and np.all(sigma < 0.001)


def test_filter_settings_that_do_not_fit_are_rejected_naming_them() -> None:
    params = effective_parameters(None, options())['nav_node']
    params.update(coarse_align_duration_s=400.0)
    with pytest.raises(ConfigError, match=r'nav_node\.coarse_align_duration_s = 400'):
        navigator_from_params(params)



SEEDS = tuple(range(1, 9))


def test_published_pose_error_is_consistent_with_its_covariance() -> None:
    """
    Over seeds, the pose error at the last output against the published covariance.

    Each seed draws its IMU errors (``error_draw: gaussian``, the configured values as
    standard deviations, which is the filter's prior): with the fixed Table 4 values every
    seed would share the same sensor errors and the seeds would not be independent. E and N
    position and the three orientation errors (the held height's error is zero here, its
    variance a stated figure, so it is left out): for a consistent filter the NEES summed
    over the independent seeds is chi-square with 5 degrees of freedom per seed.
    """
    from scipy import stats  # type: ignore[import-untyped]

    keep = [0, 1, 3, 4, 5]
    total = 0.0
    for seed in SEEDS:
        _, chunks = batch(seed, 'gaussian')
        nav, solutions, _ = navigate(seed, 'gaussian')
        solution = concatenate(solutions).outputs()
        last = chunks[-1]
        assert solution.sample[-1] == last.sample[-1]
        _, odometry, _ = solution_messages(nav, solution)[-1]
        assert nav.origin is not None
        lat0, _, h0 = nav.origin
        R_M0, R_N0 = radii_of_curvature(lat0)
        # Navigated minus true, as the covariance's convention (theta: R_nav R_true^T).
        e = np.array([
            (solution.longitude[-1] - last.true_longitude[-1]) * (R_N0 + h0) * np.cos(lat0),
            (solution.latitude[-1] - last.true_latitude[-1]) * (R_M0 + h0),
            *rotvec(solution.C_b_n[-1] @ last.true_C_b_n[-1].T)])
        S = np.array(odometry.pose.covariance).reshape(6, 6)[np.ix_(keep, keep)]
        total += float(e @ np.linalg.solve(S, e))
    dof = len(keep) * len(SEEDS)
    # Two-sided 99 % band of chi-square(40), [20.7, 66.8]: a covariance 1.5x too small in
    # sigma puts the expected sum at 2.25 * 40 = 90, one 1.5x too large at 18 (measured
    # here: 53.5, 1.34 per degree of freedom).
    lower, upper = stats.chi2.ppf([0.005, 0.995], dof)
    assert lower < total < upper, (total, lower, upper)


def test_fixes_from_a_topic_are_the_configured_ones() -> None:
    """
    Fixes given with add_aiding (as the aiding/fix topic does) equal the batch's configured
    ones: same epochs, same values and noise, the same solution to round-off.
    """
    config, chunks = batch(fixes=True)
    nav, solutions, _ = navigate(fixes=True)
    solution = concatenate(solutions).outputs()
    expected = int(HOURS * 3600 / FIX_PERIOD_S)  # 6 fixes after the alignment
    assert nav.aiding_received == nav.aiding_queued == nav.aiding_applied == expected
    sample = np.concatenate([c.sample for c in chunks])
    np.testing.assert_array_equal(solution.sample, sample)
    # The tolerances of the first test (the same round-off of the increments); a fix missed
    # or applied an epoch late moves the position by ~0.1 m (~1e-8 rad), far outside them.
    np.testing.assert_allclose(solution.latitude, np.concatenate(
        [c.nav_latitude for c in chunks]), rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(solution.longitude, np.concatenate(
        [c.nav_longitude for c in chunks]), rtol=0.0, atol=1e-12)
    # The fixes reach the covariance: from the first fix on, the latitude variance is below
    # the unaided run's at the same samples (5 m fixes against a sigma of ~0.1 to 1 m: a
    # small but strict decrease).
    _, unaided, _ = navigate()
    P_aided = solution.P[:, DLAT, DLAT]
    P_unaided = concatenate(unaided).outputs().P[:, DLAT, DLAT]
    first = int(np.argmax(solution.sample == 120 * 100 + 7 * int(FIX_PERIOD_S * config.rate_hz)))
    assert first > 0
    assert np.all(P_aided[first:] < P_unaided[first:])
    np.testing.assert_array_equal(P_aided[:first], P_unaided[:first])


def test_aiding_during_the_alignment_is_not_used() -> None:
    nav, _, _ = navigate()
    assert nav.origin is not None and nav.period_ns is not None
    # After the run: a fix stamped in the alignment goes to the next epoch to come, which is
    # in the navigation, so it is queued; before the first joint state nothing is.
    assert nav.add_aiding(POSITION_FIX, 10 * PERIOD_NS, list(nav.origin[:2]),
                          [5.0, 5.0]) is not None
    fresh = navigator_from_params(effective_parameters(None, options())['nav_node'])
    assert fresh.add_aiding(POSITION_FIX, 0, [0.5, 2.0], [5.0, 5.0]) is None
    with pytest.raises(ConfigError, match='sigma'):
        nav.add_aiding(POSITION_FIX, 10 * PERIOD_NS, list(nav.origin[:2]), [5.0, 0.0])
