"""Tests of rins_core.imu_model: deterministic errors, noise statistics, seeds, parameters."""

import math

import numpy as np
import pytest

from rins_core.config import IMU_SIM_PARAMS, imu_errors_from_params
from rins_core.imu_model import (
    DRAW_SIZE,
    DRAWN_TERMS,
    ERROR_DRAWS,
    IMU_ERROR_PARAMS,
    RANDOM_STREAMS,
    ImuErrorInjector,
    ImuErrorModel,
    ImuErrorModelError,
    TriadErrors,
    default_error_model,
    deterministic_error_values,
    draw_errors,
    error_model_from_params,
    imu_message_covariances,
    increment_noise_std,
    select_errors,
)
from rins_core.params import ParamError, defaults, validate_params
from rins_core.units import ARCSEC, DEG_PER_H, DEG_PER_SQRT_H, MICRO_G, PPM

RATE_HZ = 100.0
DT = 1.0 / RATE_HZ


def true_increments(n: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Plausible true increments: rotation of ~1e-3 rad and specific force of ~1 g."""
    rng = np.random.default_rng(seed)
    dtheta = rng.normal(0.0, 1e-3, (n, 3))
    dv = rng.normal(0.0, 0.03, (n, 3)) + np.array([0.0, 0.0, 9.8 * DT])
    return dtheta, dv


def test_table4_defaults() -> None:
    model = default_error_model()
    assert error_model_from_params({}) == model
    assert error_model_from_params(defaults(IMU_ERROR_PARAMS)) == model
    g, a = model.gyro, model.accel
    np.testing.assert_array_equal(g.bias, 0.001 * DEG_PER_H)
    np.testing.assert_array_equal(g.white_noise, 0.0003 * DEG_PER_SQRT_H)
    np.testing.assert_array_equal(g.scale_factor, 5 * PPM)
    np.testing.assert_array_equal(g.installation, np.full(6, 5 * ARCSEC))
    np.testing.assert_array_equal(a.bias, 10 * MICRO_G)
    np.testing.assert_array_equal(a.white_noise, 1 * MICRO_G)
    np.testing.assert_array_equal(a.scale_factor, 10 * PPM)
    np.testing.assert_array_equal(a.installation, np.full(6, 10 * ARCSEC))
    for triad in (g, a):
        assert not triad.enabled('bias_instability') and not triad.enabled('quantization')
    # 0.0003 deg/sqrt(h) is 8.7e-8 rad/sqrt(s); 1 micro-g/sqrt(Hz) is 9.8e-6 m/s/sqrt(s).
    # Tolerance: the printed digits.
    assert g.white_noise[0] == pytest.approx(8.7266e-8, rel=1e-4)
    assert a.white_noise[0] == pytest.approx(9.80665e-6, rel=1e-6)


def test_deterministic_errors_are_the_matrix_and_bias() -> None:
    k = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) * 1e-5  # k12 k13 k21 k23 k31 k32
    gyro = TriadErrors(bias=[1e-6, -2e-6, 3e-6], scale_factor=[1e-5, 2e-5, -3e-5],
                       installation=k)
    M = gyro.matrix()
    expected_M = np.array([[1 + 1e-5, k[0], k[1]], [k[2], 1 + 2e-5, k[3]],
                           [k[4], k[5], 1 - 3e-5]])
    np.testing.assert_array_equal(M, expected_M)
    injector = ImuErrorInjector(ImuErrorModel(gyro=gyro), RATE_HZ)
    dtheta, dv = true_increments(1000)
    measured_dtheta, measured_dv = injector.apply(dtheta, dv)
    # x + E x + b dt vs (I + E) x + b dt: two orders of the same sum, a few ulps of 1e-3 rad.
    np.testing.assert_allclose(measured_dtheta, dtheta @ M.T + gyro.bias * DT, rtol=0,
                               atol=2e-18)
    np.testing.assert_array_equal(measured_dv, dv)  # accelerometers are error-free here


def test_error_free_model_is_the_identity() -> None:
    dtheta, dv = true_increments(500)
    out_theta, out_v = ImuErrorInjector(ImuErrorModel(), RATE_HZ).apply(dtheta, dv)
    np.testing.assert_array_equal(out_theta, dtheta)
    np.testing.assert_array_equal(out_v, dv)


def sample_std_bound(n: int) -> float:
    """
    Five standard deviations of the relative error of a sample standard deviation.

    ``(n - 1) s^2 / sigma^2`` is chi-squared with ``n - 1`` degrees of freedom, so ``s /
    sigma`` is chi-distributed with mean ~1 and standard deviation ~``1 / sqrt(2 n)``; five
    of them bound a seeded draw (false alarm 6e-7 for an unseeded one).
    """
    return 5.0 / math.sqrt(2.0 * n)


def test_white_noise_statistics() -> None:
    model = ImuErrorModel(gyro=TriadErrors(white_noise=[0.0003 * DEG_PER_SQRT_H, 0.001
                                                        * DEG_PER_SQRT_H, 0.0]),
                          accel=TriadErrors(white_noise=1.0 * MICRO_G), seed=11)
    n = 400_000
    zeros = np.zeros((n, 3))
    dtheta, dv = ImuErrorInjector(model, RATE_HZ).apply(zeros, zeros)
    gyro_std, accel_std = increment_noise_std(model, RATE_HZ)
    np.testing.assert_array_equal(gyro_std, model.gyro.white_noise * math.sqrt(DT))
    for measured, sigma in ((dtheta, gyro_std), (dv, accel_std)):
        for axis in range(3):
            if sigma[axis] == 0.0:
                assert np.all(measured[:, axis] == 0.0)
                continue
            s = np.std(measured[:, axis], ddof=1)
            assert abs(s / sigma[axis] - 1.0) < sample_std_bound(n)
            # Sample mean: standard deviation sigma / sqrt(n); five of them.
            assert abs(np.mean(measured[:, axis])) < 5.0 * sigma[axis] / math.sqrt(n)
    # Independent axes: sample correlation has standard deviation 1/sqrt(n); five of them.
    assert abs(np.corrcoef(dv[:, 0], dv[:, 1])[0, 1]) < 5.0 / math.sqrt(n)


def test_gauss_markov_stationary_variance_and_autocorrelation() -> None:
    sigma = 0.01 * DEG_PER_H
    tau = 0.2  # 20 samples, so that a short run covers many correlation times
    model = ImuErrorModel(gyro=TriadErrors(bias_instability=sigma, correlation_time=tau),
                          seed=5)
    n = 400_000
    zeros = np.zeros((n, 3))
    dtheta, _ = ImuErrorInjector(model, RATE_HZ).apply(zeros, zeros)
    b = dtheta / DT
    phi = math.exp(-DT / tau)
    # An AR(1) series has var(s^2)/sigma^4 ~ (2/n)(1 + phi^2)/(1 - phi^2): five of those.
    effective = (1 + phi**2) / (1 - phi**2)
    var_bound = 5.0 * math.sqrt(2.0 * effective / n)
    # Bartlett: the sample autocorrelation has standard deviation below sqrt(effective/n).
    acf_bound = 5.0 * math.sqrt(effective / n)
    for axis in range(3):
        x = b[:, axis]
        assert abs(np.var(x) / sigma**2 - 1.0) < var_bound
        x0 = x - np.mean(x)
        for lag in (1, 5, 20, 60):
            r = np.dot(x0[:-lag], x0[lag:]) / np.dot(x0, x0)
            assert abs(r - phi**lag) < acf_bound, (axis, lag, r, phi**lag)


def test_gauss_markov_starts_stationary() -> None:
    # The first sample's bias over many seeds has the stationary std sigma, not the one-step
    # std sigma sqrt(1 - phi^2) of a process started at zero (0.1 sigma here).
    sigma = 1.0 * MICRO_G
    firsts = []
    for seed in range(3000):
        model = ImuErrorModel(accel=TriadErrors(bias_instability=sigma, correlation_time=1.0),
                              seed=seed)
        _, dv = ImuErrorInjector(model, RATE_HZ).apply(np.zeros((1, 3)), np.zeros((1, 3)))
        firsts.append(dv[0] / DT)
    values = np.concatenate(firsts)
    assert abs(np.std(values) / sigma - 1.0) < sample_std_bound(values.size)


def test_quantisation_keeps_the_running_sum_within_half_an_lsb() -> None:
    lsb_theta = 0.05 * ARCSEC
    lsb_v = 1e-4
    model = ImuErrorModel(gyro=TriadErrors(quantization=lsb_theta),
                          accel=TriadErrors(quantization=[lsb_v, 2 * lsb_v, 0.0]))
    dtheta, dv = true_increments(20_000)
    injector = ImuErrorInjector(model, RATE_HZ)
    parts = [injector.apply(dtheta[a:a + 333], dv[a:a + 333]) for a in range(0, 20_000, 333)]
    q_theta = np.concatenate([p[0] for p in parts])
    q_v = np.concatenate([p[1] for p in parts])
    # Every output is a whole number of LSBs (to the round-off of the division).
    np.testing.assert_allclose(q_theta / lsb_theta, np.round(q_theta / lsb_theta), atol=1e-6)
    np.testing.assert_allclose(q_v[:, :2] / [lsb_v, 2 * lsb_v],
                               np.round(q_v[:, :2] / [lsb_v, 2 * lsb_v]), atol=1e-6)
    np.testing.assert_array_equal(q_v[:, 2], dv[:, 2])
    # The running sums differ by the carried remainder, at most half an LSB. Sums in long
    # double (eps 1e-19) keep the reference's round-off below 1e-15 rad and 1e-11 m/s; the
    # quantiser's own rounding of v = x + r (eps |v| per sample, the rest is exact by
    # Sterbenz) adds at most 20000 eps |v|: 4e-15 rad and 3e-13 m/s.
    def drift(out: np.ndarray, inp: np.ndarray) -> np.ndarray:
        result: np.ndarray = np.cumsum(out.astype(np.longdouble), axis=0) - np.cumsum(
            inp.astype(np.longdouble), axis=0)
        return result.astype(np.float64)

    drift_theta = drift(q_theta, dtheta)
    assert np.max(np.abs(drift_theta)) <= 0.5 * lsb_theta + 1e-14
    drift_v = drift(q_v[:, :2], dv[:, :2])
    assert np.all(np.max(np.abs(drift_v), axis=0) <= 0.5 * np.array([lsb_v, 2 * lsb_v])
                  + 1e-11)
    # The carried remainder is the drift, to the same round-off.
    np.testing.assert_allclose(-drift_theta[-1], injector.state.gyro.remainder, rtol=0,
                               atol=1e-14)


def everything_model(seed: int) -> ImuErrorModel:
    table4 = default_error_model(seed)
    return ImuErrorModel(
        gyro=table4.gyro.replace(bias_instability=0.003 * DEG_PER_H, correlation_time=100.0,
                                 quantization=0.01 * ARCSEC),
        accel=table4.accel.replace(bias_instability=[5 * MICRO_G, 0.0, 2 * MICRO_G],
                                   correlation_time=[30.0, 1.0, 600.0], quantization=1e-6),
        seed=seed,
    )


def test_same_seed_same_bits_whatever_the_chunking() -> None:
    dtheta, dv = true_increments(3000)
    model = everything_model(seed=42)
    whole = ImuErrorInjector(model, RATE_HZ).apply(dtheta, dv)
    for size in (1, 7, 1000):
        injector = ImuErrorInjector(model, RATE_HZ)
        parts = [injector.apply(dtheta[a:a + size], dv[a:a + size])
                 for a in range(0, 3000, size)]
        np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), whole[0])
        np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), whole[1])
        assert injector.state.samples == 3000
    other = ImuErrorInjector(model, RATE_HZ, seed=43).apply(dtheta, dv)
    assert not np.array_equal(other[0], whole[0])
    assert not np.array_equal(other[1], whole[1])


def test_enabling_one_process_leaves_the_others_draws_alone() -> None:
    dtheta, dv = true_increments(2000)
    white = TriadErrors(white_noise=0.0003 * DEG_PER_SQRT_H)
    only_gyro_white = ImuErrorModel(gyro=white, seed=3)
    busy = everything_model(seed=3)
    with_accel = ImuErrorModel(gyro=white, accel=busy.accel, seed=3)
    a = ImuErrorInjector(only_gyro_white, RATE_HZ).apply(dtheta, dv)
    b = ImuErrorInjector(with_accel, RATE_HZ).apply(dtheta, dv)
    np.testing.assert_array_equal(a[0], b[0])
    # Adding the gyro Gauss-Markov process adds exactly its own sequence to the gyro output.
    gm = TriadErrors(bias_instability=0.01 * DEG_PER_H, correlation_time=50.0)
    both = white.replace(bias_instability=gm.bias_instability,
                         correlation_time=gm.correlation_time)
    zeros = np.zeros_like(dtheta)
    c = ImuErrorInjector(ImuErrorModel(gyro=both, seed=3), RATE_HZ).apply(zeros, zeros)
    w = ImuErrorInjector(ImuErrorModel(gyro=white, seed=3), RATE_HZ).apply(zeros, zeros)
    g = ImuErrorInjector(ImuErrorModel(gyro=gm, seed=3), RATE_HZ).apply(zeros, zeros)
    # The kernel adds the same two numbers in the same order as numpy here: bit for bit.
    np.testing.assert_array_equal(c[0], w[0] + g[0])


def test_select_errors() -> None:
    model = everything_model(seed=1)
    assert select_errors(model, 'all') is model
    # The correlation time is a parameter of bias instability, not a term: it stays.
    tau_g, tau_a = model.gyro.correlation_time, model.accel.correlation_time
    none = select_errors(model, 'none')
    assert none == ImuErrorModel(gyro=TriadErrors(correlation_time=tau_g),
                                 accel=TriadErrors(correlation_time=tau_a), seed=1)
    bias = select_errors(model, 'bias')
    assert bias == ImuErrorModel(gyro=TriadErrors(bias=model.gyro.bias, correlation_time=tau_g),
                                 accel=TriadErrors(bias=model.accel.bias,
                                                   correlation_time=tau_a), seed=1)
    mixed = select_errors(model, ' gyro_random, accel_installation,scale_factor ')
    assert mixed.gyro.enabled('white_noise') and mixed.gyro.enabled('bias_instability')
    assert mixed.gyro.enabled('scale_factor') and mixed.accel.enabled('scale_factor')
    assert not mixed.gyro.enabled('installation') and mixed.accel.enabled('installation')
    assert not mixed.accel.enabled('white_noise') and not mixed.accel.enabled('bias')
    assert not mixed.gyro.enabled('quantization')


@pytest.mark.parametrize(('spec', 'fragment'), [
    ('bias,noise', "unknown word 'noise'; allowed: none, all, bias, random, scale_factor"),
    ('gyro_bais', "unknown word 'gyro_bais'"),
    ('', "unknown word ''"),
    ('none,bias', '"all" and "none" stand alone'),
])
def test_select_errors_rejects_unknown_words(spec: str, fragment: str) -> None:
    with pytest.raises(ImuErrorModelError) as info:
        select_errors(default_error_model(), spec)
    assert fragment in str(info.value)
    if 'unknown' in fragment:
        assert 'accel_quantization' in str(info.value)  # the whole list is shown


def test_per_axis_and_six_angle_parameters() -> None:
    model = error_model_from_params({
        'gyro_bias_deg_per_h': [0.001, 0.002, -0.003],
        'accel_installation_arcsec': [1, 2, 3, 4, 5, 6],
        'gyro_arw_deg_per_sqrt_h': [0.0],
        'accel_quantization_m_per_s': [1e-5],
        'seed': 9,
        'mount': 'body_diagonal',  # another component's key: ignored by default
    })
    np.testing.assert_array_equal(model.gyro.bias, np.array([0.001, 0.002, -0.003]) * DEG_PER_H)
    np.testing.assert_array_equal(model.accel.installation, np.arange(1, 7) * ARCSEC)
    assert not model.gyro.enabled('white_noise')
    np.testing.assert_array_equal(model.accel.quantization, 1e-5)
    assert model.seed == 9
    E = model.accel.error_matrix()
    assert (E[0, 1], E[0, 2], E[1, 0], E[1, 2], E[2, 0], E[2, 1]) == tuple(np.arange(1, 7)
                                                                          * ARCSEC)


@pytest.mark.parametrize(('values', 'fragment'), [
    ({'gyro_bias_deg_per_h': [1.0, 2.0]},
     'gyro_bias_deg_per_h = [1.0, 2.0]: allowed: a list of 1 or 3 numbers >= -3600 <= 3600 '
     '[deg/h]'),
    ({'gyro_arw_deg_per_sqrt_h': [-0.1]},
     'gyro_arw_deg_per_sqrt_h = [-0.1]: allowed: a list of 1 or 3 numbers >= 0'),
    ({'accel_installation_arcsec': [1.0, 2.0, 3.0]},
     'accel_installation_arcsec = [1.0, 2.0, 3.0]: allowed: a list of 1 or 6 numbers'),
    ({'gyro_correlation_time_s': [0.0]},
     'gyro_correlation_time_s = [0.0]: allowed: numbers > 0 [s]'),
    ({'accel_bias_ug': 'ten'}, "accel_bias_ug = 'ten': allowed: a list of 1 or 3 numbers"),
    # Finite but absurd: it ran before and every figure came out NaN.
    ({'gyro_bias_deg_per_h': [1.0e300]}, 'gyro_bias_deg_per_h = [1e+300]: allowed: a list'),
    ({'seed': 10**23}, 'seed = 100000000000000000000000: allowed: an integer >= 0 <= 9.22337e+18'),
    ({'seed': -1}, 'seed = -1: allowed: an integer >= 0'),
    ({'seed': 1.5}, 'seed = 1.5: allowed: an integer'),
])
def test_bad_parameters_are_rejected(values: dict[str, object], fragment: str) -> None:
    with pytest.raises(ParamError) as info:
        error_model_from_params(values, section='imu_sim_node')
    assert f'imu_sim_node.{fragment}' in str(info.value)


def test_unknown_parameter_can_be_rejected() -> None:
    with pytest.raises(ParamError, match='gyro_bias: unknown parameter; allowed: .*seed'):
        error_model_from_params({'gyro_bias': [1.0]}, allow_unknown=False)


@pytest.mark.parametrize(('kwargs', 'fragment'), [
    ({'white_noise': -1.0}, 'white_noise = -1.0: allowed: >= 0'),
    ({'correlation_time': [1.0, 0.0, 1.0]}, 'correlation_time = [1.0, 0.0, 1.0]: allowed: > 0'),
    ({'installation': [1.0, 2.0, 3.0]}, 'installation = [1.0, 2.0, 3.0]: allowed: one number '
                                        'or 6'),
    ({'bias': math.nan}, 'bias = nan: allowed: finite numbers'),
])
def test_bad_triad_errors_are_rejected(kwargs: dict[str, object], fragment: str) -> None:
    with pytest.raises(ImuErrorModelError) as info:
        TriadErrors(**kwargs)  # type: ignore[arg-type]
    assert fragment in str(info.value)


def test_bad_injector_arguments_are_rejected() -> None:
    with pytest.raises(ImuErrorModelError, match='rate_hz = 0: allowed: a number > 0'):
        ImuErrorInjector(default_error_model(), 0)
    with pytest.raises(ImuErrorModelError, match='seed = -2'):
        ImuErrorInjector(default_error_model(), RATE_HZ, seed=-2)
    injector = ImuErrorInjector(default_error_model(), RATE_HZ)
    with pytest.raises(ImuErrorModelError, match=r'shape \(4,\), expected \(N, 3\)'):
        injector.apply(np.zeros(4), np.zeros(4))


def test_imu_message_covariances() -> None:
    model = default_error_model()
    gyro_cov, accel_cov = imu_message_covariances(model, RATE_HZ)
    # Rate noise: (N sqrt(dt) / dt)^2 = N^2 / dt. Tolerance: a few ulps.
    np.testing.assert_allclose(np.diag(gyro_cov), model.gyro.white_noise**2 * RATE_HZ,
                               rtol=1e-15)
    np.testing.assert_allclose(np.diag(accel_cov), model.accel.white_noise**2 * RATE_HZ,
                               rtol=1e-15)
    assert np.count_nonzero(gyro_cov - np.diag(np.diag(gyro_cov))) == 0
    quantised = ImuErrorModel(accel=TriadErrors(quantization=1e-3))
    _, accel_cov = imu_message_covariances(quantised, RATE_HZ)
    # Difference of two remainders uniform over one LSB: LSB^2 / 6, over dt^2.
    np.testing.assert_allclose(np.diag(accel_cov), 1e-6 / 6 * RATE_HZ**2, rtol=1e-15)


# ---------------------------------------------------------------------------------------------
# Error realizations (draw_errors, the error_draw parameter).

DRAW_SEEDS = range(1, 501)


def drawn_vector(model: ImuErrorModel) -> np.ndarray:
    """The 24 drawn values of a model, in the draw's order (DRAWN_TERMS)."""
    return np.concatenate([getattr(model.triad(t), term) for t, term, _ in DRAWN_TERMS])


def table4_magnitudes() -> np.ndarray:
    return drawn_vector(default_error_model())


def test_fixed_draw_is_todays_model_bit_for_bit() -> None:
    model = default_error_model(seed=3)
    assert draw_errors(model, 'fixed') is model
    # The params path of every run and of the live node: fixed (the default) is the model
    # the parameters gave before error draws existed.
    today = select_errors(error_model_from_params({'seed': 3}), 'all')
    assert imu_errors_from_params(validate_params(IMU_SIM_PARAMS, {'seed': 3})) == today
    # The noise streams keep their spawn keys, so their numbers are today's.
    assert {k: v for k, v in RANDOM_STREAMS.items() if k != 'error_draw'} == {
        'gyro_white_noise': 0, 'accel_white_noise': 1, 'gyro_bias_instability': 2,
        'accel_bias_instability': 3}
    dtheta, dv = true_increments(2000)
    a = ImuErrorInjector(imu_errors_from_params(validate_params(IMU_SIM_PARAMS, {'seed': 3})),
                         RATE_HZ).apply(dtheta, dv)
    b = ImuErrorInjector(today, RATE_HZ).apply(dtheta, dv)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_signs_keep_the_magnitudes_and_are_balanced() -> None:
    magnitudes = table4_magnitudes()
    signs = np.array([drawn_vector(draw_errors(default_error_model(seed=s), 'signs'))
                      / magnitudes for s in DRAW_SEEDS])
    # The configured magnitude exactly, with a sign (|v| * 1.0 or * -1.0 is exact).
    np.testing.assert_array_equal(np.abs(signs), 1.0)
    n = signs.shape[0]
    positive = np.sum(signs > 0, axis=0)
    # Binomial(500, 1/2) per term: mean 250, std 11.2; 4 std (two-sided 6e-5 per term).
    assert np.all(np.abs(positive - n / 2) <= 4.0 * math.sqrt(n) / 2.0), positive
    total = np.sum(signs > 0)
    assert abs(total - signs.size / 2) <= 4.0 * math.sqrt(signs.size) / 2.0
    # Independent axes: all three gyro biases of one sign in 1/4 of the seeds (not in
    # every run, as with the fixed errors); Binomial(500, 1/4): 125 +- 9.7, 4 std.
    same = np.sum(np.all(signs[:, :3] > 0, axis=1) | np.all(signs[:, :3] < 0, axis=1))
    assert abs(same - n / 4) <= 4.0 * math.sqrt(n * 0.25 * 0.75)


def test_gaussian_draws_have_the_configured_standard_deviation() -> None:
    from scipy import stats

    sigma = table4_magnitudes()
    z = np.array([drawn_vector(draw_errors(default_error_model(seed=s), 'gaussian')) / sigma
                  for s in DRAW_SEEDS])
    n = z.shape[0]
    # Per term, (n - 1) s^2 / sigma^2 is chi-square with n - 1 degrees of freedom: inside
    # its 1e-4 and 1 - 1e-4 quantiles (s / sigma within about [0.92, 1.08] for n = 500).
    chi2 = (n - 1) * np.var(z, axis=0, ddof=1)
    low, high = stats.chi2.ppf([1e-4, 1.0 - 1e-4], n - 1)
    assert np.all((chi2 > low) & (chi2 < high)), np.sqrt(chi2 / (n - 1))
    # Zero mean: within 4 standard errors (sigma / sqrt(n)).
    assert np.all(np.abs(np.mean(z, axis=0)) <= 4.0 / math.sqrt(n))
    # Terms are independent: sample correlations within 4 / sqrt(n) (their std 1/sqrt(n)).
    r = np.corrcoef(z.T)[np.triu_indices(DRAW_SIZE, k=1)]
    assert np.max(np.abs(r)) <= 4.0 / math.sqrt(n)


def test_gaussian_and_signs_share_one_draw_per_seed() -> None:
    model = ImuErrorModel(
        gyro=TriadErrors(bias=[1e-8, 2e-8, 3e-8], scale_factor=[1e-6, 2e-6, 3e-6],
                         installation=np.arange(1, 7) * ARCSEC),
        accel=TriadErrors(bias=-1e-4, scale_factor=5e-6, installation=2 * ARCSEC), seed=9)
    gaussian = drawn_vector(draw_errors(model, 'gaussian'))
    signs = drawn_vector(draw_errors(model, 'signs'))
    magnitudes = np.abs(drawn_vector(model))
    # The configured value is each term's scale (per axis and angle, sign ignored).
    np.testing.assert_array_equal(np.sign(gaussian), signs / magnitudes)
    z = gaussian / magnitudes
    again = drawn_vector(draw_errors(model, 'gaussian')) / magnitudes
    np.testing.assert_array_equal(z, again)  # same seed, same draw
    other = drawn_vector(draw_errors(ImuErrorModel(gyro=model.gyro, accel=model.accel,
                                                   seed=10), 'gaussian')) / magnitudes
    assert not np.any(z == other)


def test_draw_leaves_noise_and_the_other_terms_alone() -> None:
    model = ImuErrorModel(
        gyro=default_error_model().gyro.replace(bias_instability=0.01 * DEG_PER_H),
        accel=default_error_model().accel.replace(quantization=1e-6), seed=6)
    for mode in ('signs', 'gaussian'):
        drawn = draw_errors(model, mode)
        for triad in ('gyro', 'accel'):
            for term in ('white_noise', 'bias_instability', 'correlation_time',
                         'quantization'):
                np.testing.assert_array_equal(getattr(drawn.triad(triad), term),
                                              getattr(model.triad(triad), term))
        assert drawn.seed == model.seed
    # Same seed in every mode: the noise is the same. Bias-only deterministic errors and
    # white noise: the outputs differ by exactly the bias difference times dt (round-off of
    # the sums, ~1e-19 on increments of 1e-3 rad and 0.1 m/s).
    noisy = ImuErrorModel(gyro=TriadErrors(bias=1e-7, white_noise=1e-6),
                          accel=TriadErrors(bias=1e-4, white_noise=1e-5), seed=2)
    dtheta, dv = true_increments(5000)
    fixed = ImuErrorInjector(noisy, RATE_HZ).apply(dtheta, dv)
    for mode in ('signs', 'gaussian'):
        drawn = draw_errors(noisy, mode)
        out = ImuErrorInjector(drawn, RATE_HZ).apply(dtheta, dv)
        for triad, a, b in zip(('gyro', 'accel'), out, fixed, strict=True):
            shift = (drawn.triad(triad).bias - noisy.triad(triad).bias) * DT
            np.testing.assert_allclose(a - b, np.broadcast_to(shift, a.shape), rtol=0,
                                       atol=1e-17)


def test_draw_does_not_depend_on_the_selection() -> None:
    params = validate_params(IMU_SIM_PARAMS, {'error_draw': 'gaussian', 'seed': 4})
    everything = imu_errors_from_params(params)
    bias_only = imu_errors_from_params({**params, 'errors': 'gyro_bias,accel_installation'})
    np.testing.assert_array_equal(bias_only.gyro.bias, everything.gyro.bias)
    np.testing.assert_array_equal(bias_only.accel.installation, everything.accel.installation)
    assert not bias_only.gyro.enabled('scale_factor')
    assert not bias_only.gyro.enabled('white_noise')
    assert np.all(everything.gyro.bias != default_error_model().gyro.bias)


def test_error_draw_is_validated() -> None:
    with pytest.raises(ImuErrorModelError, match="error_draw = 'sign'"):
        draw_errors(default_error_model(), 'sign')
    with pytest.raises(ParamError, match='error_draw'):
        validate_params(IMU_SIM_PARAMS, {'error_draw': 'uniform'}, section='imu_sim_node')
    assert ERROR_DRAWS == ('fixed', 'signs', 'gaussian')


def test_deterministic_error_values_in_parameter_units() -> None:
    values = {f'{name}_{unit}': v for name, unit, v in
              deterministic_error_values(default_error_model())}
    # The Table 4 parameters back, to the round-off of one multiply and divide.
    for key in ('gyro_bias_deg_per_h', 'gyro_scale_factor_ppm', 'gyro_installation_arcsec',
                'accel_bias_ug', 'accel_scale_factor_ppm', 'accel_installation_arcsec'):
        spec = next(s for s in IMU_ERROR_PARAMS if s.name == key)
        expected = spec.default[0]  # type: ignore[index]
        np.testing.assert_allclose(values[key], expected, rtol=1e-15)
        assert len(values[key]) == (6 if 'installation' in key else 3)
