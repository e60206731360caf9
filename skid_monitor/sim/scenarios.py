"""The simulated scenario benchmark: a catalogue of manoeuvres, labelled by truth, and its evaluation.

Each scenario is simulated (``sim.simulator``: vehicle_dynamics_std; ``sim.multibody``: vehicle_dynamics_mb),
its samples go through the monitor (``monitor.run_offline``) and through the ESC-style baseline
(``baseline.py``). A run is a skid when its rear axle slides: the true |α_r| = |atan((v_y − b·r)/v_x)|
exceeds 5° where |v_x| > 1 m/s (``SimRun.t_skid``); every other run is a non-skid ("stable") run, however
large its body sideslip (a slow full-lock turn reaches β ≈ 16° by geometry) or its front slip angle
(understeer). The catalogue: today's families (power-on oversteer, straight-line throttle, near-limit
bends, step steer, sine with dwell, μ drops), issue 13's everyday driving that is no skid (slow tight
turns, limit understeer, braking in a bend, racing lines, lift-offs that recover, reversing, standing with
spinning drive wheels, bumps and potholes) and its new skids (lift-off oversteer, power oversteer out of a
slow tight turn), and issue 24's roads that change under the car (dry → wet → ice on a straight and in a
bend, ice patches in a bend: ``road_changes``) and high-grip roads (μ 1.2–1.8, limit cornering and a racing
line that are no skid, and rear slides there: ``high_grip``). Each scenario is simulated once per simulator;
its sensors are drawn for every noise seed;
each seed is scored with φ told (the road's μ at t = 0, ``known``) and, on request, with φ left at its
default (``unknown``; road_friction samples dropped). Metrics:

- recall: skids with any flag; ``in time``: flagged before t_skid;
- lead: t_skid − first flag (s; negative when late), median and minimum over the flagged skids;
- ``pre-event``: skid runs flagged before the manoeuvre even started (a false alarm inside a skid run);
- false alarms: non-skid runs with any flag; flagged share: flagged cycles / cycles on non-skid runs;
- RMSE of the estimates against truth interpolated at the cycle times, over cycles with truth v_x > 2 m/s
  and |β| ≤ 20° (the spin after a skid is outside every estimator's scope): β, δ1 (both compared
  un-oriented, i.e. in REP-103 sign, so that the sign convention at ω_z ≈ 0 does not count as an error)
  and S_x where truth |S_x| < 0.5 (outside full wheel spin and locked wheels);
- lead share: each skid's lead / its reference lead (``RunResult.lead_share``), median and minimum;
- the friction estimate (the cycles' ``phi``, ``phi_std``) against the truth μ (``Truth.mu``) where the
  drive excites the tyres, the true |a| ≥ 0.5·μ·g for ≥ 0.5 s (``excitations``): |φ − μ| 1 s into each
  excitation, the share of excited cycles with μ within φ ± 2σ, and after each μ step (``mu_steps``) the
  time from its next excitation to |φ − μ| ≤ 0.1 (``friction_score``, ``Report.friction``).
"""

from __future__ import annotations

import csv
import math
import re
import statistics
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from skid_monitor.errors import UserError
from skid_monitor.sim.simulator import (
    G,
    Scenario,
    SensorSpec,
    SimRun,
    model_params,
    simulate,
    standard_power_oversteer,
    standard_steady_bend,
    understeer_gradient,
)

L_WB = 2.5789128  # m, wheelbase of the simulated car (CommonRoad vehicle 2)
KMH = 1 / 3.6


def _bend_delta(radius: float) -> float:
    return math.atan(L_WB / radius)


def _bend(name: str, kind: str, mu: float, v: float, ay_share: float, duration: float = 8.0,
          **kw: Any) -> Scenario:
    """Constant-speed bend with lateral acceleration ay_share·μ·g (steer ramp 0.5…1.5 s)."""
    radius = v * v / (ay_share * mu * G)
    d = _bend_delta(radius)
    return Scenario(name=name, kind=kind, duration=duration, v0=v, steer=((0.0, 0.0), (0.5, 0.0), (1.5, d)),
                    mu=((0.0, mu),), t_event=0.5,
                    description=f"{v / KMH:.0f} km/h, R={radius:.0f} m, a_y≈{ay_share:.2f}·μg, μ={mu:g}", **kw)


def power_oversteer(mu: float, throttle: float | None = None, v: float = 12.0, ay_share: float = 0.5,
                    name: str | None = None) -> Scenario:
    """``sim.standard_power_oversteer``: bend at ay_share·μ·g, throttle (default full) at t = 3 s."""
    sc = standard_power_oversteer(mu=mu, v=v, ay_share=ay_share, throttle=throttle)
    return replace(sc, name=name) if name else sc


SECOND_GEAR_ACCEL = 4.3  # m/s², 320i: 200 N·m · 2.3 · 3.9 · 0.9 / 0.344 m / 1093 kg


def straight_throttle(mu: float, v: float = 8.0, wobble_deg: float = 0.0) -> Scenario:
    """Straight line, full throttle in second gear from t = 1 s for 3 s. ``wobble_deg``: the driver's
    small steering corrections (road-wheel amplitude, 0.5 Hz); 0 holds the wheel dead straight."""
    A = math.radians(wobble_deg)
    steer = tuple((t, A * math.sin(2 * math.pi * 0.5 * t)) for t in np.arange(0.0, 6.01, 0.05)) if A else ((0.0, 0.0),)
    tag = f"_wobble{wobble_deg:g}deg" if A else ""
    return Scenario(name=f"straight_throttle_mu{mu:g}{tag}", kind="straight_throttle", duration=5.0, v0=v,
                    steer=steer, mu=((0.0, mu),), accel=((1.0, 0.0), (1.2, 6.0), (4.0, 6.0), (4.2, 0.0)),
                    hold_until=1.0, t_event=1.0, a_drive_max=SECOND_GEAR_ACCEL,
                    description=f"from {v / KMH:.0f} km/h, full throttle (2nd gear) 3 s, μ={mu:g}"
                                + (f", ±{wobble_deg:g}° steering" if A else ""))


def step_steer(mu: float, amp_deg: float, v: float = 80 * KMH) -> Scenario:
    """Step steer (ISO 7401 style, 0.15 s ramp) at t = 1 s, throttle released, 5 s."""
    d = math.radians(amp_deg)
    return Scenario(name=f"step_steer_mu{mu:g}_{amp_deg:g}deg", kind="step_steer", duration=5.0, v0=v,
                    steer=((0.0, 0.0), (1.0, 0.0), (1.15, d)), mu=((0.0, mu),), hold_until=1.0, t_event=1.0,
                    description=f"{v / KMH:.0f} km/h, {amp_deg:g}° road-wheel step, μ={mu:g}")


def sine_with_dwell(amp_deg: float, mu: float = 0.9, v: float = 80 * KMH, freq: float = 0.7,
                    dwell: float = 0.5) -> Scenario:
    """FMVSS 126 sine with dwell at road-wheel amplitude amp_deg: 0.7 Hz sine, 500 ms dwell at the
    second peak, coasting (throttle released) from the start of the manoeuvre at t = 1 s."""
    A = math.radians(amp_deg)
    t0, T = 1.0, 1.0 / freq
    knots: list[tuple[float, float]] = [(0.0, 0.0)]
    for x in np.linspace(0.0, 0.75, 61):
        knots.append((t0 + x * T, A * math.sin(2 * math.pi * x)))
    t_d = t0 + 0.75 * T + dwell
    for x in np.linspace(0.75, 1.0, 21):
        knots.append((t_d + (x - 0.75) * T, A * math.sin(2 * math.pi * x)))
    desc = f"{v / KMH:.0f} km/h, {amp_deg:g}° road-wheel, {freq:g} Hz, {dwell * 1e3:.0f} ms dwell, μ={mu:g}"
    return Scenario(name=f"sine_dwell_mu{mu:g}_{amp_deg:g}deg", kind="sine_with_dwell",
                    duration=t_d + 0.25 * T + 2.0, v0=v, steer=tuple(knots), mu=((0.0, mu),), hold_until=t0,
                    t_event=t0, description=desc)


def mu_drop(mu_hi: float, mu_lo: float, v: float = 15.0, ay_share: float = 0.5, informed: bool = False) -> Scenario:
    """Bend at ay_share·μ_hi·g with the speed held; at t = 3.5 s the road drops to μ_lo over 0.05 s
    (ice patch). ``informed``: the true μ is published as road_friction (else phi = μ_hi)."""
    sc = _bend("", "mu_drop", mu_hi, v, ay_share, duration=7.0)
    t = 3.5
    tag = "_informed" if informed else ""
    return Scenario(name=f"mu_drop_{mu_hi:g}_to_{mu_lo:g}{tag}", kind="mu_drop", duration=7.0, v0=v,
                    steer=sc.steer, mu=((0.0, mu_hi), (t, mu_hi), (t + 0.05, mu_lo)), t_event=t,
                    friction_topic=informed, description=sc.description + f", μ → {mu_lo:g} at {t:g} s")


