"""
``rins launch``: the live system as separate processes talking DDS, recorded to a bag.

Starts the nodes of :data:`rins_bringup.system.NODES` exactly as ``ros2 run`` would (the
executable ``lib/<package>/<executable>`` of the ament prefix that has the package) with the
config's params file, plus a recorder. DDS stays on this host by default
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``). Simulated time: the turntable is the time
source; ``--rate 1`` is wall-paced, ``N`` is N times faster, ``max`` as fast as the pipeline
allows, the turntable keeping a bounded window ahead of the slowest consumer.

Shutdown: when the turntable has published ``--duration`` and every consumer has finished
it, the nodes get SIGINT, each stopping once its last messages are acknowledged, then the
recorder, which writes what is still queued for it and closes the bag. On SIGINT or SIGTERM
to the launcher every process gets SIGINT. A node that dies is reported by name; the
launcher then stops the others, lets the recorder close the bag, and exits non-zero.

A recorder that dies (killed, or stopped by a full disk) is reported by name too; the
launcher stops the nodes, reindexes the bag (``rins bag reindex``: every complete chunk is
kept), prints what it holds per topic and exits non-zero.
"""

import argparse
from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from rins_bringup.cli_support import EXIT_FAILED, UsageError, new_output_path, parse_rate
from rins_bringup.recorder import add_split_options, split_options
from rins_bringup.run_config import check_live_config
from rins_bringup.system import NODES, Layout, LayoutError, Placement, layout, parse_instances
from rins_bringup.workers import signal_when_parent_dies
from rins_ros.node_main import ACK_TIMEOUT_S, DRAIN_LIMIT_S, STACK_DUMP_SIGNAL

STOP_TIMEOUT_S = DRAIN_LIMIT_S + ACK_TIMEOUT_S + 5.0
"""How long a signalled process may take to stop: a node's longest drain, its wait for
acknowledgements, and a few seconds to shut down."""

STACK_DUMP_WAIT_S = 1.0
"""Time a process that did not stop gets to print its threads' stacks before it is killed."""

EXIT_MEANING = {
    ('turntable_node', 2): 'a bad parameter, or another time source on the domain',
    ('turntable_node', 3): 'a consumer stalled past stall_abort_s',
    ('recorder', 1): 'it stopped recording, e.g. the disk filled',
}
"""What a child's exit status says, for the launcher's report (details are in its log)."""
FASTDDS_PROFILE = Path(__file__).with_name('data') / 'fastdds_profile.xml'
"""Fast DDS defaults for the launched processes: a 50 ms heartbeat (see the file)."""


def resolve_executable(package: str, executable: str) -> Path:
    """
    The program ``ros2 run <package> <executable>`` runs.

    Searches AMENT_PREFIX_PATH for the package's ament index marker, then
    ``<prefix>/lib/<package>/<executable>``; the active Python environment (where the rins
    packages install their executables to ``lib/<package>``) is the last prefix.
    """
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in map(Path, prefixes):
        marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        if marker.exists():
            candidate = prefix / 'lib' / package / executable
            if candidate.is_file():
                return candidate
    candidate = Path(sys.prefix) / 'lib' / package / executable
    if candidate.is_file():
        return candidate
    raise UsageError(f'{package}/{executable}: not found in AMENT_PREFIX_PATH or in '
                      f'{sys.prefix}/lib/{package}; is the workspace built / installed?')


