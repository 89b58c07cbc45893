"""Tests of rins_core.imu_truth: true increments against physics and brute-force integrals."""

from collections.abc import Callable
import math

import numpy as np
import pytest
from scipy.integrate import quad_vec

from rins_core import earth, rotation, turntable
from rins_core.imu_truth import TruthError, TruthGenerator, node_count
from rins_core.schedule import builtin_scheme, scheme_from_mapping
from rins_core.trajectory import Scenario, Sway, default_scenario
from rins_core.turntable import Turntable, TurntableImperfections, mounting_matrix
from rins_core.units import ARCSEC, DEG

Array = np.ndarray
RATE_HZ = 100.0


def still_scenario(**kwargs: float) -> Scenario:
    return Scenario(heading=Sway.constant(kwargs.pop('heading', 0.0)),
                    pitch=Sway.constant(kwargs.pop('pitch', 0.0)),
                    roll=Sway.constant(kwargs.pop('roll', 0.0)), **kwargs)


def accelerating_turntable(acceleration_deg_per_s2: float) -> Turntable:
    scheme = scheme_from_mapping({
        'name': 'accelerating',
        'defaults': {'rate_deg_per_s': 6.0, 'rest_s': 10.0,
                     'acceleration_deg_per_s2': acceleration_deg_per_s2},
        'moves': [{'gimbal': 'outer', 'angle_deg': 180}, {'gimbal': 'inner', 'angle_deg': -90},
                  {'gimbal': 'outer', 'angle_deg': -180}, {'gimbal': 'inner', 'angle_deg': 90}],
    })
    return Turntable(scheme, TurntableImperfections(nonorthogonality=20.0 * ARCSEC))


def test_stationary_imu_reads_earth_rate_and_gravity() -> None:
    # Tilted, turned vehicle at rest; zha16 rests at alpha = 180 deg during t in [30, 60] s.
    sc = still_scenario(heading=30 * DEG, pitch=2 * DEG, roll=-1 * DEG, height=120.0)
    tt = Turntable(builtin_scheme('zha16'))
    C_m_p = mounting_matrix('body_diagonal')
    chunk = TruthGenerator(sc, tt, C_m_p, RATE_HZ).increments(3000, 6000)
    np.testing.assert_array_equal(chunk.alpha, math.pi)
    np.testing.assert_array_equal(chunk.beta, 0.0)
    C_m_n = sc.C_b_n(0.0) @ tt.C_p_b(45.0) @ C_m_p
    w_ie_n = earth.earth_rate_n(sc.latitude)
    f_n = -earth.gravity_n(sc.latitude, sc.height)
    assert f_n[2] > 9.7  # f_n = -g_n = [0, 0, +g]: the accelerometers feel the floor push up
    dt = 1.0 / RATE_HZ
    expected_dtheta = C_m_n.T @ w_ie_n * dt
    expected_dv = C_m_n.T @ f_n * dt
    # Round-off: two chains of a few 3x3 products and a 3-node weighted sum, ~ 8 ulps of
    # the largest component (7e-7 rad, 0.098 m/s).
    np.testing.assert_allclose(chunk.dtheta_m, np.tile(expected_dtheta, (3000, 1)),
                               rtol=0, atol=8 * 2.2e-16 * 7.3e-7)
    np.testing.assert_allclose(chunk.dv_m, np.tile(expected_dv, (3000, 1)),
                               rtol=0, atol=8 * 2.2e-16 * 0.0979)


def test_full_gimbal_revolution_integrates_to_two_pi() -> None:
    sc = still_scenario()
    tt = Turntable(builtin_scheme('single_axis_continuous'))
    gen = TruthGenerator(sc, tt, 'traditional', RATE_HZ)
    chunk = gen.increments(0, 6000)  # 60 s: one revolution at 6 deg/s
    omega_up = earth.OMEGA_IE * math.sin(sc.latitude)
    # About the vertical: the revolution plus the Earth rate's Up component over 60 s.
    total_z = math.fsum(chunk.dtheta_m[:, 2])
    # 6000 exact-sum increments each within ~2 ulp (2e-19 rad) plus the reference's 1 ulp.
    assert total_z == pytest.approx(2 * math.pi + omega_up * 60.0, abs=3e-15)
    # The horizontal Earth rate turns with the gimbal and cancels over the revolution.
    for axis in (0, 1):
        # 6000 x ~1e-22 rad of round-off on increments of 6e-7 rad, exactly summed.
        assert abs(math.fsum(chunk.dtheta_m[:, axis])) < 1e-17
    np.testing.assert_array_equal(chunk.alpha[-1], 2 * math.pi)
    # While turning, each increment about z is (6 deg/s + Omega sin L) dt, to 2 ulps.
    np.testing.assert_allclose(chunk.dtheta_m[:, 2], (6 * DEG + omega_up) / RATE_HZ,
                               rtol=4e-16, atol=0)


