<?xml version="1.0"?>
<package format="2">
  <name>tracekb_msgs</name>
  <version>0.1.0</version>
  <description>TraceKB's own ROS services and actions: ask with the truth value, tell and untell with a reason, verify.</description>
  <maintainer email="tracekb@example.org">TraceKB</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>actionlib_msgs</depend>
</package>
