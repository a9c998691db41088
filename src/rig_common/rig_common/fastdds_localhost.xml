<?xml version="1.0" encoding="UTF-8" ?>
<!-- The rig's Fast DDS profile for a process that joins a graph kept on this host while its loop
     runs: the rig daemon, the operator commands (rig_common.dds.LOCALHOST_PROFILES). fastdds.xml's
     writers, and a participant that discovers and reaches the graph by UDP on 127.0.0.1 only
     (initial peers: the first 32 participants of the domain on this host, as rmw_fastrtps's
     LOCALHOST range), without shared memory: a graph process's first shared-memory message to a
     participant that joined waits for the port's health check, up to 333 ms, holding every send of
     the graph process (docs/performance.md, "A participant that joins"). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rig_localhost_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rig_localhost" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList><locator/></metatrafficUnicastLocatorList>
          <initialPeersList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></initialPeersList>
        </builtin>
        <userTransports><transport_id>rig_localhost_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="rig_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
