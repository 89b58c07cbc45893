"""
Faults, driven through the real commands and processes (issue 11): what each leaves behind.

Every live run here is a real ``rins launch`` (recorder, turntable, IMU simulator and
navigator processes talking DDS in the test run's own domain, tests/conftest.py). A
:class:`~live.Witness` in the test's process subscribes like the recorder, so a bag can be
held against what was actually published: exact where nothing may be lost (the topics of
the processes still alive), a contiguous prefix from the first sample where the fault cut
a stream, and nothing the witness did not see. The exit status and the first line of each
report are asserted as a user reads them.

Synchronisation is on conditions with deadlines (a stamp seen on the wire, a line in a
log, a file's size), never on a bare sleep.
"""

from collections.abc import Callable
import math
import os
from pathlib import Path
import re
import shutil
import signal
import socket
import time
from typing import Any

from live import (
    NODE_EXECUTABLES,
    OUTPUT_EVERY,
    PERIOD_NS,
    Listener,
    LiveRun,
    MountTmpfs,
    Witness,
    bag_stamps,
    copy_bag,
    grid,
    process_state,
    rins,
    stamp_ns,
    wait_for,
)
import pytest

from rins_bringup.bag import BagWriter, bag_topics, read_bag, read_raw
from rins_bringup.cli_support import EXIT_FAILED, EXIT_USAGE
from rins_bringup.recorder import FLUSH_PERIOD_S
from rins_bringup.sweep.plan import MAX_SEEDS
from rins_ros.live_params import TURNTABLE_LIVE_PARAMS
from rins_ros.progress import REPORT_INTERVAL_S

S = 1_000_000_000
JOINTS = '/turntable/joint_states'
IMU = '/imu/data_raw'
TRUTH_FIX = '/truth/fix'
NAV_FIX = '/nav/fix'
NAV_ODOMETRY = '/nav/odometry'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'

PUBLISHER = {JOINTS: 'turntable_node', IMU: 'imu_sim_node', TRUTH_FIX: 'imu_sim_node',
             NAV_FIX: 'nav_node'}
"""The lossless topics the witness watches, and the process that publishes each."""

RUN_TIMEOUT_S = 300.0
"""Longest a live run here may take, start to exit (about 30 s on an idle 2-core machine)."""

MAX_IN_FLIGHT = next(p.default for p in TURNTABLE_LIVE_PARAMS if p.name == 'max_in_flight')
"""Samples the time source may publish ahead of its slowest consumer, the recorder included."""

WARN, ERROR = 1, 2
"""diagnostic_msgs/DiagnosticStatus levels."""


def launcher_lines(text: str) -> list[str]:
    """The launcher's own report lines (not its 'starting ...' echo of each command)."""
    return [line for line in text.splitlines()
            if line.startswith('rins launch: ') and not line.startswith('rins launch: starting ')]


def message_line(stderr: str, command: str) -> str:
    """The first line of a command's message (``rins <command>: ...``)."""
    return next((line for line in stderr.splitlines() if line.startswith(f'rins {command}: ')),
                '')


def level_of(status: Any) -> int:
    """A DiagnosticStatus level as a number (rclpy gives bytes, rosbags an int)."""
    level = status.level
    return level[0] if isinstance(level, bytes) else int(level)


def numbers(msg: Any) -> list[float]:
    """Every floating-point number in a (rosbags) message, nested fields included."""
    import numpy as np

    found: list[float] = []
    if isinstance(msg, float):
        return [msg]
    if isinstance(msg, np.ndarray):
        return [float(v) for v in msg.ravel()] if msg.dtype.kind == 'f' else []
    if isinstance(msg, list | tuple):
        return [v for item in msg for v in numbers(item)]
    for name in getattr(msg, '__dataclass_fields__', {}):
        found += numbers(getattr(msg, name))
    return found


def assert_gone(pids: dict[str, int]) -> None:
    """No process of the run outlives it."""
    left = {name: pid for name, pid in pids.items() if process_state(pid) not in ('', 'Z')}
    assert not left, f'processes left running: {left}'


def assert_contiguous_prefixes(stamps: Any, *, recording_cut: bool = False,
                               killed: str | None = None) -> None:
    """
    Each lossless stream of a live bag: every sample from the first, none after a hole.

    With ``recording_cut`` (the recorder itself stopped mid-run) every stream is cut at the
    moment the recorder stopped, each at its own point (a topic that lags in the
    recorder's queue loses more): the streams are then not compared with each other.

    With ``killed`` (that node got kill -9) its stream ends where the recorder's copy
    ended: what it had sent but DDS had not yet delivered to the recorder died with it,
    while a faster subscriber (its consumer) may already hold it. So that stream's
    consumers may be ahead of the bag's copy, by no more than :data:`IN_FLIGHT_AT_KILL`
    allows (the flow window). The same holds for the bag's own /clock against its joint
    states when the time source is the one killed.
    """
    joints, imu, truth, fixes = (stamps[t] for t in (JOINTS, IMU, TRUTH_FIX, NAV_FIX))
    assert joints == grid(0, len(joints) - 1)  # joint state k at k * period, k = 0..N'
    assert imu == grid(1, len(imu))  # IMU sample k ends at k * period, k = 1..N
    assert truth == grid(1, len(truth))
    assert fixes == grid(1, len(fixes), OUTPUT_EVERY * PERIOD_NS)
    # /clock is keep-last (a clock is a latest value): holes allowed, inventions not.
    clock = stamps[CLOCK]
    assert clock == sorted(set(clock)) and all(s % PERIOD_NS == 0 for s in clock)
    if not recording_cut:
        # Causality: a sample needs its joint state, a fix its samples, /clock its sample.
        ahead = {topic: IN_FLIGHT_AT_KILL[killed] if PUBLISHER[topic] == killed else 0
                 for topic in (JOINTS, IMU)}
        assert len(imu) <= len(joints) - 1 + ahead[JOINTS]
        assert len(fixes) <= (len(imu) + ahead[IMU]) // OUTPUT_EVERY
        # A killed time source's /clock can reach the recorder past the joint states that
        # died in flight (a fresh-clone CI run: clocks 145 samples past the bag's last joint
        # state), within the window; within the joint states, every clock has its sample.
        last_joint = joints[-1] if joints else -1
        assert {c for c in clock if c <= last_joint} <= set(joints)
        assert not clock or clock[-1] <= last_joint + ahead[JOINTS] * PERIOD_NS, (
            clock[-1], last_joint)


