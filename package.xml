<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skid_monitor</name>
  <version>0.1.0</version>
  <description>Onboard skid monitor for rear-drive vehicles: estimates drive-wheel slip and slip angles
    with a Kalman filter, evaluates Klets' eq. (23) and flags skid risk when V exceeds V_Xstab.</description>
  <maintainer email="skid-monitor@example.com">skid_monitor developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Supported ROS 2 distros: Humble, Jazzy, Kilted, Rolling (where rclpy differs:
       skid_monitor/ros/compat.py). Checked: Kilted and Jazzy over real DDS (./run test), Humble
       against its rclpy API (test/unit/test_rclpy_api.py). -->

  <!-- Every third-party import of skid_monitor/ is declared here (when rosdep has a key for it)
       and in setup.py (test/unit/test_package.py checks both). Every key here resolves with
       rosdep install (from the paths, source packages ignored) on Humble, Jazzy, Kilted and Rolling
       (test/unit/test_rosdep.py checks each against rosdistro's base.yaml, python.yaml and the
       distros' released packages). What rosdep has no key for is a pip extra of setup.py only. -->
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <!-- ROS 2 packages: -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- optional: can.from_topic (ros2_socketcan's can_msgs/msg/Frame); without it the node says
       ERROR on /diagnostics. Released on Humble, Jazzy, Kilted and Rolling. -->
  <exec_depend>can_msgs</exec_depend>
  <!-- not imported: launch/skid_monitor.launch.xml is started with `ros2 launch` -->
  <exec_depend>ros2launch</exec_depend>
  <!-- Python packages (setup.py install_requires): -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-filterpy-pip</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- No rosdep key, so pip extras of setup.py only (the command that needs one says which to
       install when it is missing): `opendbc` (the DBC files of the CAN profiles toyota and
       bmw_e9x; or give the DBC file instead), `sim` (skid-monitor scenarios), `mf4` (.mf4 CAN logs),
       `fleet` (skid-monitor fleet); setup.py's extra `test` brings them for the tests. -->

  <!-- The tests (setup.py extra `test`) and `./run test`'s ruff, mypy and colcon build: -->
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>python3-ruff-pip</test_depend>
  <test_depend>python3-types-pyyaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
