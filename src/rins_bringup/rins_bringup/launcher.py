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
"""

import argparse
from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from rins_bringup.cli_support import UsageError, new_output_path, parse_rate
from rins_bringup.run_config import RunOptions, effective_parameters
from rins_bringup.system import NODES, RECORDED_TOPICS, NodeDescription

STOP_TIMEOUT_S = 20.0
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


PR_SET_PDEATHSIG = 1


def _interrupt_when_parent_dies() -> None:
    """In the child, before exec: ask Linux for SIGINT when the launcher exits."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGINT)


@dataclass
class Child:
    """A started process and what it is."""

    name: str
    process: subprocess.Popen[bytes]


def node_command(node: NodeDescription, *, config: Path | None,
                 overrides: dict[str, object]) -> list[str]:
    """The command line of one node: the executable, the params file, the overrides."""
    argv = [str(resolve_executable(node.package, node.executable)), '--ros-args',
            '-r', f'__node:={node.name}']
    if config is not None:
        argv += ['--params-file', str(config)]
    for key, value in overrides.items():
        argv += ['-p', f'{key}:={_ros_arg(value)}']
    return argv


def launch_overrides(*, rate: float, duration: float, with_recorder: bool
                     ) -> dict[str, dict[str, object]]:
    """
    The parameters the launcher sets per node, on top of the params file.

    This function's source is copied verbatim into the generated ``rins.launch.py``, so
    ``ros2 launch`` and ``rins launch`` set the same values.
    """
    consumers = ['imu_sim_node', 'nav_node'] + (['recorder'] if with_recorder else [])
    return {
        'turntable_node': {
            'real_time_factor': float(rate), 'duration_s': float(duration),
            'wait_for_subscribers': len(consumers),
            'backpressure_consumers': ','.join(consumers),
        },
        'imu_sim_node': {'use_sim_time': True},
        'nav_node': {'use_sim_time': True},
    }


def _ros_arg(value: object) -> str:
    """A parameter value as ``-p name:=value`` text (YAML, as ros2 run parses it)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    return repr(value)


class Launcher:
    """Starts, watches and stops the processes of one live run."""

    def __init__(self, *, config: Path | None, rate: float, duration: float,
                 bag: Path | None, env: dict[str, str]) -> None:
        self.config = config
        self.rate = rate
        self.duration = duration
        self.bag = bag
        self.env = env
        self.children: list[Child] = []
        self._stop_requested: int | None = None

    def start(self) -> None:
        """Recorder first (it must listen before anything is published), then the nodes."""
        if self.bag is not None:
            argv = [sys.executable, '-m', 'rins_bringup.cli', 'record', '--out', str(self.bag),
                    '--topics', *RECORDED_TOPICS]
            self._spawn('recorder', argv)
        overrides = launch_overrides(rate=self.rate, duration=self.duration,
                                     with_recorder=self.bag is not None)
        for node in reversed(NODES):  # consumers before the time source
            self._spawn(node.name, node_command(node, config=self.config,
                                                overrides=overrides.get(node.name, {})))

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
                try:
                    child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    print(f'rins launch: {child.name} did not stop within {STOP_TIMEOUT_S:g} s; '
                          'killing it', file=sys.stderr)
                    child.process.kill()
                    child.process.wait()

    def watch(self) -> int:
        """Wait for the end of the run, a crash or a signal; stop everything; exit status."""
        status = 0
        time_source = next(c for c in self.children if c.name == 'turntable_node')
        while True:
            if self._stop_requested is not None:
                print(f'rins launch: {signal.Signals(self._stop_requested).name}: stopping',
                      file=sys.stderr)
                status = 128 + self._stop_requested
                break
            crashed = [c for c in self.children if c.process.poll() not in (None, 0)]
            if crashed:
                for c in crashed:
                    print(f'rins launch: {c.name} exited with status {c.process.returncode}',
                          file=sys.stderr)
                status = 1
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
            status = 1
        return status


def launch_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', help='params file for every node')
    parser.add_argument('--duration', type=float, default=60.0,
                        help='simulated seconds to run (default 60)')
    parser.add_argument('--rate', default='1', help='1 (wall-paced), N (N times faster) or max')
    parser.add_argument('--bag', metavar='DIR', help='record every topic to this new bag')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID (default: the environment, else 0)')


def launch_run(args: argparse.Namespace) -> int:
    rate = parse_rate(args.rate)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f'--duration {args.duration!r}: allowed: a finite number > 0 s')
    config = Path(args.config) if args.config else None
    # The same validation the nodes and the batch runner apply, before anything starts.
    effective_parameters(config, RunOptions())
    bag = new_output_path(args.bag, option='--bag') if args.bag else None
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise UsageError(f'--domain-id {args.domain_id}: allowed: 0..232')
    for node in NODES:
        resolve_executable(node.package, node.executable)
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if not any(k in env for k in ('FASTRTPS_DEFAULT_PROFILES_FILE',
                                  'FASTDDS_DEFAULT_PROFILES_FILE')):
        # Stopping nodes wait for their last messages to be acknowledged; with Fast DDS's
        # default 3 s heartbeat that wait alone cost a second or more per node.
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILE)
    if args.domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(args.domain_id)
    launcher = Launcher(config=config, rate=rate, duration=args.duration, bag=bag, env=env)
    signal.signal(signal.SIGINT, launcher.request_stop)
    signal.signal(signal.SIGTERM, launcher.request_stop)
    launcher.start()
    status = launcher.watch()
    if bag is not None:
        print(f'rins launch: bag {bag}', file=sys.stderr)
    return status