IN_FLIGHT_AT_KILL = {
    'turntable_node': MAX_IN_FLIGHT,
    'imu_sim_node': MAX_IN_FLIGHT,
    'nav_node': 0,
}
"""Messages a publisher killed by kill -9 can have sent, and its consumer received, that the
recorder never got: the flow window. The recorder reports as its progress the stamp up to
which it has recorded every IMU stream and the joint states, and the turntable publishes
joint state k only while k is at most ``max_in_flight`` past the slowest report (design 7.3),
so neither the turntable nor the IMU simulator can have made more than that many samples
past the bag's copy of its stream.

One burst was the bound before (the turntable's 200 per tick, the IMU simulator's batch of
64), with the recorder reporting its IMU stream alone: a fresh-clone CI run had the navigator
400 samples in while the bag held 203, and a loaded run had 402 IMU samples in the bag
against 202 joint states (the recorder's joint states were in no report, so nothing held
the time source back from them)."""


def assert_nothing_lost(stamps: Any, seen: dict[str, list[int]], *, alive: set[str]) -> None:
    """Every stamp the witness saw from a process still alive is in the bag, the last too."""
    for topic, publisher in PUBLISHER.items():
        if publisher not in alive:
            continue
        assert seen[topic], f'the witness saw nothing on {topic}'
        missing = sorted(set(seen[topic]) - set(stamps[topic]))
        assert not missing, f'{topic}: {len(missing)} published stamps not in the bag, ' \
                            f'first {missing[:3]}'
        assert stamps[topic][-1] == seen[topic][-1], topic


# -- kill -9 --------------------------------------------------------------------------------


@pytest.mark.parametrize('victim', ['turntable_node', 'imu_sim_node', 'nav_node'])
def test_kill_9_of_a_node_is_reported_by_name_and_the_bag_keeps_the_rest(
        tmp_path: Path, victim: str) -> None:
    bag = tmp_path / 'bag'
    with Witness(list(PUBLISHER)) as witness:
        with LiveRun(tmp_path, '--rate', 'max', '--duration', '60', '--bag', str(bag)) as run:
            pids = {name: run.child(name) for name in (*NODE_EXECUTABLES, 'recorder')}
            # Every node has worked: the navigator has published its second fix.
            wait_for(lambda: witness.newest(NAV_FIX) >= 2 * S or run.process.poll() is not None,
                     timeout_s=RUN_TIMEOUT_S, what='the second /nav/fix')
            assert run.process.poll() is None, run.output()[-3000:]
            os.kill(pids[victim], signal.SIGKILL)
            status = run.wait(RUN_TIMEOUT_S)
        seen = {topic: witness.stamps(topic) for topic in PUBLISHER}
    text = run.output()
    assert status == EXIT_FAILED, text[-3000:]
    assert launcher_lines(text)[0] == (f'rins launch: {victim} exited with status -9; '
                                       'stopping the system')
    assert 'Traceback' not in text
    assert_gone(pids)
    # The recorder outlived the fault and closed the bag itself: readable as it is.
    assert 'reindexing' not in text
    assert (bag / 'metadata.yaml').is_file()
    stamps = bag_stamps(bag)
    assert_contiguous_prefixes(stamps, killed=victim)
    assert_nothing_lost(stamps, seen, alive=set(NODE_EXECUTABLES) - {victim})
    # The run was stopped at the fault, long before its 60 s.
    assert stamps[JOINTS][-1] < 30 * S


def test_recorder_killed_at_8_s_of_a_60_s_wall_paced_run_is_recovered(
        tmp_path: Path) -> None:
    """
    The issue's must-show case: ``rins launch --rate 1 --duration 60``, recorder kill -9 at 8 s.

    Run it alone with ``-s`` to see the figures it checks (they are also in
    ``must_show.txt`` of the test's folder).
    """
    bag = tmp_path / 'bag'
    with Witness(list(PUBLISHER)) as witness:
        with LiveRun(tmp_path, '--rate', '1', '--duration', '60', '--bag', str(bag)) as run:
            pids = {name: run.child(name) for name in (*NODE_EXECUTABLES, 'recorder')}
            wait_for(lambda: witness.newest(IMU) >= 8 * S or run.process.poll() is not None,
                     timeout_s=RUN_TIMEOUT_S, what='8 s of /imu/data_raw')
            assert run.process.poll() is None, run.output()[-3000:]
            os.kill(pids['recorder'], signal.SIGKILL)
            killed_at = witness.newest(IMU)
            status = run.wait(RUN_TIMEOUT_S)
        seen = {topic: witness.stamps(topic) for topic in PUBLISHER}
    text = run.output()
    report = launcher_lines(text)
    recovered = text[text.index('rins launch: recovered'):].splitlines()[1:]
    recovered = recovered[:next((i for i, line in enumerate(recovered)
                                 if not line.startswith('  ')), len(recovered))]
    stamps = bag_stamps(bag)  # readable: the launcher has reindexed it
    imu = stamps[IMU]
    summary = '\n'.join([
        'rins launch --rate 1 --duration 60 --bag BAG; kill -9 of the recorder when the '
        f'witness had seen /imu/data_raw up to {killed_at / S:.2f} s',
        f'exit status {status}; the launcher reported:', *report[:-1], *recovered,
        report[-1],
        'read back with rosbags: ' + ', '.join(f'{t} {n}' for t, n in stamps.counts().items()),
        f'/imu/data_raw: {len(imu)} samples, stamps {imu[0] / S:.2f} .. {imu[-1] / S:.2f} s, '
        f'contiguous from the first: {imu == grid(1, len(imu))}; published up to '
        f'{seen[IMU][-1] / S:.2f} s'])
    (tmp_path / 'must_show.txt').write_text(summary + '\n')
    print(summary)
    assert 8 * S <= killed_at <= 9 * S  # 'about 8 s': the wait polls every 50 ms
    assert status == EXIT_FAILED, text[-3000:]
    assert report[0] == 'rins launch: recorder exited with status -9; stopping the system'
    assert f'rins launch: the recorder stopped early; reindexing {bag}' in report
    assert any(line.startswith(f'rins launch: recovered {sum(stamps.counts().values())} '
                               f'messages in {bag}:') for line in report)
    # The report's per-topic counts are what the repaired bag holds.
    reported = dict(re.findall(r'^  (/\S+) \[\S+\]: (\d+)$', text, re.MULTILINE))
    assert {t: int(n) for t, n in reported.items()} == stamps.counts()
    assert_gone(pids)
    assert_contiguous_prefixes(stamps, recording_cut=True)
    # Nothing invented: the recovered stamps were published (the witness, matched a moment
    # after the recorder, may have missed the very first)...
    for topic in PUBLISHER:
        assert {s for s in stamps[topic] if s >= seen[topic][0]} <= set(seen[topic]), topic
    # ... and little lost: the recorder lags the time source by at most the back-pressure
    # window (as far as its last progress report, sent at most REPORT_INTERVAL_S apart,
    # tells), and a kill costs at most what it wrote since its last hand-over to the OS
    # (FLUSH_PERIOD_S of wall time: at rate 1 as many seconds of samples).
    bound_ns = MAX_IN_FLIGHT * PERIOD_NS + (FLUSH_PERIOD_S + REPORT_INTERVAL_S) * S
    assert imu[-1] >= killed_at - bound_ns
    assert imu[-1] < 10 * S  # the system stopped at the fault


