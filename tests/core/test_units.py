"""Tests for rins_core.units: conversion factors from human units to SI."""

import math

import numpy as np
from numpy.testing import assert_allclose

from rins_core import units

EPS = np.finfo(np.float64).eps


def test_angles():
    # One division of the correctly rounded pi: within an ulp or two.
    assert_allclose(units.DEG, math.pi / 180.0, rtol=2 * EPS, atol=0)
    assert_allclose(180.0 * units.DEG, math.pi, rtol=2 * EPS, atol=0)
    # 1 arcsec = pi / 648000 rad = 4.84813681109536e-6 rad (15 significant digits quoted).
    assert_allclose(units.ARCSEC, 4.84813681109536e-6, rtol=1e-15, atol=0)
    assert_allclose(3600.0 * units.ARCSEC, units.DEG, rtol=2 * EPS, atol=0)


def test_angular_rates():
    assert units.DEG_PER_S == units.DEG
    # 1 deg/h = pi / 180 / 3600 rad/s = 4.84813681109536e-6 rad/s (15 digits quoted).
    assert_allclose(1.0 * units.DEG_PER_H, 4.84813681109536e-6, rtol=1e-15, atol=0)
    # 1 deg/h is 1 arcsec/s: the same number, computed the same way.
    assert units.DEG_PER_H == units.ARCSEC
    # The gyro bias of the design's Table 4, 0.001 deg/h, is ~4.85e-9 rad/s; a couple of ulps.
    assert_allclose(0.001 * units.DEG_PER_H, 4.84813681109536e-9, rtol=1e-15, atol=0)
    # Earth rate, 15.041 deg/h, is 7.2921e-5 rad/s (5 digits).
    assert abs(15.04107 * units.DEG_PER_H - 7.292115e-5) < 5e-10


def test_angle_random_walk():
    # 1 deg/sqrt(h) = (pi / 180) rad / sqrt(3600 s) = pi / 180 / 60 rad/sqrt(s).
    assert_allclose(units.DEG_PER_SQRT_H, math.pi / 180.0 / 60.0, rtol=2 * EPS, atol=0)
    assert_allclose(units.DEG_PER_SQRT_H * math.sqrt(units.HOUR), units.DEG, rtol=2 * EPS, atol=0)
    # Angle std after t: ARW sqrt(t). the design document's 0.0003 deg/sqrt(h) over 72 h gives
    # 0.0003 sqrt(72) deg, whichever unit system it is computed in; a few roundings.
    arw = 0.0003 * units.DEG_PER_SQRT_H
    assert_allclose(arw * math.sqrt(72.0 * units.HOUR), 0.0003 * math.sqrt(72.0) * units.DEG,
                    rtol=4 * EPS, atol=0)
    # Not to be confused with a rate: 1 deg/sqrt(h) is 60 times 1 deg/h in these factors.
    assert_allclose(units.DEG_PER_SQRT_H / units.DEG_PER_H, 60.0, rtol=2 * EPS, atol=0)


def test_acceleration_and_noise_density():
    assert units.STANDARD_GRAVITY == 9.80665
    # 1 micro-g = 9.80665e-6 m/s^2; one multiplication by 1e-6.
    assert_allclose(units.MICRO_G, 9.80665e-6, rtol=EPS, atol=0)
    # the design document's 10 micro-g accelerometer bias is 1e-5 g; a couple of roundings.
    assert_allclose(10.0 * units.MICRO_G / units.STANDARD_GRAVITY, 1e-5, rtol=2 * EPS, atol=0)
    # (m/s^2)/sqrt(Hz) is (m/s)/sqrt(s): the same factor.
    assert units.MICRO_G_PER_SQRT_HZ == units.MICRO_G


def test_other_factors():
    assert units.NAUTICAL_MILE == 1852.0
    assert units.HOUR == 3600.0
    assert units.PPM == 1e-6


def test_convert_and_report_round_trip():
    rng = np.random.default_rng(1)
    x = rng.uniform(-1e3, 1e3, 1000)
    for factor in (units.DEG, units.ARCSEC, units.DEG_PER_H, units.DEG_PER_SQRT_H,
                   units.PPM, units.MICRO_G, units.NAUTICAL_MILE):
        # Multiply to SI, divide back to the human unit: at most an ulp per operation.
        assert_allclose(x * factor / factor, x, rtol=2 * EPS, atol=0)
