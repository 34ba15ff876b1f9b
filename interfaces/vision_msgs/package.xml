<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vision_msgs</name>
  <version>4.1.1</version>
  <description>
    The detection messages of vision_msgs 4.1 (Detection2DArray, Detection3DArray and what they
    nest), rewritten
    from the documented interface for machines without a vision_msgs package. Built by sdp_ros'
    tools/setup.sh only where `import vision_msgs.msg` fails; on a ROS 2 install use
    ros-$ROS_DISTRO-vision-msgs instead.
  </description>
  <maintainer email="dev@sdp-ros.local">sdp_ros developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
