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
