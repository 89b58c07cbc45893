"""
rins_core: the pure math of a dual-axis rotational inertial navigation system (RINS).

No ROS, no message types, no file I/O: numpy (and scipy where it helps) only, so every
function here is testable in isolation and shared by the live nodes, the batch runner and
the tests alike.

Conventions (docs/design.md section 1)
---------------------------------
Frames
    ``i`` inertial (ECI); ``e`` Earth-fixed (ECEF, WGS-84); ``n`` local level East-North-Up;
    ``b`` vehicle body / turntable base, x right, y forward, z up; ``p`` rotation frame (the
    inner gimbal, equal to ``b`` at zero gimbal angles); ``m`` installation frame (the
    sensitive axes of the gyros and accelerometers). ``base_link`` (REP-103, x forward,
    y left, z up) exists only at the ROS boundary.
Direction cosine matrices
    ``C_a_b`` maps coordinates from frame ``a`` to frame ``b``: ``v_b = C_a_b @ v_a``, so
    chains read ``C_m_n = C_b_n @ C_p_b @ C_m_p``. A scipy ``Rotation`` built from ``C_b_n``
    is called ``rot_b_n``.
Rates and increments
    ``w_ie_n`` is the angular rate of ``e`` relative to ``i`` in ``n`` coordinates.
    Increments over a sample interval are ``dtheta_m`` (rad) and ``dv_m`` (m/s).
Euler angles
    ``C_b_n = Rz(psi) @ Rx(theta) @ Ry(gamma)``: heading ``psi`` about Up (0 = forward axis
    North, positive counter-clockwise seen from above), pitch ``theta`` about body x, roll
    ``gamma`` about body y. ``Rx, Ry, Rz`` are right-handed active rotations.
Turntable
    ``C_p_b = Rz(alpha) @ Rx(beta)``: outer gimbal ``alpha`` about ``b`` z, inner gimbal
    ``beta`` about the outer gimbal's x axis.
Quaternions
    Stored ``[x, y, z, w]`` (scipy's and ``geometry_msgs/Quaternion``'s order); a quaternion
    ``q_b_n`` has ``dcm_from_quat(q_b_n) == C_b_n``.
Units
    SI and radians everywhere in this package, with no suffix. Degrees, deg/h, arcsec, ppm,
    micro-g and nautical miles appear only at the edges (YAML, CLI, reports), always with a
    unit suffix, converted once with the constants in :mod:`rins_core.units`.
Arrays
    Functions are vectorised: a leading shape ``(...)`` or ``(N,)`` of samples broadcasts,
    vectors are ``(..., 3)`` and matrices ``(..., 3, 3)``. Time is float seconds.

References
----------
Wei, Zha & Chang 2022, Meas. Sci. Technol. 33 095105: body-diagonal rotation of the IMU.
Zha, Chang & He 2020, IEEE Sensors J. 20 3788: comprehensive error compensation, zha16.
Savage 1998, J. Guid. Control Dyn. 21(1) 19-28 and 21(2) 208-221: strapdown algorithms.
Groves 2013, Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems.
NIMA TR8350.2 (2000): WGS-84 constants and normal gravity.
"""

__version__ = '0.1.0'
