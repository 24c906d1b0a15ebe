<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS (Jazzy: Fast DDS 2.14) profile of the command line's runs on one machine
  (hsv_bringup.exposure): shared memory and UDPv4 on the loopback interface only, so that no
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
</profiles>
