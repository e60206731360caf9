"""The second truth simulator: CommonRoad's multi-body model ``vehicle_dynamics_mb`` with the same driver,
sensors and truth as ``sim.simulator``, so that the same scenario catalogue and evaluation apply.

Vehicle: CommonRoad vehicle 2 (BMW 320i, rear drive), the same parameter set as the single-track
simulator (``simulator.model_params``: the raised steering-rate limit, the zeroed asymmetric tyre terms,
μ by scaling the tyres' ``p_dx1``/``p_dy1``). The model has 29 states: a sprung body with roll and pitch
on compliant suspensions, two unsprung axles, vertical tyre springs (so the load moves between the four
wheels), and four wheels, each with its own spin state, slip and slip angle (Pacejka, combined slip).
It is integrated with ``scipy.integrate.solve_ivp`` (RK45, ``RTOL``/``ATOL``) with the driver inside the
right-hand side: the steering-rate controller, the PI speed controller (its integral is an extra
state), the scenario's acceleration command, the engine-power limit ``P_MAX`` at the rear wheels' speed
and the brake split ``Scenario.brake_front``. A run stops ``AFTER_SKID`` s (1.5 s) after its skid starts
(|α_r| > 5°, the terminal event of a first integration): a car spinning beyond that stiffens the model
and tells the benchmark nothing. It stops earlier when a wheel hub's longitudinal speed falls to
``HUB_MIN`` (a spinning car; the model divides by that speed): ``SimRun.notes["hub_stop"]`` is then 1.
Scenarios with ``motion`` ``kinematic`` or ``standing`` are the same kinematic runs as in
``sim.simulator`` (neither model reverses or spins its wheels at standstill).

Sensors: the wheel speeds are the model's four wheels (R_w·ω of each), the yaw rate, the road-wheel angle,
and the sprung body's accelerations; the accelerometer's gravity leakage comes from the model's own roll
and pitch angles (not from ``SensorSpec.roll_gradient``/``pitch_gradient``). Truth: v_x, v_y, r of the
sprung mass at its centre (the model's reference point), ω_r the mean of the rear wheels.

Limits: the model has no wheel lift: above ~0.9 g lateral its inner wheels unload until the tyre model
spins them up unphysically (an undriven front wheel at many times the road speed);
``SimRun.notes["t_front_overspeed"]`` is the first moment a front wheel turns ``OVERSPEED`` times faster
than the car moves (NaN if never), so a scenario can be checked to stay inside the model. The driver
recovery (``Scenario.recovery``) is not modelled here; the model's tyres are the
single-track model's (the same cornering stiffness per load), so the car is near neutral-steer here too,
with the understeer its lateral load transfer adds.

Needs the ``sim`` extra (commonroad-vehicle-models and scipy). API: ``simulate_mb(scenario, seed=0,
sensors=None) -> SimRun`` (``SimRun.sim == "mb"``).
"""

from __future__ import annotations

import functools
import math
import time

import numpy as np

from skid_monitor.errors import UserError
from skid_monitor.sim.simulator import (
    ALPHA_SKID,
    P_MAX,
    STEP,
    V_TRUTH_MIN,
    G,
    Scenario,
    SensorSpec,
    SimRun,
    Trace,
    _interp,
    _set_mu,
    check_scenario,
    finish_run,
    model_params,
    simulate_kinematic,
)

RTOL = 1e-5  # solve_ivp tolerances (RK45); states in SI
ATOL = 1e-6
MAX_STEP = 0.01  # s, so the piecewise-linear references' corners are not stepped over
AFTER_SKID = 1.5  # s the run goes on after its skid starts
HUB_MIN = 0.5  # m/s: a run ends when a wheel hub's speed falls to this (the model divides by it)
OVERSPEED = 1.5  # an undriven front wheel turning this much faster than the car moves: an unloaded wheel spun up
K_STEER, KP, KI, I_MAX = 25.0, 1.5, 0.5, 3.0  # the driver: as in sim.simulator

# indices into the mb state vector (vehiclemodels.vehicle_dynamics_mb)
_DELTA, _VX, _R, _ROLL, _PITCH, _VY = 2, 3, 5, 6, 8, 10
_W_LF, _W_RF, _W_LR, _W_RR = 23, 24, 25, 26


