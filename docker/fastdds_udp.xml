<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS (Jazzy: Fast DDS 2.14) profile for the HSV containers: UDPv4 only, no shared memory.

  Fast DDS takes two participants for "same host", and then tries shared memory, when their
  network interfaces hash the same, e.g. containers with network_mode: host. Unless the
  containers also share /dev/shm (ipc: host), discovery then succeeds but no data arrives.
  With this profile every participant uses UDP, which works for any network mode.
  Selected with FASTRTPS_DEFAULT_PROFILES_FILE (set in docker/Dockerfile and compose.yaml).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hsv_udpv4</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>

  <participant profile_name="hsv_udp_only" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>hsv_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <!--
    Reliable writers announce what they hold every 100 ms (Fast DDS's default: 3 s), as in the
    command line's loopback profile: a sample a reader missed (a socket buffer that overflowed
    while its process waited for a core) is asked for again at the next announcement, while the
    writer's history still holds it.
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
