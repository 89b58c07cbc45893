"""
The Jazzy ``main()`` idiom shared by every rins node.

Build the node before ``try`` so that a configuration error ends the process with a
non-zero status and a message naming the parameter; spin; on Ctrl-C or an external
shutdown, destroy the node and shut down cleanly.
"""

from collections.abc import Callable, Sequence
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from rins_core.params import ConfigError

EXIT_BAD_PARAMETER = 2


def run_node(factory: Callable[[], Node], argv: Sequence[str] | None = None) -> int:
    """
    Initialise rclpy, build the node with ``factory``, spin until shutdown.

    Returns
    -------
    int : exit status, 0 on a clean stop, 2 for a bad parameter.
    """
    args = list(sys.argv if argv is None else argv)
    if '-h' in args[1:] or '--help' in args[1:]:
        name = args[0].rsplit('/', 1)[-1] if args else 'node'
        print(f'usage: ros2 run <package> {name} [--ros-args --params-file FILE '
              '-p name:=value ...]\n\n' + (factory.__doc__ or '').strip())
        return 0
    rclpy.init(args=args)
    try:
        node = factory()
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_BAD_PARAMETER
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
