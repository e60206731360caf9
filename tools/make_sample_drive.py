#!/usr/bin/env python3
"""Regenerate the bundled sample drive (skid_monitor/data/sample_drive.mcap and sample_drive.yaml).

The drive comes from the truth simulator (skid_monitor.sim.simulator, seed ``SEED``): a bend, a power-oversteer
skid, the recovery. 4 s straight at 12 m/s on a dry road (μ 0.9), then a left bend of R ≈ 40 m (steered
in over 4–5 s, held, stable); at ``T_PATCH`` − ``LEAD`` a low-grip patch (μ ``MU_PATCH`` for ``PATCH`` s)
that the bend alone does not slide on, and at ``T_PATCH`` a throttle step (``THROTTLE`` m/s²): the rear
wheels spin up and the rear axle slides out (power oversteer, truth |β| > 5°). The simulated driver
catches it (``sim.Recovery``: lift, counter-steer on β and yaw rate, blend back to the bend, then hold
the speed), drives the bend on and straightens the wheel ``T_PATCH`` + 5–6 s; calm driving until
``DURATION``. Topics: wheel_speeds
(JointState, 50 Hz), imu (Imu, 100 Hz), steering_angle (Float64, 100 Hz) and road_friction (Float64,
10 Hz, the true μ as a friction estimator would report it); zstd-compressed mcap, stamps from
``T0`` (2026-01-01 00:00:00 UTC). Deterministic: the same command writes the same messages.

    PYTHONPATH=. python tools/make_sample_drive.py [--out-dir skid_monitor/data]
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

SEED = 7
T0 = 1_767_225_600.0  # s, bag time of the simulation's t = 0
T_PATCH = 14.0  # s, the throttle step on the low-grip patch
LEAD = 0.5  # s, the patch starts this long before the throttle
PATCH = 4.0  # s on the patch
MU_PATCH = 0.45  # the patch's friction
THROTTLE = 2.5  # m/s², the throttle step (until the driver lifts)
DURATION = 28.0  # s, the whole drive
RADIUS = 40.0  # m, the bend
V0 = 12.0  # m/s


def scenario():
    from skid_monitor.sim import simulator as sim

    base = sim._base_params()
    d = math.atan((base.a + base.b) / RADIUS)
    t1, p0, p1 = T_PATCH, T_PATCH - LEAD, T_PATCH - LEAD + PATCH
    return sim.Scenario(
        name="sample_drive", kind="sample_drive", duration=DURATION, v0=V0,
        steer=((0.0, 0.0), (4.0, 0.0), (5.0, d), (t1 + 5.0, d), (t1 + 6.0, 0.0)),
        mu=((0.0, 0.9), (p0, 0.9), (p0 + 0.05, MU_PATCH), (p1, MU_PATCH), (p1 + 0.05, 0.9)),
        accel=((t1, 0.0), (t1 + 0.2, THROTTLE), (t1 + 3.0, THROTTLE), (t1 + 3.2, 0.0)), hold_until=t1, t_event=t1,
        friction_topic=True, recovery=sim.Recovery(),
        description=f"{V0 * 3.6:.0f} km/h, bend R≈{RADIUS:g} m on μ 0.9, μ {MU_PATCH:g} patch, throttle at {t1:g} s, "
                    "caught by the driver",
    )


def params_yaml(overrides: dict) -> str:
    """A ROS 2 parameter file (nested keys) for the simulated car."""
    tree: dict = {}
    for name, value in sorted(overrides.items()):
        *path, leaf = name.split(".")
        node = tree
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    import yaml

    body = yaml.safe_dump({SECTION: {"ros__parameters": tree}}, sort_keys=True)
    return ("# Parameters of the simulated car of the bundled sample drive (tools/make_sample_drive.py).\n"
            "# Use with: skid-monitor replay skid_monitor/data/sample_drive.mcap --params THIS_FILE\n"
            "# The key /**/skid_monitor applies to the node in any namespace (launch namespace:=car1);\n"
            "# a key it does not have is refused (a typo must not keep the default).\n" + body)


SECTION = "/**/skid_monitor"  # the node skid_monitor in any namespace (rcl's wildcard)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(Path(__file__).resolve().parents[1] / "skid_monitor" / "data"))
    args = ap.parse_args(argv)
    import numpy as np

    from skid_monitor.bag.inputbag import write_input_bag
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(scenario(), seed=SEED)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_input_bag(Path(tmp) / "bag", samples, "mcap", compress=True)
        mcaps = list(bag.glob("*.mcap"))
        shutil.copyfile(mcaps[0], out / "sample_drive.mcap")
    overrides = run.params()
    (out / "sample_drive.yaml").write_text(params_yaml(overrides), encoding="utf-8")
    size = (out / "sample_drive.mcap").stat().st_size
    T = run.truth
    late = np.flatnonzero(np.abs(T.beta) > math.radians(2.0))
    print(f"wrote {out / 'sample_drive.mcap'} ({size / 1024:.0f} KiB, {len(samples)} samples, "
          f"{run.scenario.duration:g} s, first |β| > 5° at t = {run.t_beta5} s, max |β| "
          f"{math.degrees(run.max_beta):.1f}° at t = {T.t[np.argmax(np.abs(T.beta))]:.2f} s, last |β| > 2° at "
          f"t = {T.t[late[-1]]:.2f} s) and {out / 'sample_drive.yaml'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