def _is_stopped(pid: int) -> bool:
    """Whether process ``pid`` is stopped by a signal (state T in /proc), as far as known."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[-1].split()[0] == 'T'


def _interrupt_when_parent_dies() -> None:
    """In the child, before exec: ask Linux for SIGINT when the launcher exits."""
    signal_when_parent_dies(signal.SIGINT)


@dataclass
class Child:
    """A started process and what it is."""

    name: str
    process: subprocess.Popen[bytes]


def node_command(placement: Placement, *, config: Path | None,
                 override_file: Path | None) -> list[str]:
    """
    The command line of one node: the executable, its place, the params files.

    The launcher's parameters come as a second params file keyed by the node's full name: a
    later params file wins over an earlier one, whereas ``-p`` (a ``/**`` entry) would lose
    to a ``<node>:`` section of the user's file.
    """
    node = placement.node
    argv = [str(resolve_executable(node.package, node.executable)), '--ros-args',
            '-r', f'__node:={node.name}']
    if placement.namespace:
        argv += ['-r', f'__ns:=/{placement.namespace}']
    for source, target in placement.remaps:
        argv += ['-r', f'{source}:={target}']
    if config is not None:
        argv += ['--params-file', str(config)]
    if override_file is not None:
        argv += ['--params-file', str(override_file)]
    return argv


def launch_settings(rate: str, duration: str | float) -> tuple[float, float]:
    """
    The pacing and duration of a live run, checked: ``rins launch`` and the launch file.

    Raises
    ------
    UsageError
        Naming the option, its value and what is allowed.
    """
    rate_factor = parse_rate(str(rate))
    try:
        seconds = float(duration)
    except ValueError:
        seconds = math.nan
    if not (math.isfinite(seconds) and seconds > 0):
        raise UsageError(f'--duration {duration!r}: allowed: a finite number > 0 s')
    return rate_factor, seconds


def override_params_file(overrides: dict[str, dict[str, object]], folder: Path) -> Path:
    """The launcher's parameters as a params file, one section per node (full names)."""
    import yaml

    path = folder / 'rins_launch_overrides.yaml'
    path.write_text(yaml.safe_dump({f'/{node}': {'ros__parameters': values}
                                    for node, values in overrides.items()}, sort_keys=False))
    return path


def with_fastdds_profile(env: dict[str, str]) -> dict[str, str]:
    """
    ``env`` with rins' Fast DDS profile unless the user has set one.

    Stopping nodes wait for their last messages to be acknowledged; with Fast DDS's default
    3 s heartbeat that wait alone cost a second or more per node.
    """
    if not any(k in env for k in ('FASTRTPS_DEFAULT_PROFILES_FILE',
                                  'FASTDDS_DEFAULT_PROFILES_FILE')):
        env = {**env, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(FASTDDS_PROFILE)}
    return env


def launch_overrides(*, rate: float, duration: float, with_recorder: bool,
                     system: Layout | None = None) -> dict[str, dict[str, object]]:
    """
    The parameters the launcher sets per node (by full name), on top of the params file.

    ``ros2 launch rins_bringup rins.launch.py`` sets the same (through
    :mod:`rins_bringup.launch_description`). The pacing and back-pressure ones are not in
    the shipped config: the launcher owns them.
    """
    system = system or layout()
    consumers = [p.full_name for p in system.consumers] + (
        ['recorder'] if with_recorder else [])
    overrides: dict[str, dict[str, object]] = {
        system.time_source.full_name: {
            'real_time_factor': float(rate), 'duration_s': float(duration),
            'wait_for_subscribers': len(consumers),
            'backpressure_consumers': ','.join(consumers),
            **system.time_source.parameters,
        },
    }
    for placement in system.consumers:
        overrides[placement.full_name] = {'use_sim_time': True, **placement.parameters}
    return overrides


class Launcher:
    """Starts, watches and stops the processes of one live run."""

    def __init__(self, *, config: Path | None, rate: float, duration: float,
                 bag: Path | None, env: dict[str, str],
                 recorder_options: list[str] | None = None,
                 system: Layout | None = None) -> None:
        self.system = system or layout()
        self.config = config
        self.rate = rate
        self.duration = duration
        self.bag = bag
        self.env = env
        self.recorder_options = recorder_options or []
        self._folder: tempfile.TemporaryDirectory[str] | None = None
        self.children: list[Child] = []
        self._stop_requested: int | None = None

    def start(self) -> None:
        """Recorder first (it must listen before anything is published), then the nodes."""
        if self.bag is not None:
            argv = [sys.executable, '-m', 'rins_bringup.cli', 'record', '--out', str(self.bag),
                    *self.recorder_options, '--progress-topic', *self.system.progress_topics,
                    '--topics', *self.system.recorded]
            self._spawn('recorder', argv)
        overrides = launch_overrides(rate=self.rate, duration=self.duration,
                                     with_recorder=self.bag is not None, system=self.system)
        self._folder = tempfile.TemporaryDirectory(prefix='rins_launch_')
        override_file = override_params_file(overrides, Path(self._folder.name))
        for placement in reversed(self.system.placements):  # consumers before the time source
            self._spawn(placement.full_name, node_command(placement, config=self.config,
                                                          override_file=override_file))

    def _spawn(self, name: str, argv: list[str]) -> None:
        print(f'rins launch: starting {name}: {" ".join(argv)}', file=sys.stderr)
        # Own process group: a Ctrl-C in the terminal reaches the launcher only, which then
        # stops the children in order (the recorder last). If the launcher itself dies, the
        # kernel sends each child SIGINT (PR_SET_PDEATHSIG), so no node outlives it.
        process = subprocess.Popen(argv, env=self.env, start_new_session=True,
                                   preexec_fn=_interrupt_when_parent_dies)
        self.children.append(Child(name, process))

    def request_stop(self, signum: int, _frame: object) -> None:
        """Signal handler: remember the request; the watch loop stops everything."""
        self._stop_requested = signum

    def _stop(self, children: list[Child]) -> None:
        # The nodes together, the recorder once they have all exited: each node, stopping,
        # waits until its subscribers (the recorder among them) have acknowledged its last
        # messages; the recorder then takes what is queued for it and closes the bag.
        nodes = [c for c in children if c.name != 'recorder']
        recorder = [c for c in children if c.name == 'recorder']
        for group in (nodes, recorder):
            for child in group:
                if child.process.poll() is None:
                    child.process.send_signal(signal.SIGINT)
            deadline = time.monotonic() + STOP_TIMEOUT_S
            for child in group:
                if _is_stopped(child.process.pid):
                    # A stopped process (SIGSTOP) cannot act on SIGINT: waiting is useless.
                    print(f'rins launch: {child.name} is stopped (SIGSTOP); killing it',
                          file=sys.stderr)
                    child.process.kill()
                try:
                    child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    # Its stacks name the line it hangs in (rins_ros.node_main).
                    child.process.send_signal(STACK_DUMP_SIGNAL)
                    time.sleep(STACK_DUMP_WAIT_S)
                    print(f'rins launch: {child.name} did not stop within {STOP_TIMEOUT_S:g} s '
                          '(the stacks of its threads are above); killing it', file=sys.stderr)
                    child.process.kill()
                    child.process.wait()

    def watch(self) -> int:
        """Wait for the end of the run, a crash or a signal; stop everything; exit status."""
        status = 0
        time_source = next(c for c in self.children
                           if c.name == self.system.time_source.full_name)
        while True:
            if self._stop_requested is not None:
                print(f'rins launch: {signal.Signals(self._stop_requested).name}: stopping',
                      file=sys.stderr)
                status = 128 + self._stop_requested
                break
            crashed = [c for c in self.children if c.process.poll() not in (None, 0)]
            if crashed:
                for c in crashed:
                    why = EXIT_MEANING.get((c.name.rsplit('/', 1)[-1], c.process.returncode), '')
                    print(f'rins launch: {c.name} exited with status {c.process.returncode}'
                          + (f' ({why})' if why else '') + '; stopping the system',
                          file=sys.stderr)
                status = EXIT_FAILED
                break
            if time_source.process.poll() == 0:
                print(f'rins launch: {self.duration:g} s simulated; stopping', file=sys.stderr)
                break
            time.sleep(0.05)
        self._stop(self.children)
        late = [c for c in self.children
                if c.process.returncode not in (0, -signal.SIGINT, 128 + signal.SIGINT)]
        if status == 0 and late:
            for c in late:
                print(f'rins launch: {c.name} exited with status {c.process.returncode}',
                      file=sys.stderr)
            status = EXIT_FAILED
        if self._folder is not None:
            self._folder.cleanup()
        recorder = next((c for c in self.children if c.name == 'recorder'), None)
        if recorder is not None and recorder.process.returncode not in (0, -signal.SIGINT,
                                                                        128 + signal.SIGINT):
            status = self._recover_bag() or EXIT_FAILED
        return status

    def _recover_bag(self) -> int:
        """After the recorder died: reindex the bag and say what it holds; the exit status."""
        from rins_bringup.bag import BagError, reindex
        from rins_bringup.bag_cli import format_report

        assert self.bag is not None
        print(f'rins launch: the recorder stopped early; reindexing {self.bag}', file=sys.stderr)
        try:
            report = reindex(self.bag)
        except BagError as exc:
            print(f'rins launch: failed: the bag could not be recovered: {exc}',
                  file=sys.stderr)
            return EXIT_FAILED
        print(f'rins launch: recovered {report.total} messages in {self.bag}:\n'
              + format_report(report), file=sys.stderr)
        return EXIT_FAILED


def launch_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', help='params file for every node')
    parser.add_argument('--duration', type=float, default=60.0,
                        help='simulated seconds to run (default 60)')
    parser.add_argument('--rate', default='1', help='1 (wall-paced), N (N times faster) or max')
    parser.add_argument('--bag', metavar='DIR', help='record every topic to this new bag')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID (default: the environment, else 0)')
    parser.add_argument('--namespace', metavar='NS', default='',
                        help='run the whole system under /NS, frames prefixed NS/')
    parser.add_argument('--instances', metavar='LIST', default='',
                        help='several IMUs on one turntable: e.g. traditional,body_diagonal '
                        '(or a=traditional,b=body_diagonal): per instance an IMU simulator '
                        'and a navigator under /<instance>, frames <instance>/...')
    add_split_options(parser)


def launch_run(args: argparse.Namespace) -> int:
    rate, duration = launch_settings(args.rate, args.duration)
    try:
        system = layout(namespace=args.namespace,
                        instances=parse_instances(args.instances) if args.instances else ())
    except LayoutError as exc:
        raise UsageError(str(exc)) from exc
    config = Path(args.config) if args.config else None
    # The same validation the nodes and the batch runner apply, before anything starts.
    check_live_config(config)
    bag = new_output_path(args.bag, option='--bag') if args.bag else None
    writer = split_options(args)
    recorder_options = ['--max-bag-size', str(writer['max_bag_size']),
                        '--max-bag-duration', repr(args.max_bag_duration),
                        '--min-free-space', repr(args.min_free_space)]
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise UsageError(f'--domain-id {args.domain_id}: allowed: 0..232')
    for node in NODES:
        resolve_executable(node.package, node.executable)
    if args.domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from rins_ros.graph_check import domain_id, running_system

    others = running_system()
    if others:
        raise UsageError(f'ROS_DOMAIN_ID {domain_id()} is in use by another rins system ('
                         + '; '.join(others) + '): stop it, or run with --domain-id N')
    env = with_fastdds_profile(dict(os.environ))
    launcher = Launcher(config=config, rate=rate, duration=duration, bag=bag, env=env,
                        recorder_options=recorder_options, system=system)
    signal.signal(signal.SIGINT, launcher.request_stop)
    signal.signal(signal.SIGTERM, launcher.request_stop)
    launcher.start()
    status = launcher.watch()
    if bag is not None:
        print(f'rins launch: bag {bag}', file=sys.stderr)
    return status
