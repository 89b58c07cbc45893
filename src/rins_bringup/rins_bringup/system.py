"""
The one description of the live system: its nodes, their packages, parameters and places.

``rins launch`` starts exactly these, and so does ``ros2 launch rins_bringup
rins.launch.py`` (:mod:`rins_bringup.launch_description`).

Three layouts: the plain system in the root namespace; the whole system under a namespace
(``--namespace NS``: every node in ``/NS``, frames prefixed ``NS/``); and several IMUs on
one turntable (``--instances traditional,body_diagonal``): one time source in the root
namespace and, per instance, an IMU simulator and a navigator in ``/<instance>`` with frame
prefix ``<instance>`` and that instance's mounting, reading the shared joint states.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field

from rins_core.params import ParamSpec
from rins_core.turntable import MOUNTINGS
from rins_ros.live_params import IMU_SIM_NODE_PARAMS, NAV_NODE_PARAMS, TURNTABLE_NODE_PARAMS
from rins_ros.topics import IMU_RAW, JOINT_STATES, instance_topics, recorded_topics


@dataclass(frozen=True)
class NodeDescription:
    """A node of the live system: ``ros2 run <package> <executable>``, named ``name``."""

    package: str
    executable: str
    name: str
    params: tuple[ParamSpec, ...]
    sim_time: bool
    """Whether it follows /clock (all but the time source)."""


NODES: tuple[NodeDescription, ...] = (
    NodeDescription('rins_turntable', 'turntable_node', 'turntable_node', TURNTABLE_NODE_PARAMS,
                    sim_time=False),
    NodeDescription('rins_imu_sim', 'imu_sim_node', 'imu_sim_node', IMU_SIM_NODE_PARAMS,
                    sim_time=True),
    NodeDescription('rins_nav', 'nav_node', 'nav_node', NAV_NODE_PARAMS, sim_time=True),
)

RECORDED_TOPICS: tuple[str, ...] = recorded_topics()
"""What ``rins launch --bag`` records: everything on the topic contract (docs/design.md 6)."""


class LayoutError(ValueError):
    """A bad --namespace or --instances value; the message names it and what is allowed."""


@dataclass(frozen=True)
class Placement:
    """
    One process of a live system: the node, its namespace and its remappings.

    Attributes
    ----------
    node : NodeDescription
    namespace : str, '' for the root namespace, else a name without slashes
    remaps : (from, to) topic remappings
    parameters : values the layout sets (frame prefix, mounting of an instance)
    """

    node: NodeDescription
    namespace: str = ''
    remaps: tuple[tuple[str, str], ...] = ()
    parameters: dict[str, object] = field(default_factory=dict)

    @property
    def full_name(self) -> str:
        """``ins_a/nav_node`` (no leading slash): the consumer name and params-file key."""
        return f'{self.namespace}/{self.node.name}' if self.namespace else self.node.name


@dataclass(frozen=True)
class Layout:
    """Where the processes of a live run go, and what the recorder records."""

    placements: tuple[Placement, ...]
    recorded: tuple[str, ...]

    @property
    def time_source(self) -> Placement:
        """The turntable."""
        return next(p for p in self.placements if p.node.name == 'turntable_node')

    @property
    def progress_topics(self) -> list[str]:
        """
        The streams whose recording the recorder reports as its progress.

        Every IMU's, and the time source's joint states when they are recorded: the time
        source then keeps within its flow window of the recorder's copy of its own stream
        too, so a killed time source takes at most that window with it (design 7.3).
        """
        imus = [IMU_RAW.resolve('/' + p.namespace) for p in self.placements
                if p.node.name == 'imu_sim_node']
        joints = JOINT_STATES.resolve('/' + self.time_source.namespace)
        return imus + ([joints] if joints in self.recorded else [])

    @property
    def consumers(self) -> list[Placement]:
        """Every node the time source waits for (all but itself)."""
        return [p for p in self.placements if p.node.name != 'turntable_node']


def _name(text: str, option: str) -> str:
    name = text.strip().strip('/')
    if not name or not all(c.isalnum() or c == '_' for c in name) or name[0].isdigit():
        raise LayoutError(f'{option} {text!r}: allowed: a ROS name (letters, digits and _, not '
                          'starting with a digit)')
    return name


def parse_instances(text: str) -> list[tuple[str, str]]:
    """
    ``--instances``: ``traditional,body_diagonal`` or ``a=traditional,b=body_diagonal``.

    Returns (name, mounting) per instance; a bare mounting names its instance.
    """
    instances = []
    for item in text.split(','):
        name, _, mount = item.partition('=')
        mount = (mount or name).strip()
        if mount not in MOUNTINGS:
            raise LayoutError(f'--instances {text!r}: {item!r}: allowed: NAME=MOUNTING or '
                              'MOUNTING, with MOUNTING one of ' + ', '.join(MOUNTINGS))
        instances.append((_name(name, '--instances'), mount))
    if len({n for n, _ in instances}) != len(instances):
        raise LayoutError(f'--instances {text!r}: a name is given twice')
    return instances


def layout(*, namespace: str = '', instances: Sequence[tuple[str, str]] = ()) -> Layout:
    """
    The processes of a live run and the topics to record.

    Raises
    ------
    LayoutError
        For a bad namespace, or both a namespace and instances.
    """
    turntable, imu_sim, nav = NODES
    if instances and namespace:
        raise LayoutError('--namespace and --instances: allowed: one of them (each instance '
                          'has its own namespace already)')
    if not instances:
        ns = _name(namespace, '--namespace') if namespace else ''
        frames = {'frame_prefix': ns} if ns else {}
        return Layout(tuple(Placement(node, ns, (), dict(frames)) for node in NODES),
                      recorded_topics('/' + ns if ns else '/'))
    shared = ((JOINT_STATES.name, JOINT_STATES.resolve()),)
    placements = [Placement(turntable, '', (), {
        'tf_instances': ','.join(f'{name}={mount}' for name, mount in instances)})]
    for name, mount in instances:
        for node in (imu_sim, nav):
            placements.append(Placement(node, name, shared,
                                        {'frame_prefix': name, 'mount': mount}))
    return Layout(tuple(placements), instance_topics([n for n, _ in instances]))
