"""
Test-wide isolation: DDS traffic of this run stays on this host, in a domain of its own.

A random ROS_DOMAIN_ID per test run (chosen once, inherited by every subprocess) keeps
parallel runs on one machine apart; LOCALHOST discovery keeps packets off the network.
"""

import os
import random

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
