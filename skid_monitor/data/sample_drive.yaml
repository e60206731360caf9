# Parameters of the simulated car of the bundled sample drive (tools/make_sample_drive.py).
# Use with: skid-monitor replay skid_monitor/data/sample_drive.mcap --params THIS_FILE
# The key /**/skid_monitor applies to the node in any namespace (launch namespace:=car1);
# a key it does not have is refused (a typo must not keep the default).
/**/skid_monitor:
  ros__parameters:
    drive: rear
    phi: 0.9
    vehicle:
      a: 1.1561957064
      c_y: 0.0
      cg_height: 0.61373004
      kF: 0.0
      mass: 1093.2952334674046
      track_width: 1.37541
      wheel_radius: 0.344
      wheelbase: 2.5789128
      yaw_radius_of_gyration: 1.2801231236665744
