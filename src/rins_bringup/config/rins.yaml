# rins parameters, in the ROS 2 --params-file format: `ros2 run <pkg> <node> --ros-args
# --params-file config/rins.yaml`, `rins launch --config`, and `rins simulate --config`.
# Generated from the parameter specs by `rins config`; every value here is the default.
# Lists of 1 value apply to every axis; 3 values are x, y, z of the IMU frame m.

/**:
  ros__parameters:
    # IMU mounting on the inner gimbal; one of: traditional, body_diagonal, custom_matrix, custom_euler; default 'traditional'
    mount: 'traditional'
    # C_m_p row by row, used when mount is custom_matrix (orthonormal, det +1); default [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    mount_matrix: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    # C_m_p = Rz(h) Rx(p) Ry(r) from [h, p, r] in degrees, used when mount is custom_euler [deg]; default [0.0, 0.0, 0.0]
    mount_euler_deg: [0.0, 0.0, 0.0]
    # prefix of every frame id the node publishes (ins_a gives ins_a/base_link, ins_a/imu_link; rins launch --namespace and --instances set it); empty: none; default ''
    frame_prefix: ''
    # publish the transforms of the frames the node knows on /tf and /tf_static; default true
    publish_tf: true
    # geodetic latitude at t = 0 in degrees [deg]; default 30.58
    latitude_deg: 30.58
    # longitude at t = 0 in degrees [deg]; default 114.23
    longitude_deg: 114.23
    # height above the WGS-84 ellipsoid in metres (constant) [m]; default 0.0
    height_m: 0.0
    # heading sway amplitude in degrees (0: constant heading) [deg]; default 0.5
    heading_amplitude_deg: 0.5
    # heading sway period in seconds (> 0) [s]; default 8.0
    heading_period_s: 8.0
    # heading sway phase at t = 0 in degrees [deg]; default 0.0
    heading_phase_deg: 0.0
    # mean heading in degrees [deg]; default 0.0
    heading_mean_deg: 0.0
    # pitch sway amplitude in degrees (0: constant pitch) [deg]; default 5.0
    pitch_amplitude_deg: 5.0
    # pitch sway period in seconds (> 0) [s]; default 12.0
    pitch_period_s: 12.0
    # pitch sway phase at t = 0 in degrees [deg]; default 0.0
    pitch_phase_deg: 0.0
    # mean pitch in degrees [deg]; default 0.0
    pitch_mean_deg: 0.0
    # roll sway amplitude in degrees (0: constant roll) [deg]; default 3.0
    roll_amplitude_deg: 3.0
    # roll sway period in seconds (> 0) [s]; default 7.0
    roll_period_s: 7.0
    # roll sway phase at t = 0 in degrees [deg]; default 0.0
    roll_phase_deg: 0.0
    # mean roll in degrees [deg]; default 0.0
    roll_mean_deg: 0.0
    # constant East velocity in metres per second (0 with north: moored) [m/s]; default 0.0
    velocity_east_m_per_s: 0.0
    # constant North velocity in metres per second (0 with east: moored) [m/s]; default 0.0
    velocity_north_m_per_s: 0.0

turntable_node:
  ros__parameters:
    # rotation scheme: a built-in name (zha16, zha8, single_axis_continuous, single_axis_4pos, calib90, calib6) or a path to a scheme YAML file; default 'zha16'
    scheme: 'zha16'
    # IMU sample rate, equal to the joint-state rate; its period must be a whole number of nanoseconds so that stamps are exact [Hz]; default 100.0
    rate_hz: 100.0
    # tilt of the inner gimbal axis out of the plane perpendicular to the outer axis [arcsec]; default 0.0
    axis_nonorthogonality_arcsec: 0.0
    # encoder quantisation step of both gimbals, 0 for exact readings [arcsec]; default 0.0
    encoder_resolution_arcsec: 0.0
    # standard deviation of white noise on both encoder readings [arcsec]; default 0.0
    encoder_noise_arcsec: 0.0
    # seed of the encoder noise; default 0
    encoder_seed: 0
    # publish /clock (be the simulated time source); default true
    publish_clock: true
    # /clock with the joint states up to this rate: with every one when rate_hz is not higher (or 0), else with every (rate_hz / clock_rate_hz)-th, which must be whole; sim-time consumers need no more, and a 1 kHz IMU would spend a tenth of its time on it [Hz]; default 100.0
    clock_rate_hz: 100.0
    # the gimbal transforms on /tf with the joint states up to this rate (as clock_rate_hz) [Hz]; default 100.0
    tf_rate_hz: 100.0
    # simulated time between /diagnostics messages [s]; default 1.0
    diagnostics_period_s: 1.0
    # most joint states published per 10 ms wall tick (bounds latency); default 200
    max_samples_per_tick: 200
    # most samples published ahead of the slowest back-pressure consumer; default 200
    max_in_flight: 200
    # wall seconds a back-pressure consumer may make no progress while samples wait for it before it is reported (log and /diagnostics) by name; 0: never [s]; default 10.0
    stall_timeout_s: 10.0
    # wall seconds without progress after which the time source stops the run (exit status 3), so a stalled consumer cannot hold the system forever; 0: never [s]; default 60.0
    stall_abort_s: 60.0
    # refuse to start (exit status 2) when another time source publishes /clock or turntable/joint_states on this DDS domain; default true
    check_domain: true
    # wall seconds to wait, after the last sample, for the consumers to finish [s]; default 60.0
    finish_timeout_s: 60.0
    # several IMUs on this turntable, each with its own frames: a comma list of prefix=mounting (traditional or body_diagonal), e.g. 'traditional=traditional,body_diagonal=body_diagonal'; the turntable publishes the transforms and the <prefix>/robot_description of each; empty: one, with frame_prefix and mount; default ''
    tf_instances: ''

imu_sim_node:
  ros__parameters:
    # gyro constant bias in deg/h (one value for every axis or one per axis x, y, z) [deg/h]; default [0.001]
    gyro_bias_deg_per_h: [0.001]
    # gyro angle random walk in deg/sqrt(h), white rate noise (one value for every axis or one per axis x, y, z; 0: off) [deg/sqrt(h)]; default [0.0003]
    gyro_arw_deg_per_sqrt_h: [0.0003]
    # gyro scale factor error in ppm (one value for every axis or one per axis x, y, z) [ppm]; default [5.0]
    gyro_scale_factor_ppm: [5.0]
    # gyro installation (non-orthogonality) angles in arcsec (one value for all six or k12, k13, k21, k23, k31, k32) [arcsec]; default [5.0]
    gyro_installation_arcsec: [5.0]
    # gyro Gauss-Markov bias instability, stationary std in deg/h (one value for every axis or one per axis x, y, z; 0: off) [deg/h]; default [0.0]
    gyro_bias_instability_deg_per_h: [0.0]
    # gyro Gauss-Markov correlation time in seconds, > 0 (one value for every axis or one per axis x, y, z) [s]; default [3600.0]
    gyro_correlation_time_s: [3600.0]
    # gyro angle increment LSB in arcsec (one value for every axis or one per axis x, y, z; 0: not quantised) [arcsec]; default [0.0]
    gyro_quantization_arcsec: [0.0]
    # accelerometer constant bias in micro-g (one value for every axis or one per axis x, y, z) [ug]; default [10.0]
    accel_bias_ug: [10.0]
    # accelerometer white noise density in micro-g/sqrt(Hz) (one value for every axis or one per axis x, y, z; 0: off) [ug/sqrt(Hz)]; default [1.0]
    accel_white_noise_ug_per_sqrt_hz: [1.0]
    # accelerometer scale factor error in ppm (one value for every axis or one per axis x, y, z) [ppm]; default [10.0]
    accel_scale_factor_ppm: [10.0]
    # accelerometer installation (non-orthogonality) angles in arcsec (one value for all six or k12, k13, k21, k23, k31, k32) [arcsec]; default [10.0]
    accel_installation_arcsec: [10.0]
    # accelerometer Gauss-Markov bias instability, stationary std in micro-g (one value for every axis or one per axis x, y, z; 0: off) [ug]; default [0.0]
    accel_bias_instability_ug: [0.0]
    # accelerometer Gauss-Markov correlation time in seconds, > 0 (one value for every axis or one per axis x, y, z) [s]; default [3600.0]
    accel_correlation_time_s: [3600.0]
    # accelerometer velocity increment LSB in m/s (one value for every axis or one per axis x, y, z; 0: not quantised) [m/s]; default [0.0]
    accel_quantization_m_per_s: [0.0]
    # seed of every random error process (same seed, same bits); default 1
    seed: 1
    # which IMU errors are on: none, all, or a comma list of bias, random, scale_factor, installation (both triads) or gyro_bias, accel_random, ... (one triad); default 'all'
    errors: 'all'
    # bias, scale factor and installation errors of the run: fixed (the configured values), signs (configured magnitudes, a random sign per axis and angle, from the seed) or gaussian (normal, the configured value as standard deviation); one of: fixed, signs, gaussian; default 'fixed'
    error_draw: 'fixed'
    # also publish /imu/dtheta and /imu/dv (geometry_msgs/Vector3Stamped); default false
    publish_increments: false
    # /truth/odometry and /truth/fix with the IMU samples up to this rate: with every one when the IMU is not faster (or 0), else with those whose stamp is a multiple of 1 / truth_rate_hz (the IMU rate must be a whole multiple of it); a 1 kHz IMU would spend over a third of its time on the truth topics [Hz]; default 100.0
    truth_rate_hz: 100.0

nav_node:
  ros__parameters:
    # known gyro bias removed before integration, one value or x y z [deg/h]; default [0.0]
    calibrated_gyro_bias_deg_per_h: [0.0]
    # known gyro scale-factor error removed before integration [ppm]; default [0.0]
    calibrated_gyro_scale_factor_ppm: [0.0]
    # known gyro installation angles k12 k13 k21 k23 k31 k32, one value or six [arcsec]; default [0.0]
    calibrated_gyro_installation_arcsec: [0.0]
    # known accel bias removed before integration, one value or x y z [micro-g]; default [0.0]
    calibrated_accel_bias_ug: [0.0]
    # known accel scale-factor error removed before integration [ppm]; default [0.0]
    calibrated_accel_scale_factor_ppm: [0.0]
    # known accel installation angles k12 k13 k21 k23 k31 k32, one value or six [arcsec]; default [0.0]
    calibrated_accel_installation_arcsec: [0.0]
    # rate of /nav/odometry, /nav/fix and of recorded error figures (decimation of the IMU rate) [Hz]; default 1.0
    output_rate_hz: 1.0
    # the vertical channel: held at the initial height with v_U = 0 (as the paper does), free (integrated with gravity of latitude and height: unstable, time constant about 570 s) or damped (integrated, with a third-order loop driven by the height reference; the plain strapdown only). With the Kalman filter (start: align or filter_enabled) held or free: free gives the filter vertical velocity and height error states, damped by the zero-velocity and mooring-height measurements of the alignment and by the height reference; one of: held, free, damped; default 'held'
    vertical_channel: 'held'
    # time constant of the damped vertical loop: its three poles at -1/tau [s]; default 100.0
    vertical_time_constant_s: 100.0
    # period of the height reference that drives the damped vertical channel, or, with the filter and the free channel, of the filter's height measurement (a batch run simulates it: true height plus white noise from the seed; the live nav node takes aiding/height); 0: none [s]; default 0.0
    aiding_height_period_s: 0.0
    # noise of the height reference [m]; default 1.0
    aiding_height_sigma_m: 1.0
    # subscribe /truth/odometry and /truth/fix and report the navigation errors (latitude, longitude, attitude) on /diagnostics; default false
    use_truth: false
    # how the navigation starts: from the true state (truth), or by self-alignment at mooring while the turntable turns (align: coarse, then fine alignment with the Kalman filter; navigation outputs begin at its end); one of: truth, align; default 'truth'
    start: 'truth'
    # alignment time from power-on (start: align), a whole number of filter intervals [s]; default 1800.0
    align_duration_s: 1800.0
    # inertial-frame coarse alignment from power-on, then the fine alignment (start: align); at most align_duration_s [s]; default 120.0
    coarse_align_duration_s: 120.0
    # run the error-state Kalman filter from the true start too (start: truth): covariance and aiding; start: align always runs it; default false
    filter_enabled: false
    # rate of the filter epochs (time update, measurements, feedback); the IMU rate divided by a whole number [Hz]; default 1.0
    filter_rate_hz: 1.0
    # sensor-error states of the filter besides attitude, velocity and position: gyro and accelerometer bias (3 + 3), plus scale factors (3 + 3), plus the installation angles (6 of the gyro, the 3 symmetric ones of the accelerometer, which define the IMU frame); one of: bias, bias,scale_factor, bias,scale_factor,installation; default 'bias,scale_factor,installation'
    filter_sensor_errors: 'bias,scale_factor,installation'
    # gyro angle random walk the filter assumes (process noise), one value or x y z [deg/sqrt(h)]; default [0.0003]
    filter_gyro_arw_deg_per_sqrt_h: [0.0003]
    # accelerometer white noise the filter assumes (velocity random walk), one value or x y z [micro-g/sqrt(Hz)]; default [1.0]
    filter_accel_vrw_ug_per_sqrt_hz: [1.0]
    # prior standard deviation of the (residual) gyro bias, one value or x y z [deg/h]; default [0.001]
    filter_gyro_bias_sigma_deg_per_h: [0.001]
    # prior standard deviation of the (residual) accelerometer bias, one value or x y z [micro-g]; default [10.0]
    filter_accel_bias_sigma_ug: [10.0]
    # random walk of the gyro bias states (0: random constants) [deg/h/sqrt(h)]; default [0.0]
    filter_gyro_bias_random_walk_deg_per_h_per_sqrt_h: [0.0]
    # random walk of the accelerometer bias states (0: random constants) [micro-g/sqrt(h)]; default [0.0]
    filter_accel_bias_random_walk_ug_per_sqrt_h: [0.0]
    # prior standard deviation of the gyro scale-factor states [ppm]; default 5.0
    filter_gyro_scale_factor_sigma_ppm: 5.0
    # prior standard deviation of the accelerometer scale-factor states [ppm]; default 10.0
    filter_accel_scale_factor_sigma_ppm: 10.0
    # prior standard deviation of the gyro installation-angle states [arcsec]; default 5.0
    filter_gyro_installation_sigma_arcsec: 5.0
    # prior standard deviation of the accelerometer installation-angle states [arcsec]; default 10.0
    filter_accel_installation_sigma_arcsec: 10.0
    # attitude uncertainty about East and North after coarse alignment (the fine alignment's prior) [arcsec]; default 60.0
    align_coarse_level_sigma_arcsec: 60.0
    # heading uncertainty after coarse alignment [deg]; default 1.0
    align_coarse_heading_sigma_deg: 1.0
    # velocity uncertainty after coarse alignment [m/s]; default 0.1
    align_velocity_sigma_mps: 0.1
    # noise of the zero-velocity measurement at mooring (every filter epoch of the fine alignment) [m/s]; default 0.01
    align_zero_velocity_sigma_mps: 0.01
    # noise of the known-position measurement at mooring (North and East, every filter epoch of the fine alignment), also the position prior [m]; default 1.0
    align_position_sigma_m: 1.0
    # period of position fixes (GNSS or a known mooring) after alignment; 0: none [s]; default 0.0
    aiding_position_period_s: 0.0
    # noise of a position fix, North and East [m]; default 5.0
    aiding_position_sigma_m: 5.0
    # period of East/North velocity measurements after alignment; 0: none [s]; default 0.0
    aiding_velocity_n_period_s: 0.0
    # noise of a velocity measurement in n, each component [m/s]; default 0.05
    aiding_velocity_n_sigma_mps: 0.05
    # period of vehicle-frame velocity measurements (log / DVL, 3 components) after alignment; 0: none [s]; default 0.0
    aiding_velocity_b_period_s: 0.0
    # noise of a vehicle-frame velocity measurement, each component [m/s]; default 0.05
    aiding_velocity_b_sigma_mps: 0.05
    # seed of the simulated noise of the measurements the navigator makes itself (start: align: zero velocity and the known mooring position at every filter epoch of the fine alignment; the aiding_*_period_s ones): a batch run draws them from imu_sim_node.seed, so the same value reproduces it; default 1
    measurement_seed: 1
    # standard deviation published for the held height (the vertical channel is not navigated) in the /nav/odometry pose and /nav/fix covariances [m]; default 1.0
    held_height_sigma_m: 1.0
    # standard deviation published for the held (zero) vertical velocity in the /nav/odometry twist covariance [m/s]; default 0.01
    held_vertical_velocity_sigma_mps: 0.01
    # publish imu/data at the IMU rate: rates and specific force in base_link, with the navigated orientation, as INS drivers publish it; default true
    publish_imu_data: true
