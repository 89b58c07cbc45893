"""
Tests for rins_core.filter_nav: the time line (coarse, fine, navigation), chunking, the
feedback of sensor-error estimates into the strapdown's known errors, the settings'
validation and the simulated aiding.
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy import stats

from rins_core.aiding import AIDING_STREAMS, SimulatedAiding
from rins_core.compensation import GimbalRateSteps, initial_state_from_truth
from rins_core.earth import radii_kernel
from rins_core.filter_nav import (
    MOORING_POSITION,
    PHASE_FINE,
    PHASE_NAVIGATION,
    POSITION_FIX,
    VELOCITY_B,
    VELOCITY_N,
    ZERO_VELOCITY,
    Aiding,
    FilterNavigator,
    FilterSettings,
    _fed_back,
)
from rins_core.imu_model import ImuErrorInjector, default_error_model
from rins_core.imu_truth import TruthGenerator
from rins_core.ins_filter import (
    ACCEL,
    GYRO,
    FilterError,
    StateLayout,
    bias_block,
    installation_block,
    nonorthogonality_block,
    scale_factor_block,
)
from rins_core.schedule import builtin_scheme
from rins_core.strapdown import Calibration, StrapdownError, error_matrix
from rins_core.trajectory import Scenario
from rins_core.turntable import BODY_DIAGONAL_C_M_P, C_p_b, Turntable
from rins_core.units import ARCSEC, DEG, DEG_PER_H, DEG_PER_SQRT_H, MICRO_G, PPM

RATE_HZ = 100.0


def _settings(**changes):
    base = dict(start='align', coarse_align_duration_s=10.0, align_duration_s=30.0,
                gyro_arw=0.0003 * DEG_PER_SQRT_H, accel_vrw=1.0 * MICRO_G,
                gyro_bias_sigma=0.001 * DEG_PER_H, accel_bias_sigma=10 * MICRO_G,
                scale_factor_states=True, gyro_scale_factor_sigma=5 * PPM,
                accel_scale_factor_sigma=10 * PPM, installation_states=True,
                gyro_installation_sigma=5 * ARCSEC, accel_installation_sigma=10 * ARCSEC,
                coarse_level_sigma=60 * ARCSEC, coarse_heading_sigma=1.0 * DEG,
                aiding=(Aiding(POSITION_FIX, 5.0, 5.0),), record_every_s=2.0,
                covariance_every_s=4.0)
    base.update(changes)
    return FilterSettings(**base)


def _inputs(seconds, seed=1):
    scenario = Scenario()
    turntable = Turntable(builtin_scheme('zha16'))
    truth = TruthGenerator(scenario, turntable, BODY_DIAGONAL_C_M_P, RATE_HZ)
    n = int(seconds * RATE_HZ)
    inc = truth.increments(0, n)
    dtheta, dv = ImuErrorInjector(default_error_model(), RATE_HZ, seed=seed).apply(
        inc.dtheta_m, inc.dv_m)
    rates = np.stack(turntable.rates(np.arange(n + 1) / RATE_HZ), axis=1)
    beta_start = np.concatenate([[0.0], inc.beta[:-1]])
    steps = GimbalRateSteps(BODY_DIAGONAL_C_M_P, RATE_HZ).changes(beta_start, rates)
    return scenario, dtheta, dv, steps


def _navigator(settings, scenario, seed=1):
    lat, lon, h = (float(x) for x in scenario.position(0.0))
    return FilterNavigator(settings=settings, rate_hz=RATE_HZ, latitude=lat, longitude=lon,
                           height=h, calibration=None,
                           aiding_source=SimulatedAiding(scenario, settings, RATE_HZ, seed))


def _run(chunk, seconds=50.0):
    settings = _settings()
    scenario, dtheta, dv, steps = _inputs(seconds)
    nav = _navigator(settings, scenario)
    outs, records = [], []
    for k in range(0, len(dtheta), chunk):
        outs.append(nav.run(dtheta[k:k + chunk], dv[k:k + chunk], output_every=50,
                            gimbal_rate_change=steps[k:k + chunk]))
        records.append(nav.take_records())
    return nav, outs, records


def test_time_line_outputs_and_records():
    nav, outs, records = _run(5000)
    sample = np.concatenate([o.sample for o in outs])
    # Outputs from the end of the alignment (k_a = 3000) at the output rate.
    assert sample[0] == 3000 and np.all(np.diff(sample) == 50) and sample[-1] == 5000
    rec = records[0]
    assert rec.sample[0] == 1000  # the start of the fine alignment (k_c)
    fine = rec.sample[rec.phase == PHASE_FINE]
    assert np.array_equal(fine, np.arange(1000, 3001, 100))
    navigation = np.concatenate([r.sample[r.phase == PHASE_NAVIGATION] for r in records])
    # Navigation records every record_every_s = 2 s (200 samples) of the epochs from k_c,
    # and at every position fix (every 5 s).
    expected = sorted(set(range(3200, 5001, 200)) | set(range(3500, 5001, 500)))
    assert np.array_equal(navigation, expected)
    kinds = [m[1] for r in records for m in r.measurements]
    assert kinds.count(ZERO_VELOCITY) == kinds.count(MOORING_POSITION) == 20
    assert kinds.count(POSITION_FIX) == 4  # at 35, 40, 45, 50 s
    assert all(np.isfinite(m[2]) and m[2] >= 0.0 for r in records for m in r.measurements)


@pytest.mark.parametrize('chunk', [7, 1], ids=['7 samples', 'one sample (a live node)'])
def test_chunking_does_not_change_the_run(chunk):
    _, outs_a, rec_a = _run(5000)
    _, outs_b, rec_b = _run(chunk)
    for name in ('sample', 'q_m_n', 'v_n', 'latitude', 'longitude'):
        a = np.concatenate([getattr(o, name) for o in outs_a])
        b = np.concatenate([getattr(o, name) for o in outs_b])
        assert np.array_equal(a, b), name
    for name in ('sample', 'phase', 'q_m_n', 'sigma'):
        a = np.concatenate([getattr(r, name) for r in rec_a])
        b = np.concatenate([getattr(r, name) for r in rec_b])
        assert np.array_equal(a, b), name


@pytest.mark.parametrize('vertical', ['held', 'free'])
def test_compiled_fine_alignment_equals_the_epoch_by_epoch_path_bit_for_bit(vertical):
    # The compiled loop (rins_core._fine_alignment) against the Python path it replaces in
    # the fine alignment: every output, record, P, calibration and NIS to the last bit. The
    # chunk of 2345 samples makes epochs start and end inside chunks.
    settings = _settings(vertical_channel=vertical)
    scenario, dtheta, dv, steps = _inputs(50.0)
    runs = []
    for compiled in (True, False):
        nav = _navigator(settings, scenario)
        nav._fine_compiled = compiled
        outs, records = [], []
        for k in range(0, len(dtheta), 2345):
            outs.append(nav.run(dtheta[k:k + 2345], dv[k:k + 2345], output_every=50,
                                gimbal_rate_change=steps[k:k + 2345]))
            records.append(nav.take_records())
        runs.append((outs, records))
    (outs_a, rec_a), (outs_b, rec_b) = runs
    for name in ('sample', 'q_m_n', 'v_n', 'latitude', 'longitude', 'height'):
        a = np.concatenate([getattr(o, name) for o in outs_a])
        b = np.concatenate([getattr(o, name) for o in outs_b])
        assert np.array_equal(a, b), name
    for a, b in zip(rec_a, rec_b, strict=True):
        for name in ('sample', 'phase', 'q_m_n', 'v_n', 'latitude', 'longitude', 'sigma',
                     'P_index', 'calibration_index', 'P'):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.measurements == b.measurements
        assert len(a.calibrations) == len(b.calibrations)
        for ca, cb in zip(a.calibrations, b.calibrations, strict=True):
            for name in ('gyro_bias', 'gyro_scale_factor', 'gyro_installation', 'accel_bias',
                         'accel_scale_factor', 'accel_installation'):
                assert np.array_equal(getattr(ca, name), getattr(cb, name)), name
    # Every fine epoch fed back new known errors (the comparison is not of untouched
    # calibrations): the first chunk's 14 records (k_c and 13 epochs), 14 calibrations.
    assert len(rec_a[0].calibrations) == np.count_nonzero(rec_a[0].phase == PHASE_FINE) == 14


def test_a_non_finite_increment_in_the_fine_alignment_is_refused_by_both_paths():
    settings = _settings()
    scenario, dtheta, dv, steps = _inputs(20.0)
    dtheta[1550, 1] = np.nan
    for compiled in (True, False):
        nav = _navigator(settings, scenario)
        nav._fine_compiled = compiled
        with pytest.raises(StrapdownError, match='dtheta_m: contains non-finite values'):
            nav.run(dtheta, dv, output_every=50, gimbal_rate_change=steps)


def test_fed_back_sensor_errors_compose_with_the_known_ones():
    layout = StateLayout([bias_block(GYRO, 1.0), bias_block(ACCEL, 1.0),
                          scale_factor_block(GYRO, 1.0), scale_factor_block(ACCEL, 1.0),
                          installation_block(GYRO, 1.0), nonorthogonality_block(ACCEL, 1.0)])
    known = Calibration(gyro_bias=[1e-8, 2e-8, 3e-8], gyro_scale_factor=[1e-5, 2e-5, 3e-5],
                        gyro_installation=[1e-5, 0, 0, 2e-5, 0, 0], accel_bias=1e-4,
                        accel_scale_factor=-1e-5, accel_installation=3e-5)
    x = np.zeros(layout.size)
    x[layout.index('gyro_bias')] = [4e-9, -1e-9, 2e-9]
    x[layout.index('gyro_scale')] = [1e-6, 2e-6, -3e-6]
    x[layout.index('gyro_installation')] = [1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6]
    x[layout.index('accel_nonorthogonality')] = [7e-6, 8e-6, 9e-6]
    new = _fed_back(known, layout, x)
    M = error_matrix(known.gyro_scale_factor, known.gyro_installation)
    E = np.diag([1e-6, 2e-6, -3e-6]) + error_matrix([0.0] * 3, [1e-6, 2e-6, 3e-6, 4e-6, 5e-6,
                                                          6e-6]) - np.eye(3)
    # The compensation inv(M_new)(measured - b_new) of measured = M (I + E) true + M e + b
    # gives back the true value: M_new = M (I + E), b_new = b + M e (exactly).
    assert_allclose(error_matrix(new.gyro_scale_factor, new.gyro_installation),
                    M @ (np.eye(3) + E), rtol=0.0, atol=1e-18)
    assert_allclose(new.gyro_bias, known.gyro_bias + M @ [4e-9, -1e-9, 2e-9], rtol=1e-15)
    A = error_matrix(new.accel_scale_factor, new.accel_installation)
    M_a = error_matrix(known.accel_scale_factor, known.accel_installation)
    E_a = np.zeros((3, 3))
    for value, (i, j) in zip([7e-6, 8e-6, 9e-6], ((0, 1), (0, 2), (1, 2)), strict=True):
        E_a[i, j] = E_a[j, i] = value
    assert_allclose(A, M_a @ (np.eye(3) + E_a), rtol=0.0, atol=1e-18)
    assert np.array_equal(new.accel_bias, known.accel_bias)


def _fed_back_loop(calibration, layout, x):
    """
    The feedback of the module docstring, state by state in Python floats (the oracle).

    ``bias + M e`` and ``M (I + E) = M + M E``, each sum from left to right: the kernel's
    operations, so the results agree to the last bit.
    """
    out = {}
    for triad in (GYRO, ACCEL):
        M = error_matrix(getattr(calibration, f'{triad}_scale_factor'),
                         getattr(calibration, f'{triad}_installation')).tolist()
        E = [[0.0] * 3 for _ in range(3)]
        e = [0.0] * 3
        for block in layout.blocks:
            if block.triad == triad:
                for value, term in zip(x[layout.index(block.name)].tolist(), block.terms,
                                       strict=True):
                    for i, j in term:
                        if j is None:
                            e[i] += value
                        else:
                            E[i][j] += value
        bias = getattr(calibration, f'{triad}_bias').tolist()
        out[f'{triad}_bias'] = np.array(
            [bias[i] + (M[i][0] * e[0] + M[i][1] * e[1] + M[i][2] * e[2]) for i in range(3)])
        if any(v != 0.0 for row in E for v in row):
            M_new = [[M[i][j] + M[i][0] * E[0][j] + M[i][1] * E[1][j] + M[i][2] * E[2][j]
                      for j in range(3)] for i in range(3)]
            out[f'{triad}_scale_factor'] = np.array([M_new[i][i] - 1.0 for i in range(3)])
            out[f'{triad}_installation'] = np.array(
                [M_new[i][j] for i, j in ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))])
        else:
            out[f'{triad}_scale_factor'] = getattr(calibration, f'{triad}_scale_factor')
            out[f'{triad}_installation'] = getattr(calibration, f'{triad}_installation')
    return out


@pytest.mark.parametrize('blocks', [
    # The full layout of FilterSettings: every entry of E and e from one state.
    [bias_block(GYRO, 1.0), bias_block(ACCEL, 1.0), scale_factor_block(GYRO, 1.0),
     scale_factor_block(ACCEL, 1.0), installation_block(GYRO, 1.0),
     nonorthogonality_block(ACCEL, 1.0)],
    # Entries from two states (installation and non-orthogonality of one triad): summed.
    [bias_block(ACCEL, 1.0), installation_block(ACCEL, 1.0),
     nonorthogonality_block(ACCEL, 1.0)],
    [bias_block(GYRO, 1.0)],
])
def test_fed_back_equals_the_state_by_state_feedback_bit_for_bit(blocks):
    layout = StateLayout(blocks)
    rng = np.random.default_rng(7)
    known = Calibration(gyro_bias=rng.normal(0, 1e-8, 3),
                        gyro_scale_factor=rng.normal(0, 1e-5, 3),
                        gyro_installation=rng.normal(0, 1e-5, 6),
                        accel_bias=rng.normal(0, 1e-4, 3),
                        accel_scale_factor=rng.normal(0, 1e-5, 3),
                        accel_installation=rng.normal(0, 1e-5, 6))
    for _ in range(20):
        x = rng.normal(0.0, 1e-6, layout.size)
        x[:layout.nav_size] = 0.0
        x[rng.random(layout.size) < 0.2] = -0.0
        new = _fed_back(known, layout, x)
        for name, value in _fed_back_loop(known, layout, x).items():
            # The same floating-point operations: equal to the last bit, zeros' signs too.
            assert np.array_equal(getattr(new, name), value), name
            assert np.array_equal(np.signbit(getattr(new, name)), np.signbit(value)), name
        for triad, M, M_new in zip((GYRO, ACCEL), known.error_matrices(),
                                   new.error_matrices(), strict=True):
            # And the matrix product itself (numpy's, summed in its own order): the new
            # I + K + A to a few units in the last place of its unit diagonal.
            E = np.zeros((3, 3))
            for block in layout.blocks:
                if block.triad == triad:
                    for value, term in zip(x[layout.index(block.name)], block.terms,
                                           strict=True):
                        for i, j in term:
                            if j is not None:
                                E[i, j] += value
            expected = M @ (np.eye(3) + E)
            assert_allclose(M_new, expected, rtol=0,
                            atol=4 * np.finfo(float).eps)
        known = new


def test_start_from_truth_runs_the_filter_without_alignment():
    settings = _settings(start='truth')
    scenario, dtheta, dv, steps = _inputs(20.0)
    lat, lon, h = (float(x) for x in scenario.position(0.0))
    initial = initial_state_from_truth(scenario, C_p_b=np.eye(3), C_m_p=BODY_DIAGONAL_C_M_P)
    nav = FilterNavigator(settings=settings, rate_hz=RATE_HZ, latitude=lat, longitude=lon,
                          height=h, calibration=None,
                          aiding_source=SimulatedAiding(scenario, settings, RATE_HZ, 1),
                          initial=initial)
    out = nav.run(dtheta, dv, output_every=100, gimbal_rate_change=steps)
    assert out.sample[0] == 100 and out.sample[-1] == 2000
    rec = nav.take_records()
    assert np.all(rec.phase == PHASE_NAVIGATION)
    assert [m[1] for m in rec.measurements] == [POSITION_FIX] * 4


def test_settings_validation_names_the_parameter():
    with pytest.raises(FilterError, match='align_duration_s'):
        _settings(align_duration_s=5.0)
    with pytest.raises(FilterError, match='start'):
        _settings(start='gnss')
    with pytest.raises(FilterError, match='gyro_arw'):
        _settings(gyro_arw=[1.0, 2.0])
    with pytest.raises(FilterError, match='align_duration_s = 30.5'):
        _settings(align_duration_s=30.5).schedule(RATE_HZ)
    with pytest.raises(FilterError, match='filter_rate_hz'):
        _settings(filter_rate_hz=3.0).schedule(RATE_HZ)
    with pytest.raises(FilterError, match='aiding_position_period_s'):
        _settings(aiding=(Aiding(POSITION_FIX, 2.5, 5.0),)).schedule(RATE_HZ)
    with pytest.raises(FilterError, match='sigma'):
        Aiding(POSITION_FIX, 10.0, 0.0)
    with pytest.raises(FilterError, match='initial state'):
        _navigator(_settings(start='truth'), Scenario())


def test_simulated_aiding_noise_and_streams():
    scenario = Scenario()
    settings = _settings(zero_velocity_sigma=0.02, mooring_position_sigma=3.0)
    source = SimulatedAiding(scenario, settings, RATE_HZ, seed=5)
    zv = np.array([source(ZERO_VELOCITY, k) for k in range(4000)])
    # 8000 draws of N(0, 0.02^2): the sample sigma is within 5 % (3.2 standard errors
    # of 1/sqrt(2 * 8000) = 0.8 %), the mean within 4 standard errors.
    assert np.std(zv) == pytest.approx(0.02, rel=0.05)
    assert abs(np.mean(zv)) < 4 * 0.02 / np.sqrt(zv.size)
    fix = np.array([source(MOORING_POSITION, k) for k in range(2000)])
    lat = scenario.latitude
    north_m = (fix[:, 0] - lat) * radii_kernel(lat)[0]
    assert np.std(north_m) == pytest.approx(3.0, rel=0.08)
    # Independent streams: drawing fixes does not change the zero-velocity numbers.
    again = SimulatedAiding(scenario, settings, RATE_HZ, seed=5)
    assert np.array_equal(np.array([again(ZERO_VELOCITY, k) for k in range(4000)]), zv)
    assert len(set(AIDING_STREAMS.values())) == len(AIDING_STREAMS)


def test_velocity_aiding_in_n_and_in_b():
    settings = _settings(start='truth', aiding=(Aiding(VELOCITY_N, 1.0, 0.05),
                                                Aiding(VELOCITY_B, 2.0, 0.02)))
    scenario, dtheta, dv, steps = _inputs(20.0)
    turntable = Turntable(builtin_scheme('zha16'))
    t = np.arange(1, len(dtheta) + 1) / RATE_HZ
    state = turntable.state(t)
    C_m_b = C_p_b(state.alpha, state.beta) @ BODY_DIAGONAL_C_M_P
    lat, lon, h = (float(x) for x in scenario.position(0.0))
    initial = initial_state_from_truth(scenario, C_p_b=np.eye(3), C_m_p=BODY_DIAGONAL_C_M_P)
    nav = FilterNavigator(settings=settings, rate_hz=RATE_HZ, latitude=lat, longitude=lon,
                          height=h, calibration=None,
                          aiding_source=SimulatedAiding(scenario, settings, RATE_HZ, 1),
                          initial=initial)
    nav.run(dtheta, dv, output_every=100, gimbal_rate_change=steps, C_m_b=C_m_b)
    rec = nav.take_records()
    kinds = [m[1] for m in rec.measurements]
    assert kinds.count(VELOCITY_N) == 20 and kinds.count(VELOCITY_B) == 10
    assert np.all((rec.sigma[:, 3:5] > 0.0) & (rec.sigma[:, 3:5] < 0.05))
    # The normalised innovations of a consistent filter: the sum over the N measurements
    # of one kind is chi-square with N times its dimension; two-sided 99 % band.
    for kind, dim in ((VELOCITY_N, 2), (VELOCITY_B, 3)):
        nis = np.array([m[2] for m in rec.measurements if m[1] == kind])
        dof = dim * len(nis)
        assert stats.chi2.ppf(0.005, dof) < nis.sum() < stats.chi2.ppf(0.995, dof), (kind, nis)
    with pytest.raises(FilterError, match='C_m_b'):
        nav2 = FilterNavigator(settings=settings, rate_hz=RATE_HZ, latitude=lat,
                               longitude=lon, height=h, calibration=None,
                               aiding_source=SimulatedAiding(scenario, settings, RATE_HZ, 1),
                               initial=initial)
        nav2.run(dtheta, dv, output_every=100, gimbal_rate_change=steps)