def reference_rates(sc: Scenario, tt: Turntable, C_m_p: Array) -> Callable[[float], Array]:
    """w_im_m and f_m by the design's matrix formulas, from the public truth of each module."""
    def rates(t: float) -> Array:
        C_b_n = sc.C_b_n(t)
        C_m_b = tt.C_p_b(t) @ C_m_p
        C_m_n = C_b_n @ C_m_b
        lat, _, h = sc.position(np.array(t))
        v_n = sc.velocity_n(t)
        w_ie_n = earth.earth_rate_n(lat)
        w_en_n = earth.transport_rate_n(lat, h, v_n)
        w_im_m = (C_m_n.T @ (w_ie_n + w_en_n) + C_m_b.T @ sc.w_nb_b(t)
                  + C_m_p.T @ tt.w_bp_p(t))
        f_n = np.cross(2 * w_ie_n + w_en_n, v_n) - earth.gravity_n(lat, h)
        return np.concatenate([w_im_m, C_m_n.T @ f_n])
    return rates


def brute_force(sc: Scenario, tt: Turntable, C_m_p: Array, k: int) -> tuple[Array, Array]:
    """
    Adaptive Gauss-Kronrod integral of sample k, split at the profile's breakpoints.

    Returns the integral (6,) and its tolerance (6,) for comparison with the truth: 16 ulps
    of the triad's largest component (round-off of the chains and sums, and the truth's
    quadrature bound of 1.3e-16 relative), plus the reference's own time resolution: its
    float times t_(k-1) + u are off by up to ulp(t), which moves the integral by up to
    h ulp(t) |d rates/dt| (1e-13 m/s at t = 2e5 s; the truth reduces phases exactly).
    """
    rates = reference_rates(sc, tt, C_m_p)
    t_a = (k - 1) / RATE_HZ
    h = 1.0 / RATE_HZ
    p = tt.profile
    cycle = math.floor(t_a / p.period)
    breaks = [c * p.period + s for c in (cycle, cycle + 1) for s in p.start]
    inside = [b - t_a for b in breaks if t_a < b < t_a + h]
    # Integrate over the offset from t_a: the length is exactly 1/rate_hz, as in the truth
    # (t_k - t_(k-1) in floating point would not be).
    result, _ = quad_vec(lambda u: rates(t_a + u), 0.0, h, epsabs=1e-21, epsrel=1e-15,
                         points=inside or None)
    integral = np.asarray(result)
    step = 1e-3
    slope = np.max([np.abs(rates(t + step) - rates(t - step)) / (2 * step)
                    for t in (t_a + 2 * step, t_a + h - 2 * step)], axis=0)
    scale = np.repeat([np.max(np.abs(integral[:3])), np.max(np.abs(integral[3:]))], 3)
    tolerance = 16 * np.finfo(float).eps * scale + 2 * h * np.spacing(t_a + h) * slope
    return integral, tolerance


def assert_matches_brute_force(sc: Scenario, tt: Turntable, mount: str,
                               samples: list[int]) -> None:
    C_m_p = mounting_matrix(mount)
    gen = TruthGenerator(sc, tt, C_m_p, RATE_HZ)
    for k in samples:
        chunk = gen.increments(k - 1, k)
        reference, tolerance = brute_force(sc, tt, C_m_p, k)
        # The acceptance bounds hold everywhere, here with room to spare.
        assert np.all(tolerance[:3] < 1e-13) and np.all(tolerance[3:] < 1e-12)
        error = np.concatenate([chunk.dtheta_m[0], chunk.dv_m[0]]) - reference
        assert np.all(np.abs(error) <= tolerance), (k, error, tolerance)


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_increments_match_brute_force_over_zha16(mount: str) -> None:
    # First sample, mid-turn, the end of step 1's turn (t = 30 s), the start of its rest,
    # a step boundary (60 s), inner-gimbal turn, a later odd time and one near 56 h.
    samples = [1, 1500, 3000, 3001, 6000, 6001, 9001, 12345, 20_000_000]
    assert_matches_brute_force(default_scenario(), Turntable(builtin_scheme('zha16')), mount,
                               samples)


