"""Truth simulation for tests and the scenario benchmark (CommonRoad vehicle models), and the
ESC-style baseline detector the benchmark compares the monitor with.

- :mod:`~skid_monitor.sim.simulator`: drives simulated with sensors, as monitor samples;
- :mod:`~skid_monitor.sim.scenarios`: the scenario catalogue, its truth labels and scoring;
- :mod:`~skid_monitor.sim.baseline`: yaw rate against the steady-state bicycle yaw rate.

Needs the ``sim`` extra (commonroad-vehicle-models); nothing at run time imports it.
"""

__all__ = ["baseline", "scenarios", "simulator"]  # submodules, imported on use
