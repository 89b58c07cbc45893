"""
Test-wide isolation: DDS traffic of this run stays on this host, in a domain of its own.

Also the ``context`` fixture of the node tests (tests/nav/conftest.py moves it to a domain
of its own).

A random ROS_DOMAIN_ID per test run (chosen once, inherited by every subprocess) keeps
parallel runs on one machine apart; LOCALHOST discovery keeps packets off the network.
"""

from collections.abc import Iterator
import os
import random
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from rclpy.context import Context

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture()
def context() -> Iterator['Context']:
    """An rclpy context of the test's own, on the run's domain; shut down after the test."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
