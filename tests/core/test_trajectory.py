"""Tests of rins_core.trajectory: sway, attitude and body rate truth, rhumb-line course."""

import math

import numpy as np
import pytest
from scipy.special import ellipeinc

from rins_core.earth import E2, A, position_rate, radii_of_curvature
from rins_core.params import ParamError, defaults
from rins_core.rotation import dcm_from_euler, skew
from rins_core.trajectory import (
    MERIDIAN_ARC_COEFFICIENTS,
    SCENARIO_PARAMS,
    Scenario,
    Sway,
    default_scenario,
    isometric_latitude,
    meridian_arc,
    scenario_from_params,
    w_nb_b_from_euler,
)
from rins_core.units import DEG


def test_default_scenario_is_table4() -> None:
    sc = default_scenario()
    assert sc == Scenario()
    assert sc.moored
    assert sc.latitude == 30.58 * DEG and sc.longitude == 114.23 * DEG and sc.height == 0.0
    assert (sc.roll.amplitude, sc.roll.period) == (3.0 * DEG, 7.0)
    assert (sc.pitch.amplitude, sc.pitch.period) == (5.0 * DEG, 12.0)
    assert (sc.heading.amplitude, sc.heading.period) == (0.5 * DEG, 8.0)
    t = np.array([0.75, 1.75, 3.0])
    # the design document's closed forms: pitch 5 deg sin(pi t / 6), heading 0.5 deg sin(pi t / 4).
    # Tolerance: a few ulps of angles below 0.1 rad.
    np.testing.assert_allclose(sc.pitch.angle(t), 5 * DEG * np.sin(np.pi * t / 6), atol=1e-17)
    np.testing.assert_allclose(sc.heading.angle(t), 0.5 * DEG * np.sin(np.pi * t / 4),
                               atol=1e-17)


def test_sway_rate_is_derivative_of_angle() -> None:
    sway = Sway(amplitude=0.3, period=2.5, phase=0.4, mean=-0.2)
    t = np.linspace(0.0, 10.0, 41)
    h = 1e-3
    fd = (sway.angle(t - 2 * h) - 8 * sway.angle(t - h) + 8 * sway.angle(t + h)
          - sway.angle(t + 2 * h)) / (12 * h)
    # 5-point stencil: truncation h^4 A w^5 / 30 ~ 1e-12, round-off ~ 1.5 eps / h ~ 3e-13.
    np.testing.assert_allclose(sway.rate(t), fd, atol=3e-12)
    still = Sway.constant(0.1)
    assert np.all(still.angle(t) == 0.1) and np.all(still.rate(t) == 0.0)


@pytest.mark.parametrize('kwargs', [{'period': 0.0}, {'period': -1.0}, {'amplitude': math.nan},
                                    {'phase': math.inf}])
