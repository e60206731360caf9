"""The monitor pipeline: samples in, one CycleResult per cycle out (contract: docs/ARCHITECTURE.md).

Per cycle ``t``: the buffered samples with stamp ≤ t go through the estimator in time order
(``skid_monitor.core.estimator``); the state at the newest consumed sample gives V = v_x, ω_z = r,
S_x = 1 − V / V_circ (V_circ = r_d · mean rear wheel speed, eq. 3), δ1 = −s·atan((v_y + a·r)/v_x)
and the rear axle's angle δ2 = −s·atan((v_y − b·r)/v_x) (s = sign ω_z, +1 at 0). The model gives
ε_z (eq. 23, always when evaluable) and V_Xstab; ``raw_risk = V > V_Xstab``. The state is the
filter's at its newest sample (≤ t, at most one sample period old), not extrapolated to t; late
samples (stamp ≤ the filter time, within ``estimator.max_sample_age``) are applied without
predicting backwards. A cycle time more than ``estimator.time_jump_back`` before the previous one
(bag loop) restarts the filter (status filter_reset).

Gate (``monitor.gate``): eq. (23) assumes the rear axle slides at the friction limit (eq. 21);
in ordinary cornering on a slippery road V > V_Xstab holds long before anything slides, so the
paper's flag alone (``none``) raises false alarms in every brisk bend. With ``rear_sliding``
(default) the raw risk only counts while the rear axle does slide:

- ``S_x > monitor.gate_slip_ratio`` (drive slip: power oversteer), or
- the rear slip angle, looked ahead by ``monitor.gate_lead_time`` s along its low-passed rate
  (``|δ2| + lead·max(d|δ2|/dt, 0)``), above ``max(monitor.gate_slip_angle,
  monitor.gate_peak_share · α_peak(φ))``, where α_peak is the slip angle at which the
  estimator's tyre curve peaks at the current φ (``Estimator.peak_slip_angle``): the threshold
  scales with the road's grip, so "sliding" means "close to the top of the tyre curve" on ice and
  on dry asphalt alike, and the look-ahead catches a slip angle that is running away.

Road more slippery than φ (``monitor.phi_from_sliding``): eq. (21) has the rear axle sliding at
R_B = φ·R_z2, so while it slides the friction in use is observable from the accelerometer (roll
leakage k removed, low-passed over ``monitor.phi_sliding_tau``): the rear axle's force over its load,
μ_used = hypot(a_x·L, a_y·a) / (g·a + a_x·h) (all of the drive force, the share a/L of the lateral
one, the static load plus the longitudinal load transfer; = a_y/g in a steady bend). Where the
present rear slip angle exceeds ``max(gate_slip_angle, gate_peak_share · α_peak(μ_used))`` — the
axle is at the top of its tyre curve on a road of grip μ_used (in the benchmark's stable bends,
seeds 0–2, |δ2| stays below 0.8 of that threshold) — and μ_used < φ, the cycle uses
φ = μ_used for eq. (23), for the gate's peak-share threshold and in ``CycleResult.phi``; once flagged,
while |δ2| stays above GATE_KEEP of that threshold. Unless ``estimator.estimate_friction`` is set,
the filter's tyre model uses it too until the next cycle decides again (its a_y pseudo-measurement
then stops pulling v_y towards the grip of a road that is not there: β RMSE of the benchmark's
unannounced μ drop 0.8 → 0.3 from 0.97° to 0.68° on seed 0).

The defaults (share 0.7, lead 0.3 s, 0.035 rad, 0.1) were chosen on the simulated scenario
benchmark (``skid-monitor scenarios``) over two noise seeds and checked on a third. Hysteresis:
once up, the flag stays up while the gate holds at half its thresholds (without look-ahead) and
``V ≥ V_Xstab − monitor.hysteresis``, and for at least ``monitor.min_on_time``.
The flag is forced false while a required input is stale, the state is invalid, the car is not
moving (V < model.v_min) or not rotating (|ω_z| < model.omega_min), and for ``drive`` front or all:
eq. (23) assumes a rear-drive car, so there the status says outside_model and only ``raw_risk``,
ε_z and V_Xstab report what the paper's formula would say.

Statuses (one per cycle, the first that applies wins): no_data, invalid (ERROR), stale (STALE),
filter_reset (WARN, for ``RESET_HOLD`` s after a reset), outside_model (WARN, drive ≠ rear),
singular (WARN, D ≤ 0), not_moving, not_rotating, wheel_spin (S_x clamped below 1), braking
(S_x < −BRAKE_DEADBAND; any S_x < 0 is clamped to 0), ok. Required inputs: wheel_speeds,
yaw_rate, steering_angle; acceleration only once it has been received (and
``imu.use_acceleration``).

Counts per channel: received, used, rejected_<reason> (nonfinite, implausible — beyond the
``MAX_*`` limits below —, too_old, outlier, reset), buffered —
every pushed sample is in exactly one of used / rejected_* / buffered.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping

from skid_monitor.core.estimator import ACCEPTED, K_MAX, REJECT_NONFINITE, Estimator, EstimatorConfig
from skid_monitor.core.params import Value, validate
from skid_monitor.core.result import CycleResult, Level, Status
from skid_monitor.core.samples import (
    CHANNEL_NAMES,
    Acceleration,
    Channel,
    RoadFriction,
    Sample,
    Steering,
    VehicleSpeed,
    WheelSpeeds,
    YawRate,
)

RESET_HOLD = 0.5  # s, the filter_reset status is shown this long after a reset
SPIN_CLAMP = 0.99  # S_x is clamped to this for eq. (23)
GATE_KEEP = 0.5  # once up, the flag holds while the gate holds at this share of its thresholds
# Plausibility limits: a sample beyond them is rejected as 'implausible' (sensor fault, bad scaling)
MAX_SPEED = 150.0  # m/s, vehicle speed and wheel rim speed
MAX_YAW_RATE = 10.0  # rad/s
MAX_STEER = 1.2  # rad, road-wheel angle
MAX_ACCEL = 100.0  # m/s²
MAX_PHI = 2.0  # grip coefficient (the parameter's own range)
REJECT_IMPLAUSIBLE = "implausible"
RATE_TAU = 0.05  # s, low-pass time constant of the rear slip-angle rate (gate lead term)
BRAKE_DEADBAND = 0.01  # S_x below −this is reported as braking (always clamped to 0 for eq. 23)
MU_USED_MIN = 1e-3  # the friction in use below this is no measurement of the road (phi_from_sliding)
REQUIRED = (Channel.WHEELS, Channel.YAW_RATE, Channel.STEERING)
_isfinite = math.isfinite
_NAN = math.nan


class Monitor:
    """Estimator → ε_z, V_Xstab → gated flag with hysteresis → status, for one vehicle."""

    def __init__(self, params: Mapping[str, Value] | None = None) -> None:
        self._buf: list[Sample] = []
        self._buf_sorted = True  # the buffer is in stamp order
        self._buf_max = -math.inf  # largest stamp in the buffer
        self._handlers = {WheelSpeeds: self._on_wheels, YawRate: self._on_yaw, Steering: self._on_steering,
                          Acceleration: self._on_accel, RoadFriction: self._on_friction,
                          VehicleSpeed: self._on_speed}
        self._counts: dict[Channel, dict[str, int]] = {}
        self._params: dict[str, Value] = {}
        self.est: Estimator | None = None
        self.set_params(params or {})
        self._clear_state()
        self._reset_counts()

    # ---------------------------------------------------------------- parameters
    def set_params(self, params: Mapping[str, Value]) -> None:
        """Apply validated parameters mid-drive (the node's ros2 param set).

        The filter keeps its state (the vehicle and noise settings only change how it moves on);
        a change of the drive layout restarts it, since the wheels it trusts change.
        """
        from skid_monitor.core.model.stability import StabilitySolver
        from skid_monitor.core.model.vehicle import VehicleParams

        p = validate(params, self._params or None)
        old_drive = self._params.get("drive")
        self._params = p
        self.vehicle = VehicleParams.from_params(p)
        cfg = EstimatorConfig.from_params(p)
        if self.est is None:
            self.est = Estimator(cfg)
        else:
            self.est.set_config(cfg)
            if old_drive != p["drive"]:
                self.est.reset()
        self.est.use_acc = bool(p["imu.use_acceleration"])
        self.est.acc_timeout = float(p["input_timeout"])
        self._phi = float(p["phi"])
        self._ratio = float(p["steering_ratio"])
        self._timeout = float(p["input_timeout"])
        self._f_timeout = float(p["friction_timeout"])
        self._equations = str(p["model.equations"])
        self._v_lo, self._v_hi = float(p["model.v_lo"]), float(p["model.v_hi"])
        self._v_min, self._w_min = float(p["model.v_min"]), float(p["model.omega_min"])
        self._hyst = float(p["monitor.hysteresis"])
        self._gate = str(p["monitor.gate"])
        self._gate_angle = float(p["monitor.gate_slip_angle"])
        self._gate_ratio = float(p["monitor.gate_slip_ratio"])
        self._gate_peak = float(p["monitor.gate_peak_share"])
        self._peak_phi = _NAN  # φ for which _peak (the peak-share slip-angle threshold, rad) holds
        self._peak = 0.0
        self._lead = float(p["monitor.gate_lead_time"])
        self._phi_slide = bool(p["monitor.phi_from_sliding"])
        self._slide_tau = float(p["monitor.phi_sliding_tau"])
        self._min_on = float(p["monitor.min_on_time"])
        self._drive = str(p["drive"])
        self._rd = float(p["vehicle.wheel_radius"])
        self._w_max = MAX_SPEED / self._rd  # rad/s, fastest plausible wheel
        self._a = float(p["vehicle.a"])
        self._L = float(p["vehicle.wheelbase"])
        self._b = self._L - self._a
        self._h = float(p["vehicle.cg_height"])
        self._ga = float(p["gravity"]) * self._a
        self._jump = float(p["estimator.time_jump_back"])
        self.solver = StabilitySolver(self.vehicle, self._equations, self._v_lo, self._v_hi)
        self._peak_per_mu = self._gate_peak * self.est.peak_slip_angle(1.0)  # α_peak ∝ μ

    @property
    def params(self) -> dict[str, Value]:
        """The parameters in use (validated, complete)."""
        return dict(self._params)

    # ---------------------------------------------------------------- state
    def _clear_state(self) -> None:
        self._last: dict[Channel, float] = {}  # last accepted stamp per channel
        self._w_rear = _NAN  # mean rear wheel angular speed, rad/s
        self._friction = _NAN
        self._t_friction = -math.inf
        self._flag = False
        self._t_on = -math.inf
        self._a2 = 0.0  # |rear slip angle| at _t_a2, rad
        self._t_a2: float | None = None
        self._a2_rate = 0.0  # its low-passed rate, rad/s
        self._mu_used = _NAN  # low-passed |a|/g (monitor.phi_from_sliding)
        self._t_used: float | None = None
        self._t_cycle: float | None = None
        self._t_reset = -math.inf
        self._any = False

    def _reset_counts(self) -> None:
        self._counts = {ch: {"received": 0, "used": 0} for ch in Channel}

    def reset(self) -> None:
        """Forget the filter state and buffered samples (time jumped back, bag loop)."""
        for s in self._buf:
            self._count(s.channel, "rejected_reset")
        self._buf.clear()
        self._buf_sorted, self._buf_max = True, -math.inf
        self.est.reset()
        self._clear_state()

    def counts(self) -> dict[str, dict[str, int]]:
        """Per channel name: {'received': n, 'used': n, 'rejected_<reason>': n, 'buffered': n}."""
        out = {CHANNEL_NAMES[ch]: dict(c, buffered=0) for ch, c in self._counts.items()}
        for s in self._buf:
            out[CHANNEL_NAMES[s.channel]]["buffered"] += 1
        return out

    def _count(self, ch: Channel, key: str) -> None:
        c = self._counts[ch]
        c[key] = c.get(key, 0) + 1

    # ---------------------------------------------------------------- input
    def push(self, sample: Sample) -> None:
        """Buffer one sample; it is used by the first cycle whose time is ≥ its stamp."""
        self._counts[sample.channel]["received"] += 1
        t = sample.t
        if not _isfinite(t):
            self._count(sample.channel, "rejected_nonfinite")
            return
        if t < self._buf_max:
            self._buf_sorted = False
        else:
            self._buf_max = t
        self._buf.append(sample)

    def _apply(self, s: Sample) -> str:
        """Run one sample through the estimator; '' if used, else the rejection reason."""
        handler = self._handlers.get(type(s))
        return handler(s) if handler is not None else "unknown"

    def _on_wheels(self, s: WheelSpeeds) -> str:
        fl, fr, rl, rr = s.fl, s.fr, s.rl, s.rr
        frl, frr = _isfinite(rl), _isfinite(rr)
        if not (_isfinite(fl) or _isfinite(fr) or frl or frr):
            return REJECT_NONFINITE
        w_max = self._w_max
        if abs(fl) > w_max or abs(fr) > w_max or abs(rl) > w_max or abs(rr) > w_max:  # nan compares False
            return REJECT_IMPLAUSIBLE
        why = self.est.wheels(s.t, fl, fr, rl, rr)
        if not why and (frl or frr):
            self._w_rear = 0.5 * (rl + rr) if frl and frr else (rl if frl else rr)
        return why

    def _on_yaw(self, s: YawRate) -> str:
        if not _isfinite(s.r):
            return REJECT_NONFINITE
        return self.est.yaw_rate(s.t, s.r) if abs(s.r) <= MAX_YAW_RATE else REJECT_IMPLAUSIBLE

    def _on_steering(self, s: Steering) -> str:
        if not _isfinite(s.angle):
            return REJECT_NONFINITE
        delta = s.angle / self._ratio
        return self.est.steering(s.t, delta) if abs(delta) <= MAX_STEER else REJECT_IMPLAUSIBLE

    def _on_accel(self, s: Acceleration) -> str:
        if not (_isfinite(s.ax) or _isfinite(s.ay)):
            return REJECT_NONFINITE
        if abs(s.ax) > MAX_ACCEL or abs(s.ay) > MAX_ACCEL:
            return REJECT_IMPLAUSIBLE
        return self.est.acceleration(s.t, s.ax, s.ay)

    def _on_friction(self, s: RoadFriction) -> str:
        if not _isfinite(s.phi):
            return REJECT_NONFINITE
        if not 0.0 < s.phi <= MAX_PHI:
            return REJECT_IMPLAUSIBLE
        if s.t >= self._t_friction:
            self._friction, self._t_friction = s.phi, s.t
        return ACCEPTED

    def _on_speed(self, s: VehicleSpeed) -> str:
        if not _isfinite(s.v):
            return REJECT_NONFINITE
        return self.est.vehicle_speed(s.t, s.v) if abs(s.v) <= MAX_SPEED else REJECT_IMPLAUSIBLE

    # ---------------------------------------------------------------- cycle
    def cycle(self, t: float) -> CycleResult:
        """Consume buffered samples with stamp ≤ t in time order and evaluate at t."""
        est = self.est
        if self._t_cycle is not None and t < self._t_cycle - self._jump:
            est._diverged(None)  # time jumped back (bag loop): start again, keep the counts
            self._last.clear()
            self._w_rear = _NAN
            self._flag = False
        self._t_cycle = t
        buf = self._buf
        if buf:
            if self._buf_sorted and self._buf_max <= t:
                due, self._buf = buf, []
                self._buf_max = -math.inf
            else:
                due = sorted((s for s in buf if s.t <= t), key=_stamp)
                self._buf = rest = [s for s in buf if s.t > t]
                self._buf_sorted = True
                self._buf_max = -math.inf
                for s in rest:
                    if s.t < self._buf_max:
                        self._buf_sorted = False
                    else:
                        self._buf_max = s.t
            last = self._last
            handlers = self._handlers
            counts = self._counts
            for s in due:
                handler = handlers.get(type(s))
                why = handler(s) if handler is not None else "unknown"
                ch = s.channel
                if why:
                    self._count(ch, "rejected_" + why)
                else:
                    counts[ch]["used"] += 1
                    self._any = True
                    if s.t > last.get(ch, -math.inf):
                        last[ch] = s.t
                if est.reset_pending:
                    est.reset_pending = False
                    self._t_reset = s.t
        if est.reset_pending:
            est.reset_pending = False
            self._t_reset = t
        return self._evaluate(t)

    def _stale(self, t: float) -> tuple[str, ...]:
        last = self._last
        timeout = self._timeout
        get = last.get
        ninf = -math.inf
        if (t - get(Channel.WHEELS, ninf) <= timeout and t - get(Channel.YAW_RATE, ninf) <= timeout
                and t - get(Channel.STEERING, ninf) <= timeout
                and not (self.est.use_acc and t - get(Channel.ACCEL, t) > timeout)):
            return ()  # the common case, without building the list
        names = []
        for ch in REQUIRED:
            if t - last.get(ch, -math.inf) > timeout:
                names.append(CHANNEL_NAMES[ch])
        if self.est.use_acc and Channel.ACCEL in last and t - last[Channel.ACCEL] > timeout:
            names.append(CHANNEL_NAMES[Channel.ACCEL])
        return tuple(names)

    def _evaluate(self, t: float) -> CycleResult:
        est = self.est
        informed = t - self._t_friction <= self._f_timeout
        phi = self._friction if informed else self._phi
        if phi != est.phi or informed != est.phi_informed:
            est.set_phi(phi, informed)
        if est.cfg.estimate_mu:
            phi = est.mu
        stale = self._stale(t)
        if not self._any:
            return _invalid(t, phi, Status.NO_DATA, Level.STALE, "no input received yet", stale)
        if not est.initialised:
            return _invalid(t, phi, Status.STALE, Level.STALE,
                            "waiting for wheel speeds: " + ", ".join(stale), stale)
        vx, vy, r, bias, k_ay, _mu = est.kf.x.tolist()
        a, b = self._a, self._b
        w_rear = self._w_rear
        v_circ = self._rd * w_rear
        s_x = 1.0 - vx / v_circ if _isfinite(v_circ) and v_circ > 0.1 else 0.0
        est.s_x = s_x
        s = 1.0 if r >= 0.0 else -1.0
        if not (_isfinite(vx) and _isfinite(vy) and _isfinite(r)) or vx <= 0.0:
            if not (_isfinite(vx) and _isfinite(vy) and _isfinite(r)):
                est._diverged(est.t)
                self._t_reset = t
            if _isfinite(vx) and vx <= 0.0:
                return self._result_standstill(t, vx, r, phi, stale)
            return _invalid(t, phi, Status.INVALID, Level.ERROR, "estimator state not finite", stale)
        beta = math.atan2(vy, vx)
        delta1 = -s * math.atan((vy + a * r) / vx)
        delta2 = -s * math.atan((vy - b * r) / vx)
        # clamp S_x for eq. (23)
        mode = ""
        s_eval = s_x
        if s_x < 0.0:
            s_eval = 0.0
            if s_x < -BRAKE_DEADBAND:
                mode = Status.BRAKING
        elif s_x > SPIN_CLAMP:
            s_eval, mode = SPIN_CLAMP, Status.WHEEL_SPIN
        # rear slip angle, looked ahead along its low-passed rate (gate)
        a2 = abs(delta2)
        if self._lead > 0.0:  # where the rear slip angle will be in `lead` s (filtered rate)
            if self._t_a2 is not None and t > self._t_a2:
                dt = t - self._t_a2
                k = dt / (dt + RATE_TAU)
                self._a2_rate += k * ((a2 - self._a2) / dt - self._a2_rate)
            self._a2, self._t_a2 = a2, t
            a2 = a2 + self._lead * max(self._a2_rate, 0.0)
        if self._phi_slide:
            phi = self._phi_used(t, phi, abs(delta2))
            if phi != est.phi and not est.cfg.estimate_mu:  # the filter's tyre model too, until the next cycle
                est.set_phi(phi, informed)
        ev = self.solver.evaluate(vx, r, phi, s_eval, delta1)
        eps = ev.epsilon_z
        singular = bool(ev.singular)
        moving = vx >= self._v_min
        rotating = abs(r) >= self._w_min
        vxs = _NAN
        raw = False
        if moving and rotating:
            vxs = self.solver.v_xstab(r, phi, s_eval, delta1)
            raw = vx > vxs
        # gate and hysteresis
        g_angle = self._gate_angle
        if self._gate_peak > 0.0:
            if phi != self._peak_phi:
                self._peak_phi, self._peak = phi, self._gate_peak * est.peak_slip_angle(phi)
            g_angle = max(g_angle, self._peak)
        sliding = a2 > g_angle or s_x > self._gate_ratio
        sliding_loose = abs(delta2) > GATE_KEEP * g_angle or s_x > GATE_KEEP * self._gate_ratio
        ungated = self._gate == "none"
        blocked = bool(stale) or not (moving and rotating) or self._drive != "rear"
        flag = self._flag
        if blocked:
            flag = False
        elif flag:
            hold = t - self._t_on < self._min_on
            keep = vx >= vxs - self._hyst and (ungated or sliding_loose)
            flag = hold or keep
        else:
            flag = raw and (ungated or sliding)
            if flag:
                self._t_on = t
        self._flag = flag
        # status
        if stale:
            status, level, msg = Status.STALE, Level.STALE, "stale input: " + ", ".join(stale)
        elif t - self._t_reset <= RESET_HOLD:
            status, level, msg = Status.FILTER_RESET, Level.WARN, "estimator was reset (diverged or time jump)"
        elif self._drive != "rear":
            status, level = Status.OUTSIDE_MODEL, Level.WARN
            msg = f"drive = {self._drive}: eq. (23) assumes rear-wheel drive"
        elif singular:
            status, level, msg = Status.SINGULAR, Level.WARN, "model singular: D <= 0"
        elif not moving:
            status, level, msg = Status.NOT_MOVING, Level.OK, f"V = {vx:.2f} m/s below v_min"
        elif not rotating:
            status, level, msg = Status.NOT_ROTATING, Level.OK, f"|ω_z| = {abs(r):.3f} rad/s below omega_min"
        elif mode == Status.WHEEL_SPIN:
            status, level, msg = mode, Level.OK, f"S_x = {s_x:.2f} clamped to {SPIN_CLAMP:g}"
        elif mode == Status.BRAKING:
            status, level, msg = mode, Level.OK, f"braking (S_x = {s_x:.3f}) clamped to 0"
        else:
            status, level, msg = Status.OK, Level.OK, ""
        vstd, beta_std, d1_std = est.stds(a)
        # positional in CycleResult's field order (t … valid, v_x_std … sideslip_angle_std, extras)
        return CycleResult(
            t, vx, r, s_x, delta1, delta2, beta, phi, eps, vxs, raw, flag, status, level, msg, stale, True,
            vstd, vstd / v_circ if _isfinite(v_circ) and v_circ > 0.1 else _NAN, d1_std, beta_std,
            {"v_y": vy, "gyro_bias": bias, "accel_scale": k_ay, "steering": est.delta,
             "gate_sliding": float(sliding),
             "v_circ": v_circ if _isfinite(v_circ) else _NAN},
        )

    def _phi_used(self, t: float, phi: float, a2: float) -> float:
        """φ for eq. (23) and the gate with ``monitor.phi_from_sliding``: the friction the rear axle
        uses, μ_used (module docstring; accelerometer, low-passed), where the present rear slip angle
        |δ2| = ``a2`` (once flagged: GATE_KEEP of the threshold) is beyond ``gate_peak_share`` of the
        tyre model's peak slip angle *at μ_used*: the axle is then at the top of its curve on a road
        of grip μ_used, the sliding eq. (21) assumes, whatever φ says. Else, or when μ_used ≥ φ, φ.
        (Not the looked-ahead angle: in a brisk but stable turn-in the slip angle's rate runs ahead
        of the lateral force, and the look-ahead alone raised false alarms on the benchmark.)"""
        est = self.est
        u = _NAN
        if est._acc_fresh() and _isfinite(est.ay):
            kk = est.accel_scale
            kk = K_MAX if kk > K_MAX else (-K_MAX if kk < -K_MAX else kk)  # as the filter clamps it
            ax = est.ax if _isfinite(est.ax) else 0.0
            # the rear axle's force over its load (eq. 21): it carries all the drive force m·a_x and
            # the share a/L of m·a_y, on the load m·(g·a + a_x·h)/L (static share + load transfer)
            load = self._ga + ax * self._h
            if load > 0.1 * self._ga:
                u = math.hypot(ax * self._L, est.ay / (1.0 + kk) * self._a) / load
        if u != u:  # no fresh accelerometer, or hard braking (not the traction mode of eq. 21)
            self._mu_used, self._t_used = _NAN, None
            return phi
        if self._t_used is None or not t > self._t_used:
            self._mu_used = mu = u
        else:
            dt = t - self._t_used
            self._mu_used = mu = self._mu_used + dt / (dt + self._slide_tau) * (u - self._mu_used)
        self._t_used = t
        if not (MU_USED_MIN <= mu < phi):  # not more slippery than φ; or no force used at all, which says
            return phi  # nothing about the grip (an accelerometer at ~0 in a turn), and μ = 0 would divide
        limit = self._peak_per_mu * mu
        if limit < self._gate_angle:
            limit = self._gate_angle
        if a2 > limit or (self._flag and a2 > GATE_KEEP * limit):
            return mu
        return phi

    def _result_standstill(self, t, vx, r, phi, stale) -> CycleResult:
        status, level, msg = ((Status.STALE, Level.STALE, "stale input: " + ", ".join(stale)) if stale
                              else (Status.NOT_MOVING, Level.OK, f"V = {vx:.2f} m/s below v_min"))
        self._flag = False
        return CycleResult(t=t, v_x=vx, omega_z=r, slip_ratio=0.0, front_slip_angle=0.0,
                           rear_slip_angle=0.0, sideslip_angle=0.0, phi=phi, epsilon_z=_NAN,
                           v_xstab=_NAN, raw_risk=False, skid_risk=False, status=status, level=level,
                           message=msg, stale=stale)


def _stamp(s: Sample) -> tuple[float, int]:
    return (s.t, int(s.channel))


def _invalid(t: float, phi: float, status: str, level: Level, msg: str, stale: tuple[str, ...]) -> CycleResult:
    return CycleResult(t=t, v_x=_NAN, omega_z=_NAN, slip_ratio=_NAN, front_slip_angle=_NAN,
                       rear_slip_angle=_NAN, sideslip_angle=_NAN, phi=phi, epsilon_z=_NAN, v_xstab=_NAN,
                       raw_risk=False, skid_risk=False, status=status, level=level, message=msg,
                       stale=stale, valid=False)


OFFLINE_MAX_GAP = 10.0  # s, the longest silence run_offline cycles through (then it skips ahead)


def run_offline(samples: Iterable[Sample], params: Mapping[str, Value] | None = None,
                monitor: Monitor | None = None) -> Iterator[CycleResult]:
    """Run time-ordered samples through a Monitor, one cycle per tick of the grid k / rate_hz.

    The first tick is the first grid point ≥ the first sample's stamp; ticks go on until the
    last sample has been consumed. ``params`` applies to a new Monitor, or (if given) is set on
    ``monitor`` first.

    - Stamps going back by more than ``estimator.time_jump_back`` (a looped or concatenated
      recording) restart the grid from the new time, and the monitor resets its filter as the
      node does when its clock jumps back — but only when the next sample confirms the new
      timeline; a single stray old stamp is passed on and rejected as ``too_old``.
    - A silence longer than ``OFFLINE_MAX_GAP`` is cycled through for that long (the inputs go
      STALE, as in the node), then the grid skips to the next sample: an absurd stamp hours or
      years ahead costs at most ``OFFLINE_MAX_GAP · rate_hz`` cycles, never a hang.
    """
    if monitor is None:
        monitor = Monitor(params)
    elif params:
        monitor.set_params(params)
    rate = float(monitor.params["rate_hz"])
    jump = float(monitor.params["estimator.time_jump_back"])
    k: int | None = None
    it = iter(samples)
    nxt = next(it, None)
    while nxt is not None:
        s, nxt = nxt, next(it, None)
        st = s.t
        if not _isfinite(st):
            monitor.push(s)
            continue
        if k is None:
            k = math.ceil(st * rate - 1e-9)
        elif st < k / rate - jump:
            if nxt is None or not (_isfinite(nxt.t) and nxt.t < k / rate - jump):
                monitor.push(s)  # a stray old stamp, not a new timeline: rejected as too_old
                continue
            yield monitor.cycle(k / rate)  # flush what is due before the jump
            k = math.ceil(st * rate - 1e-9)
        k_end = k + int(OFFLINE_MAX_GAP * rate)
        while k / rate < st and k < k_end:
            yield monitor.cycle(k / rate)
            k += 1
        if k / rate < st:
            k = math.ceil(st * rate - 1e-9)  # skip the rest of a long silence
        monitor.push(s)
    if k is not None:
        while monitor._buf:
            yield monitor.cycle(k / rate)
            k += 1
