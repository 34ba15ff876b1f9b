<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for sdp_ros: 720p RGB-D frames over best-effort QoS arrive intact.
  - shared memory with a 16 MiB segment (the default 512 KiB drops most 720p frames);
  - UDPv4 restricted to 127.0.0.1 so nothing leaves the machine.
  Use: export FASTRTPS_DEFAULT_PROFILES_FILE=<install>/share/sdp_ros/config/fastdds_localhost_shm.xml
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>sdp_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <maxMessageSize>16777216</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>sdp_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sdp_ros_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>sdp_shm</transport_id>
        <transport_id>sdp_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
