"""skid_monitor: onboard skid monitor for rear-drive vehicles (Klets, eq. 23).

Rooms (docs/ARCHITECTURE.md): ``core`` (samples, parameters, the model, the estimator, the
monitor; no ROS, no files), ``io`` (bytes and files), ``ros`` (the rclpy node), ``bag`` (rosbags),
``can`` (python-can + cantools), ``sim`` (truth simulation), ``fleet`` (many drives on Dask into a
Parquet dataset), ``cli`` (``skid-monitor``), and ``parallel`` (``run_parallel``, the one way to run in
parallel) beside ``errors``. The public
model API keeps its name: ``skid_monitor.model``.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