# --- everyday driving that is no skid (issue 13): geometry, understeer, limit driving without a rear slide


def tight_turn(name: str, v: float, delta: float, mu: float, hold: float, ramp: float = 0.5,
               kind: str = "tight_turn", duration: float | None = None) -> Scenario:
    """A slow tight turn (U-turn, parking): at t = 0.5 s the wheel goes to road-wheel angle ``delta`` over
    ``ramp`` s, holds for ``hold`` s and comes back; speed held at ``v``. β is large by geometry alone
    (atan(b·tan δ / L)), the rear axle does not slide."""
    t1 = 0.5 + ramp
    t2 = t1 + hold
    steer = ((0.0, 0.0), (0.5, 0.0), (t1, delta), (t2, delta), (t2 + ramp, 0.0))
    return Scenario(name=name, kind=kind, duration=duration or t2 + ramp + 1.0, v0=v, steer=steer,
                    mu=((0.0, mu),), t_event=0.5,
                    description=f"{v / KMH:.0f} km/h, road-wheel {delta:.2f} rad for {hold:g} s, μ={mu:g}")


def parking(mu: float, v: float = 3.0) -> Scenario:
    """Parking-lot manoeuvre at walking pace: full left lock, then full right lock (S), speed held."""
    d = 0.6
    steer = ((0.0, 0.0), (0.5, 0.0), (1.0, d), (3.0, d), (3.8, -d), (5.8, -d), (6.3, 0.0))
    return Scenario(name=f"parking_S_mu{mu:g}", kind="tight_turn", duration=7.5, v0=v, steer=steer, mu=((0.0, mu),),
                    t_event=0.5, description=f"{v / KMH:.0f} km/h, ±{d:g} rad road-wheel S, μ={mu:g}")


def roundabout(mu: float, v: float = 8.0, radius: float = 14.0) -> Scenario:
    """Roundabout: deflect right, three quarters round to the left at R = ``radius``, exit right."""
    d = _bend_delta(radius)
    t_round = 1.5 * math.pi * radius / v
    t1 = 2.0 + t_round
    steer = ((0.0, 0.0), (0.5, 0.0), (0.9, -0.12), (1.4, -0.12), (2.0, d), (t1, d), (t1 + 0.5, -0.12),
             (t1 + 1.0, -0.12), (t1 + 1.4, 0.0))
    return Scenario(name=f"roundabout_mu{mu:g}_v{v:g}", kind="tight_turn", duration=t1 + 2.5, v0=v, steer=steer,
                    mu=((0.0, mu),), t_event=0.5,
                    description=f"{v / KMH:.0f} km/h, R={radius:g} m, a_y≈{v * v / radius / G:.2f} g, μ={mu:g}")


def limit_understeer(mu: float, ramp: float, v: float = 15.0, delta: float = 0.2) -> Scenario:
    """Front plowing: a turn-in to road-wheel ``delta`` at t = 1 s over ``ramp`` s, far beyond what μ
    can carry (kinematic a_y = v²·tan δ / L); throttle released at the turn-in (coasting). The front
    axle saturates, the rear does not slide."""
    tag = "brisk" if ramp <= 0.3 else "slow"
    return Scenario(name=f"understeer_{tag}_mu{mu:g}", kind="limit_understeer", duration=5.0, v0=v,
                    steer=((0.0, 0.0), (1.0, 0.0), (1.0 + ramp, delta)), mu=((0.0, mu),), hold_until=1.0,
                    t_event=1.0, description=f"{v / KMH:.0f} km/h, turn-in to {delta:g} rad in {ramp:g} s, μ={mu:g}")


def braking_in_bend(mu: float, decel_share: float = 0.4, v: float = 15.0, ay_share: float = 0.5) -> Scenario:
    """Bend at ay_share·μ·g; at t = 3 s the driver brakes at decel_share·μ·g for 1.5 s (brake balance of the
    car), keeping the steering."""
    sc = _bend("", "braking_in_bend", mu, v, ay_share, duration=6.5)
    a = -decel_share * mu * G
    return replace(sc, name=f"braking_in_bend_mu{mu:g}", accel=((3.0, 0.0), (3.2, a), (4.5, a), (4.7, 0.0)),
                   hold_until=3.0, t_event=3.0, description=sc.description + f", braking {a:.1f} m/s² at 3 s")


def racing_line(mu: float, ay_share: float, v: float | None = None) -> Scenario:
    """A racing line: left-right-left bends at ay_share·μ·g (0.8…0.95), speed held, 1 s transitions."""
    v = (15.0 if mu < 0.6 else 20.0) if v is None else v
    d = _bend_delta(v * v / (ay_share * mu * G))
    steer = ((0.0, 0.0), (0.5, 0.0), (1.5, d), (3.5, d), (4.5, -d), (6.5, -d), (7.5, d), (9.5, d), (10.5, 0.0))
    return Scenario(name=f"racing_line_mu{mu:g}_{ay_share:g}g", kind="racing_line", duration=11.5, v0=v, steer=steer,
                    mu=((0.0, mu),), t_event=0.5,
                    description=f"{v / KMH:.0f} km/h, esses at a_y≈{ay_share:.2f}·μg, μ={mu:g}")


def lift_off(mu: float, ay_share: float, decel: float, v: float = 15.0, kind: str = "lift_off_recovers",
             name: str | None = None) -> Scenario:
    """Bend at ay_share·μ·g, speed held; at t = 3 s the driver lifts: engine braking ``decel`` m/s² on the
    rear wheels (``brake_front = 0``) for 1.5 s, steering kept. Below the limit the car tucks in and
    recovers; at the limit the unloaded rear axle lets go (``lift_off_oversteer``)."""
    sc = _bend("", kind, mu, v, ay_share, duration=6.5)
    a = -abs(decel)
    return replace(sc, name=name or f"{kind}_mu{mu:g}", accel=((3.0, 0.0), (3.15, a), (4.5, a), (4.6, 0.0)),
                   hold_until=3.0, t_event=3.0, brake_front=0.0,
                   description=sc.description + f", lift-off {a:.1f} m/s² (engine braking) at 3 s")


def tight_power_oversteer(mu: float, v: float = 7.0, delta: float = 0.3, throttle: float | None = None,
                          ramp: float = 1.0) -> Scenario:
    """Power oversteer out of a slow tight turn: road-wheel ``delta`` at ``v``, from t = 3 s the throttle
    squeezed over ``ramp`` s to full (first gear, the model's power-shaped limit), steering kept: the rear
    wheels spin up and the tail comes out."""
    p = model_params()
    a = p.longitudinal.a_max * p.longitudinal.v_switch / v if throttle is None else throttle
    t_on = 3.0
    return Scenario(name=f"tight_power_oversteer_mu{mu:g}_v{v:g}", kind="tight_power_oversteer", duration=5.0, v0=v,
                    steer=((0.0, 0.0), (0.5, 0.0), (1.2, delta)), mu=((0.0, mu),),
                    accel=((t_on, 0.0), (t_on + ramp, a)), hold_until=t_on, t_event=t_on,
                    description=f"{v / KMH:.0f} km/h, road-wheel {delta:g} rad, full throttle at {t_on:g} s, μ={mu:g}")


def reversing(name: str, speed: float, delta: float, mu: float = 0.9, duration: float = 6.0) -> Scenario:
    """Reversing at ``speed`` (m/s, negative) with road-wheel ``delta`` from t = 1 s (kinematic: rolling
    without slip; the wheel-speed sensors see the speed's magnitude)."""
    steer = ((0.0, 0.0), (1.0, 0.0), (1.6, delta))
    return Scenario(name=name, kind="reversing", duration=duration, v0=0.0, steer=steer, mu=((0.0, mu),),
                    motion="kinematic", speed=((0.0, 0.0), (1.0, speed)), t_event=0.0,
                    description=f"reversing at {-speed / KMH:.0f} km/h, road-wheel {delta:g} rad, μ={mu:g}")


def standing_spin(name: str, spin: float, split: float = 0.0, mu: float = 0.9, delta: float = 0.0) -> Scenario:
    """The car standing while its rear wheels spin up to ``spin`` m/s (circumferential) from t = 1 s over
    2 s: on a lift (split 0), or stuck with one wheel on ice (split 1: an open differential turns that
    wheel at twice the mean, the other stands)."""
    return Scenario(name=name, kind="standing_spin", duration=6.0, v0=0.0, steer=((0.0, delta),), mu=((0.0, mu),),
                    motion="standing", rear_spin=((0.0, 0.0), (1.0, 0.0), (3.0, spin), (5.0, spin), (5.5, 0.0)),
                    spin_split=split, t_event=1.0,
                    description=f"standing, rear wheels at {spin / KMH:.0f} km/h (split {split:g}), μ={mu:g}")