def test_sway_rejects_bad_values(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        Sway(**kwargs)


def test_attitude_matches_euler_convention() -> None:
    sc = default_scenario()
    t = np.array([0.3, 1.1, 2.9])
    heading, pitch, roll = sc.euler(t)
    # Exactly the same function of the same angles.
    np.testing.assert_array_equal(sc.C_b_n(t), dcm_from_euler(heading, pitch, roll))


def test_w_nb_b_is_consistent_with_finite_differences_of_C_b_n() -> None:
    # Large, fast sways so that every term of the Euler-rate formula matters.
    sc = Scenario(heading=Sway(amplitude=0.7, period=3.0, phase=0.3, mean=0.4),
                  pitch=Sway(amplitude=0.5, period=2.0, phase=1.0, mean=0.2),
                  roll=Sway(amplitude=0.9, period=5.0, phase=-0.5, mean=-0.3))
    t = np.linspace(0.0, 6.0, 25)
    h = 1e-3
    dC = (sc.C_b_n(t - 2 * h) - 8 * sc.C_b_n(t - h) + 8 * sc.C_b_n(t + h)
          - sc.C_b_n(t + 2 * h)) / (12 * h)
    C = sc.C_b_n(t)
    # dC_b_n/dt = C_b_n [w_nb_b x]: compare the whole matrices.
    expected = C @ skew(sc.w_nb_b(t))
    # 5-point stencil: truncation h^4 |C^(5)| / 30 with |C^(5)| ~ (sum of A w)^5 ~ 30 gives
    # 1e-12; round-off ~ 1.5 eps / h ~ 3e-13; rates are ~ 2 rad/s.
    np.testing.assert_allclose(dC, expected, atol=5e-12)


def test_w_nb_b_closed_form_special_cases() -> None:
    # Heading rate alone, level: rotation about Up = body z.
    w = w_nb_b_from_euler(pitch=0.0, roll=0.0, heading_rate=0.1, pitch_rate=0.0,
                          roll_rate=0.0)
    np.testing.assert_array_equal(w, [0.0, 0.0, 0.1])
    # Pitch rate about body x, rolled by 90 deg: Ry(-90 deg) maps x to z.
    w = w_nb_b_from_euler(pitch=0.0, roll=0.5 * math.pi, heading_rate=0.0, pitch_rate=0.2,
                          roll_rate=0.0)
    # cos(pi/2) ~ 6e-17 times 0.2 rad/s.
    np.testing.assert_allclose(w, [0.0, 0.0, 0.2], atol=1e-16)


def test_meridian_arc_matches_elliptic_integral() -> None:
    lat = np.linspace(-1.5, 1.5, 31)
    s = np.sin(lat)
    # M(L) = a (E(L | e^2) - e^2 sin L cos L / sqrt(1 - e^2 sin^2 L)) (Legendre form).
    exact = A * (ellipeinc(lat, E2) - E2 * s * np.cos(lat) / np.sqrt(1 - E2 * s * s))
    # Values up to 1e7 m: a few ulps (1.9e-9 m each) of the larger terms.
    np.testing.assert_allclose(meridian_arc(lat), exact, atol=1e-8, rtol=0)
    # Rectifying radius of WGS-84 (Karney 2011): 6367449.14582 m.
    # Tolerance: the published value's last digit.
    assert MERIDIAN_ARC_COEFFICIENTS[0] == pytest.approx(6367449.14582, abs=1e-5)


def test_isometric_latitude_derivative() -> None:
    lat = np.linspace(-1.2, 1.2, 13)
    h = 1e-4
    fd = (isometric_latitude(lat + h) - isometric_latitude(lat - h)) / (2 * h)
    R_M, R_N = radii_of_curvature(lat)
    # Central difference: truncation h^2 q''' / 6 ~ 1e-8 * 10 / 6; round-off eps / h ~ 2e-12.
    np.testing.assert_allclose(fd, R_M / (R_N * np.cos(lat)), rtol=3e-8)


def test_moored_position_and_velocity() -> None:
    sc = default_scenario()
    t = np.array([0.0, 100.0, 259200.0])
    lat, lon, h = sc.position(t)
    np.testing.assert_array_equal(lat, sc.latitude)
    np.testing.assert_array_equal(lon, sc.longitude)
    np.testing.assert_array_equal(h, 0.0)
    np.testing.assert_array_equal(sc.velocity_n(t), np.zeros((3, 3)))


@pytest.mark.parametrize(('v_e', 'v_n', 'height'), [
    (12.0, -7.0, 50.0),     # closed form (long arc) with the height correction
    (10.0, 0.0, 30.0),      # due East: constant latitude
    (0.0, 15.0, 0.0),       # due North
    (20.0, 1e-4, 0.0),      # nearly East: the short-arc quadrature mean
    (-300.0, 20.0, 9000.0),  # fast, high: 47 deg of latitude in 72 h
])
def test_rhumb_line_rates_match_velocity(v_e: float, v_n: float, height: float) -> None:
    sc = Scenario(velocity_east=v_e, velocity_north=v_n, height=height)
    t = np.array([0.0, 60.0, 3600.0, 36000.0, 259200.0])
    step = 5.0
    lat, lon, h = sc.position(t)
    assert np.all(h == height)
    np.testing.assert_array_equal(sc.velocity_n(t)[:, :2], np.tile([v_e, v_n], (5, 1)))
    stencil = [sc.position(t + k * step) for k in (-2, -1, 1, 2)]
    dlat = (stencil[0][0] - 8 * stencil[1][0] + 8 * stencil[2][0] - stencil[3][0]) / (12 * step)
    dlon = (stencil[0][1] - 8 * stencil[1][1] + 8 * stencil[2][1] - stencil[3][1]) / (12 * step)
    lat_rate, lon_rate = position_rate(lat, height, sc.velocity_n(t))
    # 5-point stencil over 5 s: truncation ~ (5 s)^4 |d5 L| / 30, negligible for rates of
    # 1e-4 rad/s or less; round-off ~ 1.5 ulp(2 rad) / 5 s = 1.3e-16 rad/s. A missing height
    # term would be off by h e^2 / a ~ 1e-5 relative.
    np.testing.assert_allclose(dlat, lat_rate, rtol=2e-10, atol=3e-16)
    np.testing.assert_allclose(dlon, lon_rate, rtol=2e-10, atol=3e-16)
    np.testing.assert_array_equal(lat[0], sc.latitude)
    np.testing.assert_array_equal(lon[0], sc.longitude)


def test_rhumb_line_longitude_branches_agree() -> None:
    # Around |L - L0| = 0.01 rad the longitude switches from the quadrature mean to the
    # closed form; both sides must describe the same curve.
    sc = Scenario(velocity_east=30.0, velocity_north=5.0, height=1000.0)
    R_M = float(radii_of_curvature(sc.latitude)[0])
    t_switch = 0.01 * (R_M + 1000.0) / 5.0
    t = t_switch * np.array([0.999, 0.9999, 1.0001, 1.001])
    lat, lon, _ = sc.position(t)
    slope = np.diff(lon) / np.diff(t)
    _, lon_rate = position_rate(lat, 1000.0, sc.velocity_n(t))
    # Steps of 11, 2.5 and 11 s at a rate of 4e-6 rad/s: a jump of even 1e-12 rad between
    # the branches would be 1e-7 relative in the middle slope; round-off of the longitude
    # (ulp 4e-16 rad) is 4e-11 relative, the chord-vs-mean-rate difference below 1e-12.
    np.testing.assert_allclose(slope, 0.5 * (lon_rate[1:] + lon_rate[:-1]), rtol=1e-9)


def test_course_reaching_the_pole_is_rejected() -> None:
    sc = Scenario(latitude=89.0 * DEG, velocity_north=100.0)
    with pytest.raises(ValueError, match='pole'):
        sc.position(np.array([1e5]))


def test_scenario_from_params_defaults_and_units() -> None:
    assert scenario_from_params({}) == default_scenario()
    assert scenario_from_params(defaults(SCENARIO_PARAMS)) == default_scenario()
    sc = scenario_from_params({'latitude_deg': 45, 'roll_amplitude_deg': 0.0,
                               'heading_mean_deg': 90.0, 'velocity_north_m_per_s': 2.5,
                               'mount': 'body_diagonal'})
    assert sc.latitude == 45 * DEG and sc.heading.mean == 90 * DEG
    assert sc.roll.amplitude == 0.0 and sc.velocity_north == 2.5
    assert not sc.moored


@pytest.mark.parametrize(('values', 'fragment'), [
    ({'latitude_deg': 95.0}, 'latitude_deg = 95.0: allowed: a number >= -89 <= 89 [deg]'),
    ({'roll_period_s': 0.0}, 'roll_period_s = 0.0: allowed: > 0 [s]'),
    ({'pitch_amplitude_deg': 'five'}, "pitch_amplitude_deg = 'five': allowed: a number"),
    ({'height_m': [1.0]}, 'height_m = [1.0]: allowed: a number'),
])
def test_scenario_from_params_rejects_bad_values(values: dict[str, object],
                                                 fragment: str) -> None:
    with pytest.raises(ParamError) as info:
        scenario_from_params(values, section='imu_sim_node')
    assert f'imu_sim_node.{fragment}' in str(info.value)


def test_scenario_from_params_can_reject_unknown_keys() -> None:
    with pytest.raises(ParamError, match='latitude: unknown parameter; allowed: .*latitude_deg'):
        scenario_from_params({'latitude': 30.0}, allow_unknown=False)
