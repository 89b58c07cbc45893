"""
``rins nav``: navigate a recorded bag with the nav node's code, without ROS running.

Reads ``/imu/data_raw`` and ``/turntable/joint_states`` from a bag, feeds them in bag
order to the same :class:`rins_nav.navigator.Navigator` the nav node wraps (the
``nav_node`` section of ``--config`` configures it, as ``--params-file`` does the node),
and writes ``/nav/odometry``, ``/nav/fix`` and ``/diagnostics`` (every stream issue, and a
final status) to a new bag with the messages the node publishes.
"""

import argparse
from pathlib import Path
import sys

from rins_bringup.bag import BagError, BagWriter, bag_topics, read_bag, serialize
from rins_bringup.cli_support import EXIT_FAILED, UsageError, new_output_path
from rins_bringup.run_config import RunOptions, effective_parameters
from rins_core.turntable import MOUNTINGS
from rins_nav.messages import (
    issue_diagnostic,
    no_fix_message,
    solution_messages,
    status_diagnostic,
)
from rins_nav.navigator import Navigator, navigator_from_params
from rins_ros.ros_conversions import imu_vectors, joint_state_values
from rins_ros.topics import DIAGNOSTICS, IMU_RAW, JOINT_STATES, NAV_FIX, NAV_ODOMETRY

STEP_EVERY = 1000
"""Messages read between navigation steps (the result does not depend on it)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rins nav``."""
    parser.add_argument('--bag', required=True, metavar='IN',
                        help='bag with /imu/data_raw and /turntable/joint_states (e.g. from '
                        'rins simulate --record-imu, or ros2 bag record)')
    parser.add_argument('--out', required=True, metavar='OUT',
                        help='bag to write (a new folder): /nav/odometry, /nav/fix, '
                        '/diagnostics')
    parser.add_argument('--config', metavar='FILE',
                        help='params file; its nav_node section (and /**) configures the '
                        'navigator as --params-file does the node')
    parser.add_argument('--namespace', metavar='NS', default='',
                        help='navigate the instance under /NS (rins launch --namespace or '
                        '--instances): its imu/data_raw, the joint states under /NS or the '
                        'shared /turntable/joint_states; the outputs go under /NS too')
    parser.add_argument('--mount', help='the IMU mounting of the recorded instance (default: '
                        'the namespace when it names a mounting, as rins launch --instances '
                        "names them, else the config's)")


def _streams(namespace: str, topics: dict[str, tuple[str, int]]) -> tuple[str, str]:
    """The IMU and joint-state topics of an instance: (imu, joints)."""
    ns = '/' + namespace.strip('/')
    joints = JOINT_STATES.resolve(ns)
    if joints not in topics:  # instances share the one time source's joint states
        joints = JOINT_STATES.resolve()
    return IMU_RAW.resolve(ns), joints


def _check_inputs(bag: Path, out: Path, namespace: str) -> tuple[str, str]:
    if not bag.exists():
        raise UsageError(f'--bag {str(bag)!r}: not found')
    new_output_path(out, option='--out')
    try:
        topics = bag_topics(bag)
    except BagError as exc:
        raise UsageError(f'--bag {str(bag)!r}: {exc}') from exc
    imu, joints = _streams(namespace, topics)
    for topic, msgtype in ((imu, IMU_RAW.msgtype), (joints, JOINT_STATES.msgtype)):
        if topic not in topics or topics[topic][1] == 0:
            raise UsageError(f'--bag {str(bag)!r}: no {topic} messages (found: '
                             + (', '.join(sorted(topics)) or 'none') + ')')
        if topics[topic][0] != msgtype:
            raise UsageError(f'--bag {str(bag)!r}: {topic} is {topics[topic][0]}, expected '
                             f'{msgtype}')
    return imu, joints


def navigator_from_config(config: str | None, mount: str | None = None) -> Navigator:
    """The navigator of the ``nav_node`` parameters in ``config`` (defaults without one)."""
    return navigator_from_params(effective_parameters(config, RunOptions(mount=mount))
                                 ['nav_node'])


def run(args: argparse.Namespace) -> int:
    """Navigate the bag; exit status 0, 1 if the navigation halted (the bag says where)."""
    bag, out = Path(args.bag), Path(args.out)
    imu_topic, joint_topic = _check_inputs(bag, out, args.namespace)
    ns = '/' + args.namespace.strip('/')
    odometry_topic, fix_topic = NAV_ODOMETRY.resolve(ns), NAV_FIX.resolve(ns)
    prefix = args.namespace.strip('/')
    mount = args.mount or (args.namespace.strip('/') if args.namespace.strip('/') in MOUNTINGS
                           else None)
    navigator = navigator_from_config(args.config, mount)
    outputs = 0
    issues = 0
    last_stamp = 0
    last_fix = None
    halt_text = ''
    with BagWriter(out) as writer:
        for topic, msgtype in ((odometry_topic, NAV_ODOMETRY.msgtype),
                               (fix_topic, NAV_FIX.msgtype),
                               (DIAGNOSTICS.resolve(), DIAGNOSTICS.msgtype)):
            writer.add_topic(topic, msgtype)

        def flush() -> None:
            nonlocal outputs, issues, last_fix, halt_text
            halted_before = navigator.halted
            solution = navigator.step()
            for stamp, odometry, fix in solution_messages(navigator, solution,
                                                          frame_prefix=prefix):
                writer.write(odometry_topic, stamp, serialize(odometry))
                writer.write(fix_topic, stamp, serialize(fix))
                last_fix = fix
                outputs += 1
            for issue in navigator.take_issues():
                issues += 1
                print(f'rins nav: {issue.text}', file=sys.stderr)
                # Stamped where it happened (the newest stamp the issue names), not at the
                # last message read.
                at = max(issue.stamps_ns)
                writer.write(DIAGNOSTICS.resolve(), at, serialize(
                    issue_diagnostic(at, issue, navigator.samples)))
                if issue.halts:
                    halt_text = halt_text or issue.text
            if navigator.halted and not halted_before:
                done = navigator.done_ns or 0
                writer.write(fix_topic, done + 1, serialize(
                    no_fix_message(done + 1, last_fix)))

        for count, (topic, _, _, msg) in enumerate(read_bag(bag, [imu_topic, joint_topic]),
                                                   1):
            if topic == imu_topic:
                last_stamp, w, a = imu_vectors(msg)
                navigator.add_imu(last_stamp, w, a)
            else:
                try:
                    values = joint_state_values(msg)
                except ValueError as exc:  # dropped, as the node drops it: a gap follows
                    print(f'rins nav: {exc}; message dropped', file=sys.stderr)
                    continue
                last_stamp = values[0]
                navigator.add_joint_state(*values)
            if count % STEP_EVERY == 0:
                flush()
        flush()
        status = 'halted' if navigator.halted else 'ok'
        writer.write(DIAGNOSTICS.resolve(), last_stamp, serialize(status_diagnostic(
            last_stamp, navigator, {'outputs': outputs, 'issues': issues})))
    print(f'rins nav: {navigator.samples} samples, {outputs} solutions, {issues} issues '
          f'({status}); written: {out}', file=sys.stderr)
    if navigator.halted:
        print(f'rins nav: failed: navigation halted: {halt_text}', file=sys.stderr)
        return EXIT_FAILED
    return 0
