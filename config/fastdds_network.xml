<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for sdp_ros across machines (camera driver on the robot, nodes offboard):
  - UDPv4 only, on every interface: no shared memory (it only reaches processes on the same
    machine, and a peer that advertises it makes Fast DDS try it first);
  - 4 MiB socket buffers, so a burst of 720p fragments is not dropped by the kernel before
    Fast DDS reads it (Linux caps them at net.core.rmem_max / wmem_max: raise those too,
    docs/two_machines.md);
  - 64 KB datagrams: one image is sent as many fragments.
  Use on both machines: SDP_NETWORK=1 source tools/env.sh, or
  export FASTRTPS_DEFAULT_PROFILES_FILE=<install>/share/sdp_ros/config/fastdds_network.xml
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>sdp_udp_network</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <maxMessageSize>65500</maxMessageSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sdp_ros_network_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>sdp_udp_network</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
    </rtps>
  </participant>
</profiles>
