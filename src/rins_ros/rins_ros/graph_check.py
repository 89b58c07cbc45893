"""
Whether another rins system already runs on this DDS domain.

Two time sources on one domain mix their samples into each other's consumers and bags. A
time source (the turntable node) and ``rins launch`` therefore look at the ROS graph before
they publish anything: another publisher of ``/clock`` or of a ``turntable/joint_states``
topic (in any namespace) means the domain is taken.
"""

import os
import time

from rclpy.node import Node

from rins_ros.topics import CLOCK, JOINT_STATES

DISCOVERY_S = 3.5
"""How long a check waits for the graph to fill. Participants on one host mostly meet within
a few hundred milliseconds, but one that misses the first announcements (a loaded host) is
found only at a later one, Fast DDS announcing every 3 s by default: on a loaded 2-core
host a running system's /clock took up to 2.4 s to appear (20 trials), and a 1 s wait
missed it in 2 of 8."""


def domain_id() -> int:
    """The DDS domain this process talks on (ROS_DOMAIN_ID, default 0)."""
    text = os.environ.get('ROS_DOMAIN_ID', '').strip()
    return int(text) if text.isdigit() else 0


def time_sources(node: Node, *, exclude_self: bool = True) -> list[str]:
    """
    Publishers of ``/clock`` or of any ``.../turntable/joint_states`` in the graph.

    Returns ``'<topic> from <node>'`` per publisher other than ``node``'s own. Another node
    of the same name (a second ``ros2 run`` or ``ros2 launch`` of the same system) counts:
    only as many publishers of that name as ``node`` itself has on a topic are its own.
    """
    found = []
    own = node.get_fully_qualified_name()
    for name, _ in node.get_topic_names_and_types():
        if name != CLOCK.name and not name.endswith('/' + JOINT_STATES.name):
            continue
        mine = sum(1 for p in node.publishers if p.topic_name == name) if exclude_self else 0
        for info in node.get_publishers_info_by_topic(name):
            who = (info.node_namespace.rstrip('/') + '/' + info.node_name)
            if who == own and mine > 0:
                mine -= 1
                continue
            # A participant discovered before its node names carries placeholders.
            known = '_NODE_NAME_UNKNOWN_' not in who
            found.append(f'{name} from {who}' if known else name)
    return sorted(set(found))


def running_system(timeout_s: float = DISCOVERY_S) -> list[str]:
    """
    Look at the graph from a short-lived node of this process's own: the time sources seen.

    For ``rins launch``, before it starts anything.
    """
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        node = Node('rins_graph_check', context=context)
        deadline = time.monotonic() + timeout_s
        found: list[str] = []
        while time.monotonic() < deadline and not found:
            time.sleep(0.1)
            found = time_sources(node)
        node.destroy_node()
        return found
    finally:
        rclpy.try_shutdown(context=context)
