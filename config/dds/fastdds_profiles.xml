<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for this system (loaded through FASTRTPS_DEFAULT_PROFILES_FILE, which the
  runner and the tests set; ROS QoS still sets history, depth, reliability and durability).

  Under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, rmw_fastrtps gives every participant a
  shared-memory port of 512 messages. A recorder of 48 slaves takes about 240 messages a
  step, so a short stall of its process overflows the port and a sample is lost on the way.
  A reliable writer repairs it only when the reader answers a heartbeat, by default every 3 s:
  a lockstep world then waits seconds for one late relay or force. A heartbeat every 250 ms
  bounds that stall; more often costs more than it saves (README, "Large swarms").
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="swarm_teleop_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>250000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