# -- SIGSTOP --------------------------------------------------------------------------------

STALL_TIMEOUT_S = 3.0
STALL_ABORT_S = 6.0
NAMED_SLACK_S = 2.0
"""The watchdog looks once per 10 ms tick; on a busy machine a tick may come late."""


def test_sigstop_of_the_nav_node_is_named_by_the_watchdog_and_the_run_stops_cleanly(
        tmp_path: Path) -> None:
    config = tmp_path / 'watchdog.yaml'
    config.write_text('turntable_node:\n  ros__parameters:\n'
                      f'    stall_timeout_s: {STALL_TIMEOUT_S}\n'
                      f'    stall_abort_s: {STALL_ABORT_S}\n')
    bag = tmp_path / 'bag'
    with Witness(list(PUBLISHER)) as witness:
        with LiveRun(tmp_path, '--config', str(config), '--rate', 'max', '--duration', '300',
                     '--bag', str(bag)) as run:
            pids = {name: run.child(name) for name in (*NODE_EXECUTABLES, 'recorder')}
            wait_for(lambda: witness.newest(NAV_FIX) >= 2 * S or run.process.poll() is not None,
                     timeout_s=RUN_TIMEOUT_S, what='the second /nav/fix')
            assert run.process.poll() is None, run.output()[-3000:]
            os.kill(pids['nav_node'], signal.SIGSTOP)
            stopped = time.monotonic()
            wait_for(lambda: 'consumer nav_node has made no progress' in run.output(),
                     timeout_s=STALL_TIMEOUT_S + NAMED_SLACK_S,
                     what='the watchdog naming nav_node',
                     context=lambda: run.output()[-6000:])
            named_after = time.monotonic() - stopped
            status = run.wait(RUN_TIMEOUT_S)
    text = run.output()
    assert named_after <= STALL_TIMEOUT_S + NAMED_SLACK_S
    assert status == EXIT_FAILED, text[-3000:]
    assert launcher_lines(text)[0] == ('rins launch: turntable_node exited with status 3 (a '
                                       'consumer stalled past stall_abort_s); stopping the '
                                       'system')
    assert (f'stopping the run: nav_node stalled for more than {STALL_ABORT_S:g} s '
            '(stall_abort_s)') in text
    assert 'rins launch: nav_node is stopped (SIGSTOP); killing it' in text
    # Only the stopped consumer was named: the healthy ones kept up.
    named = set(re.findall(r'consumer (\w+) has made no progress', text))
    assert named == {'nav_node'}
    assert_gone(pids)
    # A clean stop: the recorder closed the bag, nothing to repair.
    assert 'reindexing' not in text and (bag / 'metadata.yaml').is_file()
    stamps = bag_stamps(bag)
    assert_contiguous_prefixes(stamps)
    assert stamps[JOINTS][-1] < 100 * S  # stopped, not run to its 300 s
    stalls = [status for _, _, _, msg in read_bag(bag, [DIAGNOSTICS]) for status in msg.status
              if any(kv.key == 'stalled_consumer' and kv.value == 'nav_node'
                     for kv in status.values)]
    assert stalls and all(level_of(s) == ERROR for s in stalls)


# -- a full disk ----------------------------------------------------------------------------


def test_launch_on_a_filling_disk_closes_the_bag_and_stops_with_exit_1(
        tmp_path: Path, mount_tmpfs: MountTmpfs) -> None:
    disk = mount_tmpfs('disk', size='2m')
    bag = disk / 'bag'
    with LiveRun(tmp_path, '--rate', 'max', '--duration', '600', '--bag', str(bag),
                 '--min-free-space', '1.5') as run:
        status = run.wait(RUN_TIMEOUT_S)
    text = run.output()
    assert status == EXIT_FAILED, text[-3000:]
    assert launcher_lines(text)[0] == ('rins launch: recorder exited with status 1 (it stopped '
                                       'recording, e.g. the disk filled); stopping the system')
    failed = next(line for line in text.splitlines() if line.startswith('rins record: failed:'))
    match = re.fullmatch(r'rins record: failed: (\S+): ([\d.]+) MiB free on its file system, '
                         r'below the 1.5 MiB limit: the bag is closed with (\d+) messages',
                         failed)
    assert match and match[1] == str(bag) and float(match[2]) < 1.5, failed
    assert 'Traceback' not in text
    assert (bag / 'metadata.yaml').is_file()
    stamps = bag_stamps(bag)
    # The count the recorder reported is the closed bag's, and its metadata says the same.
    assert sum(stamps.counts().values()) == int(match[3])
    assert {t: n for t, (_, n) in bag_topics(bag).items()} == stamps.counts()
    assert_contiguous_prefixes(stamps, recording_cut=True)
    assert stamps[IMU]


def test_launch_onto_a_disk_that_fills_without_the_guard_names_the_repair(
        tmp_path: Path, mount_tmpfs: MountTmpfs) -> None:
    import subprocess

    disk = mount_tmpfs('disk', size='512k')
    bag = disk / 'bag'
    with LiveRun(tmp_path, '--rate', 'max', '--duration', '600', '--bag', str(bag),
                 '--min-free-space', '0') as run:
        status = run.wait(RUN_TIMEOUT_S)
    text = run.output()
    report = launcher_lines(text)
    assert status == EXIT_FAILED, text[-3000:]
    assert report[0] == ('rins launch: recorder exited with status 1 (it stopped recording, '
                         'e.g. the disk filled); stopping the system')
    failed = next(line for line in text.splitlines() if line.startswith('rins record: failed:'))
    assert failed.startswith(f'rins record: failed: {bag}: writing failed (No space left on '
                             'device) after '), failed
    assert f'rins bag reindex {bag} recovers every complete chunk' in failed
    assert 'Traceback' not in text
    assert report[1] == f'rins launch: the recorder stopped early; reindexing {bag}'
    # The launcher's reindex either made room by cutting the unfinished chunk, or found the
    # disk too full for the rebuilt index (of a file, or metadata.yaml after the files) and
    # says so, naming the repair.
    recovered = re.fullmatch(rf'rins launch: recovered (\d+) messages in {bag}:', report[2])
    assert recovered or re.fullmatch(
        rf'rins launch: failed: the bag could not be recovered: {bag}(/\S+: cannot repair it'
        r'|: cannot write metadata\.yaml): '
        r'No space left on device; free some space and run rins bag reindex again',
        report[2]), report
    # With room again, the repair the messages name makes every complete chunk readable.
    subprocess.run(['mount', '-o', 'remount,size=4m', str(disk)], check=True)
    again = rins('bag', 'reindex', str(bag))
    assert again.returncode == 0, again.stderr
    stamps = bag_stamps(bag)
    if recovered:
        assert sum(stamps.counts().values()) == int(recovered[1])
    assert_contiguous_prefixes(stamps, recording_cut=True)
    assert stamps[IMU]