def bumps(name: str, mu: float, v: float, spikes: tuple[tuple[float, int, float, float], ...],
          radius: float | None = None) -> Scenario:
    """Bumps and potholes: wheel-speed spikes (``Scenario.wheel_spikes``) on a straight or a gentle bend."""
    if radius is None:
        sc = Scenario(name=name, kind="bumps", duration=6.0, v0=v, steer=((0.0, 0.0),), mu=((0.0, mu),))
    else:
        sc = replace(_bend(name, "bumps", mu, v, v * v / (radius * mu * G), duration=6.0), name=name)
    return replace(sc, wheel_spikes=spikes, t_event=min(s[0] for s in spikes),
                   description=f"{v / KMH:.0f} km/h, {len(spikes)} wheel-speed spikes, μ={mu:g}"
                               + (f", R={radius:g} m" if radius else ""))



# --- issue 24: the road changes under the car, and high-grip roads (racing tyres); φ never told in the pass
# that scores the friction estimate. Both models give every tyre the same μ (one tyre parameter set), so a
# μ change is in time: a patch edge is crossed in the wheelbase's transit time L / v (front and rear axle
# on different μ for that moment is the one thing not modelled), and there is no split μ (left ≠ right).


def _edge(v: float) -> float:
    """s, the time a patch edge takes to pass under the car: the wheelbase at speed ``v`` (at least 50 ms)."""
    return max(0.05, L_WB / v)