def test_increments_match_brute_force_with_breakpoints_inside_intervals() -> None:
    # 7 deg/s^2 ramps last 6/7 s: breakpoints fall inside sample intervals.
    tt = accelerating_turntable(7.0)
    off_grid = [b for b in tt.profile.start if abs(b * RATE_HZ - round(b * RATE_HZ)) > 1e-3]
    assert len(off_grid) == 14
    inside = [int(math.ceil(b * RATE_HZ)) for b in off_grid]
    assert_matches_brute_force(default_scenario(), tt, 'body_diagonal', inside + [50])


def test_increments_match_brute_force_with_breakpoints_on_sample_ends() -> None:
    # 12 deg/s^2 ramps last 0.5 s: every breakpoint is on a sample end up to round-off.
    tt = accelerating_turntable(12.0)
    ends = [int(round(b * RATE_HZ)) for b in tt.profile.start[1:]]
    assert_matches_brute_force(default_scenario(), tt, 'body_diagonal',
                               ends + [k + 1 for k in ends])


def test_increments_match_brute_force_on_a_course() -> None:
    sc = Scenario(velocity_east=12.0, velocity_north=-7.0, height=50.0)
    assert_matches_brute_force(sc, Turntable(builtin_scheme('zha16')), 'body_diagonal',
                               [1, 3001, 100_000])
    assert_matches_brute_force(sc, accelerating_turntable(7.0), 'traditional', [86, 3086])


def test_increments_match_brute_force_for_large_fast_sway() -> None:
    # Sways of up to 50 deg at periods of 2-5 s: the library-sine branches of the offsets
    # and a larger node count.
    sc = Scenario(heading=Sway(amplitude=0.7, period=3.0, phase=0.3, mean=0.4),
                  pitch=Sway(amplitude=0.5, period=2.0, phase=1.0, mean=0.2),
                  roll=Sway(amplitude=0.9, period=5.0, phase=-0.5, mean=-0.3))
    tt = Turntable(builtin_scheme('zha16'))
    assert TruthGenerator(sc, tt, 'body_diagonal', RATE_HZ).nodes == 4
    assert_matches_brute_force(sc, tt, 'body_diagonal', [1, 777, 3001, 5000])


def test_gimbal_angles_are_the_turntable_truth() -> None:
    tt = accelerating_turntable(7.0)
    gen = TruthGenerator(default_scenario(), tt, 'body_diagonal', RATE_HZ)
    chunk = gen.increments(0, 20_000)
    state = tt.state(chunk.t)
    # Same formula, same operations: bit for bit.
    np.testing.assert_array_equal(chunk.alpha, state.alpha)
    np.testing.assert_array_equal(chunk.beta, state.beta)
    np.testing.assert_array_equal(chunk.t, np.arange(1, 20_001) / RATE_HZ)


@pytest.mark.parametrize('case', ['zha16', 'accelerating', 'course'])
def test_output_does_not_depend_on_chunking(case: str) -> None:
    sc = Scenario(velocity_east=5.0, velocity_north=3.0) if case == 'course' \
        else default_scenario()
    tt = accelerating_turntable(7.0) if case == 'accelerating' \
        else Turntable(builtin_scheme('zha16'))
    gen = TruthGenerator(sc, tt, 'body_diagonal', RATE_HZ)
    k0, n = 2900, 1200  # across step 1's end at t = 30 s and several phase blocks
    whole = gen.increments(k0, k0 + n)
    for size in (1, 7, 1000):
        parts = [gen.increments(a, min(a + size, k0 + n)) for a in range(k0, k0 + n, size)]
        for name in ('t', 'dtheta_m', 'dv_m', 'alpha', 'beta'):
            np.testing.assert_array_equal(
                np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name),
                err_msg=f'{name}, chunks of {size}')
    from_iterator = list(gen.chunks(3000, 1024))
    assert [len(c.t) for c in from_iterator] == [1024, 1024, 952]
    np.testing.assert_array_equal(np.concatenate([c.dv_m for c in from_iterator])[k0:],
                                  whole.dv_m[:3000 - k0])


