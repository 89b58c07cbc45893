"""
The ``rins`` command line.

``rins`` with no arguments runs the main job on built-in defaults; ``rins <command> -h``
explains each command. Bad input is reported here, once for every command: a command raises
:class:`~rins_bringup.cli_support.UsageError` or a core
:class:`~rins_core.params.ConfigError` before it starts any work, and ``main`` prints
``rins <command>: error: <message>``, exit status
:data:`~rins_bringup.cli_support.EXIT_USAGE`. Work that started and failed (a
:class:`~rins_bringup.cli_support.RunFailedError`, a non-finite navigation solution) ends
with ``rins <command>: failed: <message>`` and :data:`~rins_bringup.cli_support.EXIT_FAILED`.

Every command accepts the ROS arguments that ``ros2 run`` and launch_ros append
(``--ros-args ... [--]``): they are taken out before the command's own options are parsed
and handed to the commands that start ROS nodes (``args.ros_args``).
"""

import argparse
from collections.abc import Callable, Sequence
import sys

from rins_bringup.bag import BagError
from rins_bringup.cli_support import EXIT_FAILED, EXIT_USAGE, RunFailedError, UsageError
from rins_core.batch import NonFiniteError
from rins_core.params import ConfigError
from rins_core.schedule import BUILTIN_SCHEMES, builtin_scheme, builtin_scheme_yaml

# The main job (what `rins` does with no arguments), as the argument list it stands for.
MAIN_JOB = ['compare']


def _schemes_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--show', metavar='NAME', choices=sorted(BUILTIN_SCHEMES),
                        help='print the YAML of a built-in scheme (a template for your own)')


def _schemes_run(args: argparse.Namespace) -> int:
    if args.show:
        scheme = builtin_scheme(args.show)
        print(f'# {scheme.name}: {len(scheme.moves)} moves, cycle {scheme.cycle_duration:g} s')
        print(builtin_scheme_yaml(args.show), end='')
        return 0
    for name in sorted(BUILTIN_SCHEMES):
        scheme = builtin_scheme(name)
        print(f'{name:24s} {len(scheme.moves):3d} moves  cycle {scheme.cycle_duration:7.1f} s  '
              f'{BUILTIN_SCHEMES[name]["description"]}')
    return 0


Command = tuple[str, Callable[[argparse.ArgumentParser], None],
                Callable[[argparse.Namespace], int]]


def _config_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--write', metavar='FILE', help='write it to FILE instead of stdout')


def _config_run(args: argparse.Namespace) -> int:
    from rins_bringup.cli_support import output_file, write_text_atomic
    from rins_bringup.config_file import render_default_config

    out = output_file(args.write, option='--write') if args.write else None
    text = render_default_config()
    if out is not None:
        write_text_atomic(out, text)
    else:
        print(text, end='')
    return 0


def _commands() -> list[Command]:
    # One import per line: several commands are added independently.
    from rins_bringup import (
        align_cli,
        align_study,
        allan,
        analyze,
        bag_cli,
        batch_cli,
        bench,
        calibrate_cli,
        imu_plot,
        launcher,
        nav_offline,
        recorder,
        replay,
        sweep,
    )

    commands: list[Command] = [
        ('compare: the 72 h comparison of traditional and body-diagonal mounting (main job)',
         batch_cli.compare_arguments, batch_cli.compare_run),
        ('simulate: one batch run: truth, IMU errors, navigation, error figures and a bag',
         batch_cli.simulate_arguments, batch_cli.simulate_run),
        ('align: self-alignment alone at mooring: attitude error and filter sigma against '
         'time, table and PNG', align_cli.align_arguments, align_cli.align_run),
        ('align-study: Monte Carlo studies of the alignment and the filter: accuracy, NEES, '
         'bias observability, 72 h from own alignment, aided consistency, cost',
         align_study.study_arguments, align_study.study_run),
        ('calibrate: system-level self-calibration on the turntable with the Kalman filter: '
         'estimates, sigmas, a calibration params file, sigma PNG; --study the Monte Carlo',
         calibrate_cli.calibrate_arguments, calibrate_cli.calibrate_run),
        ('analyze: error-modulation tables of a scheme (design 5.3), per step, with a plot',
         analyze.add_arguments, analyze.run),
        ('launch: the live system: turntable, IMU simulator, navigator and recorder processes',
         launcher.launch_arguments, launcher.launch_run),
        ('record: record topics losslessly to a rosbag2 bag (MCAP or sqlite3)',
         recorder.record_arguments, recorder.record_run),
        ('replay: publish a bag with its original timing and /clock',
         replay.replay_arguments, replay.replay_run),
        ('bag: bag tools: info, and reindex for a bag whose writer died',
         bag_cli.add_arguments, bag_cli.run),
        ('nav: navigate a bag of /imu/data_raw and /turntable/joint_states as the nav node',
         nav_offline.add_arguments, nav_offline.run),
        ('imu-plot: gyro and accelerometer outputs over minutes of a scheme, as a PNG',
         imu_plot.add_arguments, imu_plot.run),
        ('bench: speed of the batch pipeline on this machine (72 h runs, per-sample Python)',
         bench.bench_arguments, bench.bench_run),
        ('sweep: Monte Carlo and scheme sweeps as Dask tasks, with a Parquet results store',
         sweep.add_arguments, sweep.run),
        ('allan: Allan deviation of a static or bag IMU record, noise fits, Kalibr imu.yaml',
         allan.add_arguments, allan.run),
        ('config: print the default params file (every parameter, unit and default)',
         _config_arguments, _config_run),
        ('schemes: list the built-in rotation schemes or print one as YAML',
         _schemes_arguments, _schemes_run),
    ]
    return commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='rins',
        description='Virtual dual-axis rotational INS: turntable, IMU simulator, navigation. '
                    f'With no command, runs the main job: rins {" ".join(MAIN_JOB)}.',
    )
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for help_text, add_arguments, run in _commands():
        name, _, summary = help_text.partition(': ')
        p = sub.add_parser(name, help=summary, description=summary)
        add_arguments(p)
        p.set_defaults(run=run)
    return parser


ROS_ARGS_START = '--ros-args'
ROS_ARGS_END = '--'


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """
    Separate the ROS arguments from a command line.

    As rcl parses them: each ``--ros-args`` opens a ROS section that runs to the next
    ``--`` or to the end. Returns (the other arguments, the ROS sections with their
    ``--ros-args`` markers, ready for ``rclpy.init(args=...)``).
    """
    own: list[str] = []
    ros: list[str] = []
    inside = False
    for arg in argv:
        if arg == ROS_ARGS_START:
            inside = True
            ros.append(arg)
        elif inside and arg == ROS_ARGS_END:
            inside = False
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def main(argv: Sequence[str] | None = None) -> int:
    args_list, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    if not args_list:
        print(f'rins: main job: rins {" ".join(MAIN_JOB)}', file=sys.stderr)
    args = parser.parse_args(args_list or MAIN_JOB)
    if not getattr(args, 'run', None):
        parser.print_help()
        return EXIT_USAGE
    args.ros_args = ros_args
    try:
        status: int = args.run(args)
    except (UsageError, ConfigError) as exc:
        print(f'rins {args.command}: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except (RunFailedError, NonFiniteError, BagError) as exc:
        print(f'rins {args.command}: failed: {exc}', file=sys.stderr)
        return EXIT_FAILED
    return status


if __name__ == '__main__':
    sys.exit(main())
