# The rins live system for `ros2 launch` (a full ROS 2 Jazzy install):
#   ros2 launch rins_bringup rins.launch.py [config:=/path/rins.yaml] [rate:=max]
#       [duration:=120] [bag:=/tmp/run1]
# rate: 1 (wall-paced), N (N times faster) or max; bag: empty for no recording. The same
# nodes, parameters and checks as `rins launch`: see rins_bringup/launch_description.py.
from rins_bringup.launch_description import generate_launch_description

__all__ = ['generate_launch_description']