def _fill(disk: Path, *, leave_bytes: int) -> None:
    """
    Take the free space of ``disk`` down to ``leave_bytes`` (0: until a write fails).

    In one allocation, so that a run writing meanwhile sees the space go at once (and, for
    ``leave_bytes = 0``, meets the full disk in a write rather than in its free-space check).
    """
    filler = disk / 'filler'
    last = 2**16  # what the allocation leaves; small writes take it when filling up
    with filler.open('ab', buffering=0) as stream:  # unbuffered: nothing left to fail at close
        for _ in range(20):
            want = shutil.disk_usage(disk).free - max(leave_bytes, last)
            if want <= 0:
                break
            try:
                os.posix_fallocate(stream.fileno(), os.fstat(stream.fileno()).st_size, want)
                break
            except OSError:
                continue  # the run wrote meanwhile: measure again
        if leave_bytes == 0:
            try:
                while True:
                    stream.write(b'\0' * 4096)
            except OSError:
                pass  # full


def _simulate_while_the_disk_fills(out: Path, disk: Path, *, leave_bytes: int
                                   ) -> tuple[int, str]:
    """``rins simulate --record-imu`` into ``out``; the disk filled once its bag grows."""
    import subprocess
    import sys

    log = out.parent / 'simulate.log'
    with log.open('w') as stream:
        process = subprocess.Popen(
            [sys.executable, '-m', 'rins_bringup.cli', 'simulate', '--hours', '0.9',
             '--record-imu', '--out', str(out)], stdout=stream, stderr=subprocess.STDOUT)
        try:
            # Someone else fills the disk once the run writes (its first 1 MiB chunk).
            wait_for(lambda: process.poll() is not None or any(
                f.stat().st_size > 2**20 for f in out.glob('bag_*/*.mcap')),
                timeout_s=RUN_TIMEOUT_S, what='the bag of rins simulate', poll_s=0.005)
            assert process.poll() is None, log.read_text()
            assert shutil.disk_usage(disk).free > 64 * 2**20, (shutil.disk_usage(disk), [
                (p, p.stat().st_size) for p in disk.rglob('*')])
            _fill(disk, leave_bytes=leave_bytes)
            process.wait(timeout=RUN_TIMEOUT_S)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    return process.returncode, log.read_text()


def _zero_byte_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob('*') if p.is_file() and p.stat().st_size == 0]


def test_simulate_is_refused_before_work_on_a_disk_too_small(
        tmp_path: Path, mount_tmpfs: MountTmpfs) -> None:
    disk = mount_tmpfs('disk', size='32m')
    result = rins('simulate', '--hours', '0.5', '--record-imu', '--out', str(disk / 'sim'))
    assert result.returncode == EXIT_USAGE, result.stderr[-3000:]
    line = message_line(result.stderr, 'simulate')
    assert line.startswith('rins simulate: error: estimated '), line
    assert f"not enough disk space in '{disk}'" in line
    assert not (disk / 'sim').exists()


def test_simulate_on_a_disk_filled_under_it_fails_without_claiming_a_result(
        tmp_path: Path, mount_tmpfs: MountTmpfs) -> None:
    disk = mount_tmpfs('disk', size='256m')
    out = disk / 'sim'
    status, text = _simulate_while_the_disk_fills(out, disk, leave_bytes=16 * 2**20)
    assert status == EXIT_FAILED, text[-3000:]
    line = next(x for x in text.splitlines() if x.startswith('rins simulate: failed:'))
    match = re.fullmatch(r'rins simulate: failed: (\S+): [\d.]+ MiB free on its file system, '
                         r'below the 64 MiB limit: the bag is closed with (\d+) messages',
                         line)
    assert match, line
    assert 'Traceback' not in text
    assert not (out / 'summary.json').exists() and not list(out.rglob('*.partial'))
    assert not _zero_byte_files(out)
    bag = Path(match[1])
    counted = {t: n for t, (_, n) in bag_topics(bag).items()}
    read = bag_stamps(bag).counts()
    # The closed bag says what it holds: its metadata, the message and the messages agree.
    assert counted == read and sum(read.values()) == int(match[2]) > 0


def test_simulate_onto_a_full_disk_fails_with_the_repair_named(
        tmp_path: Path, mount_tmpfs: MountTmpfs) -> None:
    disk = mount_tmpfs('disk', size='256m')
    out = disk / 'sim'
    status, text = _simulate_while_the_disk_fills(out, disk, leave_bytes=0)
    assert status == EXIT_FAILED, text[-3000:]
    line = next((x for x in text.splitlines() if x.startswith('rins simulate: failed:')), text)
    assert 'Traceback' not in text
    assert not (out / 'summary.json').exists() and not _zero_byte_files(out)
    closed = re.fullmatch(r'rins simulate: failed: (\S+): [\d.]+ MiB free on its file '
                          r'system, below the 64 MiB limit: the bag is closed with (\d+) '
                          r'messages', line)
    if closed:
        # The race the filling can win: the writer's free-space check after a write that
        # stayed in its chunk buffer sees the full disk before a write meets ENOSPC. Then
        # the bag must be closed and whole, as when the floor is crossed.
        bag = Path(closed[1])
        counted = {t: n for t, (_, n) in bag_topics(bag).items()}
        assert counted == bag_stamps(bag).counts() and sum(counted.values()) == int(closed[2])
        return
    assert re.fullmatch(r'rins simulate: failed: \S+: writing failed \(No space left on '
                        r'device\) after \d+ messages; the bag is left unfinished: rins bag '
                        r'reindex \S+ recovers every complete chunk', line), line
    # Space freed, the repair the message names makes the bag readable.
    (disk / 'filler').unlink()
    bag = next(out.glob('bag_*'))
    repaired = rins('bag', 'reindex', str(bag))
    assert repaired.returncode == 0, repaired.stderr
    stamps = bag_stamps(bag)
    assert stamps[IMU] == grid(1, len(stamps[IMU])) and stamps[IMU]


