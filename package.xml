<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>deadzone_es_ros</name>
  <version>0.1.0</version>
  <description>
    Online dead-zone compensation for a two-wheeled balancing robot by discrete-time extremum
    seeking: ROS-free core (plant, LQG, extremum seeker, simulator) plus rclpy nodes plant,
    controller, extremum_seeker and recorder, and the deadzone-es command line tool.
  </description>
  <maintainer email="dev@deadzone-es-ros.invalid">deadzone_es_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- python-control (import control), mcap, mcap-ros2-support, rosbags and foxglove-sdk have no rosdep
       keys for Jazzy, so rosdep cannot install them: install them with pip, pinned in requirements.txt:
         python3 -m pip install control==0.10.2 mcap==1.6.0 mcap-ros2-support==0.6.0 rosbags==0.11.9 foxglove-sdk==0.30.3
       (scripts/setup_env does this, together with everything else, inside .venv). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
