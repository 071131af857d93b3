<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the sea_vsic processes (sea_vsic_ros/nodes/dds_profile.py points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless the user has set a profiles file of their own).

  One change from the Fast DDS defaults: a reliable writer's periodic heartbeat every
  10 ms instead of every 3 s. A reader acknowledges what it has received only when a
  heartbeat asks, and with a single matched reader and a keep-last history Fast DDS
  piggybacks no heartbeat on the data, so an acknowledgement could take up to 3 s. The
  composed lockstep loop waits for its readers' acknowledgements every qos_depth/2 states
  (so that no observer loses a sample); at 3 s per wait it ran 250 steps/s. The timer
  runs only while a writer has unacknowledged samples.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <publisher profile_name="sea_vsic_loop_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </heartbeatPeriod>
    </times>
  </publisher>
</profiles>