class _Driver:
    """The right-hand side: the mb model driven by the scenario's driver (state = mb states + PI integral)."""

    def __init__(self, sc: Scenario, p) -> None:
        from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

        self.f = vehicle_dynamics_mb
        self.sc, self.p = sc, p
        n = round(sc.duration / STEP)
        self.tt = np.arange(n + 1) * STEP
        d_ref = _interp(sc.steer, self.tt)
        self.d_ref, self.dd_ref = d_ref, np.gradient(d_ref, STEP)
        self.a_cmd = _interp(sc.accel, self.tt)
        self.mu_t = _interp(sc.mu, self.tt)
        self.mu_now = float(self.mu_t[0])
        self.v_tgt = sc.v0 if sc.v_target is None else sc.v_target
        self.T_sb = float(p.T_sb)
        self.m, self.R = float(p.m), float(p.R_w)
        self.broken = math.inf  # first time the model could not be evaluated (a wheel hub at standstill)

    def _i(self, t: float) -> int:
        return min(max(round(t / STEP), 0), len(self.tt) - 1)

    def inputs(self, t: float, x) -> tuple[float, float, float]:
        """(steering rate, acceleration command, d(integral)/dt) at time t, state x."""
        sc, i = self.sc, self._i(t)
        u_s = float(self.dd_ref[i]) + K_STEER * (float(self.d_ref[i]) - x[_DELTA])
        integ = x[-1]
        if t < sc.hold_until:
            err = self.v_tgt - x[_VX]
            d_integ = KI * err
            if (integ >= I_MAX and d_integ > 0) or (integ <= -I_MAX and d_integ < 0):
                d_integ = 0.0
            u_a = KP * err + integ
        else:
            d_integ = 0.0
            u_a = float(self.a_cmd[i])
        if u_a > 0.0:
            w_r = 0.5 * (x[_W_LR] + x[_W_RR])
            u_a = min(u_a, sc.a_drive_max, P_MAX / (self.m * self.R * max(w_r, 1.0)))
        return u_s, u_a, d_integ

    def __call__(self, t: float, y: np.ndarray) -> list[float]:
        x = y.tolist()
        i = self._i(t)
        mu = float(self.mu_t[i])
        if mu != self.mu_now:
            self.mu_now = mu
            _set_mu(self.p, mu)
        if self.sc.brake_front is not None:
            self.p.T_sb = self.sc.brake_front if t >= self.sc.hold_until else self.T_sb
        u_s, u_a, d_integ = self.inputs(t, x)
        try:
            dx = self.f(x[:-1], [u_s, u_a], self.p)
        except (ZeroDivisionError, ValueError):  # the model divides by each wheel hub's speed
            self.broken = min(self.broken, t)
            return [0.0] * len(x)
        return [*dx, d_integ]


def _hub_speed_event(p):
    """Terminal: a wheel hub's longitudinal speed falls to HUB_MIN (the model divides by it; a spun car)."""
    a, tf, tr = float(p.a), 0.5 * float(p.T_f), 0.5 * float(p.T_r)

    def g(t: float, y: np.ndarray) -> float:
        vx, r, vy, d = y[_VX], y[_R], y[_VY], y[_DELTA]
        c, s = math.cos(d), math.sin(d)
        lat = (vy + a * r) * s
        return min((vx + tf * r) * c + lat, (vx - tf * r) * c + lat, vx + tr * r, vx - tr * r) - HUB_MIN

    g.terminal = True  # type: ignore[attr-defined]
    g.direction = -1.0  # type: ignore[attr-defined]
    return g


def _rear_slip_event(b: float):
    def g(t: float, y: np.ndarray) -> float:
        v_x = y[_VX]
        if abs(v_x) <= V_TRUTH_MIN:
            return -1.0
        return abs(math.atan((y[_VY] - b * y[_R]) / v_x)) - ALPHA_SKID

    g.terminal = True  # type: ignore[attr-defined]
    g.direction = 1.0  # type: ignore[attr-defined]
    return g


def simulate_mb(scenario: Scenario, seed: int = 0, sensors: SensorSpec | None = None) -> SimRun:
    """Integrate ``scenario`` on ``vehicle_dynamics_mb`` and produce sensor samples and truth (seeded noise),
    sampled on the 1 kHz grid of ``sim.simulator``; the run ends ``AFTER_SKID`` s after its skid starts."""
    check_scenario(scenario)
    sensors = SensorSpec() if sensors is None else sensors
    if scenario.motion != "dynamic":
        return simulate_kinematic(scenario, seed, sensors, sim="mb")
    if scenario.recovery is not None:
        raise UserError(f"scenario {scenario.name!r}: the recovery driver is not modelled on the mb simulator")
    cpu0 = time.process_time()
    trace, p, notes = _trajectory(scenario)
    return finish_run(scenario, seed, sensors, trace, p, "mb", cpu0, notes, accel_scale=roll_leakage())