@pytest.mark.parametrize('case', ['zha16', 'accelerating'])
def test_mountings_sharing_the_gimbals_get_the_bits_of_their_own_generators(case: str
                                                                           ) -> None:
    tt = accelerating_turntable(7.0) if case == 'accelerating' \
        else Turntable(builtin_scheme('zha16'))
    sc = default_scenario()
    # A custom mounting too: nothing may depend on the built-in matrices' zeros.
    custom = rotation.rx(0.3) @ rotation.rz(-1.1)
    mounts: list[object] = ['traditional', 'body_diagonal', custom]
    shared = TruthGenerator(sc, tt, 'traditional', RATE_HZ)
    k0, k1 = 2900, 4100  # across step 1's end (a breakpoint) and several phase blocks
    chunks = shared.increments_mounted(k0, k1, mounts)
    assert len(chunks) == 3
    for mount, chunk in zip(mounts, chunks, strict=True):
        alone = TruthGenerator(sc, tt, mount, RATE_HZ).increments(k0, k1)  # type: ignore[arg-type]
        for name in ('t', 'dtheta_m', 'dv_m', 'alpha', 'beta'):
            np.testing.assert_array_equal(getattr(chunk, name), getattr(alone, name),
                                          err_msg=f'{name}, {mount}')
    with pytest.raises(TruthError, match='at least one'):
        shared.increments_mounted(k0, k1, [])
    with pytest.raises(TruthError, match='k0'):
        shared.increments_mounted(5, 4, mounts)


def test_phase_keeps_its_digits_late_in_a_long_run() -> None:
    # Moored default scenario on zha16 repeats every lcm(7, 12, 8, 960) = 6720 s: the last
    # sample of 72 h must equal its image 38 periods earlier to round-off.
    gen = TruthGenerator(default_scenario(), Turntable(builtin_scheme('zha16')),
                         'body_diagonal', RATE_HZ)
    late = gen.increments(25_919_990, 25_920_000)
    early = gen.increments(25_919_990 - 38 * 672_000, 25_920_000 - 38 * 672_000)
    # Exact phase reduction leaves ulp-level differences (1e-19 rad, 1e-17 m/s); unreduced
    # float times would leave ~1e-13 m/s.
    np.testing.assert_allclose(late.dtheta_m, early.dtheta_m, rtol=0, atol=1e-18)
    np.testing.assert_allclose(late.dv_m, early.dv_m, rtol=0, atol=1e-16)


def test_quadrature_has_converged() -> None:
    sc = default_scenario()
    assert TruthGenerator(sc, Turntable(builtin_scheme('zha16')), 'body_diagonal',
                          RATE_HZ).nodes == 3
    tt = accelerating_turntable(7.0)
    # The ramps widen the band estimate (sqrt of 7 deg/s^2): the bound asks for 4 nodes.
    assert TruthGenerator(sc, tt, 'body_diagonal', RATE_HZ).nodes == 4
    three = TruthGenerator(sc, tt, 'body_diagonal', RATE_HZ, nodes=3)
    many = TruthGenerator(sc, tt, 'body_diagonal', RATE_HZ, nodes=8)
    a, b = three.increments(0, 6000), many.increments(0, 6000)
    # The 3-node bound is 1.3e-16 relative (1.3e-17 m/s on 0.1 m/s, 2e-19 rad on 1.2e-3 rad);
    # round-off of the two sums adds up to ~ 6 ulps (ulp(0.08) = 1.4e-17 m/s,
    # ulp(1.2e-3) = 2.2e-19 rad).
    np.testing.assert_allclose(a.dv_m, b.dv_m, rtol=0, atol=1e-16)
    np.testing.assert_allclose(a.dtheta_m, b.dtheta_m, rtol=0, atol=1.5e-18)
    two = TruthGenerator(sc, tt, 'body_diagonal', RATE_HZ, nodes=2).increments(0, 6000)
    # Two nodes are measurably worse: the choice of three is not arbitrary.
    assert np.max(np.abs(two.dv_m - b.dv_m)) > 1e-15


def test_node_count_follows_the_error_bound() -> None:
    assert node_count(0.025) == 3
    assert node_count(0.25) > 3
    gen = TruthGenerator(default_scenario(), Turntable(builtin_scheme('zha16')),
                         'traditional', 10.0)
    assert gen.nodes > 3 and gen.error_bound <= 2.0**-52
    with pytest.raises(TruthError, match='too fast for the sample rate'):
        node_count(20.0)


