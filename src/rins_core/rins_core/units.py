"""
Unit conversion factors between the human units at the edges and SI inside the core.

Multiply a value in the named unit by its constant to get SI; divide an SI value by the
constant to report it. For example ``bias = cfg['gyro_bias_deg_per_h'] * DEG_PER_H`` gives
rad/s, and ``err_arcsec = err / ARCSEC``.
"""

import math

DEG = math.pi / 180.0
"""Radians per degree."""

ARCSEC = DEG / 3600.0
"""Radians per arcsecond."""

DEG_PER_S = DEG
"""(rad/s) per (deg/s)."""

DEG_PER_H = DEG / 3600.0
"""(rad/s) per (deg/h)."""

DEG_PER_SQRT_H = DEG / 60.0
"""(rad/sqrt(s)) per (deg/sqrt(h)): sqrt(3600 s) = 60 sqrt(s)."""

PPM = 1.0e-6
"""Dimensionless ratio per part-per-million."""

STANDARD_GRAVITY = 9.80665
"""m/s^2 per g, the conventional value (CGPM 1901) used for micro-g specifications."""

MICRO_G = 1.0e-6 * STANDARD_GRAVITY
"""(m/s^2) per micro-g."""

MICRO_G_PER_SQRT_HZ = MICRO_G
"""(m/s/sqrt(s)) per (micro-g/sqrt(Hz)): a white-noise density in (m/s^2)/sqrt(Hz) is a
velocity random walk in (m/s)/sqrt(s), since 1/sqrt(Hz) = sqrt(s)."""

NAUTICAL_MILE = 1852.0
"""Metres per international nautical mile."""

HOUR = 3600.0
"""Seconds per hour."""