def _trajectory(sc: Scenario) -> tuple[Trace, object, dict[str, float]]:
    """The integrated trajectory of a dynamic scenario on the 1 kHz grid, the model's parameters and notes."""
    from scipy.integrate import solve_ivp
    from vehiclemodels.init_mb import init_mb

    p = model_params(float(_interp(sc.mu, np.array([0.0]))[0]))
    drv = _Driver(sc, p)
    L = float(p.a + p.b)
    d0 = float(drv.d_ref[0])
    y0 = [*(float(v) for v in init_mb([0.0, 0.0, d0, sc.v0, 0.0, sc.v0 * math.tan(d0) / L, 0.0], p)), 0.0]
    t_end = sc.duration
    hub = _hub_speed_event(p)
    sol = solve_ivp(drv, (0.0, t_end), y0, method="RK45", rtol=RTOL, atol=ATOL, max_step=MAX_STEP,
                    dense_output=True, events=[_rear_slip_event(float(p.b)), hub])
    pieces = [sol]
    if sol.status == 1 and sol.t_events[0].size:  # the skid started: 1.5 s more, then stop
        t_s = float(sol.t_events[0][0])
        t_end = min(sc.duration, t_s + AFTER_SKID)
        if t_end > t_s:
            sol2 = solve_ivp(drv, (t_s, t_end), sol.y_events[0][0], method="RK45", rtol=RTOL, atol=ATOL,
                             max_step=MAX_STEP, dense_output=True, events=[hub])
            pieces.append(sol2)
    elif sol.status != 0 and not (sol.status == 1 and sol.t_events[1].size):
        raise UserError(f"simulation of {sc.name!r} on the mb model failed: {sol.message}")
    hub_stop = any(s.status == 1 and s.t_events[-1].size for s in pieces) or math.isfinite(drv.broken)
    t_end = min(t_end, float(pieces[-1].t[-1]), drv.broken - MAX_STEP)
    if t_end <= 0.0:
        raise UserError(f"simulation of {sc.name!r} on the mb model failed at its start")
    n = math.floor(t_end / STEP + 1e-9)
    tt = np.arange(n + 1) * STEP
    Y = np.empty((len(y0), tt.size))
    start = 0
    for k, s in enumerate(pieces):
        hi = s.t[-1] if k < len(pieces) - 1 else math.inf
        stop = int(np.searchsorted(tt, hi, side="right")) if k < len(pieces) - 1 else tt.size
        Y[:, start:stop] = s.sol(tt[start:stop])
        start = stop
    if not np.all(np.isfinite(Y)):
        raise UserError(f"simulation of {sc.name!r} on the mb model diverged")

    v_x, v_y, r, delta = Y[_VX], Y[_VY], Y[_R], Y[_DELTA]
    a_x = np.gradient(v_x, STEP) - r * v_y
    a_y = np.gradient(v_y, STEP) + r * v_x
    R = float(p.R_w)
    # the model names the wheel on the outside of a positive (left, REP-103) turn "left": u_w_lf = v_x + T_f/2·r;
    # the wheel speeds here follow REP-103 (left = +y), so its "left" states are the right wheels
    wheels = np.stack([Y[_W_RF], Y[_W_LF], Y[_W_RR], Y[_W_LR]], axis=1) * R
    om_r = 0.5 * (Y[_W_LR] + Y[_W_RR])
    mu_t = _interp(sc.mu, tt)
    roll, pitch = Y[_ROLL], Y[_PITCH]
    # the accelerometer leaks gravity through the model's own roll and pitch (not the sensor model's
    # gradients). The model's roll is negative when the body leans out of a left turn (right side down),
    # its pitch negative nose-down: both leak in the direction of the acceleration that causes them.
    leak = np.stack([G * np.sin(pitch), G * np.sin(-roll)], axis=1)
    trace = Trace(t=tt, delta=delta, v_x=v_x, v_y=v_y, r=r, omega_r=om_r, a_x=a_x, a_y=a_y, mu=mu_t,
                  wheels=wheels, leak=leak)
    p.T_sb = drv.T_sb
    over = np.flatnonzero(np.max(wheels[:, :2], axis=1) > OVERSPEED * np.maximum(np.abs(v_x), 1.0))
    notes = {"nfev": float(sum(s.nfev for s in pieces)), "max_roll_deg": float(np.degrees(np.max(np.abs(roll)))),
             "max_pitch_deg": float(np.degrees(np.max(np.abs(pitch)))), "t_end": float(tt[-1]),
             "hub_stop": float(hub_stop), "t_front_overspeed": float(tt[over[0]]) if over.size else math.nan}
    return trace, p, notes


@functools.lru_cache(maxsize=1)
def roll_leakage() -> float:
    """The accelerometer's roll leakage k of the simulated car (its a_y reads (1 + k)·a_y), measured as
    a test engineer measures a roll gradient on a skidpad: the median of the model's own gravity
    leakage over a_y in the steady part of a bend at 15 m/s on R = 60 m, μ 0.9 (a_y ≈ 0.4 g, the
    linear range). ``SimRun.vehicle`` hands it to the monitor as ``estimator.accel_scale_prior``."""
    from skid_monitor.sim.simulator import standard_steady_bend

    tr, _p, _notes = _trajectory(standard_steady_bend(mu=0.9, v=15.0, radius=60.0))
    if tr.leak is None:  # the trajectory always carries the model's leakage
        raise RuntimeError("the mb trajectory has no gravity leakage")
    steady = tr.t > 4.0
    return float(np.median(tr.leak[steady, 1] / tr.a_y[steady]))
