# Every parameter of the skid_monitor node at its default, with its unit, range and meaning.
# GENERATED from skid_monitor/core/params.py (PARAMS) by tools/param_yaml.py: do not edit here;
# change PARAMS and run  python tools/param_yaml.py --write
# The values are the paper's vehicle (Klets; docs/MODEL.md). A file of your own needs only the
# parameters it changes: the others keep these defaults.
# Use:      ros2 run skid_monitor node --ros-args --params-file config/skid_monitor.yaml
# Offline:  skid-monitor replay BAG --params config/skid_monitor.yaml
# The key /**/skid_monitor applies to the node in any namespace (launch namespace:=car1), and a
# key the node does not have is refused (a typo must not keep the default). Under /** (a section
# every node reads) other nodes' keys are ignored with a warning that names them.
/**/skid_monitor:
  ros__parameters:
    vehicle:
      # vehicle mass m_a — kg, (0, 100000]
      mass: 1500.0
      # front axle to centre of mass, horizontal — m, (0, 20]
      a: 1.2
      # wheelbase L — m, (0, 20]
      wheelbase: 2.5
      # centre-of-mass height h — m, [0, 10]
      cg_height: 0.5
      # dynamic rolling radius r_d — m, (0, 3]
      wheel_radius: 0.29
      # yaw radius of gyration i_z = sqrt(I_zc/m_a) — m, (0, 20]
      yaw_radius_of_gyration: 1.3
      # track width (wheel-speed yaw correction) — m, (0, 5]
      track_width: 1.5
      # aerodynamic drag factor k·F — N·s²/m², [0, 100]
      kF: 0.58
      # lateral aerodynamic coefficient c_Y (side wind) — dimensionless, [-10, 10]
      c_y: 0.0
      # projected area F for the lateral air force — m², [0, 100]
      frontal_area: 2.2
    # air density ρ — kg/m³, [0, 10]
    air_density: 1.22
    # gravitational acceleration g — m/s², (0, 30]
    gravity: 9.81
    # driven axle; eq. (23) assumes rear drive — rear | front | all
    drive: rear
    # grip coefficient φ of the road (road_friction topic overrides it while fresh) — dimensionless, (0, 2]
    phi: 0.8
    model:
      # eq. (4)/(23) as corrected in MODEL.md, or as printed — corrected | printed
      equations: corrected
      # lower end of the V_Xstab search — m/s, (0, 100]
      v_lo: 0.1
      # upper end of the V_Xstab search — m/s, (0, 1000]
      v_hi: 100.0
      # below this |yaw rate| the car is not rotating: no risk — rad/s, [0, 10]
      omega_min: 0.02
      # below this speed the car is not moving: no risk — m/s, [0, 100]
      v_min: 1.0
    # monitor cycle rate — Hz, [1, 1000]
    rate_hz: 100.0
    # an input silent for longer is STALE and the flag is forced false — s, (0, 60]
    input_timeout: 0.25
    # road_friction older than this falls back to the parameter phi — s, (0, 3600]
    friction_timeout: 1.0
    monitor:
      # flag falls only when V < V_Xstab - hysteresis — m/s, [0, 50]
      hysteresis: 0.5
      # when the paper's flag may be raised: always (none) or only while the rear axle slides — none |
      #   rear_sliding
      gate: rear_sliding
      # rear slip angle above which the rear axle counts as sliding — rad, [0, 1]
      gate_slip_angle: 0.035
      # the rear slip angle that counts as sliding on any road, however high phi (the skid's definition:
      #   |alpha_r| > 5 deg); caps gate_peak_share's threshold — rad, (0, 1]
      gate_slip_angle_max: 0.0873
      # if > 0, the rear slip angle counts as sliding only above this share of the tyre model's peak slip
      #   angle at the current φ (and above gate_slip_angle, at most gate_slip_angle_max); 1: beyond the peak
      #   of a tyre model fitted to the car — dimensionless, [0, 2]
      gate_peak_share: 1.0
      # the gate looks at the rear slip angle this far ahead (its rate times this time added); 0: the present
      #   value — s, [0, 2]
      gate_lead_time: 0.3
      # the gate also runs the estimator's own tyre model gate_lead_time ahead from the present state
      #   (steering and speed held, the axle loads moved by the drive or brake force, the lateral acceleration
      #   the car has beyond the model carried along; needs the accelerometer): a rear slip angle it takes
      #   past the sliding threshold within that time counts as sliding
      gate_forecast: true
      # drive or brake slip above which the rear axle counts as sliding on a straight (in a bend the side
      #   force the axle carries weighs its slip: the friction circle) — dimensionless, [0, 1]
      gate_slip_ratio: 0.1
      # the flag stays up at least this long once raised — s, [0, 10]
      min_on_time: 0.0
      # while the rear slip angle says the rear axle is at the top of its tyre curve on the friction it
      #   actually uses (its side force from the yaw balance and its drive force, or its brake force while
      #   braked beyond gate_slip_ratio, over its load, from the accelerometer and the yaw rate; never below
      #   what the front axle uses), eq. (23), the gate and the filter's tyre model use min(phi, that
      #   friction): a road more slippery than phi says (eq. 21, R_B = phi·R_z2)
      phi_from_sliding: true
      # low-pass time constant of the used friction (monitor.phi_from_sliding) — s, [0, 5]
      phi_sliding_tau: 0.1
    friction:
      # learn the road's friction from the drive (the friction used without sliding as a lower bound, the
      #   driven axle's slip slope, an axle at its peak, a fresh road_friction; prior: phi, ±
      #   estimator.friction_prior_std) and use it wherever phi enters while no road_friction is fresh; false:
      #   phi
      learn: true
      # without information from the drive the learned friction relaxes toward the prior phi (and its σ toward
      #   the prior's) with this time constant — s, [0.1, 3600]
      memory: 30.0
      # low-pass time constant of the friction used without sliding (the lower bound) — s, [0, 5]
      bound_tau: 0.2
      # the most of the road's friction a car uses without sliding: the learned friction is at least the
      #   friction used without sliding over this — dimensionless, [0.5, 1]
      bound_share: 0.9
      # also read the rear axle's side force along the filter's tyre curve at its estimated slip angle
      #   (experimental: that angle comes from the same tyre model, whose μ is the one learned, a loop that
      #   can run away either way)
      side_curve: true
      # σ of the friction an axle at its peak uses as a reading of the road's (per 0.2 s of sliding) —
      #   dimensionless, (0, 1]
      peak_std: 0.05
      # longitudinal slip stiffness of the driven tyres per unit load, K_x/F_z (the slip slope; passenger-car
      #   tyres 15-30); 0: the slip slope is not read — dimensionless, [0, 200]
      slip_stiffness: 20.0
      # shape factor C of the driven tyres' longitudinal curve D·sin(C·atan(B·κ − E·(B·κ − atan(B·κ)))) —
      #   dimensionless, [1, 1.9]
      slip_shape: 1.65
      # curvature factor E of that curve — dimensionless, [-5, 0.99]
      slip_curvature: 0.0
      # learn the rear tyre's peak slip angle per unit friction from steady holds (the gate's sliding
      #   threshold and monitor.phi_from_sliding use it)
      learn_peak_slip: true
      # a rear slip angle held this long, steadily and without the body's sideslip growing, is below the
      #   tyre's peak — s, [0.05, 60]
      peak_hold_time: 0.5
    # steering-wheel to road-wheel ratio (1: the input is the road-wheel angle) — dimensionless, (0, 50]
    steering_ratio: 1.0
    joints:
      # JointState name of the front-left wheel
      fl: wheel_fl
      # JointState name of the front-right wheel
      fr: wheel_fr
      # JointState name of the rear-left wheel
      rl: wheel_rl
      # JointState name of the rear-right wheel
      rr: wheel_rr
      # JointState name of the steering joint (steering.msg_type JointState): its position is the angle,
      #   positive left, as the Float64 input (steering_ratio applies)
      steering: steering
    imu:
      # use Imu.linear_acceleration (a_x, a_y) in the estimator
      use_acceleration: true
      # header.frame_id the Imu messages must carry (the frame the mounting describes); other messages are
      #   refused, counted; empty: not checked
      frame_id: ""
      # IMU orientation in the body frame, roll (as a static transform body -> imu: R =
      #   Rz(yaw)·Ry(pitch)·Rx(roll)) — rad, [-3.14159, 3.14159]
      mounting_roll: 0.0
      # IMU orientation in the body frame, pitch — rad, [-3.14159, 3.14159]
      mounting_pitch: 0.0
      # IMU orientation in the body frame, yaw — rad, [-3.14159, 3.14159]
      mounting_yaw: 0.0
      # IMU position from the centre of mass, forward (the acceleration is moved to the centre of mass: r²·x
      #   and dr/dt·x terms) — m, [-10, 10]
      lever_arm_x: 0.0
      # IMU position from the centre of mass, left — m, [-10, 10]
      lever_arm_y: 0.0
      # IMU position from the centre of mass, up (no in-plane effect: recorded for completeness) — m, [-10,
      #   10]
      lever_arm_z: 0.0
    steering:
      # type of the steering_angle topic: Float64 (data = the angle), JointState (the position of joint
      #   joints.steering) or Autoware's SteeringReport (steering_tire_angle, a road-wheel angle:
      #   steering_ratio does not apply) — std_msgs/msg/Float64 | sensor_msgs/msg/JointState |
      #   autoware_vehicle_msgs/msg/SteeringReport, read-only (set at start-up)
      msg_type: std_msgs/msg/Float64
    vehicle_speed:
      # type of the optional vehicle_speed topic: TwistStamped (twist.linear.x), Odometry or
      #   TwistWithCovarianceStamped (twist.twist.linear.x, twist.covariance[0] its variance where given) or
      #   Autoware's VelocityReport (longitudinal_velocity) — geometry_msgs/msg/TwistStamped |
      #   nav_msgs/msg/Odometry | geometry_msgs/msg/TwistWithCovarianceStamped |
      #   autoware_vehicle_msgs/msg/VelocityReport, read-only (set at start-up)
      msg_type: geometry_msgs/msg/TwistStamped
      # when the vehicle_speed input is used: fallback, only while the undriven axle's wheel speeds are silent
      #   for input_timeout (a car's own speed signal is mostly computed from its wheels, and a spinning
      #   driven axle takes it along; beside fresh wheels it is counted as standby); always, beside the wheels
      #   too (an independent ground speed: GNSS/INS, radar) — fallback | always
      use: fallback
      # frame the vehicle speed must be in (TwistStamped header.frame_id, Odometry child_frame_id), e.g.
      #   base_link; other messages are refused, counted; empty: not checked
      frame_id: ""
    qos:
      # QoS of the input topics — sensor_data | reliable, read-only (set at start-up)
      inputs: sensor_data
    estimator:
      # wheel angular speed noise (1σ) — rad/s, (0, 100]
      wheel_speed_noise: 0.05
      # gyro yaw rate noise (1σ) — rad/s, (0, 10]
      yaw_rate_noise: 0.005
      # road-wheel steering angle noise (1σ) — rad, (0, 1]
      steering_noise: 0.002
      # accelerometer noise (1σ) — m/s², (0, 100]
      accel_noise: 0.3
      # vehicle_speed input noise (1σ) where the message gives no variance of its own
      #   (TwistWithCovarianceStamped and Odometry give one in twist.covariance[0]) — m/s, (0, 100]
      vehicle_speed_noise: 0.3
      # process noise: unmodelled longitudinal/lateral acceleration (1σ) — m/s², (0, 100]
      process_accel: 3.0
      # process noise: unmodelled yaw acceleration (1σ) — rad/s², (0, 100]
      process_yaw_accel: 2.0
      # innovations beyond this many σ are rejected — σ, [1, 100]
      innovation_gate: 5.0
      # samples older than the filter time by more than this are rejected — s, [0, 10]
      max_sample_age: 0.1
      # a sample or cycle this much older than the filter time (bag loop, clock reset) resets the filter — s,
      #   (0, 3600]
      time_jump_back: 1.0
      # process noise: gyro bias random walk — rad/s/√s, (0, 1]
      gyro_bias_walk: 1e-05
      # process noise: random walk of the lateral accelerometer's scale error (roll leakage) — 1/√s, (0, 1]
      accel_scale_walk: 0.001
      # prior of the lateral accelerometer's scale error k at a filter start: g times the body's roll gradient
      #   (rad per m/s²) for a body-fixed IMU, about 0.07 at 4°/g — dimensionless, [-0.3, 0.3]
      accel_scale_prior: 0.0
      # estimate the grip coefficient in the filter (prior: phi) while no road_friction topic is fresh; the
      #   model then uses the estimate
      estimate_friction: false
      # process noise: random walk of the estimated grip coefficient — 1/√s, (0, 10]
      friction_walk: 0.05
      # σ of the grip estimate's prior, as a share of phi — dimensionless, (0, 10]
      friction_prior_std: 0.5
      # axle cornering stiffness per unit axle load (tyre model; passenger-car tyres 15-25) — 1/rad, (0, 100]
      cornering_stiffness: 20.0
      # shape factor C of the tyre model's lateral curve F = D·sin(C·atan(B·α)) (peak at a finite slip angle)
      #   — dimensionless, [1, 1.9]
      tyre_shape: 1.3
      # drive slip at which the driven axle has no lateral grip left (friction circle of the tyre model) —
      #   dimensionless, (0, 1]
      slip_peak: 0.15
      # tyre-model error of the lateral acceleration (1σ per 10 ms of anchoring); weighs the tyre model's a_y
      #   pseudo-measurement against the integrated IMU — m/s², (0, 100]
      tyre_model_noise: 5.0
      # Kalman filter implementation: fast (preallocated numpy, the default), filterpy (filterpy's
      #   ExtendedKalmanFilter predict/update, the reference) or compiled (numba kernels, compiled on the
      #   first start after an install and cached) — fast | filterpy | compiled
      backend: fast
      # below this speed the lateral states follow the kinematic single track instead of the tyre model — m/s,
      #   (0, 50]
      model_speed: 3.0
    can:
      # python-can interface (socketcan, virtual, pcan, ...); empty: use the topics — read-only (set at
      #   start-up)
      interface: ""
      # python-can channel (can0, vcan0, ...) — read-only (set at start-up)
      channel: ""
      # CAN bitrate (where the interface sets it) — bit/s, [10000, 8000000], read-only (set at start-up)
      bitrate: 500000
      # shipped signal map and its opendbc DBC (bmw_e9x, toyota) — read-only (set at start-up)
      profile: ""
      # DBC file (with can.signals, instead of can.profile) — read-only (set at start-up)
      dbc: ""
      # YAML signal map (with can.dbc) — read-only (set at start-up)
      signals: ""
      # decode can_msgs/msg/Frame messages of the topic from_can_bus (ros2_socketcan) with can.profile or
      #   can.dbc + can.signals, instead of the input topics and of a python-can bus — read-only (set at
      #   start-up)
      from_topic: false
    outputs:
      # header.frame_id of velocity_estimate (the body frame of the estimate)
      frame_id: base_link
    diagnostics:
      # hardware_id of the node's /diagnostics statuses
      hardware_id: skid_monitor
      # time between /diagnostics reports on the node clock (diagnostic_updater's period); a change of level
      #   is reported at once, but never sooner than 0.1 s after the last report — s, [0.1, 3600]
      period: 1.0
      # status names start with the node's fully qualified name (/car1/skid_monitor: skid risk), else with its
      #   name (skid_monitor: skid risk), as diagnostic_updater's use_fqn — read-only (set at start-up)
      use_fqn: true
      rate:
        # expected rate of the wheel_speeds input (/diagnostics frequency status); 0: measured, not checked —
        #   Hz, [0, 10000]
        wheel_speeds: 0.0
        # expected rate of the imu input; 0: not checked — Hz, [0, 10000]
        imu: 0.0
        # expected rate of the steering_angle input; 0: not checked — Hz, [0, 10000]
        steering_angle: 0.0
        # expected rate of the road_friction input; 0: not checked — Hz, [0, 10000]
        road_friction: 0.0
        # expected rate of the vehicle_speed input; 0: not checked — Hz, [0, 10000]
        vehicle_speed: 0.0
        # expected rate of CAN frames (python-can bus or from_can_bus); 0: not checked — Hz, [0, 100000]
        can: 0.0
      # a measured rate below expected·(1 − this) or above expected·(1 + this) is WARN (diagnostic_updater
      #   FrequencyStatus) — dimensionless, [0, 1]
      rate_tolerance: 0.1
      # window of the measured input rates — s, [1, 60]
      rate_window: 5.0
    # QoS of a topic, over qos.inputs and the defaults (rclpy's QoSOverridingOptions), e.g.:
    # qos_overrides:
    #   /wheel_speeds:
    #     subscription:
    #       reliability: reliable
