<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for the processes `rins launch` starts (unless the user has set
  FASTRTPS_DEFAULT_PROFILES_FILE). Only non-QoS timing is changed; ROS QoS still comes
  from each publisher.

  A reliable writer learns that its readers have its last messages only when they answer
  a heartbeat, sent every 3 s by default. A stopping node waits for those answers (so
  nothing it published is lost), which cost up to 3 s per node; every 50 ms it is a few
  milliseconds. Heartbeats only go out while messages are unacknowledged.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <publisher profile_name="rins_default_publisher" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </publisher>
</profiles>
