"""
The navigator's stream checks, without ROS: every irregular stamp is reported, never repaired.
"""

import numpy as np

from rins_core.trajectory import default_scenario
from rins_core.turntable import mounting_matrix
from rins_nav.navigator import Navigator, StreamIssue

P = 10_000_000  # 100 Hz


def navigator() -> Navigator:
    return Navigator(scenario=default_scenario(), C_m_p=mounting_matrix('traditional'),
                     calibration=None, output_rate_hz=10.0)


def feed(nav: Navigator, joints: list[int], imus: list[int]) -> list[StreamIssue]:
    """Joint states and IMU samples at the stamps given (a stationary gimbal), in order."""
    events = sorted([(s, 1, 'joint') for s in joints] + [(s, 0, 'imu') for s in imus])
    for stamp, _, kind in events:
        if kind == 'joint':
            nav.add_joint_state(stamp, 0.0, 0.0, 0.0, 0.0)
        else:
            nav.add_imu(stamp, [0.0, 0.0, 7.29e-5], [0.0, 0.0, 9.8])
        nav.step()
    return nav.take_issues()


def test_regular_streams_pair_and_decimate() -> None:
    nav = navigator()
    outputs = []
    for k in range(31):
        nav.add_joint_state(k * P, 0.0, 0.0, 0.0, 0.0)
        if k:
            nav.add_imu(k * P, [0.0, 0.0, 0.0], [0.0, 0.0, 9.8])
        outputs.append(nav.step())
    assert nav.take_issues() == [] and nav.samples == 30
    np.testing.assert_array_equal(np.concatenate([o.stamp_ns for o in outputs]),
                                  [10 * P, 20 * P, 30 * P])


def test_duplicate_and_out_of_order_are_reported_and_dropped() -> None:
    nav = navigator()
    issues = feed(nav, [0, P, 2 * P, 3 * P], [P, 2 * P])
    assert issues == [] and nav.samples == 2
    nav.add_imu(2 * P, [0.0] * 3, [0.0] * 3)  # duplicate
    nav.add_imu(P, [0.0] * 3, [0.0] * 3)  # out of order
    kinds = [(i.kind, i.stamps_ns) for i in nav.take_issues()]
    assert kinds == [('duplicate', (2 * P, 2 * P)), ('out_of_order', (2 * P, P))]
    assert not nav.halted and nav.dropped == 2
    assert feed(nav, [], [3 * P]) == [] and nav.samples == 3


def test_joint_state_gap_halts_naming_the_stamps() -> None:
    nav = navigator()
    issues = feed(nav, [0, P, 2 * P, 4 * P], [P, 2 * P, 3 * P, 4 * P])
    assert issues[0].kind == 'gap' and issues[0].topic == '/turntable/joint_states'
    assert issues[0].stamps_ns == (2 * P, 3 * P, 4 * P)
    assert str(3 * P) in issues[0].text and nav.halted and nav.samples == 2
    assert 'halted' in issues[1].text


def test_imu_sample_without_its_joint_state_is_reported() -> None:
    nav = navigator()
    issues = feed(nav, [0, P, 2 * P, 3 * P], [P, 2 * P + 5])
    assert issues[0].kind == 'unpaired' and issues[0].topic == '/imu/data_raw'
    assert issues[0].stamps_ns[0] == 2 * P + 5 and nav.halted and nav.samples == 1


def test_output_rate_not_dividing_the_sample_rate_halts() -> None:
    nav = Navigator(scenario=default_scenario(), C_m_p=np.eye(3), calibration=None,
                    output_rate_hz=3.0)
    issues = feed(nav, [0, P], [P])
    assert issues[0].kind == 'bad_rate' and 'output_rate_hz = 3' in issues[0].text
    assert nav.halted and nav.samples == 0


def feed_at_once(nav: Navigator, joints: list[int], imus: list[int]) -> list[StreamIssue]:
    """As :func:`feed`, but one step after all the messages (a batch, as the nav node steps)."""
    for stamp in joints:
        nav.add_joint_state(stamp, 0.0, 0.0, 0.0, 0.0)
    for stamp in imus:
        nav.add_imu(stamp, [0.0, 0.0, 7.29e-5], [0.0, 0.0, 9.8])
    nav.step()
    return nav.take_issues()


def test_a_batch_with_a_gap_integrates_the_samples_before_it() -> None:
    nav = navigator()
    k = [k * P for k in range(8)]
    issues = feed_at_once(nav, k, k[1:5] + k[6:])  # IMU sample 5 lost
    assert issues[0].kind == 'gap' and issues[0].stamps_ns == (4 * P, 5 * P, 6 * P)
    # Samples 1..4 are whole; the halt is reported in the same step, after them.
    assert nav.halted and nav.samples == 4 and 'after sample 4' in issues[1].text


def test_a_batch_with_a_stray_integrates_only_the_samples_before_it() -> None:
    nav = navigator()
    k = [k * P for k in range(6)]
    issues = feed_at_once(nav, k, k[1:3] + [2 * P + 5] + k[3:])
    assert issues[0].kind == 'unpaired' and issues[0].stamps_ns[0] == 2 * P + 5
    # Sample 3's interval holds the stray: it and everything after stay out.
    assert nav.halted and nav.samples == 2


def test_a_non_finite_sample_halts_at_it_as_a_tuple_or_an_array() -> None:
    # The live node passes tuples read from the CDR bytes, rins nav numpy arrays: the same.
    for vector in ((0.0, float('nan'), 0.0), np.array([[0.0], [np.inf], [0.0]])):
        nav = navigator()
        assert feed(nav, [0, P, 2 * P], [P]) == []
        nav.add_imu(2 * P, (0.0, 0.0, 7.29e-5), vector)
        nav.step()
        issues = nav.take_issues()
        # The issue, then the halt it causes.
        assert [(i.kind, i.stamps_ns) for i in issues] == [('non_finite', (2 * P,))] * 2
        assert issues[0].text.startswith('/imu/data_raw: non-finite value')
        assert nav.halted and nav.samples == 1
