<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS (Jazzy: Fast DDS 2.14) profile of the command line's runs on one machine
  (hsv_bringup.ros.exposure): shared memory and UDPv4 on the loopback interface only, so that no
  DDS socket listens on a network interface. Selected with FASTRTPS_DEFAULT_PROFILES_FILE when
  discovery is LOCALHOST and the user has no profile of their own; the containers use
  docker/fastdds_udp.xml instead.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hsv_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>hsv_udpv4_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="hsv_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>hsv_shm</transport_id>
        <transport_id>hsv_udpv4_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <!--
    Reliable writers announce what they hold every 100 ms (Fast DDS's default: 3 s). A sample
    a reader missed (a shared-memory port that overflowed while its process waited for a core)
    is asked for again at the next announcement and re-sent from the writer's history; at 3 s a
    fast lockstep run has overwritten it in the 1000-deep history long before, and it is lost.
  -->
  <data_writer profile_name="hsv_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
