"""
The one description of the live system: its nodes, their packages and parameters.

``rins launch`` starts exactly these; ``launch/rins.launch.py`` for ``ros2 launch`` is
generated from it, and a test checks that the committed launch file is the generated one.
"""

from dataclasses import dataclass

from rins_core.config import IMU_SIM_PARAMS, NAV_PARAMS
from rins_core.params import ParamSpec
from rins_ros.live_params import TURNTABLE_NODE_PARAMS
from rins_ros.topics import recorded_topics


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
    NodeDescription('rins_imu_sim', 'imu_sim_node', 'imu_sim_node', IMU_SIM_PARAMS,
                    sim_time=True),
    NodeDescription('rins_nav', 'nav_node', 'nav_node', NAV_PARAMS, sim_time=True),
)

RECORDED_TOPICS: tuple[str, ...] = recorded_topics()
"""What ``rins launch --bag`` records: everything on the topic contract (DESIGN 6)."""
