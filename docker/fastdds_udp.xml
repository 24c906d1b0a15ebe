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
</profiles>
