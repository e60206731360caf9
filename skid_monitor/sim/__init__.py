"""Truth simulation for tests and the scenario benchmark (CommonRoad vehicle models), and the
ESC-style baseline detector the benchmark compares the monitor with.

- :mod:`~skid_monitor.sim.simulator`: drives simulated on ``vehicle_dynamics_std`` with sensors, as
  monitor samples, and the truth label (a skid: the rear axle sliding, |α_r| > 5°);
- :mod:`~skid_monitor.sim.multibody`: the same drives on ``vehicle_dynamics_mb`` (multi-body, solve_ivp);
- :mod:`~skid_monitor.sim.scenarios`: the scenario catalogue, its truth labels and scoring;
- :mod:`~skid_monitor.sim.baseline`: yaw rate against the steady-state bicycle yaw rate;
- :mod:`~skid_monitor.sim.can_drive`: a simulated drive as CAN frames of a shipped profile (``can.encode``).

Needs the ``sim`` extra (commonroad-vehicle-models, scipy); nothing at run time imports it.
"""

__all__ = ["baseline", "can_drive", "multibody", "scenarios", "simulator"]  # submodules, imported on use
