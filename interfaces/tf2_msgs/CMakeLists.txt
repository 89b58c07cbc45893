# tf2_msgs' messages for rins' venv: scripts/bootstrap.sh builds this with colcon into .venv.
cmake_minimum_required(VERSION 3.14)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

# Upstream's srv/FrameGraph and action/LookupTransform are left out: nothing here serves or
# calls them, and every interface costs a full set of generated typesupport libraries.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()
