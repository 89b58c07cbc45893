"""
The live nav node with ``start: align`` takes ``aiding/fix`` and ``aiding/velocity`` from
another process.

Real processes (``rins launch``: turntable, IMU simulator, nav node, recorder) in the test
run's isolated domain (tests/conftest.py); the test's own process is the aiding node: it
publishes a fix and a vehicle-frame velocity at FIX_STAMPS_S, a little ahead of the
navigation (``AidingNode``). The recorded
``/diagnostics`` count the measurements the filter applied, and ``/nav/fix`` shows the
position covariance collapsing to the fix's at each fix epoch.

Before the progress reporter left the aiding topics out of its readiness check, this run
never started: the nav node waited for a publisher on each of its subscriptions, the aiding
topics included, so without one on ``aiding/velocity`` (or on both, in a plain ``rins
launch`` with ``start: align``) it never announced itself and the turntable waited for it.
"""

from pathlib import Path

from live import BackgroundNode, LiveRun
import numpy as np

from rins_bringup.bag import read_bag
from rins_core.earth import radii_of_curvature
from rins_core.units import DEG

ALIGN_S = 30
DURATION_S = 75
FIX_STAMPS_S = (40, 50, 60)
"""After the alignment ends at ALIGN_S (a measurement during it is not used)."""
LEAD_S = 8
"""A measurement goes out when the navigation is LEAD_S before its stamp."""
FIX_SIGMA_M = 0.01
"""Far below the position sigma after a 30 s alignment (decimetres): the covariance after a
fix is then the fix's, to within the prior's share."""
VELOCITY_SIGMA_MPS = 0.05
CONFIG = f"""nav_node:
  ros__parameters:
    start: align
    coarse_align_duration_s: 20.0
    align_duration_s: {float(ALIGN_S)}
"""


class AidingNode(BackgroundNode):
    """
    ``aiding/fix`` and ``aiding/velocity`` at FIX_STAMPS_S: the truth plus seeded noise.

    Paced by the nav node's own ``/nav/fix`` (1 Hz): when it has reached ``s - LEAD_S`` the
    measurements stamped ``s`` go out, so they arrive before the node integrates epoch
    ``s`` and are applied there. The truth is the scenario the IMU simulator runs (the
    params' ``imu_sim_node`` section, through the same core code); a 100 Hz truth topic
    would do as well but a Python subscriber falls seconds behind it at 4x real time.
    """

    def __init__(self, config: Path, seed: int) -> None:
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from sensor_msgs.msg import NavSatFix

        from rins_bringup.run_config import RunOptions, effective_parameters
        from rins_core.trajectory import scenario_from_params
        from rins_ros.topics import AIDING_FIX, AIDING_VELOCITY, NAV_FIX

        self.scenario = scenario_from_params(
            effective_parameters(config, RunOptions())['imu_sim_node'])
        super().__init__('aiding_source')
        self.rng = np.random.default_rng(seed)
        self.sent: list[int] = []
        self._fix_pub = self.node.create_publisher(NavSatFix, AIDING_FIX.name, AIDING_FIX.qos)
        self._velocity_pub = self.node.create_publisher(
            TwistWithCovarianceStamped, AIDING_VELOCITY.name, AIDING_VELOCITY.qos)
        self.node.create_subscription(NavSatFix, NAV_FIX.name, self._on_nav_fix, NAV_FIX.qos)
        self.start_spinning()

    def _on_nav_fix(self, msg: object) -> None:
        stamp = msg.header.stamp  # type: ignore[attr-defined]
        due = stamp.sec + LEAD_S
        if stamp.nanosec == 0 and due in FIX_STAMPS_S and due not in self.sent:
            self._publish(due)
            self.sent.append(due)

    def _publish(self, t: int) -> None:
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from sensor_msgs.msg import NavSatFix

        from rins_core.rep103 import vector_b_to_base_link

        lat, lon, h = (float(x) for x in self.scenario.position(float(t)))
        R_M, R_N = radii_of_curvature(lat)
        north, east = self.rng.standard_normal(2) * FIX_SIGMA_M
        fix = NavSatFix()
        fix.header.stamp.sec = t
        fix.header.frame_id = 'gnss'
        fix.status.status = fix.status.STATUS_FIX
        fix.latitude = (lat + north / R_M) / DEG
        fix.longitude = (lon + east / (R_N * np.cos(lat))) / DEG
        fix.altitude = h
        fix.position_covariance = [FIX_SIGMA_M**2, 0.0, 0.0, 0.0, FIX_SIGMA_M**2, 0.0,
                                   0.0, 0.0, FIX_SIGMA_M**2]
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        self._fix_pub.publish(fix)
        # A log or DVL: the vehicle-frame velocity, in base_link as the topic takes it.
        C_b_n = self.scenario.C_b_n(float(t))
        v_b = np.asarray(C_b_n).T @ np.asarray(self.scenario.velocity_n(float(t)))
        v = vector_b_to_base_link(v_b) + self.rng.standard_normal(3) * VELOCITY_SIGMA_MPS
        velocity = TwistWithCovarianceStamped()
        velocity.header.stamp.sec = t
        velocity.header.frame_id = 'base_link'
        velocity.twist.twist.linear.x, velocity.twist.twist.linear.y, \
            velocity.twist.twist.linear.z = (float(x) for x in v)
        covariance = [0.0] * 36
        covariance[0] = covariance[7] = covariance[14] = VELOCITY_SIGMA_MPS**2
        covariance[21] = covariance[28] = covariance[35] = 1.0  # angular: unused
        velocity.twist.covariance = covariance
        self._velocity_pub.publish(velocity)