@pytest.mark.parametrize(('kwargs', 'fragment'), [
    ({'rate_hz': 0.0}, 'rate_hz = 0.0: allowed: a number > 0'),
    ({'rate_hz': math.nan}, 'rate_hz = nan'),
    ({'nodes': 0}, 'nodes = 0: allowed'),
    ({'C_m_p': 'diagonal'}, "C_m_p = 'diagonal': allowed: traditional, body_diagonal"),
    ({'C_m_p': np.diag([1.0, 1.0, -1.0])}, 'reflection'),
])
def test_bad_configuration_is_rejected(kwargs: dict[str, object], fragment: str) -> None:
    args: dict[str, object] = {'scenario': default_scenario(),
                               'turntable': Turntable(builtin_scheme('zha16')),
                               'C_m_p': 'traditional', 'rate_hz': RATE_HZ}
    args.update(kwargs)
    with pytest.raises(ValueError) as info:
        TruthGenerator(**args)  # type: ignore[arg-type]
    assert fragment in str(info.value)


def test_bad_sample_range_is_rejected() -> None:
    gen = TruthGenerator(default_scenario(), Turntable(builtin_scheme('zha16')),
                         'traditional', RATE_HZ)
    with pytest.raises(TruthError, match=r'\(k0, k1\) = \(5, 4\): allowed'):
        gen.increments(5, 4)
    with pytest.raises(TruthError, match='chunk_size'):
        list(gen.chunks(10, 0))


# --- Gimbal angles from joint states (increments_at_ticks) -----------------------------------

class LinearGimbals:
    """Gimbals turning at constant rate between ticks: the reference of increments_at_ticks."""

    def __init__(self, k0: int, alpha: Array, beta: Array) -> None:
        self.k0, self.alpha, self.beta = k0, alpha, beta

    def _interval(self, t: float) -> tuple[int, float, float, float]:
        i = min(max(int(math.floor(t * RATE_HZ)) - self.k0, 0), len(self.alpha) - 2)
        t_a = (self.k0 + i) / RATE_HZ
        # The step over the ticks' float spacing (the integral itself runs over exactly
        # 1 / rate_hz, as in brute_force).
        spacing = (self.k0 + i + 1) / RATE_HZ - t_a
        rate_a = (self.alpha[i + 1] - self.alpha[i]) / spacing
        rate_b = (self.beta[i + 1] - self.beta[i]) / spacing
        return i, t - t_a, rate_a, rate_b

    def C_p_b(self, t: float) -> Array:
        i, tau, rate_a, rate_b = self._interval(t)
        return turntable.C_p_b(self.alpha[i] + tau * rate_a, self.beta[i] + tau * rate_b)

    def w_bp_p(self, t: float) -> Array:
        i, tau, rate_a, rate_b = self._interval(t)
        return turntable.w_bp_p(self.beta[i] + tau * rate_b, rate_a, rate_b)


def test_joint_state_angles_reproduce_the_ideal_profile() -> None:
    sc = default_scenario()
    tt = Turntable(builtin_scheme('zha16'))
    n = 30_000  # 300 s: steps 1 to 5, turns of both gimbals and rests
    state = tt.state(np.arange(n + 1) / RATE_HZ)
    for mount in ('traditional', 'body_diagonal'):
        profile = TruthGenerator(sc, tt, mount, RATE_HZ).increments(0, n)
        ticks = TruthGenerator(sc, None, mount, RATE_HZ)
        assert ticks.nodes == 3  # as the profile-driven generator: the same quadrature
        out = ticks.increments_at_ticks(0, state.alpha, state.beta)
        np.testing.assert_array_equal(out.t, profile.t)
        np.testing.assert_array_equal(out.alpha, state.alpha[1:])
        # The ideal profile changes rate only on ticks, so the constant-rate reconstruction
        # is the profile; what remains is the rounding of the angles at the ticks (joint
        # states carry alpha_k rounded to ulp(pi) = 4.4e-16 rad, the profile evaluates the
        # angle inside the interval from its exact segment start). Bound: dv to 1e-15
        # relative to |dv| (the gravity increment rotated by angles off by ~1 ulp); dtheta
        # to 2 ulp(pi) = 8.9e-16 rad absolute, i.e. 1e-15 relative to the gimbal angle that
        # the joint state carries (the increment of a turning gimbal, 1e-3 rad, cannot be
        # known better than the difference of two rounded angles).
        np.testing.assert_allclose(out.dv_m, profile.dv_m, rtol=0,
                                   atol=1e-15 * float(np.max(np.abs(profile.dv_m))))
        np.testing.assert_allclose(out.dtheta_m, profile.dtheta_m, rtol=0,
                                   atol=2 * np.spacing(math.pi))
        # While both gimbals rest, the static path sees the same angles: identical bits.
        resting = (np.diff(state.alpha) == 0) & (np.diff(state.beta) == 0)
        assert resting.sum() >= n // 2
        np.testing.assert_array_equal(out.dtheta_m[resting], profile.dtheta_m[resting])
        np.testing.assert_array_equal(out.dv_m[resting], profile.dv_m[resting])