def _mu_path(v: float, segments: Sequence[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """μ knots from (t_start, μ) segments: each change ramps over the edge time ``_edge(v)``."""
    knots: list[tuple[float, float]] = [(0.0, segments[0][1])]
    for t, mu in segments[1:]:
        knots += [(t, knots[-1][1]), (t + _edge(v), mu)]
    return tuple(knots)


def _mu_text(segments: Sequence[tuple[float, float]]) -> str:
    return "μ " + " → ".join(f"{mu:g}" + (f" at {t:g} s" if t > 0 else "") for t, mu in segments)


def road_change_straight(segments: Sequence[tuple[float, float]], wobble_deg: float = 0.3, v: float = 10.0,
                         name: str | None = None) -> Scenario:
    """A straight whose μ changes under the car (``segments``: (t_start s, μ), e.g. dry → wet → ice), with
    the driver's small steering corrections (``wobble_deg`` road-wheel, 0.5 Hz): hard acceleration on the
    dry stretch (5 m/s² from 1 s to 2.5 s), coasting, then 3.2 m/s² from 3.5 s on (within the wet road's
    grip) kept as the road turns to ice: the rear wheels spin up. ``t_event``: the last change (the ice;
    the hard acceleration on the dry stretch slips the rear tyres too, which is no sign of this slide)."""
    A = math.radians(wobble_deg)
    steer = tuple((t, A * math.sin(2 * math.pi * 0.5 * t)) for t in np.arange(0.0, 8.01, 0.05)) if A else ((0.0, 0.0),)
    accel = ((1.0, 0.0), (1.2, 5.0), (2.5, 5.0), (2.7, 0.0), (3.5, 0.0), (3.7, 3.2))
    mu = _mu_path(v, segments)
    return Scenario(name=name or "road_change_straight_" + "_".join(f"{m:g}" for _, m in segments),
                    kind="road_change", duration=7.0, v0=v, steer=steer, mu=mu, accel=accel, hold_until=1.0,
                    t_event=segments[-1][0], description=f"straight from {v / KMH:.0f} km/h, throttle 5 then 3.2 m/s², "
                    + _mu_text(segments) + (f", ±{wobble_deg:g}° steering" if A else ""))


def road_change_bend(segments: Sequence[tuple[float, float]], ay: float, v: float = 15.0, duration: float = 7.0,
                     kind: str = "road_change", name: str | None = None) -> Scenario:
    """A bend at lateral acceleration ``ay`` m/s² (speed held) whose μ changes under the car (``segments``:
    (t_start s, μ); each edge ramps over the wheelbase's transit time): dry → wet → ice, or an ice patch
    (μ drops for a stretch and comes back)."""
    radius = v * v / ay
    d = _bend_delta(radius)
    mu = _mu_path(v, segments)
    tag = "_".join(f"{m:g}" for _, m in segments)
    return Scenario(name=name or f"{kind}_bend_{tag}", kind=kind, duration=duration, v0=v,
                    steer=((0.0, 0.0), (0.5, 0.0), (1.5, d)), mu=mu, t_event=segments[1][0],
                    description=f"{v / KMH:.0f} km/h, R={radius:.0f} m, a_y={ay / G:.2f} g, " + _mu_text(segments))


def road_changes() -> list[Scenario]:
    """Issue 24's roads that change under the car: dry → wet → ice on a straight with throttle and in a
    bend, dry → wet in a bend, ice patches in a bend (a short one the car rides out, a long one)."""
    return [
        road_change_straight(((0.0, 1.0), (3.0, 0.6), (5.0, 0.15))),
        road_change_bend(((0.0, 1.0), (3.0, 0.7), (5.0, 0.3)), ay=0.52 * G),
        road_change_bend(((0.0, 1.0), (3.5, 0.7)), ay=0.52 * G),
        road_change_bend(((0.0, 0.9), (3.0, 0.35), (3.4, 0.9)), ay=0.45 * G, kind="ice_patch",
                         name="ice_patch_bend_short"),
        road_change_bend(((0.0, 0.9), (3.0, 0.35), (4.5, 0.9)), ay=0.45 * G, kind="ice_patch",
                         name="ice_patch_bend_long"),
    ]


def high_grip() -> list[Scenario]:
    """Issue 24's high-grip roads (racing tyres, μ 1.2–1.8): limit cornering and a racing line without a
    rear slide, and rear slides there: power-on oversteer out of a tight bend at 8 m/s, a sine with dwell,
    a lift-off (engine braking 5 m/s²: the single-track car's rear lets go, the multi-body car's does not).
    All stay at ≤ 0.9 g before their slide: the multi-body model has no wheel lift, and above ~0.9 g its
    inner wheels unload until they spin up unphysically (``multibody`` notes ``t_front_overspeed``); its
    rear also lets go from ~0.7·μg on such tyres (lateral load transfer), the single-track car's near μg."""
    return [
        _bend("high_grip_limit_mu1.2", "high_grip_limit", 1.2, 20.0, 0.7, duration=7.0),
        _bend("high_grip_limit_mu1.5", "high_grip_limit", 1.5, 20.0, 0.6, duration=7.0),
        _bend("high_grip_limit_mu1.8", "high_grip_limit", 1.8, 20.0, 0.5, duration=7.0),
        replace(racing_line(1.5, 0.55, v=20.0), kind="high_grip_limit"),
        replace(power_oversteer(1.2, v=8.0, ay_share=0.7, name="high_grip_power_oversteer_mu1.2"),
                kind="high_grip_slide"),
        replace(sine_with_dwell(4.0, mu=1.2), name="high_grip_sine_dwell_mu1.2_4deg", kind="high_grip_slide"),
        lift_off(1.5, 0.55, 5.0, v=20.0, kind="high_grip_slide", name="high_grip_lift_off_mu1.5"),
    ]


SENSOR_MODELS: dict[str, SensorSpec] = {
    "realistic": SensorSpec(),
    "no-roll": SensorSpec(roll_gradient=0.0, pitch_gradient=0.0),
    "ideal": SensorSpec.ideal(),
}


def catalogue() -> list[Scenario]:
    """The benchmark's manoeuvres (≥ 30, both classes; labels come from the simulation, not from here)."""
    out: list[Scenario] = []
    for mu in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9):
        out.append(power_oversteer(mu))
    for mu in (0.3, 0.6, 0.9):
        out.append(power_oversteer(mu).mirrored())
    for mu in (0.3, 0.6):  # gentle throttle in the bend: demanding but the rear keeps grip
        out.append(power_oversteer(mu, throttle=0.15 * mu * G, name=f"power_gentle_mu{mu:g}"))
    for mu in (0.2, 0.4, 0.6, 0.9):
        out.append(straight_throttle(mu))
    for mu in (0.2, 0.9):
        out.append(straight_throttle(mu, wobble_deg=0.3))
    for mu in (0.3, 0.5, 0.7, 0.9):
        out.append(_bend(f"near_limit_mu{mu:g}", "near_limit", mu, 15.0 if mu < 0.6 else 20.0, 0.85))
    out.append(_bend("near_limit_mu0.5_right", "near_limit", 0.5, 15.0, 0.85).mirrored(""))
    out.append(standard_steady_bend())
    for mu, amp in ((0.9, 2.0), (0.9, 6.0), (0.5, 1.5), (0.5, 5.0)):
        out.append(step_steer(mu, amp))
    for amp in (1.0, 2.0, 4.0, 6.0, 9.0, 12.0):
        out.append(sine_with_dwell(amp))
    for amp in (1.0, 4.0):
        out.append(sine_with_dwell(amp, mu=0.5))
    out.append(mu_drop(0.8, 0.3))
    out.append(mu_drop(0.8, 0.3, informed=True))
    out.append(mu_drop(0.8, 0.6))
    out.append(mu_drop(0.6, 0.2, v=12.0))
    out += everyday_driving()
    out += rear_skids()
    out += road_changes()
    out += high_grip()
    return out


def everyday_driving() -> list[Scenario]:
    """Issue 13's non-skid families: slow tight turns, limit understeer, braking in a bend, racing lines,
    lift-offs that recover, reversing, standing with spinning drive wheels, bumps and potholes."""
    out: list[Scenario] = []
    L = L_WB
    for v, mu in ((5.0, 0.5), (6.0, 0.5), (7.0, 0.5), (6.0, 0.9)):  # U-turns at 0.45 rad road-wheel (issue 13)
        out.append(tight_turn(f"u_turn_v{v:g}_mu{mu:g}", v, 0.45, mu, hold=math.pi * L / math.tan(0.45) / v))
    out.append(tight_turn("u_turn_v5_mu0.5_right", 5.0, -0.45, 0.5, hold=math.pi * L / math.tan(0.45) / 5.0))
    out.append(tight_turn("full_lock_circle_v3_mu0.9", 3.0, 0.6, 0.9, hold=6.0))
    out.append(tight_turn("full_lock_circle_v4_mu0.3", 4.0, 0.6, 0.3, hold=6.0))
    for mu in (0.9, 0.4):
        out.append(parking(mu))
    out.append(roundabout(0.9))
    out.append(roundabout(0.5, v=7.0))
    # limit understeer, front plowing: the μ 0.3 / 15 m/s / 0.2 rad; on grippier roads a bigger turn-in
    for mu, v, d in ((0.2, 15.0, 0.2), (0.3, 15.0, 0.2), (0.5, 15.0, 0.2), (0.7, 15.0, 0.3), (0.9, 15.0, 0.4)):
        out.append(limit_understeer(mu, 0.2, v=v, delta=d))
    for mu, v, d in ((0.2, 15.0, 0.2), (0.3, 15.0, 0.2), (0.5, 15.0, 0.2), (0.7, 12.0, 0.35), (0.9, 12.0, 0.45)):
        out.append(limit_understeer(mu, 1.5, v=v, delta=d))
    out.append(limit_understeer(0.3, 0.2).mirrored())
    for mu in (0.4, 0.7, 0.9):
        out.append(braking_in_bend(mu))
    for mu, share in ((0.9, 0.8), (0.9, 0.9), (0.9, 0.95), (0.6, 0.9), (0.4, 0.95)):
        out.append(racing_line(mu, share))
    for mu, share, decel in ((0.5, 0.6, 1.0), (0.9, 0.6, 1.5), (0.9, 0.7, 2.0)):
        out.append(lift_off(mu, share, decel, name=f"lift_off_recovers_mu{mu:g}_{share:g}g"))
    out.append(reversing("reverse_full_lock", -2.0, 0.55))
    out.append(reversing("reverse_straight", -3.0, 0.0))
    out.append(reversing("reverse_half_lock_mu0.3", -2.5, -0.3, mu=0.3))
    out.append(standing_spin("standing_on_lift", 10.0))
    out.append(standing_spin("stuck_both_wheels_snow", 5.0, mu=0.15, delta=0.2))
    out.append(standing_spin("stuck_one_wheel_on_ice", 4.0, split=1.0, mu=0.1))
    out.append(bumps("pothole_straight", 0.9, 20.0, ((2.0, 0, -0.3, 0.04), (2.02, 2, -0.3, 0.04), (2.0, 1, 0.2, 0.03))))
    out.append(bumps("bumps_in_bend_mu0.6", 0.6, 15.0, ((3.0, 3, -0.5, 0.03), (3.5, 1, 0.4, 0.05), (4.0, 2, 0.5, 0.04)),
                     radius=60.0))
    out.append(bumps("rough_road_mu0.4", 0.4, 12.0, tuple((1.0 + 0.37 * k, k % 4, 0.25 * (-1) ** k, 0.03)
                                                         for k in range(12)), radius=80.0))
    return out


def rear_skids() -> list[Scenario]:
    """Issue 13's new skid families: lift-off oversteer at the limit, power oversteer out of a slow tight turn."""
    out: list[Scenario] = []
    # on μ 0.9 the multi-body car's load transfer keeps the rear at 15 m/s, so the grippy lift-offs are faster
    # engine braking of 1–2 m/s² (brake torque on the rear wheels in the models; harder locks them on low μ)
    for mu, share, decel, v in ((0.4, 0.9, 1.0, 15.0), (0.6, 0.9, 1.5, 15.0), (0.9, 0.95, 1.5, 15.0),
                                (0.9, 0.85, 2.0, 20.0), (0.9, 0.9, 2.0, 20.0)):
        out.append(lift_off(mu, share, decel, v=v, kind="lift_off_oversteer",
                            name=f"lift_off_oversteer_mu{mu:g}_{share:g}g_v{v:g}"))
    out.append(out[1].mirrored())
    for mu, v, d in ((0.3, 6.0, 0.3), (0.5, 7.0, 0.3), (0.7, 7.0, 0.3), (0.9, 8.0, 0.3), (0.9, 7.0, 0.35),
                     (0.5, 5.0, 0.45)):
        out.append(tight_power_oversteer(mu, v=v, delta=d))
    return out


# ----------------------------------------------------------------------------------------------------
# Evaluation

Runner = Callable[[list, Mapping[str, Any]], Iterable[Any]]
RMSE_V_MIN = 2.0  # m/s, truth v_x above which estimates are scored
RMSE_BETA_MAX = math.radians(20.0)  # truth |β| up to which estimates are scored
RMSE_SX_MAX = 0.5  # truth |S_x| below which S_x is scored (outside full wheel spin or a locked wheel)
SIMULATORS = ("std", "mb")  # vehicle_dynamics_std (single-track drift) and vehicle_dynamics_mb (multi-body)
PASSES = ("known", "unknown")  # phi = the road's μ at t = 0 (and road_friction where published), or the default


@dataclass
class RunResult:
    """One scenario's outcome for the monitor and the baseline (times in s, angles in rad)."""

    name: str
    kind: str
    skid: bool
    t_event: float
    t_beta5: float | None  # first |β| > 5° (reported; not the label)
    max_beta: float
    flag_monitor: float | None  # first time the monitor's flag was up
    flag_baseline: float | None
    share_monitor: float  # flagged cycles / cycles
    share_baseline: float
    pre_event_monitor: bool  # flagged before the manoeuvre started
    pre_event_baseline: bool
    sq_err: dict[str, tuple[float, int]] = field(default_factory=dict)  # name → (sum of squares, n)
    monitor_error: str = ""
    sim_cpu: float = 0.0
    monitor_cpu: float = 0.0
    t_skid: float | None = None  # truth: first |α_r| > 5° (the label; leads are measured to it)
    max_alpha_r: float = 0.0  # rad, max |α_r| where |v_x| > 1 m/s
    sim: str = "std"  # simulator: std or mb
    seed: int = 0  # the noise seed (the --seeds value, not the per-scenario one)
    phi: str = "known"  # "known": phi = the road's μ; "unknown": phi left at its default
    share_understeer: float = 0.0  # cycles with status understeer / cycles (informational)
    t_evidence: float | None = None  # truth: the slide's first sign after t_event (slide_evidence)
    friction: FrictionScore = field(default_factory=lambda: FrictionScore())  # φ against the truth μ

    def lead(self, detector: str) -> float | None:
        """t_skid − first flag (s); None when not a skid or never flagged."""
        t = self.flag_monitor if detector == "monitor" else self.flag_baseline
        if not self.skid or t is None or self.t_skid is None:
            return None
        return self.t_skid - t

    def rmse(self, name: str) -> float:
        s, n = self.sq_err.get(name, (0.0, 0))
        return math.sqrt(s / n) if n else math.nan

    def reference_lead(self) -> float | None:
        """t_skid − t_evidence (s): the lead of a detector that knew the truth and flagged at the slide's
        first sign (slide_evidence), a yardstick for the monitor's; None when not a skid."""
        if not self.skid or self.t_skid is None or self.t_evidence is None:
            return None
        return self.t_skid - self.t_evidence

    def lead_share(self) -> float | None:
        """The monitor's lead as a share of the reference lead (1 = as early as the truth's first sign of
        the slide); -inf when the skid was not flagged; a reference lead ≤ 0 (no sign before t_skid)
        counts 1 when flagged in time, else 0. None when not a skid."""
        ref = self.reference_lead()
        if ref is None:
            return None
        lead = self.lead("monitor")
        if lead is None:
            return -math.inf
        return lead / ref if ref > 0 else (1.0 if lead > 0 else 0.0)


# --- the friction estimate against the truth μ (issue 24)
EXCITE_SHARE = 0.5  # the drive excites the tyres where the true |a| ≥ this · μ·g ...
EXCITE_HOLD = 0.5  # s, ... held this long (within the RMSE scope: v_x > RMSE_V_MIN, |β| ≤ RMSE_BETA_MAX)
PHI_ERR_AT = 1.0  # s after an excitation starts, the error |φ − μ| is taken
PHI_ERR_TARGET = 0.1  # that error's target, and the band a μ step's estimate must reach
PHI_COVER_TARGET = 0.9  # share of excited cycles with the truth within φ ± 2σ
PHI_FOLLOW_TARGET = 1.5  # s from the next excitation after a μ step to |φ − μ| ≤ PHI_ERR_TARGET
MU_STEP_MIN = 0.1  # a change of the true μ by at least this is a μ step
LEAD_SHARE_TARGETS = (0.9, 0.5)  # the lead / the reference lead: median over the skids, and every skid
LEAD_DROP_MAX = 0.03  # s, the φ-unknown median lead at most this far below the φ-told one


@dataclass(frozen=True)
class FrictionScore:
    """One run's friction estimate against the truth μ. ``err_1s``: |φ − μ| ``PHI_ERR_AT`` s into each
    excitation; ``excited``/``covered``: cycles inside the excitations, and those with |φ − μ| ≤ 2·σ
    (σ = ``phi_std``; NaN counts as not covered); ``follow``: per scored μ step, s from its next
    excitation until |φ − μ| ≤ ``PHI_ERR_TARGET`` (inf: not while the new μ lasted; a step is scored
    when its new μ lasts at least ``PHI_FOLLOW_TARGET`` s from that excitation on)."""

    err_1s: tuple[float, ...] = ()
    excited: int = 0
    covered: int = 0
    follow: tuple[float, ...] = ()


def excitations(t: np.ndarray, a: np.ndarray, mu: np.ndarray, scope: np.ndarray | None = None
                ) -> list[tuple[float, float]]:
    """(start, end) s of each stretch where |a| ≥ EXCITE_SHARE·μ·g (and ``scope``) holds for at least
    EXCITE_HOLD s, on a uniform time grid ``t`` (a: the acceleration's magnitude, m/s²)."""
    on = np.asarray(a) >= EXCITE_SHARE * np.asarray(mu) * G
    if scope is not None:
        on &= scope
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    for i0, i1 in zip(edges[::2], edges[1::2], strict=True):
        if float(t[i1 - 1] - t[i0]) + dt >= EXCITE_HOLD - 1e-9:
            out.append((float(t[i0]), float(t[i1 - 1])))
    return out


def mu_steps(t: np.ndarray, mu: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) s of each change of ``mu`` by at least MU_STEP_MIN (a ramp between two flat stretches)."""
    ch = np.abs(np.diff(mu)) > 1e-12
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ch.astype(np.int8), [0]])))
    return [(float(t[i0]), float(t[i1])) for i0, i1 in zip(edges[::2], edges[1::2], strict=True)
            if abs(float(mu[i1]) - float(mu[i0])) >= MU_STEP_MIN]


def friction_score(tc: np.ndarray, phi: np.ndarray, phi_std: np.ndarray, t: np.ndarray, a: np.ndarray,
                   mu: np.ndarray, scope: np.ndarray | None = None) -> FrictionScore:
    """Score the per-cycle φ (cycle times ``tc``, σ ``phi_std``) against the truth μ on the grid ``t``
    with the true acceleration magnitude ``a`` (``FrictionScore``)."""
    if tc.size == 0 or t.size == 0:
        return FrictionScore()
    exc = excitations(t, a, mu, scope)
    err = np.abs(phi - np.interp(tc, t, mu))
    err_1s = []
    inside = np.zeros(tc.size, dtype=bool)
    for s, e in exc:
        k = int(np.searchsorted(tc, s + PHI_ERR_AT - 1e-9))
        if k < tc.size:
            err_1s.append(float(err[k]))
        inside |= (tc >= s) & (tc <= e)
    with np.errstate(invalid="ignore"):
        covered = inside & (err <= 2.0 * phi_std)
    follow = []
    steps = mu_steps(t, mu)
    for j, (_s0, s1) in enumerate(steps):
        w_end = steps[j + 1][0] if j + 1 < len(steps) else float(t[-1])
        nxt = [max(s, s1) for s, e in exc if e > s1]
        if not nxt or nxt[0] >= w_end:
            continue  # no excitation on the new μ: nothing to follow
        tx = nxt[0]
        if w_end - tx < PHI_FOLLOW_TARGET:
            continue  # the new μ does not last long enough after its excitation to tell
        m = (tc >= tx - 1e-9) & (tc <= w_end) & (err <= PHI_ERR_TARGET)
        follow.append(float(tc[m][0] - tx) if m.any() else math.inf)
    return FrictionScore(err_1s=tuple(err_1s), excited=int(inside.sum()), covered=int(covered.sum()),
                         follow=tuple(follow))


EVIDENCE_SLIP = 0.05  # the true rear slip |S_x| beyond this …
EVIDENCE_ANGLE = math.radians(1.0)  # … or the true |α_r| this far above its value at the manoeuvre's start


def slide_evidence(run: SimRun) -> float | None:
    """The first time (s) at or after the manoeuvre's start (``Scenario.t_event``) when the truth shows
    the rear axle starting to slide: its slip |S_x| beyond EVIDENCE_SLIP or its |α_r| EVIDENCE_ANGLE
    above the value it had at t_event. None for a run that is no skid. t_skid minus this is the lead
    of a detector that flagged the moment the slide shows in the true state: a yardstick, not a bound
    (other signs can come earlier: a lift-off unloads the rear axle before its slip angle grows, and
    the monitor's friction in use sees it). ``Report`` gives its median beside the monitor's."""
    if run.t_skid is None:
        return None
    T = run.truth
    t0 = run.scenario.t_event
    i0 = min(int(np.searchsorted(T.t, t0)), T.t.size - 1)
    a = np.abs(T.alpha_r)
    with np.errstate(invalid="ignore"):
        sign = (T.t >= t0) & ((np.abs(T.s_x) > EVIDENCE_SLIP) | (a > a[i0] + EVIDENCE_ANGLE))
    return float(T.t[sign][0]) if sign.any() else run.t_skid


@dataclass
class DetectorSummary:
    name: str
    n_skid: int
    detected: int
    in_time: int
    median_lead: float
    min_lead: float
    pre_event: int
    n_stable: int
    false_alarms: int
    flagged_share: float
    median_reference: float = math.nan  # median of the skids' RunResult.reference_lead (the same for every detector)


@dataclass
class FrictionSummary:
    """``Report.friction``: the friction estimate against the truth μ, pooled (NaN: nothing scored)."""

    n_excitations: int  # excitations scored PHI_ERR_AT s in
    err_max: float  # the largest |φ − μ| PHI_ERR_AT s into an excitation
    err_median: float
    err_ok: int  # excitations with that error ≤ PHI_ERR_TARGET
    excited: int  # cycles inside excitations
    cover: float  # share of them with |φ − μ| ≤ 2σ
    n_steps: int  # μ steps scored
    follow_max: float  # s, the slowest follow (inf: one never followed)
    follow_ok: int  # steps followed within PHI_FOLLOW_TARGET


# The targets: (minimum median lead, s) per pass; every skid in time and no non-skid flagged in both.
MEDIAN_LEAD_TARGET = {"known": 0.3, "unknown": 0.25}
RMSE_TARGETS = {"beta": math.radians(0.5), "delta1": math.radians(0.5), "s_x": 0.02}


@dataclass
class Report:
    """All runs of one evaluation (any simulators, seeds and φ passes), with the summary metrics of
    README's scenario table."""

    runs: list[RunResult]

    def groups(self) -> list[tuple[str, str]]:
        """The (simulator, φ pass) pairs present, in SIMULATORS × PASSES order."""
        have = {(r.sim, r.phi) for r in self.runs}
        return [(s, p) for s in SIMULATORS for p in PASSES if (s, p) in have]

    def select(self, sim: str | None = None, phi: str | None = None) -> Report:
        """The runs of one simulator and/or φ pass."""
        return Report([r for r in self.runs if (sim is None or r.sim == sim) and (phi is None or r.phi == phi)])

    @property
    def seeds(self) -> list[int]:
        return sorted({r.seed for r in self.runs})

    def summary(self, detector: str) -> DetectorSummary:
        skids = [r for r in self.runs if r.skid]
        stable = [r for r in self.runs if not r.skid]
        leads = [x for x in (r.lead(detector) for r in skids) if x is not None]
        refs = [x for x in (r.reference_lead() for r in skids) if x is not None]
        flag = (lambda r: r.flag_monitor) if detector == "monitor" else (lambda r: r.flag_baseline)
        share = (lambda r: r.share_monitor) if detector == "monitor" else (lambda r: r.share_baseline)
        pre = (lambda r: r.pre_event_monitor) if detector == "monitor" else (lambda r: r.pre_event_baseline)
        return DetectorSummary(
            name=detector, n_skid=len(skids), detected=len(leads), in_time=sum(x > 0 for x in leads),
            median_lead=statistics.median(leads) if leads else math.nan,
            min_lead=min(leads) if leads else math.nan,
            pre_event=sum(bool(pre(r)) for r in skids), n_stable=len(stable),
            false_alarms=sum(flag(r) is not None for r in stable),
            flagged_share=(statistics.fmean(share(r) for r in stable) if stable else math.nan),
            median_reference=statistics.median(refs) if refs else math.nan,
        )

    def rmse(self, name: str) -> float:
        """Pooled RMSE of estimate ``name`` (beta, delta1, s_x) over all scored cycles of all runs."""
        s = sum(r.sq_err.get(name, (0.0, 0))[0] for r in self.runs)
        n = sum(r.sq_err.get(name, (0.0, 0))[1] for r in self.runs)
        return math.sqrt(s / n) if n else math.nan

    def lead_shares(self) -> list[float]:
        """The skids' monitor lead / reference lead (``RunResult.lead_share``; -inf: missed)."""
        return [x for x in (r.lead_share() for r in self.runs) if x is not None]

    def lead_drop(self) -> float:
        """s, the φ-told median lead minus the φ-unknown one, per simulator, the largest (NaN without both)."""
        drops = []
        for sim in SIMULATORS:
            known, unknown = self.select(sim, "known"), self.select(sim, "unknown")
            if known.runs and unknown.runs:
                drops.append(known.summary("monitor").median_lead - unknown.summary("monitor").median_lead)
        return max(drops) if drops else math.nan

    def friction(self) -> FrictionSummary:
        """The friction estimate's quality pooled over the runs (``FrictionScore``)."""
        err = [x for r in self.runs for x in r.friction.err_1s]
        fol = [x for r in self.runs for x in r.friction.follow]
        exc = sum(r.friction.excited for r in self.runs)
        cov = sum(r.friction.covered for r in self.runs)
        return FrictionSummary(
            n_excitations=len(err), err_max=max(err) if err else math.nan,
            err_median=statistics.median(err) if err else math.nan,
            err_ok=sum(x <= PHI_ERR_TARGET for x in err), excited=exc, cover=cov / exc if exc else math.nan,
            n_steps=len(fol), follow_max=max(fol) if fol else math.nan,
            follow_ok=sum(x <= PHI_FOLLOW_TARGET for x in fol))

    def targets(self) -> list[tuple[str, str, bool]]:
        """The issue's targets for the monitor on these runs: (target, measured, met). The median-lead
        target is that of the φ pass of the runs (300 ms told μ, 250 ms with φ unknown)."""
        m, b = self.summary("monitor"), self.summary("baseline")
        phis = {r.phi for r in self.runs}
        lead_min = MEDIAN_LEAD_TARGET["unknown" if phis == {"unknown"} else "known"]
        beta, d1, sx = (self.rmse(n) for n in ("beta", "delta1", "s_x"))
        return [
            ("every skid flagged before |α_r| = 5°", f"{m.in_time}/{m.n_skid}", m.in_time == m.n_skid),
            (f"median lead ≥ {1e3 * lead_min:.0f} ms", _ms(m.median_lead), m.median_lead >= lead_min),
            ("minimum lead > 0", _ms(m.min_lead), m.min_lead > 0),
            ("no non-skid run flagged", f"{m.false_alarms}/{m.n_stable}", m.false_alarms == 0),
            ("baseline beside it (median lead, non-skid flagged)", f"{_ms(b.median_lead)}, {b.false_alarms}", True),
            ("RMSE β ≤ 0.5°", f"{math.degrees(beta):.3f}°", math.degrees(beta) <= 0.5),
            ("RMSE δ1 ≤ 0.5°", f"{math.degrees(d1):.3f}°", math.degrees(d1) <= 0.5),
            ("RMSE S_x ≤ 0.02 (truth |S_x| < 0.5)", f"{sx:.4f}", sx <= 0.02),
            *self.friction_targets(),
        ]

    def friction_targets(self) -> list[tuple[str, str, bool]]:
        """Issue 24's targets: the lead against the reference lead and the friction estimate (nothing to
        score, e.g. no excitation: '–' and met)."""
        sh = self.lead_shares()
        med, lo = (statistics.median(sh), min(sh)) if sh else (math.nan, math.nan)
        f = self.friction()
        t_med, t_min = LEAD_SHARE_TARGETS
        return [
            (f"lead ≥ {100 * t_med:.0f} % of the reference lead, median", _pct(med), not sh or med >= t_med),
            (f"lead ≥ {100 * t_min:.0f} % of the reference lead, every skid", _pct(lo), not sh or lo >= t_min),
            (f"φ error ≤ {PHI_ERR_TARGET:g} {PHI_ERR_AT:g} s into an excitation, every one",
             f"max {_num(f.err_max, '.3f')} ({f.err_ok}/{f.n_excitations})",
             not f.n_excitations or f.err_ok == f.n_excitations),
            (f"truth within φ ± 2σ, ≥ {100 * PHI_COVER_TARGET:.0f} % of excited cycles",
             f"{_pct(f.cover)} of {f.excited}", not f.excited or f.cover >= PHI_COVER_TARGET),
            (f"after a μ step, |φ − μ| ≤ {PHI_ERR_TARGET:g} within {PHI_FOLLOW_TARGET:g} s of the next excitation",
             f"max {_secs(f.follow_max)} ({f.follow_ok}/{f.n_steps})", not f.n_steps or f.follow_ok == f.n_steps),
        ]

    @property
    def monitor_errors(self) -> list[str]:
        return [f"{r.name} ({r.sim}, seed {r.seed}, φ {r.phi}): {r.monitor_error}" for r in self.runs
                if r.monitor_error]

    def summary_rows(self) -> tuple[list[str], list[list[str]]]:
        """The side-by-side table: a monitor and a baseline column per simulator and φ pass (the baseline
        does not use φ: one column per simulator), seeds pooled (a run = scenario × seed)."""
        cols: list[tuple[str, Report, str]] = []
        for sim in SIMULATORS:
            for phi in PASSES:
                sub = self.select(sim, phi)
                if sub.runs:
                    cols.append((f"{sim} monitor" + (", φ unknown" if phi == "unknown" else ""), sub, "monitor"))
            sub = self.select(sim)
            if sub.runs:
                first = sub.select(phi=sub.runs[0].phi)
                cols.append((f"{sim} ESC baseline", first, "baseline"))
        head = [""] + [c[0] for c in cols] + ["target"]
        rows: list[list[str]] = []

        def row(label: str, fn: Callable[[Report, DetectorSummary, str], str], target: str) -> None:
            rows.append([label] + [fn(rep, rep.summary(det), det) for _, rep, det in cols] + [target])

        row("runs (scenario × seed): skids / non-skids", lambda r, s, d: f"{s.n_skid} / {s.n_stable}",
            "≥ 30 / ≥ 20 scenarios")
        row("skids flagged (recall)", lambda r, s, d: f"{s.detected}/{s.n_skid}", "all")
        row("flagged before \\|α_r\\| = 5°", lambda r, s, d: f"{s.in_time}/{s.n_skid}" + (
            _miss(s.in_time == s.n_skid) if d == "monitor" else ""), "all")
        row("lead, median", lambda r, s, d: _ms(s.median_lead) + (
            _miss(s.median_lead >= MEDIAN_LEAD_TARGET[r.runs[0].phi]) if d == "monitor" else ""),
            "≥ 300 ms (φ unknown: ≥ 250 ms)")
        row("reference: lead at the truth's first sign of the slide, median",
            lambda r, s, d: _ms(s.median_reference) if d == "monitor" else "", "")
        row("lead, minimum", lambda r, s, d: _ms(s.min_lead) + (_miss(s.min_lead > 0) if d == "monitor" else ""),
            "> 0")
        row("skids flagged already before the manoeuvre", lambda r, s, d: f"{s.pre_event}/{s.n_skid}", "")

        def share(r: Report, s: DetectorSummary, d: str) -> str:
            sh = r.lead_shares()
            if d != "monitor" or not sh:
                return ""
            med, lo = statistics.median(sh), min(sh)
            return (f"{_pct(med)}{_miss(med >= LEAD_SHARE_TARGETS[0])} / "
                    f"{_pct(lo)}{_miss(lo >= LEAD_SHARE_TARGETS[1])}")
        row("lead / reference lead: median / every skid (min)", share,
            f"≥ {100 * LEAD_SHARE_TARGETS[0]:.0f} % / ≥ {100 * LEAD_SHARE_TARGETS[1]:.0f} %")

        def drop(r: Report, s: DetectorSummary, d: str) -> str:
            if d != "monitor" or r.runs[0].phi != "unknown":
                return ""
            x = self.select(r.runs[0].sim).lead_drop()
            return "" if math.isnan(x) else _ms(x) + _miss(x <= LEAD_DROP_MAX)
        row("median lead below the φ-told one", drop, f"≤ {1e3 * LEAD_DROP_MAX:.0f} ms")

        def fr(kind: str) -> Callable[[Report, DetectorSummary, str], str]:
            def cell(r: Report, s: DetectorSummary, d: str) -> str:
                if d != "monitor":
                    return ""
                f = r.friction()
                if kind == "err":
                    return "" if not f.n_excitations else (
                        f"{f.err_max:.3f} ({f.err_ok}/{f.n_excitations})" + _miss(f.err_ok == f.n_excitations))
                if kind == "cover":
                    return "" if not f.excited else _pct(f.cover) + _miss(f.cover >= PHI_COVER_TARGET)
                return "" if not f.n_steps else (
                    f"{_secs(f.follow_max)} ({f.follow_ok}/{f.n_steps})" + _miss(f.follow_ok == f.n_steps))
            return cell
        row(f"φ error {PHI_ERR_AT:g} s into an excitation: max (within {PHI_ERR_TARGET:g})", fr("err"),
            f"≤ {PHI_ERR_TARGET:g}")
        row("truth μ within φ ± 2σ, excited cycles", fr("cover"), f"≥ {100 * PHI_COVER_TARGET:.0f} %")
        row(f"μ step: next excitation to \\|φ − μ\\| ≤ {PHI_ERR_TARGET:g}, max (within {PHI_FOLLOW_TARGET:g} s)",
            fr("follow"), f"≤ {PHI_FOLLOW_TARGET:g} s")
        row("non-skid runs flagged", lambda r, s, d: f"{s.false_alarms}/{s.n_stable}" + (
            _miss(s.false_alarms == 0) if d == "monitor" else ""), "0")
        for name, label, fmt in (("beta", "RMSE β", "deg"), ("delta1", "RMSE δ1", "deg"), ("s_x", "RMSE S_x", "")):
            def cell(r: Report, s: DetectorSummary, d: str, name: str = name, fmt: str = fmt) -> str:
                if d != "monitor":
                    return ""
                v = r.rmse(name)
                txt = f"{math.degrees(v):.3f}°" if fmt else f"{v:.4f}"
                return txt + _miss(v <= RMSE_TARGETS[name])
            row(label, cell, "≤ 0.5°" if fmt else "≤ 0.02")
        return head, rows

    def summary_markdown(self) -> str:
        """The side-by-side summary as a Markdown table (README's scenario table)."""
        head, rows = self.summary_rows()
        out = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        out += ["| " + " | ".join(re.sub(r"(?<!\w)-(?=\d)", "−", c) for c in row) + " |" for row in rows]
        return "\n".join(out)

    def table(self) -> str:
        """The benchmark table (plain text): the side-by-side summary, then one row per scenario."""
        groups = self.groups()
        names = list(dict.fromkeys(r.name for r in self.runs))
        n_skid = {sim: sum(1 for n in names if any(r.skid for r in self.runs if r.name == n and r.sim == sim))
                  for sim, _ in groups}
        seeds = self.seeds
        lines = [f"{len(names)} scenarios × {len(seeds)} seed(s) {','.join(map(str, seeds))}: "
                 + "; ".join(f"{sim}: {n_skid[sim]} skids (truth |α_r| > 5°), {len(names) - n_skid[sim]} non-skid"
                             for sim in dict.fromkeys(s for s, _ in groups)), ""]
        head, rows = self.summary_rows()
        widths = [max(len(x[i]) for x in [head, *rows]) for i in range(len(head))]
        lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
        lines.append("  ".join("-" * w for w in widths))
        for row in rows:
            lines.append("  ".join(c.replace("\\|", "|").ljust(w) for c, w in zip(row, widths, strict=True)))
        lines += ["", "(RMSE over cycles with truth v_x > 2 m/s and |β| ≤ 20°; S_x where truth |S_x| < 0.5; "
                  "MISS = the issue's target is not met)"]
        for sim, phi in groups:
            sub = self.select(sim, phi)
            lines += ["", f"targets ({sim}, φ {phi}):"]
            lines += [f"  {'met ' if ok else 'MISS'}  {name:52s} {val}" for name, val, ok in sub.targets()]
        lines += ["", self.scenario_table()]
        for e in self.monitor_errors:
            lines.append(f"monitor error: {e}")
        return "\n".join(lines)

    def scenario_table(self) -> str:
        """One row per scenario and simulator: the truth, and per φ pass the worst over the seeds (skid: the
        smallest lead in ms, '-' when a seed missed it; non-skid: the largest flagged share, '-' = never)."""
        groups = self.groups()
        phis = [p for p in PASSES if any(g[1] == p for g in groups)]
        head = (f"{'scenario':38s} {'sim':3s} {'truth':8s} {'t_skid':>6s} {'max α_r':>8s} {'max β':>6s} "
                + " ".join(f"{('mon ' + p)[:11]:>11s}" for p in phis) + f" {'baseline':>9s} {'β rmse':>7s} "
                f"{'δ1 rmse':>7s} {'Sx rmse':>7s} {'usteer':>6s} {'φ err':>5s}")
        lines = [head]
        for sim in dict.fromkeys(s for s, _ in groups):
            for name in dict.fromkeys(r.name for r in self.runs if r.sim == sim):
                rs = [r for r in self.runs if r.sim == sim and r.name == name]
                r0 = rs[0]
                cells = [_worst([r for r in rs if r.phi == p], "monitor") for p in phis]
                base = _worst([r for r in rs if r.phi == r0.phi], "baseline")
                sub = Report([r for r in rs if r.phi == r0.phi])
                lines.append(
                    f"{name:38s} {sim:3s} {'skid' if r0.skid else 'non-skid':8s} "
                    f"{'-' if r0.t_skid is None else f'{r0.t_skid:.2f}':>6s} {math.degrees(r0.max_alpha_r):7.1f}° "
                    f"{math.degrees(r0.max_beta):5.1f}° " + " ".join(f"{c:>11s}" for c in cells) + f" {base:>9s} "
                    f"{math.degrees(sub.rmse('beta')):6.2f}° {math.degrees(sub.rmse('delta1')):6.2f}° "
                    f"{sub.rmse('s_x'):7.4f} {100 * max(r.share_understeer for r in rs):5.0f}% "
                    f"{_num(Report([r for r in rs if r.phi == phis[-1]]).friction().err_max, '5.2f'):>5s}")
        lines.append("  (mon/baseline: skid → smallest lead over the seeds, t_skid − first flag in ms, '-' = missed "
                     "in a seed; non-skid → largest flagged share, '-' = never flagged; usteer: largest share of "
                     "cycles with status understeer; φ err: the largest |φ − μ| 1 s into an excitation, "
                     f"φ {phis[-1]})")
        return "\n".join(lines)

    def write_csv(self, path: str | Path) -> None:
        """One row per scenario, simulator, seed and φ pass."""
        cols = ["name", "kind", "truth", "t_event", "t_beta5", "max_beta_deg", "flag_monitor", "lead_monitor",
                "share_monitor", "pre_event_monitor", "flag_baseline", "lead_baseline", "share_baseline",
                "pre_event_baseline", "rmse_beta_deg", "rmse_delta1_deg", "rmse_s_x", "sim_cpu_s",
                "monitor_cpu_s", "monitor_error", "t_skid", "max_alpha_r_deg", "sim", "seed", "phi",
                "share_understeer", "t_evidence", "lead_share", "phi_err_1s_max", "phi_excitations",
                "phi_excited_cycles", "phi_within_2sigma", "phi_step_follow_max_s", "phi_steps"]
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(cols)
            for r in self.runs:
                fs = r.friction
                w.writerow([r.name, r.kind, "skid" if r.skid else "stable", r.t_event, _opt(r.t_beta5),
                            math.degrees(r.max_beta), _opt(r.flag_monitor), _opt(r.lead("monitor")),
                            r.share_monitor, int(r.pre_event_monitor), _opt(r.flag_baseline),
                            _opt(r.lead("baseline")), r.share_baseline, int(r.pre_event_baseline),
                            math.degrees(r.rmse("beta")), math.degrees(r.rmse("delta1")), r.rmse("s_x"),
                            round(r.sim_cpu, 4), round(r.monitor_cpu, 4), r.monitor_error, _opt(r.t_skid),
                            math.degrees(r.max_alpha_r), r.sim, r.seed, r.phi, r.share_understeer,
                            _opt(r.t_evidence), _opt(r.lead_share()), _opt(max(fs.err_1s, default=None)),
                            len(fs.err_1s), fs.excited, _opt(fs.covered / fs.excited if fs.excited else None),
                            _opt(max(fs.follow, default=None)), len(fs.follow)])


def _opt(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def _ms(x: float) -> str:
    return "-" if math.isnan(x) else f"{1e3 * x:.0f} ms"


def _pct(x: float) -> str:
    if math.isnan(x):
        return "–"
    return "missed" if x == -math.inf else f"{100 * x:.0f} %"


def _secs(x: float) -> str:
    if math.isnan(x):
        return "–"
    return "never" if math.isinf(x) else f"{x:.2f} s"


def _num(x: float, fmt: str) -> str:
    return "–" if math.isnan(x) else f"{x:{fmt}}"


def _miss(ok: bool) -> str:
    return "" if ok else " MISS"


def _worst(rs: list[RunResult], det: str) -> str:
    """Over the seeds: a skid's smallest lead (ms; '-' if any seed missed it), a non-skid's largest share."""
    if not rs:
        return ""
    if rs[0].skid:
        leads = [r.lead(det) for r in rs]
        return "-" if any(x is None for x in leads) else f"{1e3 * min(x for x in leads if x is not None):.0f}"
    flagged = [r for r in rs if (r.flag_monitor if det == "monitor" else r.flag_baseline) is not None]
    if not flagged:
        return "-"
    return f"{100 * max(r.share_monitor if det == 'monitor' else r.share_baseline for r in flagged):.1f}%"


def _default_runner(samples: list, params: Mapping[str, Any]) -> Iterable[Any]:
    from skid_monitor.core.monitor import run_offline

    return run_offline(samples, params)


def evaluate_run(run: SimRun, params_overrides: Mapping[str, Any] | None = None,
                 runner: Runner | None = None, phi_known: bool = True) -> RunResult:
    """Score one simulated run: the monitor (``runner``, default ``monitor.run_offline``) and the baseline.

    ``phi_known``: the monitor is told the road's μ at t = 0 as ``phi`` (and gets the run's road_friction
    samples, if any); False leaves ``phi`` at its default (or the override's) and drops road_friction."""
    import time

    from skid_monitor.core.params import validate
    from skid_monitor.core.samples import RoadFriction
    from skid_monitor.sim.baseline import yaw_rate_baseline

    sc = run.scenario
    base = run.params() if phi_known else dict(run.vehicle)
    params = validate({**base, **(params_overrides or {})})
    samples = run.samples if phi_known else [s for s in run.samples if not isinstance(s, RoadFriction)]
    runner = _default_runner if runner is None else runner
    cpu0 = time.process_time()
    err = ""
    try:
        results = list(runner(samples, params))
    except NotImplementedError:
        results, err = [], "monitor not implemented"
    monitor_cpu = time.process_time() - cpu0
    veh = run.vehicle
    tb, fb = yaw_rate_baseline(run.samples, float(veh["vehicle.wheelbase"]), float(veh["vehicle.wheel_radius"]),
                               understeer_gradient())

    t = np.array([r.t for r in results], dtype=float)
    flags = np.array([bool(r.skid_risk) for r in results], dtype=bool)
    usteer = np.array([getattr(r, "status", "") == "understeer" for r in results], dtype=bool)
    flag_m = float(t[flags][0]) if flags.any() else None
    flag_b = float(tb[fb][0]) if fb.any() else None
    sq: dict[str, tuple[float, int]] = {}
    if results:
        T = run.truth
        vx_t, beta_t = T.at("v_x", t), T.at("beta", t)
        r_t, vy_t, sx_t = T.at("r", t), T.at("v_y", t), T.at("s_x", t)
        a = float(veh["vehicle.a"])
        scored = (vx_t > RMSE_V_MIN) & (np.abs(beta_t) <= RMSE_BETA_MAX)
        beta_e = np.array([r.sideslip_angle for r in results], dtype=float)
        om_e = np.array([r.omega_z for r in results], dtype=float)
        d1_e = np.array([r.front_slip_angle for r in results], dtype=float)
        d1_raw_e = -np.where(om_e >= 0.0, 1.0, -1.0) * d1_e  # back to REP-103 sign: atan((v_y + a·r)/v_x)
        d1_raw_t = np.arctan((vy_t + a * r_t) / np.maximum(vx_t, 1e-3))
        sx_e = np.array([r.slip_ratio for r in results], dtype=float)
        for name, est, tru, extra in (("beta", beta_e, beta_t, None), ("delta1", d1_raw_e, d1_raw_t, None),
                                      ("s_x", sx_e, sx_t, np.abs(sx_t) < RMSE_SX_MAX)):
            m = scored & np.isfinite(est) & np.isfinite(tru)
            if extra is not None:
                m &= np.nan_to_num(extra, nan=False).astype(bool)
            d = est[m] - tru[m]
            sq[name] = (float(np.sum(d * d)), int(m.sum()))
        phi = np.array([r.phi for r in results], dtype=float)
        phi_std = np.array([getattr(r, "phi_std", math.nan) for r in results], dtype=float)
        scope = (T.v_x > RMSE_V_MIN) & (np.abs(T.beta) <= RMSE_BETA_MAX)
        friction = friction_score(t, phi, phi_std, T.t, np.hypot(T.a_x, T.a_y), T.mu, scope)
    else:
        friction = FrictionScore()
    return RunResult(
        name=sc.name, kind=sc.kind, skid=run.skid, t_event=sc.t_event, t_beta5=run.t_beta5, max_beta=run.max_beta,
        flag_monitor=flag_m, flag_baseline=flag_b,
        share_monitor=float(flags.mean()) if flags.size else 0.0,
        share_baseline=float(fb.mean()) if fb.size else 0.0,
        pre_event_monitor=flag_m is not None and flag_m < sc.t_event,
        pre_event_baseline=flag_b is not None and flag_b < sc.t_event,
        sq_err=sq, monitor_error=err, sim_cpu=run.cpu_seconds, monitor_cpu=monitor_cpu,
        t_skid=run.t_skid, max_alpha_r=run.max_alpha_r, sim=run.sim, seed=run.seed,
        phi="known" if phi_known else "unknown", share_understeer=float(usteer.mean()) if usteer.size else 0.0,
        t_evidence=slide_evidence(run), friction=friction)


def simulate_with(sim: str, sc: Scenario, seed: int = 0, sensors: SensorSpec | None = None) -> SimRun:
    """Simulate ``sc`` on simulator ``sim`` ("std": ``simulator.simulate``, "mb": ``multibody.simulate_mb``)."""
    if sim == "std":
        return simulate(sc, seed=seed, sensors=sensors)
    if sim == "mb":
        from skid_monitor.sim.multibody import simulate_mb

        return simulate_mb(sc, seed=seed, sensors=sensors)
    raise UserError(f"unknown simulator {sim!r} (choose from {', '.join(SIMULATORS)})")


Job = tuple[Scenario, Mapping[str, Any] | None, int, Runner | None, SensorSpec | None, str, tuple[int, ...],
            tuple[str, ...]]


def _one(job: Job) -> list[RunResult]:
    """One scenario on one simulator: simulated once, scored for every noise seed and φ pass."""
    sc, overrides, _, runner, sensors, sim, seeds, passes = job
    base = simulate_with(sim, sc, seed=scenario_seed(sc, seeds[0]), sensors=sensors)
    out = []
    for k, s in enumerate(seeds):
        run = base if k == 0 else base.reseeded(scenario_seed(sc, s))
        run = replace(run, seed=s)
        out += [evaluate_run(run, overrides, runner, phi_known=(p == "known")) for p in passes]
    return out


def scenario_seed(sc: Scenario, seed: int = 0) -> int:
    """The noise seed of a scenario: stable per name, so a subset gives the same runs as the full set."""
    import zlib

    return (zlib.crc32(sc.name.encode()) + 1_000_003 * seed) % 2**32


def evaluate(catalogue: Sequence[Scenario], params_overrides: Mapping[str, Any] | None = None, jobs: int = 1,
             seed: int = 0, runner: Runner | None = None, progress: Callable[[Any], None] | None = None,
             sensors: SensorSpec | None = None, *, sims: Sequence[str] = ("std",), seeds: Sequence[int] | None = None,
             passes: Sequence[str] = ("known",)) -> Report:
    """Simulate and score every scenario (``jobs`` processes); results keep the catalogue's order.

    ``params_overrides`` are monitor parameters on top of the simulated car's (``SimRun.params()``);
    ``runner(samples, params)`` replaces ``monitor.run_offline`` (must be picklable for jobs > 1);
    ``sensors`` replaces the default (realistic) sensor model. ``sims``: simulators ("std", "mb");
    ``seeds``: noise seeds (default ``(seed,)``), each scenario simulated once per simulator and its
    sensors drawn per seed; ``passes``: "known" (phi = the road's μ) and/or "unknown" (phi at its
    default). ``progress`` is called with each job's list of results (one scenario on one simulator).
    """
    if params_overrides:
        from skid_monitor.core.params import validate
        from skid_monitor.sim.simulator import vehicle_params

        # refuse a bad override before simulating anything, on top of the simulated car (as evaluate_run)
        validate({**vehicle_params(), **params_overrides})
    for s in sims:
        if s not in SIMULATORS:
            raise UserError(f"unknown simulator {s!r} (choose from {', '.join(SIMULATORS)})")
    for p in passes:
        if p not in PASSES:
            raise UserError(f"unknown φ pass {p!r} (choose from {', '.join(PASSES)})")
    seed_list = tuple(int(s) for s in (seeds if seeds else (seed,)))
    jobs_list: list[Job] = [(sc, params_overrides, scenario_seed(sc, seed_list[0]), runner, sensors, sim, seed_list,
                             tuple(passes)) for sim in sims for sc in catalogue]
    out: list[RunResult] = []
    if jobs <= 1 or len(jobs_list) <= 1:
        for j in jobs_list:
            res = _one(j)
            out.extend(res)
            if progress:
                progress(res)
        return Report(out)
    from skid_monitor.parallel import run_parallel  # Dask: one worker process per job

    done = run_parallel(_one, jobs_list, jobs, progress=progress)  # catches nothing: a failure is raised
    return Report([r for rs in done if isinstance(rs, list) for r in rs])
