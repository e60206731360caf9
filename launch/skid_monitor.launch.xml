<!-- ros2 launch skid_monitor skid_monitor.launch.xml [params_file:=FILE] [namespace:=NS] [use_sim_time:=true]
       [wheel_speeds_topic:=T] [imu_topic:=T] [steering_angle_topic:=T] [vehicle_speed_topic:=T]
       [road_friction_topic:=T] [from_can_bus_topic:=T]
     The node with the package's default parameters (the paper's vehicle); its topics are relative,
     so a namespace moves them all (e.g. namespace:=car1 → /car1/skid_risk). Each input topic is
     remapped by its argument (default: its own name), e.g. imu_topic:=/sensing/imu/data. -->
<launch>
  <arg name="params_file" default="$(find-pkg-share skid_monitor)/config/skid_monitor.yaml"
       description="ROS 2 parameter file for the node: /**/skid_monitor: (the node in any namespace) →
                    ros__parameters:; under /**: other nodes' keys are ignored with a warning"/>
  <arg name="namespace" default="" description="namespace of the node and its topics"/>
  <arg name="use_sim_time" default="false" description="true when replaying a bag with /clock"/>
  <!-- the inputs (docs/INTERFACE.md, "Inputs"): a relative name stays in the namespace -->
  <arg name="wheel_speeds_topic" default="wheel_speeds"
       description="wheel speeds in (sensor_msgs/msg/JointState)"/>
  <arg name="imu_topic" default="imu" description="yaw rate and accelerations in (sensor_msgs/msg/Imu)"/>
  <arg name="steering_angle_topic" default="steering_angle"
       description="steering angle in (std_msgs/msg/Float64 or JointState, parameter steering.msg_type)"/>
  <arg name="vehicle_speed_topic" default="vehicle_speed"
       description="optional vehicle speed in (TwistStamped or Odometry, parameter vehicle_speed.msg_type)"/>
  <arg name="road_friction_topic" default="road_friction"
       description="optional grip coefficient in (std_msgs/msg/Float64)"/>
  <arg name="from_can_bus_topic" default="from_can_bus"
       description="raw CAN frames in with can.from_topic (can_msgs/msg/Frame, ros2_socketcan)"/>
  <node pkg="skid_monitor" exec="node" name="skid_monitor" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <remap from="wheel_speeds" to="$(var wheel_speeds_topic)"/>
    <remap from="imu" to="$(var imu_topic)"/>
    <remap from="steering_angle" to="$(var steering_angle_topic)"/>
    <remap from="vehicle_speed" to="$(var vehicle_speed_topic)"/>
    <remap from="road_friction" to="$(var road_friction_topic)"/>
    <remap from="from_can_bus" to="$(var from_can_bus_topic)"/>
  </node>
</launch>