def test_joint_state_increments_match_brute_force_with_constant_gimbal_rate() -> None:
    # Irregular angles (each interval its own rate, both gimbals at once, rates up to the
    # assumed bound) on a swaying vehicle: the kernel's piecewise-linear gimbals against
    # an adaptive integral of the design document's matrix formulas with the same linear gimbals.
    rng = np.random.default_rng(7)
    sc = default_scenario()
    k0, n = 4321, 12
    rates = rng.uniform(-8.0, 8.0, size=(n, 2)) * DEG
    rates[3] = 0.0  # one interval at rest, one with the outer gimbal only
    rates[7, 1] = 0.0
    alpha = np.concatenate([[1.1], 1.1 + np.cumsum(rates[:, 0]) / RATE_HZ])
    beta = np.concatenate([[-0.4], -0.4 - np.cumsum(rates[:, 1]) / RATE_HZ])
    gimbals = LinearGimbals(k0, alpha, beta)
    for mount in ('traditional', 'body_diagonal'):
        C_m_p = mounting_matrix(mount)
        gen = TruthGenerator(sc, None, C_m_p, RATE_HZ)
        out = gen.increments_at_ticks(k0, alpha, beta)
        rates_ref = reference_rates(sc, gimbals, C_m_p)  # type: ignore[arg-type]
        for i in range(n):
            t_a = (k0 + i) / RATE_HZ
            result, _ = quad_vec(lambda u, t_a=t_a, f=rates_ref: f(t_a + u), 0.0, 1.0 / RATE_HZ,
                                 epsabs=1e-21, epsrel=1e-15)
            reference = np.asarray(result)
            # 16 ulps of each triad's largest component, as brute_force() argues.
            scale = np.repeat([np.max(np.abs(reference[:3])),
                               np.max(np.abs(reference[3:]))], 3)
            error = np.concatenate([out.dtheta_m[i], out.dv_m[i]]) - reference
            assert np.all(np.abs(error) <= 16 * np.finfo(float).eps * scale), (i, error)


def test_joint_state_increments_do_not_depend_on_chunking() -> None:
    sc = Scenario(velocity_east=5.0, velocity_north=3.0)
    tt = Turntable(builtin_scheme('zha16'))
    k0, n = 2900, 400  # across step 1's end at t = 30 s
    state = tt.state(np.arange(k0, k0 + n + 1) / RATE_HZ)
    gen = TruthGenerator(sc, None, 'body_diagonal', RATE_HZ)
    whole = gen.increments_at_ticks(k0, state.alpha, state.beta)
    for size in (1, 7, 150):
        parts = [gen.increments_at_ticks(k0 + a, state.alpha[a:a + size + 1],
                                         state.beta[a:a + size + 1])
                 for a in range(0, n, size)]
        for name in ('t', 'dtheta_m', 'dv_m', 'alpha', 'beta'):
            np.testing.assert_array_equal(
                np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name),
                err_msg=f'{name}, chunks of {size}')


def test_generator_without_turntable_rejects_profile_use_and_bad_ticks() -> None:
    gen = TruthGenerator(default_scenario(), None, 'traditional', RATE_HZ)
    with pytest.raises(TruthError, match='no turntable profile'):
        gen.increments(0, 10)
    with pytest.raises(TruthError, match='k0 = -1'):
        gen.increments_at_ticks(-1, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(TruthError, match='shapes'):
        gen.increments_at_ticks(0, [0.0, 0.0], [0.0])
    with pytest.raises(TruthError, match='finite'):
        gen.increments_at_ticks(0, [0.0, math.nan], [0.0, 0.0])
    with pytest.raises(TruthError, match='max_gimbal_rate = -1.0'):
        TruthGenerator(default_scenario(), None, 'traditional', RATE_HZ, max_gimbal_rate=-1.0)
    assert len(gen.increments_at_ticks(5, [0.1], [0.2]).t) == 0