def test_unwritable_outputs_are_refused_before_any_work(
        tmp_path: Path, mount_tmpfs: MountTmpfs, recorded_bag: Path) -> None:
    # As root, file modes do not stop a write; a read-only mount does.
    ro = mount_tmpfs('ro', size='1m', read_only=True)
    elsewhere = tmp_path / 'out'
    cases = {
        '--bag': ['launch', '--duration', '5', '--bag', str(ro / 'bag')],
        '--out': ['simulate', '--hours', '0.01', '--no-bag', '--out', str(ro / 'sim')],
        '--summary-json': ['simulate', '--hours', '0.01', '--no-bag', '--out', str(elsewhere),
                           '--summary-json', str(ro / 'summary.json')],
        '--plot': ['analyze', '--scheme', 'zha16', '--mount', 'traditional', '--error',
                   'scale_factor', '--plot', str(ro / 'tables.png')],
        '--write': ['config', '--write', str(ro / 'params.yaml')],
    }
    more = {
        'compare': ['--out', str(ro / 'compare'), '--hours', '0.01', '--no-bag'],
        'imu-plot': ['--out', str(ro / 'imu.png')],
        'record': ['--out', str(ro / 'recorded')],
        'sweep': ['--schemes', 'zha16', '--seeds', '1', '--hours', '0.01', '--out',
                  str(ro / 'sweep')],
        'nav': ['--bag', str(recorded_bag), '--out', str(ro / 'nav')],
    }
    for command, args in more.items():
        cases[f'{command} --out'] = [command, *args]
    for what, argv in cases.items():
        result = rins(*argv)
        line = message_line(result.stderr, argv[0])
        assert result.returncode == EXIT_USAGE, (what, result.stderr[-2000:])
        option = what.split()[-1]
        assert line.startswith(f'rins {argv[0]}: error: {option} '), (what, line)
        assert line.endswith(f"the folder '{ro}' is not writable"), (what, line)
        assert 'starting' not in result.stderr
    assert not list(ro.iterdir()) and not elsewhere.exists()


# -- two systems on one domain --------------------------------------------------------------


