"""aiding/height messages into the damped vertical channel (rins_nav.messages)."""

from geometry_msgs.msg import PoseWithCovarianceStamped
import pytest

from rins_core.filter_nav import FilterSettings
from rins_core.trajectory import default_scenario
from rins_core.turntable import mounting_matrix
from rins_nav.messages import feed_aiding_height
from rins_nav.navigator import Navigator
from rins_ros.ros_conversions import time_from_ns

P = 10_000_000  # 100 Hz


def _navigator(channel: str) -> Navigator:
    nav = Navigator(scenario=default_scenario(), C_m_p=mounting_matrix('traditional'),
                    calibration=None, output_rate_hz=10.0, vertical_channel=channel)
    for k in range(3):  # the start and the sample rate
        nav.add_joint_state(k * P, 0.0, 0.0, 0.0, 0.0)
        if k:
            nav.add_imu(k * P, [0.0, 0.0, 7.29e-5], [0.0, 0.0, 9.79])
    nav.step()
    return nav


def _message(stamp_ns: int, z: float, variance: float, frame_id: str = 'odom'
             ) -> PoseWithCovarianceStamped:
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.pose.pose.position.z = z
    cov = [0.0] * 36
    cov[14] = variance
    msg.pose.covariance = cov
    return msg


def test_height_reference_goes_to_the_next_sample_still_to_come() -> None:
    nav = _navigator('damped')
    assert nav.samples == 2
    # Stamped between samples 4 and 5: sample 5; stamped at sample 1 (done): sample 3.
    assert feed_aiding_height(nav, _message(4 * P + 3, 2.0, 1.0)) == 5 * P
    assert feed_aiding_height(nav, _message(1 * P, 2.0, 1.0)) == 3 * P
    assert nav.height_references_received == 2
    # The held channel does not use them.
    assert feed_aiding_height(_navigator('held'), _message(4 * P, 2.0, 1.0)) is None


@pytest.mark.parametrize(('msg', 'text'), [
    (_message(4 * P, 2.0, 1.0, 'base_link'), "frame_id 'base_link'"),
    (_message(4 * P, float('nan'), 1.0), 'z nan'),
    (_message(4 * P, 2.0, 0.0), 'variance 0.0'),
])
def test_bad_height_messages_are_refused(msg: PoseWithCovarianceStamped, text: str) -> None:
    with pytest.raises(ValueError, match=text):
        feed_aiding_height(_navigator('damped'), msg)


def test_height_message_is_a_filter_measurement_with_the_free_channel() -> None:
    # With the filter and the free channel the reference is the filter's height measurement,
    # at the first filter epoch (1 Hz: every 100 samples) at or after its stamp, weighed
    # with the message's variance (sigma 0.5 m here).
    settings = FilterSettings(start='truth', vertical_channel='free')
    nav = Navigator(scenario=default_scenario(), C_m_p=mounting_matrix('traditional'),
                    calibration=None, output_rate_hz=10.0, vertical_channel='free',
                    filter_settings=settings)
    for k in range(3):
        nav.add_joint_state(k * P, 0.0, 0.0, 0.0, 0.0)
        if k:
            nav.add_imu(k * P, [0.0, 0.0, 7.29e-5], [0.0, 0.0, 9.79])
    nav.step()
    assert feed_aiding_height(nav, _message(4 * P + 3, 2.0, 0.25)) == 100 * P
    assert nav.aiding_queued == 1 and nav.height_references_received == 1
    queued = nav._filter._external  # type: ignore[union-attr]
    assert queued[0][1] == 'height' and queued[0][3].tolist() == [0.5]
    # The held channel with the filter has no height state: not used.
    held = Navigator(scenario=default_scenario(), C_m_p=mounting_matrix('traditional'),
                     calibration=None, output_rate_hz=10.0,
                     filter_settings=FilterSettings(start='truth'))
    assert held.add_height_reference(4 * P, 2.0, 0.5) is None
