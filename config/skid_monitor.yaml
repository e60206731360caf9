# Parameters of the skid_monitor node (ROS 2 parameter-file form). The values are the paper's
# vehicle (Klets; docs/MODEL.md). A file that sets only some parameters keeps the defaults
# for the rest. Use:  ros2 run skid_monitor node --ros-args --params-file config/skid_monitor.yaml
# Offline:            skid-monitor replay BAG --params config/skid_monitor.yaml
# The key /** applies the file to the node in any namespace (launch namespace:=car1); a key
# skid_monitor: would match /skid_monitor only (car1/skid_monitor: matches /car1/skid_monitor).
/**:
  ros__parameters:
    vehicle:
      mass: 1500.0                 # kg, m_a
      a: 1.2                       # m, front axle to centre of mass
      wheelbase: 2.5               # m, L
      cg_height: 0.5               # m, h
      wheel_radius: 0.29           # m, r_d
      yaw_radius_of_gyration: 1.3  # m, i_z
      track_width: 1.5             # m
      kF: 0.58                     # N·s²/m², k·F
      c_y: 0.0                     # lateral air-force coefficient (no side wind)
      frontal_area: 2.2            # m², F
    air_density: 1.22              # kg/m³
    gravity: 9.81                  # m/s²
    drive: rear                    # rear | front | all (eq. (23) assumes rear)
    phi: 0.8                       # road grip; the road_friction topic overrides it while fresh
    model:
      equations: corrected         # corrected | printed
    rate_hz: 100.0                 # Hz
    input_timeout: 0.25            # s
    steering_ratio: 1.0            # 1: steering_angle is the road-wheel angle
    joints:
      fl: wheel_fl
      fr: wheel_fr
      rl: wheel_rl
      rr: wheel_rr
      steering: steering           # the steering joint, with steering.msg_type JointState
    steering:
      msg_type: std_msgs/msg/Float64   # or sensor_msgs/msg/JointState (read-only)
    vehicle_speed:
      msg_type: geometry_msgs/msg/TwistStamped   # or nav_msgs/msg/Odometry (read-only); optional input
      frame_id: ""                 # e.g. base_link: a speed in another frame is refused; "": not checked
    imu:
      frame_id: ""                 # e.g. imu_link: an Imu in another frame is refused; "": not checked
      mounting_roll: 0.0           # rad, IMU orientation in the body frame (static transform rpy);
      mounting_pitch: 0.0          # rad   upside down: mounting_roll 3.14159
      mounting_yaw: 0.0            # rad
      lever_arm_x: 0.0             # m, IMU position from the centre of mass (forward, left, up)
      lever_arm_y: 0.0             # m
      lever_arm_z: 0.0             # m
    # Outputs and /diagnostics (docs/INTERFACE.md, "Outputs", "/diagnostics"); the defaults:
    outputs:
      frame_id: base_link          # velocity_estimate's header.frame_id
    diagnostics:
      hardware_id: skid_monitor    # hardware_id of the /diagnostics statuses
      rate_tolerance: 0.1          # share of the expected rate (FrequencyStatus)
      rate_window: 5.0             # s
      rate:                        # expected input rates, Hz; 0: measured, not checked
        wheel_speeds: 0.0
        imu: 0.0
        steering_angle: 0.0
        road_friction: 0.0
        vehicle_speed: 0.0
        can: 0.0
    # QoS of a topic, over qos.inputs and the defaults (rclpy's QoSOverridingOptions), e.g.:
    # qos_overrides:
    #   /wheel_speeds:
    #     subscription:
    #       reliability: reliable
