"""
``rins bag``: look into a bag and repair one whose writer died.

``rins bag info DIR`` prints the topics, types and message counts; ``rins bag reindex DIR``
rebuilds ``metadata.yaml`` from the bag's MCAP files, as ``ros2 bag reindex`` does, keeping
every message of every complete chunk of a file cut short (a recorder killed with
``kill -9``, a full disk) and printing what it recovered per topic.
"""

import argparse
from pathlib import Path

from rins_bringup.bag import BagError, ReindexReport, bag_topics, reindex
from rins_bringup.cli_support import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rins bag``."""
    sub = parser.add_subparsers(dest='bag_command', metavar='ACTION', required=True)
    info = sub.add_parser('info', help='topics, types and message counts of a bag')
    info.add_argument('bag', metavar='DIR')
    again = sub.add_parser('reindex', help="rebuild metadata.yaml from the bag's MCAP files, "
                           'recovering every complete chunk of a file cut short')
    again.add_argument('bag', metavar='DIR')


def format_report(report: ReindexReport) -> str:
    """The per-file and per-topic lines of a reindex."""
    lines = []
    for name, count, dropped, complete in report.files:
        state = 'complete' if complete else f'repaired: footer rebuilt, {dropped} bytes ' \
                                            'of an unfinished chunk cut'
        lines.append(f'  {name}: {count} messages ({state})')
    lines += [f'  {topic} [{msgtype}]: {count}' for topic, (msgtype, count)
              in report.topics.items()]
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``rins bag info`` or ``rins bag reindex``."""
    path = Path(args.bag)
    if not path.is_dir():
        raise UsageError(f'DIR {str(path)!r}: not a folder')
    try:
        if args.bag_command == 'info':
            topics = bag_topics(path)
            print(f'{path}: {sum(n for _, n in topics.values())} messages')
            for topic, (msgtype, count) in topics.items():
                print(f'  {topic} [{msgtype}]: {count}')
            return 0
        report = reindex(path)
    except BagError as exc:
        raise UsageError(f'DIR {str(path)!r}: {exc}') from exc
    print(f'rins bag reindex: {path}: {report.total} messages recovered')
    print(format_report(report))
    return 0
