<?xml version="1.0" encoding="UTF-8" ?>
<!-- The rig's Fast DDS profile (rig_common.dds.configure; a user's own
     FASTRTPS_DEFAULT_PROFILES_FILE is kept). Reliable writers send a heartbeat every 100 ms instead
     of Fast DDS's 3 s: with the loop's 1000-sample histories, each 3-s round of acknowledgments
     held the default layout's loop CPU for over a millisecond (docs/performance.md, "Missed ticks"). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="rig_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
