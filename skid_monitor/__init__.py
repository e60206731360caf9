"""skid_monitor: onboard skid monitor for rear-drive vehicles (Klets, eq. 23).

The core (``model``, ``estimator``, ``monitor``, ``params``, ``samples``, ``result``) imports no ROS
code. Adapters: ``node`` (rclpy), ``can`` (python-can + cantools), ``bag`` (rosbags), ``cli``.
"""

__version__ = "0.1.0"
