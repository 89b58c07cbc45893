"""The nav node tests' ``context``: on a domain of their own, away from the run's."""

from collections.abc import Iterator
import os

import pytest
import rclpy
from rclpy.context import Context


@pytest.fixture()
def context() -> Iterator[Context]:
    # The node's inputs are the run-wide topic names, and a live system of another test (or
    # one left over) on the run's domain must not feed it.
    run_domain = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=(run_domain + 50) % 101 + 1)
    yield ctx
    rclpy.try_shutdown(context=ctx)
