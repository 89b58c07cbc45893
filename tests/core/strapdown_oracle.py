"""
The strapdown written plainly, and the motion both oracle tests feed it.

One independent reference for the compiled kernel (tests/core/test_strapdown.py for the held
channel, test_strapdown_vertical.py for the integrated ones): DCMs, numpy 3-vectors and the
vectorised Earth model, no state array, no chunking. Also the fixed setting (site, rate,
IMU attitude) of those tests and tests/core/test_filter_vertical.py.
"""

import numpy as np

from rins_core import earth, rotation
from rins_core.units import DEG

# The fixed setting the strapdown and filter tests share: a still IMU at the paper's site.
LAT0 = 30.58 * DEG
LON0 = 114.23 * DEG
RATE_HZ = 100.0
DT = 1.0 / RATE_HZ
# A fixed IMU attitude with all three angles non-zero, so no axis is special.
C_M_N = rotation.dcm_from_euler(30.0 * DEG, 2.0 * DEG, -3.0 * DEG)
G0 = float(earth.normal_gravity(LAT0))
OMEGA_S2 = earth.vertical_gravity_gradient(LAT0, 0.0)


def turning_swaying_rates(n, dt):
    """
    Mid-interval times, angular rates and specific forces of a turning, swaying IMU (not a
    consistent trajectory: the kernel and the oracle get the same input).
    """
    t = (np.arange(n) + 0.5) * dt
    w = np.stack([
        3.0 * DEG * 2.0 * np.pi / 7.0 * np.cos(2.0 * np.pi * t / 7.0),
        5.0 * DEG * np.pi / 6.0 * np.cos(np.pi * t / 6.0),
        6.0 * DEG + 0.5 * DEG * np.pi / 4.0 * np.cos(np.pi * t / 4.0),
    ], axis=-1)
    f = np.stack([0.3 * np.sin(0.7 * t), 0.2 * np.cos(0.5 * t), G0 + 0.1 * np.sin(t)], axis=-1)
    return t, w, f


def plain_strapdown(initial, dtheta_m, dv_m, dt, *, calibration=None, gimbal_rate_change=None,
                    coning=3, vertical='held', gains=(0.0, 0.0, 0.0), reference=None):
    """
    The strapdown algorithm written plainly; rows ``(C_m_n, v_n, latitude, longitude, h)``.

    ``vertical``: 'held' (then ``v_U := 0`` and the height stays), 'free' (``v_U`` and ``h``
    integrated with gravity of latitude and height) or 'damped' (the third-order loop with
    ``gains`` k1 k2 k3, driven by the latest non-NaN ``reference`` height).
    """
    n = dtheta_m.shape[0]
    if gimbal_rate_change is None:
        gimbal_rate_change = np.zeros_like(dtheta_m)
    if reference is None:
        reference = np.full(n, np.nan)
    held = vertical == 'held'
    if calibration is None:
        gyro_inv = accel_inv = np.eye(3)
        gyro_bias = accel_bias = np.zeros(3)
    else:
        gyro_inv, accel_inv = calibration.inverse_matrices()
        gyro_bias, accel_bias = calibration.gyro_bias, calibration.accel_bias
    C = initial.C_m_n.copy()
    v = initial.v_n.copy()
    if held:
        v[2] = 0.0
    lat, lon, h = initial.latitude, initial.longitude, initial.height
    dtheta_prev, dtheta_prev2, dv_prev = np.zeros(3), np.zeros(3), np.zeros(3)
    delta_v_prev, delta_lat_prev, delta_h_prev = np.zeros(3), 0.0, 0.0
    a_c, h_ref = 0.0, None
    rows = []
    for k in range(n):
        dtheta = gyro_inv @ (dtheta_m[k] - gyro_bias * dt)
        dv = accel_inv @ (dv_m[k] - accel_bias * dt)
        # The previous increments restated at the gimbal rate that starts at t_{k-1}.
        dtheta_prev = dtheta_prev + gimbal_rate_change[k]
        dtheta_prev2 = dtheta_prev2 + gimbal_rate_change[k]
        lat_mid = lat + 0.5 * delta_lat_prev
        h_mid = h + 0.5 * delta_h_prev
        v_mid = v + 0.5 * delta_v_prev
        w_ie_n = earth.earth_rate_n(lat_mid)
        w_en_n = earth.transport_rate_n(lat_mid, h_mid, v_mid)
        zeta = (w_ie_n + w_en_n) * dt
        dv_sf_m = (dv + 0.5 * np.cross(dtheta, dv) + np.cross(dtheta, np.cross(dtheta, dv)) / 6.0
                   + (np.cross(dtheta_prev, dv) + np.cross(dv_prev, dtheta)) / 12.0)
        dv_sf_n = (np.eye(3) - 0.5 * rotation.skew(zeta)) @ C @ dv_sf_m
        g_n = earth.gravity_n(lat_mid, h_mid)
        e = h - h_ref if vertical == 'damped' and h_ref is not None else 0.0
        v_new = v + dv_sf_n + (g_n - np.cross(2.0 * w_ie_n + w_en_n, v_mid)) * dt
        if held:
            v_new[2] = 0.0
        else:
            v_new[2] -= (gains[1] * e + a_c) * dt
        R_M_mid, R_N_mid = earth.radii_of_curvature(lat_mid)
        lat_new = lat + 0.5 * (v[1] + v_new[1]) * dt / (R_M_mid + h_mid)
        lon = lon + 0.5 * (v[0] + v_new[0]) * dt / ((R_N_mid + h_mid) * np.cos(lat_mid))
        h_new = h if held else h + 0.5 * (v[2] + v_new[2]) * dt - gains[0] * e * dt
        a_c += gains[2] * e * dt
        if coning == 3 and k >= 2:  # the third sample (k counts from 0 here)
            phi = dtheta + np.cross(dtheta_prev / 6.0 - dtheta_prev2 / 24.0, dtheta)
        else:
            phi = dtheta + np.cross(dtheta_prev, dtheta) / 12.0
        C = rotation.dcm_from_rotvec(-zeta) @ C @ rotation.dcm_from_rotvec(phi)
        C = rotation.orthonormalize(C)
        delta_v_prev, delta_lat_prev, delta_h_prev = v_new - v, lat_new - lat, h_new - h
        v, lat, h = v_new, lat_new, h_new
        if not np.isnan(reference[k]):
            h_ref = reference[k]
        dtheta_prev2, dtheta_prev, dv_prev = dtheta_prev, dtheta, dv
        rows.append((C, v.copy(), lat, lon, h))
    return rows
