"""
Parameters of the live system only: pacing, back-pressure, start-up, frames and TF.

They belong to the ROS side: a batch run has no clock to pace, no consumers to wait for and
no transforms to publish. The physical parameters stay in :mod:`rins_core.config`, shared by
both; each node's full set is the core's plus these (``*_NODE_PARAMS``).
"""

from rins_core.config import IMU_SIM_PARAMS, MOUNT_PARAMS, NAV_PARAMS, TURNTABLE_PARAMS
from rins_core.params import ParamSpec

TURNTABLE_LIVE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('real_time_factor', 1.0,
              'simulated seconds per wall second; 0 runs as fast as the pipeline allows',
              minimum=0.0, maximum=1e6),
    ParamSpec('duration_s', 0.0, 'simulated time to run, then stop; 0 runs until stopped', 's',
              minimum=0.0),
    ParamSpec('publish_clock', True, 'publish /clock (be the simulated time source)'),
    ParamSpec('clock_rate_hz', 100.0,
              '/clock with the joint states up to this rate: with every one when rate_hz is '
              'not higher (or 0), else with every (rate_hz / clock_rate_hz)-th, which must '
              'be whole; sim-time consumers need no more, and a 1 kHz IMU would spend a '
              'tenth of its time on it', 'Hz', minimum=0.0),
    ParamSpec('tf_rate_hz', 100.0,
              'the gimbal transforms on /tf with the joint states up to this rate (as '
              'clock_rate_hz)', 'Hz', minimum=0.0),
    ParamSpec('diagnostics_period_s', 1.0, 'simulated time between /diagnostics messages', 's',
              minimum=0.01),
    ParamSpec('max_samples_per_tick', 200,
              'most joint states published per 10 ms wall tick (bounds latency)', minimum=1),
    ParamSpec('wait_for_subscribers', 0,
              'publish nothing until this many subscribers of /turntable/joint_states are '
              'matched (so no sample is sent before its consumers listen)', minimum=0),
    ParamSpec('backpressure_consumers', '',
              'comma list of consumer names whose progress (/rins/progress) bounds how far '
              'ahead the time source may run; empty: no back-pressure'),
    ParamSpec('max_in_flight', 200,
              'most samples published ahead of the slowest back-pressure consumer',
              minimum=1),
    ParamSpec('stall_timeout_s', 10.0,
              'wall seconds a back-pressure consumer may make no progress while samples wait '
              'for it before it is reported (log and /diagnostics) by name; 0: never',
              's', minimum=0.0),
    ParamSpec('stall_abort_s', 60.0,
              'wall seconds without progress after which the time source stops the run '
              '(exit status 3), so a stalled consumer cannot hold the system forever; 0: '
              'never', 's', minimum=0.0),
    ParamSpec('check_domain', True,
              'refuse to start (exit status 2) when another time source publishes /clock or '
              'turntable/joint_states on this DDS domain'),
    ParamSpec('finish_timeout_s', 60.0,
              'wall seconds to wait, after the last sample, for the consumers to finish', 's',
              minimum=0.0),
)

FRAME_PREFIX = ParamSpec(
    'frame_prefix', '', 'prefix of every frame id the node publishes (ins_a gives '
    'ins_a/base_link, ins_a/imu_link; rins launch --namespace and --instances set it); '
    'empty: none')
PUBLISH_TF = ParamSpec('publish_tf', True,
                       'publish the transforms of the frames the node knows on /tf and '
                       '/tf_static')
TF_INSTANCES = ParamSpec(
    'tf_instances', '',
    'several IMUs on this turntable, each with its own frames: a comma list of '
    'prefix=mounting (traditional or body_diagonal), e.g. '
    "'traditional=traditional,body_diagonal=body_diagonal'; the turntable publishes the "
    'transforms and the <prefix>/robot_description of each; empty: one, with frame_prefix '
    'and mount')
PUBLISH_IMU_DATA = ParamSpec(
    'publish_imu_data', True,
    'publish imu/data at the IMU rate: rates and specific force in base_link, with the '
    'navigated orientation, as INS drivers publish it')

TURNTABLE_NODE_PARAMS = (TURNTABLE_PARAMS + MOUNT_PARAMS + TURNTABLE_LIVE_PARAMS
                         + (FRAME_PREFIX, PUBLISH_TF, TF_INSTANCES))
"""turntable_node: the turntable (shared with batch runs), the mounting (for the frames of
the IMU), its live-time behaviour and its transforms."""

TRUTH_RATE_HZ = ParamSpec(
    'truth_rate_hz', 100.0,
    '/truth/odometry and /truth/fix with the IMU samples up to this rate: with every one '
    'when the IMU is not faster (or 0), else with those whose stamp is a multiple of '
    '1 / truth_rate_hz (the IMU rate must be a whole multiple of it); a 1 kHz IMU would '
    'spend over a third of its time on the truth topics', 'Hz', minimum=0.0)

IMU_SIM_NODE_PARAMS = IMU_SIM_PARAMS + (FRAME_PREFIX, TRUTH_RATE_HZ)
"""imu_sim_node: the core's IMU simulator parameters, the frame prefix and the truth rate."""

NAV_LIVE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('measurement_seed', 1,
              'seed of the simulated noise of the measurements the navigator makes itself '
              '(start: align: zero velocity and the known mooring position at every filter '
              'epoch of the fine alignment; the aiding_*_period_s ones): a batch run draws '
              'them from imu_sim_node.seed, so the same value reproduces it', minimum=0),
    ParamSpec('held_height_sigma_m', 1.0,
              'standard deviation published for the held height (the vertical channel is '
              'not navigated) in the /nav/odometry pose and /nav/fix covariances', 'm',
              minimum=1e-6),
    ParamSpec('held_vertical_velocity_sigma_mps', 0.01,
              'standard deviation published for the held (zero) vertical velocity in the '
              '/nav/odometry twist covariance', 'm/s', minimum=1e-9),
)
"""nav_node with the filter: what only the live navigator needs (its own measurement noise,
the held vertical channel's standard deviations in the published covariances)."""

NAV_NODE_PARAMS = NAV_PARAMS + NAV_LIVE_PARAMS + (FRAME_PREFIX, PUBLISH_TF, PUBLISH_IMU_DATA)
"""nav_node: the core's navigator parameters, the live filter's, the frame prefix and its
outputs."""
