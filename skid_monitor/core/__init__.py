"""The pure core of skid_monitor: no ROS, no files, no CAN — numbers in, numbers out.

- :mod:`~skid_monitor.core.samples`: timestamped measurements (the only input);
- :mod:`~skid_monitor.core.params`: the parameter table (names, defaults, units, ranges) and its validation;
- :mod:`~skid_monitor.core.model`: eq. (23) and V_Xstab;
- :mod:`~skid_monitor.core.estimator`: the Kalman filter (filterpy) over the vehicle state;
- :mod:`~skid_monitor.core.monitor`: one cycle in, one :class:`~skid_monitor.core.result.CycleResult` out.

Rule of this room: it imports numpy, filterpy and the standard library only (docs/ARCHITECTURE.md).
"""

__all__ = ["estimator", "model", "monitor", "params", "result", "samples"]  # submodules, imported on use