def test_a_second_launch_on_a_running_domain_is_refused_and_the_first_bag_is_complete(
        tmp_path: Path) -> None:
    import subprocess
    import sys

    domain = os.environ['ROS_DOMAIN_ID']
    bag, other_bag = tmp_path / 'bag', tmp_path / 'other'
    duration_s = 40  # wall-paced: time for both refusals, each several seconds on a busy host
    with Witness([IMU]) as witness:
        with LiveRun(tmp_path, '--rate', '1', '--duration', str(duration_s), '--bag',
                     str(bag)) as run:
            wait_for(lambda: witness.newest(IMU) >= 1 * S or run.process.poll() is not None,
                     timeout_s=RUN_TIMEOUT_S, what='the first run publishing')
            assert run.process.poll() is None, run.output()[-3000:]
            second = rins('launch', '--rate', 'max', '--duration', '5', '--bag', str(other_bag))
            # A time source started by hand (ros2 run), with the running one's node name,
            # checks the graph as well (if it did not, it would publish for 3 s and exit 0).
            node = subprocess.run([str(Path(sys.prefix) / NODE_EXECUTABLES['turntable_node']),
                                   '--ros-args', '-p', 'duration_s:=3.0'],
                                  capture_output=True, text=True, timeout=120)
            running_when_refused = run.process.poll() is None
            status = run.wait(RUN_TIMEOUT_S)
    assert running_when_refused
    assert second.returncode == EXIT_USAGE, second.stderr[-3000:]
    # The publishers, named as far as discovery has got (a node's name comes a moment after
    # its endpoints).
    assert re.fullmatch(
        rf'rins launch: error: ROS_DOMAIN_ID {domain} is in use by another rins system '
        r'\(/clock( from /turntable_node)?; /turntable/joint_states( from /turntable_node)?\): '
        r'stop it, or run with --domain-id N', message_line(second.stderr, 'launch')), \
        second.stderr[-3000:]
    assert 'starting' not in second.stderr and not other_bag.exists()
    assert node.returncode == 2, node.stderr[-3000:]
    assert f'another time source runs on ROS_DOMAIN_ID {domain}' in node.stderr
    # The first run is untouched: every sample once, exactly.
    assert status == 0, run.output()[-3000:]
    stamps = bag_stamps(bag)
    n = duration_s * S // PERIOD_NS
    assert stamps[JOINTS] == grid(0, n)
    assert stamps[IMU] == grid(1, n)
    assert stamps[TRUTH_FIX] == grid(1, n)
    assert stamps[NAV_FIX] == grid(1, n // OUTPUT_EVERY, OUTPUT_EVERY * PERIOD_NS)
    # /clock is keep-last by contract (design 6.3): a recorder descheduled on a loaded host
    # may miss some (35 of 4001 seen at load 10); none invented, none out of order.
    clock = stamps[CLOCK]
    assert clock == sorted(set(clock)) and set(clock) <= set(grid(0, n)), clock[:20]
    assert clock[-1] == n * PERIOD_NS


# -- crafted bags: duplicates, gaps, non-finite values --------------------------------------


def craft(source: Path, out: Path, *, drop: set[int] = frozenset(),  # type: ignore[assignment]
          repeat: set[int] = frozenset(),  # type: ignore[assignment]
          accel_x: dict[int, float] | None = None,
          joint_without_velocity: set[int] = frozenset()) -> Path:  # type: ignore[assignment]
    """
    The IMU and joint-state streams of ``source``, damaged: IMU samples ``drop`` left out,
    ``repeat`` written twice, ``accel_x`` values put in, joint states without velocities.
    """
    from rins_bringup.bag import TYPESTORE

    types = {t: m for t, (m, _) in bag_topics(source).items()}
    with BagWriter(out) as writer:
        for topic in (IMU, JOINTS):
            writer.add_topic(topic, types[topic])
        for topic, msgtype, stamp, raw in read_raw(source, [IMU, JOINTS]):
            k = stamp // PERIOD_NS
            data: bytes | memoryview = raw
            if topic == IMU and k in drop:
                continue
            if topic == IMU and accel_x and k in accel_x:
                msg = TYPESTORE.deserialize_cdr(raw, msgtype)
                msg.linear_acceleration.x = accel_x[k]
                data = TYPESTORE.serialize_cdr(msg, msgtype)
            if topic == JOINTS and k in joint_without_velocity:
                msg = TYPESTORE.deserialize_cdr(raw, msgtype)
                msg.velocity = msg.velocity[:0]
                data = TYPESTORE.serialize_cdr(msg, msgtype)
            writer.write(topic, stamp, data)
            if topic == IMU and k in repeat:
                writer.write(topic, stamp, data)
    return out


def fixes(bag: Path) -> list[tuple[int, int, float, float]]:
    """(stamp, status, latitude, longitude) of each /nav/fix of a bag."""
    return [(stamp, int(m.status.status), m.latitude, m.longitude)
            for _, _, stamp, m in read_bag(bag, [NAV_FIX])]


NO_FIX = -1
CRAFTED: dict[str, dict[str, Any]] = {
    # name: how the bag is damaged, rins nav's exit status, the FIX solutions kept (of 7),
    # the samples integrated, and the lines rins nav reports, in order (its issues, and a
    # malformed message it drops).
    'duplicate': dict(damage=dict(repeat={50}), status=0, kept=7, samples=720, issues=[
        '/imu/data_raw: duplicate stamp 500000000 ns after 500000000 ns; message dropped']),
    'gap': dict(damage=dict(drop={120}), status=1, kept=1, samples=119, issues=[
        '/imu/data_raw: gap: no message at 1200000000 ns (after 1190000000 ns, next received '
        '1210000000 ns)',
        'navigation halted after sample 119 (stamp 1190000000 ns): the lost interval cannot '
        'be recovered']),
    'duplicate_then_gap': dict(damage=dict(repeat={50}, drop={120}), status=1, kept=1,
                               samples=119, issues=[
        '/imu/data_raw: duplicate stamp 500000000 ns after 500000000 ns; message dropped',
        '/imu/data_raw: gap: no message at 1200000000 ns (after 1190000000 ns, next received '
        '1210000000 ns)',
        'navigation halted after sample 119 (stamp 1190000000 ns): the lost interval cannot '
        'be recovered']),
    'nan_sample': dict(damage=dict(accel_x={250: math.nan}), status=1, kept=2, samples=249,
                       issues=[
        '/imu/data_raw: non-finite value in the message at 2500000000 ns; the sample cannot '
        'be integrated',
        'navigation halted after sample 249 (stamp 2490000000 ns): the lost interval cannot '
        'be recovered']),
    'overflowing_sample': dict(damage=dict(accel_x={250: 1e300}), status=1, kept=2,
                               samples=250, issues=[
        'the navigation solution became non-finite at the sample stamped 2510000000 ns; the '
        'inputs are beyond what the navigator can integrate',
        'navigation halted after sample 250 (stamp 2500000000 ns): the lost interval cannot '
        'be recovered']),
    'joint_state_without_velocities': dict(damage=dict(joint_without_velocity={300}),
                                           status=1, kept=2, samples=299, issues=[
        'joint state at 3000000000 ns: 0 velocities for 2 joints; message dropped',
        '/turntable/joint_states: gap: no message at 3000000000 ns (after 2990000000 ns, next '
        'received 3010000000 ns)',
        'navigation halted after sample 299 (stamp 2990000000 ns): the lost interval cannot '
        'be recovered']),
}


@pytest.fixture(scope='module')
def clean_fixes(recorded_bag: Path, tmp_path_factory: pytest.TempPathFactory
                ) -> list[tuple[int, int, float, float]]:
    """The /nav/fix of ``rins nav`` on the undamaged bag: 7 solutions, 1 s apart."""
    out = tmp_path_factory.mktemp('clean') / 'nav'
    result = rins('nav', '--bag', str(recorded_bag), '--out', str(out))
    assert result.returncode == 0, result.stderr[-3000:]
    got = fixes(out)
    assert [f[0] for f in got] == grid(1, 7, OUTPUT_EVERY * PERIOD_NS)
    return got


@pytest.mark.parametrize('name', list(CRAFTED))
def test_rins_nav_on_a_damaged_bag_reports_the_stamps_and_keeps_what_came_before(
        tmp_path: Path, recorded_bag: Path, clean_fixes: list[tuple[int, int, float, float]],
        name: str) -> None:
    case = CRAFTED[name]
    bag = craft(recorded_bag, tmp_path / name, **case['damage'])
    out = tmp_path / 'out'
    result = rins('nav', '--bag', str(bag), '--out', str(out))
    assert result.returncode == case['status'], result.stderr[-3000:]
    lines = [line.removeprefix('rins nav: ') for line in result.stderr.splitlines()
             if line.startswith('rins nav: ')]
    assert lines[:len(case['issues'])] == case['issues']
    issues = sum(1 for text in case['issues'] if not text.startswith('joint state at'))
    state = 'ok' if case['status'] == 0 else 'halted'
    assert lines[len(case['issues'])] == (f"{case['samples']} samples, {case['kept']} "
                                          f'solutions, {issues} issues ({state}); written: {out}')
    got = fixes(out)
    # The solutions before the fault are the clean bag's exactly (same code, same inputs).
    assert [f for f in got if f[1] != NO_FIX] == clean_fixes[:case['kept']]
    if case['status'] == 0:
        assert len(got) == case['kept']
        return
    assert lines[-1] == f'failed: navigation halted: {case["issues"][-2]}'
    # Halted: one NO_FIX after the last solution, so a reader of /nav/fix alone knows.
    assert [f[1] for f in got].count(NO_FIX) == 1 and got[-1][1] == NO_FIX
    assert got[-1][0] > got[-2][0]
    for topic in (NAV_FIX, NAV_ODOMETRY):
        for _, _, stamp, msg in read_bag(out, [topic]):
            assert all(math.isfinite(x) for x in numbers(msg)), (topic, stamp)
    levels = [level_of(s) for _, _, _, m in read_bag(out, [DIAGNOSTICS]) for s in m.status]
    assert levels[-1] == ERROR  # the final status: halted


def _replay_into_a_nav_node(tmp_path: Path, bag: Path, *, issues: int
                            ) -> tuple[Listener, int, str]:
    """Replay a bag's IMU and joint states into a live nav_node; its outputs, exit and log."""
    import subprocess
    import sys

    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import NavSatFix

    log = tmp_path / 'nav_node.log'
    with log.open('w') as stream:
        nav = subprocess.Popen([str(Path(sys.prefix) / NODE_EXECUTABLES['nav_node']),
                                '--ros-args', '-p', 'use_sim_time:=true'],
                               stdout=stream, stderr=subprocess.STDOUT)
        listener = Listener({NAV_FIX: NavSatFix, DIAGNOSTICS: DiagnosticArray})
        try:
            listener.wait_matched(timeout_s=120, alive=lambda: nav.poll() is None)
            replay = rins('replay', str(bag), '--rate', 'max', '--topics', JOINTS, IMU,
                          '--wait-for-subscribers', '1', timeout=RUN_TIMEOUT_S)
            assert replay.returncode == 0, replay.stderr[-3000:]
            # The node has taken every message (the replay waited for that); its outputs
            # follow: every issue reported, and the NO_FIX that ends a halted navigation.
            listener.spin_until(
                lambda: nav.poll() is not None or (
                    len(_issues(listener)) >= issues
                    and any(m.status.status == NO_FIX for m in listener.messages[NAV_FIX])),
                timeout_s=60, what=f'{issues} issues and a NO_FIX from the nav node')
            alive = nav.poll() is None
            nav.send_signal(signal.SIGINT)
            status = nav.wait(timeout=60)
        finally:
            if nav.poll() is None:
                nav.kill()
                nav.wait()
            listener.close()
    assert alive, log.read_text()[-3000:]
    return listener, status, log.read_text()


def _issues(listener: Listener) -> list[tuple[int, str]]:
    """(level, message) of each stream-issue diagnostic the listener got."""
    return [(level_of(s), s.message) for m in listener.messages[DIAGNOSTICS]
            for s in m.status if any(kv.key == 'issue' for kv in s.values)]


@pytest.mark.parametrize('name', ['duplicate_then_gap', 'nan_sample', 'overflowing_sample'])
def test_a_live_nav_node_fed_a_damaged_bag_reports_it_and_keeps_running(
        tmp_path: Path, recorded_bag: Path, name: str) -> None:
    case = CRAFTED[name]
    bag = craft(recorded_bag, tmp_path / name, **case['damage'])
    offline = tmp_path / 'offline'
    rins('nav', '--bag', str(bag), '--out', str(offline))
    listener, status, log = _replay_into_a_nav_node(tmp_path, bag,
                                                    issues=len(case['issues']))
    # Defect 1 of the issue: the node outlives every stream issue and stops cleanly.
    assert status == 0, log[-3000:]
    assert 'Traceback' not in log
    expected = [(WARN if 'duplicate' in text else ERROR, text) for text in case['issues']]
    assert _issues(listener) == expected
    got = [(stamp_ns(m), int(m.status.status), m.latitude, m.longitude)
           for m in listener.messages[NAV_FIX]]
    # The live node and rins nav give the same solutions and the same halt.
    assert [f for f in got if f[1] != NO_FIX] == [f for f in fixes(offline) if f[1] != NO_FIX]
    assert got[-1][1] == NO_FIX and [f[1] for f in got].count(NO_FIX) == 1
    assert all(math.isfinite(x) for f in got for x in f[2:])


# -- bad input ------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return int(probe.getsockname()[1])


def _inputs(tmp_path: Path, recorded_bag: Path) -> dict[str, str]:
    """The bad files of the table below, written into ``tmp_path``: name -> path."""
    files: dict[str, bytes] = {
        'nan.yaml': b'imu_sim_node:\n  ros__parameters:\n    gyro_bias_deg_per_h: [1.0e+300]\n',
        'seed.yaml': b'imu_sim_node:\n  ros__parameters:\n    seed: 1.0e+23\n',
        'duplicate.yaml': b'turntable_node:\n  ros__parameters:\n    rate_hz: 100.0\n'
                          b'    rate_hz: 200.0\n',
        'latin1.yaml': b'turntable_node:\n  ros__parameters:\n    rate_hz: 100.0  # \xb0/s\n',
        'latin1_scheme.yaml': b'name: r\xe9sum\xe9\nmoves:\n  - {gimbal: outer, angle_deg: 180}\n',
        'short_scheme.yaml': b'name: tiny\nmoves:\n  - {gimbal: outer, angle_deg: 1.0e-9, '
                             b'rate_deg_per_s: 6, rest_s: 0}\n',
    }
    paths = {}
    for name, data in files.items():
        paths[name] = tmp_path / name
        paths[name].write_bytes(data)
    # Where the decoder stops, as the messages name it.
    first_non_ascii = {f'{name}@': str(next(i for i, b in enumerate(data) if b > 127))
                       for name, data in files.items() if name.startswith('latin1')}
    for scheme in ('latin1_scheme.yaml', 'short_scheme.yaml'):
        config = tmp_path / f'with_{scheme}'
        config.write_text(f'turntable_node:\n  ros__parameters:\n    scheme: {paths[scheme]}\n')
        paths[f'with_{scheme}'] = config
    truncated = copy_bag(recorded_bag, tmp_path / 'truncated')
    for file in truncated.glob('*.mcap'):
        os.truncate(file, file.stat().st_size // 2)
    paths['truncated'] = truncated
    noise = tmp_path / 'noise'
    noise.mkdir()
    (noise / 'noise_0.mcap').write_bytes(os.urandom(100_000))
    paths['noise'] = noise
    return {**{k: str(v) for k, v in paths.items()}, **first_non_ascii}


BadInput = tuple[str, Callable[[dict[str, str], Path], list[str]], str]
BAD_INPUTS: list[BadInput] = [
    # (id, argv from the files and an output path, the start of the message's first line)
    ('nan-config-simulate', lambda f, out: ['simulate', '--config', f['nan.yaml'],
                                            '--hours', '0.01', '--out', str(out)],
     'rins simulate: error: imu_sim_node.gyro_bias_deg_per_h = [1e+300]: allowed: a list of 1 '
     'or 3 numbers >= -3600 <= 3600 [deg/h]'),
    ('nan-config-launch', lambda f, out: ['launch', '--config', f['nan.yaml'],
                                          '--duration', '5', '--bag', str(out)],
     'rins launch: error: imu_sim_node.gyro_bias_deg_per_h = [1e+300]: allowed: a list of 1 '
     'or 3 numbers >= -3600 <= 3600 [deg/h]'),
    ('nan-config-sweep', lambda f, out: ['sweep', '--config', f['nan.yaml'], '--schemes',
                                         'zha16', '--seeds', '1', '--hours', '0.01', '--out',
                                         str(out)],
     'rins sweep: error: --schemes zha16 with --mounts traditional: '
     'imu_sim_node.gyro_bias_deg_per_h = [1e+300]: allowed:'),
    ('seed-1e23-option', lambda f, out: ['simulate', '--seed', '1e23', '--hours', '0.01',
                                         '--out', str(out)],
     "rins simulate: error: argument --seed: invalid int value: '1e23'"),
    ('seed-1e23-config-simulate', lambda f, out: ['simulate', '--config', f['seed.yaml'],
                                                  '--hours', '0.01', '--out', str(out)],
     'rins simulate: error: imu_sim_node.seed = 1e+23: allowed: an integer >= 0'),
    ('seed-1e23-config-launch', lambda f, out: ['launch', '--config', f['seed.yaml'],
                                                '--duration', '5', '--bag', str(out)],
     'rins launch: error: imu_sim_node.seed = 1e+23: allowed: an integer >= 0'),
    ('duration-inf', lambda f, out: ['launch', '--duration', 'inf', '--bag', str(out)],
     'rins launch: error: --duration inf: allowed: a finite number > 0 s'),
    ('non-utf8-scheme-simulate', lambda f, out: ['simulate', '--scheme',
                                                 f['latin1_scheme.yaml'], '--hours',
                                                 '0.01', '--out', str(out)],
     "rins simulate: error: turntable_node.scheme = '{latin1_scheme.yaml}': not a UTF-8 text "
     'file (invalid continuation byte at byte {latin1_scheme.yaml@}); allowed: a scheme '
     'YAML file'),
    ('non-utf8-scheme-launch', lambda f, out: ['launch', '--config',
                                               f['with_latin1_scheme.yaml'],
                                               '--duration', '5', '--bag', str(out)],
     "rins launch: error: turntable_node.scheme = '{latin1_scheme.yaml}': not a UTF-8 text "
     'file'),
    ('non-utf8-config-simulate', lambda f, out: ['simulate', '--config', f['latin1.yaml'],
                                                 '--hours', '0.01', '--out', str(out)],
     "rins simulate: error: --config = '{latin1.yaml}': not a UTF-8 text file (invalid start "
     'byte at byte {latin1.yaml@}); allowed: a params YAML file'),
    ('non-utf8-config-launch', lambda f, out: ['launch', '--config', f['latin1.yaml'],
                                               '--duration', '5', '--bag', str(out)],
     "rins launch: error: --config = '{latin1.yaml}': not a UTF-8 text file"),
    ('short-move-simulate', lambda f, out: ['simulate', '--scheme', f['short_scheme.yaml'],
                                            '--hours', '0.01', '--out', str(out)],
     'rins simulate: error: turntable_node.scheme: moves[0] turn lasts 1.67e-10 s: allowed: at '
     'least 2 samples (0.02 s at 100 Hz)'),
    ('short-move-launch', lambda f, out: ['launch', '--config', f['with_short_scheme.yaml'],
                                          '--duration', '5', '--bag', str(out)],
     'rins launch: error: turntable_node.scheme: moves[0] turn lasts 1.67e-10 s: allowed: at '
     'least 2 samples (0.02 s at 100 Hz)'),
    ('duplicate-key-simulate', lambda f, out: ['simulate', '--config',
                                               f['duplicate.yaml'], '--hours', '0.01',
                                               '--out', str(out)],
     "rins simulate: error: --config = '{duplicate.yaml}': not valid YAML: key 'rate_hz' appears "
     'twice (lines 3 and 4); allowed: each key once per mapping'),
    ('duplicate-key-launch', lambda f, out: ['launch', '--config', f['duplicate.yaml'],
                                             '--duration', '5', '--bag', str(out)],
     "rins launch: error: --config = '{duplicate.yaml}': not valid YAML: key 'rate_hz' appears "
     'twice (lines 3 and 4)'),
    ('replay-truncated-bag', lambda f, out: ['replay', f['truncated']],
     "rins replay: error: BAG '{truncated}': {truncated}: not a readable rosbag2 bag "
     '(ReaderError: File end magic is invalid.); if its writer died, rins bag reindex repairs '
     'it'),
    ('replay-random-bytes', lambda f, out: ['replay', f['noise']],
     "rins replay: error: BAG '{noise}': {noise}: not a rosbag2 bag (no metadata.yaml); its "
     'writer died before finishing it: rins bag reindex repairs it'),
    ('reindex-random-bytes', lambda f, out: ['bag', 'reindex', f['noise']],
     "rins bag: error: DIR '{noise}': {noise}/noise_0.mcap: not an MCAP file (bad magic or no "
     'header)'),
    ('scheduler-not-listening', lambda f, out: ['sweep', '--schemes', 'zha16', '--seeds', '1',
                                                '--hours', '0.01', '--out', str(out),
                                                '--scheduler', f'tcp://127.0.0.1:{_free_port()}'],
     "rins sweep: error: --scheduler 'tcp://127.0.0.1:"),
    ('scheduler-malformed', lambda f, out: ['sweep', '--schemes', 'zha16', '--seeds', '1',
                                            '--hours', '0.01', '--out', str(out),
                                            '--scheduler', 'tcp://head:port'],
     "rins sweep: error: --scheduler 'tcp://head:port': allowed: tcp://HOST:PORT (a Dask "
     'scheduler address, e.g. tcp://head:8786)'),
    ('hours-1e9', lambda f, out: ['simulate', '--hours', '1e9', '--no-bag', '--out', str(out)],
     'rins simulate: error: estimated 5e+04 h of wall time on 1 worker(s) and 1 MiB of '
     'output ('),
    ('seeds-1-100000000', lambda f, out: ['sweep', '--schemes', 'zha16', '--seeds',
                                          '1-100000000', '--hours', '0.01', '--out', str(out)],
     f"rins sweep: error: --seeds '1-100000000': more than {MAX_SEEDS} seeds; allowed: at most "
     f'{MAX_SEEDS} per sweep (split it into several sweeps)'),
    ('seeds-1-1000000', lambda f, out: ['sweep', '--schemes', 'zha16', '--seeds', '1-1000000',
                                        '--hours', '1', '--out', str(out)],
     'rins sweep: error: estimated 50 h of wall time on '),
]


@pytest.mark.parametrize(('argv', 'expected'), [(a, e) for _, a, e in BAD_INPUTS],
                         ids=[i for i, _, _ in BAD_INPUTS])
def test_bad_input_is_refused_with_one_line_before_anything_starts(
        tmp_path: Path, recorded_bag: Path, argv: Callable[[dict[str, str], Path], list[str]],
        expected: str) -> None:
    files = _inputs(tmp_path, recorded_bag)
    out = tmp_path / 'output'
    command = argv(files, out)
    result = rins(*command)
    assert result.returncode == EXIT_USAGE, result.stderr[-3000:]
    name = 'bag' if command[0] == 'bag' else command[0]
    for key, value in files.items():
        expected = expected.replace('{' + key + '}', value)
    assert message_line(result.stderr, name).startswith(expected), result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    # Before anything starts: no process, no output folder or bag.
    assert 'starting' not in result.stderr
    assert not out.exists()


def test_integers_for_doubles_run_live_and_batch_alike(tmp_path: Path) -> None:
    config = tmp_path / 'integer_rate.yaml'
    config.write_text('turntable_node:\n  ros__parameters:\n    rate_hz: 100\n'
                      'nav_node:\n  ros__parameters:\n    output_rate_hz: 1\n')
    batch = rins('simulate', '--config', str(config), '--hours', '0.001', '--no-bag', '--out',
                 str(tmp_path / 'sim'))
    assert batch.returncode == 0, batch.stderr[-3000:]
    bag = tmp_path / 'bag'
    with LiveRun(tmp_path, '--config', str(config), '--rate', 'max', '--duration', '3',
                 '--bag', str(bag)) as run:
        status = run.wait(RUN_TIMEOUT_S)
    assert status == 0, run.output()[-3000:]
    stamps = bag_stamps(bag)
    assert stamps[JOINTS] == grid(0, 300) and stamps[IMU] == grid(1, 300)
    assert stamps[NAV_FIX] == grid(1, 3, OUTPUT_EVERY * PERIOD_NS)