def test_live_nav_node_takes_fixes_and_velocities_from_another_process(tmp_path: Path
                                                                        ) -> None:
    config = tmp_path / 'align.yaml'
    config.write_text(CONFIG)
    bag = tmp_path / 'bag'
    aiding = AidingNode(config, seed=7)
    try:
        # 4 times real time: about 20 s of wall time after the start-up.
        with LiveRun(tmp_path, '--rate', '4', '--duration', str(DURATION_S), '--config',
                     str(config), '--bag', str(bag)) as run:
            assert run.wait(timeout_s=DURATION_S + 240.0) == 0, run.output()[-4000:]
    finally:
        aiding.close()
    assert aiding.sent == list(FIX_STAMPS_S), aiding.sent
    status = [{kv.key: kv.value for kv in m.status[0].values}
              for _, _, _, m in read_bag(bag, ['/diagnostics'])
              if m.status[0].name == 'nav'
              and any(kv.key == 'aiding_applied' for kv in m.status[0].values)]
    # Every message reached the node and was applied (three fixes, three velocities).
    assert (status[-1]['aiding_received'], status[-1]['aiding_applied']) == ('6', '6'), \
        status[-1]
    fixes = {stamp // 10**9: m for _, _, stamp, m in read_bag(bag, ['/nav/fix'])
             if stamp % 10**9 == 0}
    assert all(fixes[s].status.status == fixes[s].status.STATUS_NO_FIX
               for s in range(1, ALIGN_S))
    fix_variance = FIX_SIGMA_M**2
    for s in FIX_STAMPS_S:
        # Applied at its own epoch when it came in time; one that came late (a loaded
        # machine: the nav node integrates seconds in one batch) at the next epoch still to
        # come (docs/design.md 8.8). The epoch is where the variance drops.
        applied = next(e for e in range(s, DURATION_S)
                       if fixes[e].position_covariance[0] < fixes[e - 1].position_covariance[0])
        assert applied - s <= LEAD_S, (s, applied)
        before = np.array(fixes[applied - 1].position_covariance)[[0, 4]]
        after = np.array(fixes[applied].position_covariance)[[0, 4]]
        # Pure inertial before the fix: well above the fix's variance (the first one after
        # the alignment, 1000 times; later ones after 10 s of growth from the last fix,
        # about 10 times).
        assert np.all(before > 5.0 * fix_variance), (s, before)
        # Posterior 1 / (1 / prior + 1 / fix) per axis: below the fix's variance whatever
        # the prior (the velocity measured at the same epoch only lowers it), and at least
        # before / (before + fix) of it, the prior being `before` grown for 1 s (E and N
        # nearly independent; 0.02 for the share the velocity measurement takes): the
        # covariance has collapsed to the fix's.
        ratio = after / fix_variance
        assert np.all(ratio < 1.0) and np.all(ratio > before / (before + fix_variance) - 0.02), \
            (s, ratio)
