<?xml version="1.0"?>
<package format="2">
  <name>json_prolog_msgs</name>
  <version>0.1.0</version>
  <description>KnowRob's rosprolog service definitions (PrologQuery, PrologNextSolution, PrologFinish), field for field.</description>
  <maintainer email="tracekb@example.org">TraceKB</maintainer>
  <license>BSD</license>
  <buildtool_depend>catkin</buildtool_depend>
</package>
