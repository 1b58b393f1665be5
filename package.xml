<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fo_control_ros</name>
  <version>0.1.0</version>
  <description>Adaptive (DSAC, FO-DSAC, ASC) attitude control of quadrotors with parallel feedforward compensators: ROS 2 nodes, offline simulation, MAVLink bridge and MCAP recording.</description>
  <maintainer email="dev@fo-control-ros.invalid">fo_control_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <!-- pip packages (rosdep's pip keys; `pip install -e .` installs them from setup.py too):
       the MAVLink bridge, the bag writer and reader, the Mittag-Leffler function, the compiled
       closed-loop core (numba 0.68, newer than the distributions' python3-numba) -->
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-pymittagleffler-pip</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>
  <!-- campaigns and tuning (fo_control_ros/campaign); pip installs them from setup.py -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-plotly</exec_depend>
  <exec_depend>python3-optuna</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
