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
from rins_nav.messages import (
    issue_diagnostic,
    no_fix_message,
    solution_messages,
    status_diagnostic,
)
from rins_nav.navigator import Navigator, navigator_from_params
from rins_ros.ros_conversions import imu_vectors, joint_state_values
from rins_ros.topics import DIAGNOSTICS, IMU_RAW, JOINT_STATES, NAV_FIX, NAV_ODOMETRY

INPUT_TYPES = {t.resolve(): t.msgtype for t in (IMU_RAW, JOINT_STATES)}
OUTPUT_TYPES = {t.resolve(): t.msgtype for t in (NAV_ODOMETRY, NAV_FIX, DIAGNOSTICS)}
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


def _check_inputs(bag: Path, out: Path) -> None:
    if not bag.exists():
        raise UsageError(f'--bag {str(bag)!r}: not found')
    new_output_path(out, option='--out')
    try:
        topics = bag_topics(bag)
    except BagError as exc:
        raise UsageError(f'--bag {str(bag)!r}: {exc}') from exc
    for topic, msgtype in INPUT_TYPES.items():
        if topic not in topics or topics[topic][1] == 0:
            raise UsageError(f'--bag {str(bag)!r}: no {topic} messages (found: '
                             + (', '.join(sorted(topics)) or 'none') + ')')
        if topics[topic][0] != msgtype:
            raise UsageError(f'--bag {str(bag)!r}: {topic} is {topics[topic][0]}, expected '
                             f'{msgtype}')


def navigator_from_config(config: str | None) -> Navigator:
    """The navigator of the ``nav_node`` parameters in ``config`` (defaults without one)."""
    return navigator_from_params(effective_parameters(config, RunOptions())['nav_node'])


def run(args: argparse.Namespace) -> int:
    """Navigate the bag; exit status 0, 1 if the navigation halted (the bag says where)."""
    bag, out = Path(args.bag), Path(args.out)
    _check_inputs(bag, out)
    navigator = navigator_from_config(args.config)
    outputs = 0
    issues = 0
    last_stamp = 0
    last_fix = None
    halt_text = ''
    with BagWriter(out) as writer:
        for topic, msgtype in OUTPUT_TYPES.items():
            writer.add_topic(topic, msgtype)

        def flush() -> None:
            nonlocal outputs, issues, last_fix, halt_text
            halted_before = navigator.halted
            solution = navigator.step()
            for stamp, odometry, fix in solution_messages(navigator, solution):
                writer.write(NAV_ODOMETRY.resolve(), stamp, serialize(odometry))
                writer.write(NAV_FIX.resolve(), stamp, serialize(fix))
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
                writer.write(NAV_FIX.resolve(), done + 1, serialize(
                    no_fix_message(done + 1, last_fix)))

        for count, (topic, _, _, msg) in enumerate(read_bag(bag, list(INPUT_TYPES)), 1):
            if topic == IMU_RAW.resolve():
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
