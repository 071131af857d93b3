<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the sea_vsic node executables (run_node, sea_suite):
  sea_vsic_ros/nodes/dds_profile.py points FASTRTPS_DEFAULT_PROFILES_FILE here unless the
  user has named a profiles file.

  The composed lockstep loop waits for its readers' acknowledgements (outbox.Outbox),
  so that no observer loses a sample. A reader acknowledges only when the writer's
  heartbeat asks, and with one matched reader and a keep-last history Fast DDS
  piggybacks no heartbeat on the data, so every wait would last up to the default period
  (3 s). The timer runs only while a writer has unacknowledged samples.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <publisher profile_name="sea_vsic_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </heartbeatPeriod>
    </times>
  </publisher>
</profiles>
