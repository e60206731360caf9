"""A simulated drive as CAN frames: the truth simulator's samples encoded through a shipped profile's
DBC (``can.encode``), with unrelated traffic mixed in if asked, for tests, benchmarks, tools and
virtual-bus demos. The simulator composes the CAN room here; the CAN room never imports the simulator.
"""

from __future__ import annotations

from typing import Any

from skid_monitor.can.config import resolve
from skid_monitor.can.encode import encode_samples, merge_by_time, other_traffic
from skid_monitor.sim import simulator as sim

__all__ = ["simulated_drive"]


def simulated_drive(profile: str, seed: int = 1, traffic_hz: float = 0.0, t0: float = 1_700_000_000.0,
                    scenario: Any = None) -> tuple[Any, Any, list[Any]]:
    """A simulated drive (default: sim.standard_power_oversteer) as CAN frames of a shipped profile.

    Returns (setup, sim_run, frames): ``setup`` is the profile's CanSetup with the simulated car's
    parameters laid over it; frames are time-ordered, stamped ``t0`` + sim time, with ``traffic_hz``
    frames/s of unrelated traffic mixed in. For tests, benchmarks, tools and virtual-bus demos.
    """
    run = sim.simulate(scenario or sim.standard_power_oversteer(), seed=seed)
    setup = resolve(profile=profile, overrides=run.params())
    frames = encode_samples(run.samples, setup.db, setup.smap, setup.params, t0=t0)
    if traffic_hz > 0:
        mapped = {k & 0x1FFFFFFF for k in setup.decoder().plans}
        t_end = frames[-1].timestamp if frames else t0
        frames = merge_by_time(frames, other_traffic(setup.db, mapped, t0, t_end, traffic_hz, seed=seed))
    return setup, run, frames
