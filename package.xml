<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ucika_ros</name>
  <version>0.1.0</version>
  <description>
    Simulator of the UC-Ika 1 tuna-inspired fish robot (IJARS 2015, DOI 10.5772/60059) for ROS 2 Jazzy:
    the dynamic model, simulator and motor-driver nodes, rosbag2-compatible MCAP recording and
    playback, and the analysis tools behind the `ucika` command.
  </description>
  <maintainer email="maintainers@users.noreply.ucikaros.example">ucika_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS client library, index and the message packages the nodes and bridge import. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- /tf odom -> base_link (fish_sim publishes it whenever tf2_msgs is importable) -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- launch/sim.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries (rosdep keys from rosdistro's rosdep/python.yaml). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- compiles the model's hot path (ucika_ros/model/jit.py); without it the same code runs as plain Python -->
  <exec_depend>python3-numba</exec_depend>
  <!-- rosdep has no python3-mcap key; the `mcap-ros2-support` key (pip) pulls in `mcap`, and
       mcap requires `zstandard` and `lz4`, which the bag reader also imports (it inflates
       chunks itself, within limits). rosdep has no key for either (rosdistro's
       rosdep/python.yaml as of 2026-08, commit 8468e88), so they come with this one. -->
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
