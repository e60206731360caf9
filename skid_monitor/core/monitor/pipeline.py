"""Monitor: buffered samples → estimator → φ in use → eq. (23), V_Xstab → gate, flag → status."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import cast

from skid_monitor.core.estimator import Estimator, StateEstimate
from skid_monitor.core.kinematics import drive_slip, front_slip_angle, rear_slip_angle, sideslip
from skid_monitor.core.model import StabilityModel
from skid_monitor.core.monitor.config import MonitorConfig
from skid_monitor.core.monitor.friction import friction_used, phi_from_sliding, rear_utilisation
from skid_monitor.core.monitor.gate import (
    FRONT_PEAK,
    FRONT_PLOW,
    RATE_TAU,
    SIDESLIP_GROWTH,
    Gate,
    GateDecision,
    rear_slip,
)
from skid_monitor.core.monitor.grip import (
    MU_MAX,
    MU_MIN,
    SLIP_FORCE_MIN,
    SLIP_MIN,
    TIME_EPS,
    FrictionEstimator,
    PeakSlip,
    slip_friction,
)
from skid_monitor.core.monitor.hysteresis import FLAG_DOWN, block_reason, flag_reason, lowered, update_flag
from skid_monitor.core.monitor.inputs import STANDBY, Inputs
from skid_monitor.core.monitor.rates import RateFilter
from skid_monitor.core.monitor.status import (
    UNDERSTEER_OVER,
    clamp_slip,
    cycle_status,
    speed_only,
    stale_inputs,
    standstill_status,
    understeer_status,
)
from skid_monitor.core.params import Value, validate
from skid_monitor.core.result import CycleResult, Level, PhiSource, Status
from skid_monitor.core.samples import CHANNEL_NAMES, Channel, Sample

_isfinite = math.isfinite
_NAN = math.nan
_NINF = -math.inf
_INF = math.inf
_UNDERSTEER_OVER = UNDERSTEER_OVER
SLIP_FORCE_SD = 0.05  # σ of the driven axle's force per load read from the accelerometer (the slip slope)
SLIP_KAPPA_SD = 0.005  # σ of its drive slip read from the wheel speeds
SLIP_RATE_MAX = 0.2  # 1/s, the slip slope is read only while the drive slip changes slower than this (a
#                      spinning-up wheel runs ahead of its force: relaxation, the wheel's inertia)
SLIP_SIDE_MAX = 0.2  # ... and while the rear axle's side force per load is below this (a tyre's combined
#                      slip takes longitudinal stiffness the friction circle does not count)
SIDE_FORCE_SD = 0.05  # σ of the rear axle's side force per load read from the accelerometer and ṙ
SIDE_ANGLE_SD = 0.005  # rad, σ of the filter's rear slip angle (its tyre curve reading)
FRONT_SPEED_MIN = 5.0  # m/s, below this the front slip angle is not read as the front axle at its peak
SIDE_SPEED_MIN = 10.0  # m/s, below this the rear slip angle is more the geometry's than the tyre's: not read
PEAK_ANGLE_MIN = 0.0175  # rad, the rear side force is read along its curve above this slip angle (1°)
GAIN_TAU = 0.1  # s, low-pass of the rate of the friction in use (_gaining)
GAIN_RATE_MIN = 0.0175  # rad/s, a rear slip angle rising faster than this (1°/s) shows its curve's slope
GAIN_SHARE = 0.15  # the axle still gains force: its curve's slope above this share of its secant (the
#                    magic formula's at 97 % of its peak, C = 1.3)
CURVE_EVERY = 0.05  # s, the tyre curves are read this often (each reading weighs the time since the last)
_FRONT_AT_PEAK = FRONT_PEAK / FRONT_PLOW  # of front_sliding_threshold: the front axle at the top of its curve
PEAK_RATE = 0.02  # rad/s, a rear slip angle changing slower than this is held (grip.PeakSlip)


class Monitor:
    """Estimator → ε_z, V_Xstab → gated flag with hysteresis → status, for one vehicle.

    ``push`` buffers samples; ``cycle(t)`` consumes those stamped ≤ t in time order and returns one
    CycleResult. Counts per channel: received, used, rejected_<reason> (nonfinite, implausible,
    too_old, outlier, reset), buffered — every pushed sample is in exactly one of them.

    Attributes: ``cfg`` (MonitorConfig in use), ``est`` (the Estimator), ``model`` (the StabilityModel
    of eq. 23). The state of the filter is its state at its newest sample (≤ t), not extrapolated.
    """

    _grip: FrictionEstimator  # the road's friction learned from the drive
    _peak: PeakSlip  # the rear tyre's peak slip angle per μ, learned from steady holds

    def __init__(self, params: Mapping[str, Value] | None = None) -> None:
        p = validate(params or {})
        self.cfg = MonitorConfig.from_params(p)
        self._params = p
        self.est = Estimator(self.cfg.estimator)
        self.model = StabilityModel(self.cfg.vehicle, self.cfg.equations, self.cfg.v_lo, self.cfg.v_hi,
                                    backend=self.cfg.estimator.backend)
        self._estimating = self.est.estimates_friction  # μ is a filter state (estimator.estimate_friction)
        self._inputs = Inputs(self.est, self.cfg)
        self._handlers = self._inputs.handlers()
        self._buf: list[Sample] = []
        self._buf_sorted = True  # the buffer is in stamp order
        self._buf_max = _NINF  # largest stamp in the buffer
        self._counts: dict[Channel, dict[str, int]] = {ch: {"received": 0, "used": 0} for ch in Channel}
        self._clear_state()

    # ---------------------------------------------------------------- parameters
    def set_params(self, params: Mapping[str, Value]) -> None:
        """Apply parameters mid-drive (the node's ros2 param set); ParameterError leaves the old ones.

        The filter keeps its state (the vehicle and noise settings only change how it moves on);
        a change of the drive layout restarts it, since the wheels it trusts change.
        """
        p = validate(params, self._params)
        cfg = MonitorConfig.from_params(p)
        model = StabilityModel(cfg.vehicle, cfg.equations, cfg.v_lo, cfg.v_hi, backend=cfg.estimator.backend)
        old_drive = self.cfg.drive
        self._params, self.cfg, self.model = p, cfg, model
        self._inputs.cfg = cfg
        self._gate.cfg = cfg
        self.est.set_config(cfg.estimator)
        if old_drive != cfg.drive:
            self.est.reset()
        self._estimating = self.est.estimates_friction
        self._grip.set_memory(cfg.friction_memory)
        if (cfg.peak_slip_per_mu, cfg.peak_hold_time) != (self._peak.default, self._peak.hold_time):
            self._peak = PeakSlip(cfg.peak_slip_per_mu, cfg.peak_hold_time)

    @property
    def params(self) -> dict[str, Value]:
        """The parameters in use (validated, complete)."""
        return dict(self._params)

    # ---------------------------------------------------------------- state
    def _clear_state(self) -> None:
        self._inputs.clear()
        self._last: dict[Channel, float] = {}  # last accepted stamp per channel, s
        self._flag = FLAG_DOWN
        self._gate = Gate(self.cfg, self.est)  # the rear-sliding gate and the rates it looks ahead along
        self._mu_used = _NAN  # friction in use, low-passed (monitor.phi_from_sliding)
        self._phi_source, self._phi_std = PhiSource.PRIOR, _NAN  # of the φ last decided (_decide_phi)
        cfg = self.cfg
        self._grip = FrictionEstimator(cfg.phi, cfg.estimator.mu0_std * cfg.phi, cfg.friction_memory)
        self._peak = PeakSlip(cfg.peak_slip_per_mu, cfg.peak_hold_time)  # the rear tyre's peak slip angle per μ
        self._used: float | None = None  # this cycle's friction in use (None: not computed)
        self._grip_dt = 0.0  # s, this cycle's step of the friction estimate
        self._t_curves = _NINF  # s, the tyre curves' last reading (_read_curves)
        self._t_used: float | None = None  # s
        self._yaw_acc = RateFilter(RATE_TAU)  # ṙ, rad/s² (the friction in use's I_z·ṙ)
        self._used_rate = RateFilter(GAIN_TAU)  # 1/s, of the friction in use (_gaining)
        self._t_cycle: float | None = None  # s, last cycle time
        self._t_reset = _NINF  # s, last filter reset
        self._any = False  # any sample used yet

    def reset(self) -> None:
        """Forget the filter state and buffered samples (time jumped back, bag loop)."""
        for s in self._buf:
            self._count(s.channel, "rejected_reset")
        self._buf.clear()
        self._buf_sorted, self._buf_max = True, _NINF
        self.est.reset()
        self._clear_state()

    def restart(self) -> None:
        """``reset`` as a restart of the filter (a user's reset service): counted in the estimator's
        ``resets``, and the next cycles report ``filter_reset`` while it settles."""
        self.reset()
        self.est.restart(None)

    def counts(self) -> dict[str, dict[str, int]]:
        """Per channel name: {'received': n, 'used': n, 'rejected_<reason>': n, 'buffered': n}, and for the
        vehicle speed 'standby': n (kept beside fresh undriven wheels, ``vehicle_speed.use: fallback``)."""
        out = {CHANNEL_NAMES[ch]: dict(c, buffered=0) for ch, c in self._counts.items()}
        for s in self._buf:
            out[CHANNEL_NAMES[s.channel]]["buffered"] += 1
        return out

    def buffered(self) -> int:
        """Samples pushed and not yet consumed by a cycle."""
        return len(self._buf)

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

    # ---------------------------------------------------------------- cycle
    def cycle(self, t: float) -> CycleResult:
        """Consume buffered samples with stamp ≤ t (s) in time order and evaluate at t."""
        est = self.est
        if self._t_cycle is not None and t < self._t_cycle - self.cfg.estimator.time_jump_back:
            est.restart(None)  # time jumped back (bag loop): start again, keep the counts
            self._last.clear()
            self._inputs.w_rear = self._inputs.w_rear_prev = _NAN
            self._flag = lowered(self._flag)
        self._t_cycle = t
        buf = self._buf
        if buf:
            if self._buf_sorted and self._buf_max <= t:
                due, self._buf = buf, []
                self._buf_max = _NINF
            else:
                due = sorted((s for s in buf if s.t <= t), key=_stamp)
                self._buf = rest = [s for s in buf if s.t > t]
                self._buf_sorted = True
                self._buf_max = _NINF
                for s in rest:
                    if s.t < self._buf_max:
                        self._buf_sorted = False
                    else:
                        self._buf_max = s.t
            last = self._last
            handlers = self._handlers
            counts = self._counts
            take_reset = est.take_reset
            for s in due:
                handler = handlers.get(type(s))
                why = handler(s) if handler is not None else "unknown"
                ch = s.channel
                if why == STANDBY:  # alive, not used: it keeps the input fresh for the fallback
                    self._count(ch, STANDBY)
                    if s.t > last.get(ch, _NINF):
                        last[ch] = s.t
                elif why:
                    self._count(ch, "rejected_" + why)
                else:
                    counts[ch]["used"] += 1
                    self._any = True
                    if s.t > last.get(ch, _NINF):
                        last[ch] = s.t
                if take_reset():
                    self._t_reset = s.t
        if est.take_reset():
            self._t_reset = t
        res = self._evaluate(t)
        res.phi_source, res.phi_std = self._phi_source, self._phi_std
        return res

    def _decide_phi(self, t: float, angle: float, rate: float = 0.0, braked: bool = False,
                    acc: tuple[float, float] | None = None, slip: float = 0.0) -> float:
        """The φ in use at ``t`` (s), decided once per cycle and handed down to the estimator.

        The road_friction topic while fresh (told; the friction learned from the drive goes on learning and
        takes the told value as a reading, ready when the topic goes stale), else the learned friction
        (``_learn``; with ``friction.learn`` off, the parameter); with ``estimator.estimate_friction``
        the filter's μ estimated from it; then, with ``monitor.phi_from_sliding`` and a rear slip angle
        ``angle`` (rad; nan: no state) with its low-passed ``rate`` (rad/s), the friction in use where
        the sliding rear axle says the road is more slippery (friction.phi_from_sliding, from ``acc``,
        the estimator's acceleration_in_use; ``braked``: the rear axle is braked beyond
        gate_slip_ratio, its brake force counts) — a reading of the learned friction too. ``slip``: the
        drive slip S_x (the slip slope). The estimator gets the road's φ when it estimates μ itself,
        else the φ in use (from the next sample on).
        """
        est, cfg, inputs = self.est, self.cfg, self._inputs
        informed = t - inputs.t_friction <= cfg.friction_timeout  # the road_friction topic is fresh
        phi = self._learn(t, angle, rate, braked, acc, slip)  # learned while told too: ready when it goes stale
        if informed:
            phi = inputs.friction
            self._phi_source, self._phi_std = PhiSource.TOLD, 0.0
            if cfg.learn_friction:  # the told value is a reading of the road like any other
                self._grip.read(phi, cfg.friction_peak_std, self._grip_dt)
        estimating = self._estimating
        if estimating:  # the filter's tyre model starts its μ from the road's φ
            road = inputs.friction if informed else cfg.phi
            if road != est.phi or informed != est.phi_informed:
                est.set_phi(road, informed)
            if not informed:
                phi = est.mu
                self._phi_source, self._phi_std = PhiSource.LEARNED, est.mu_std
        if cfg.phi_from_sliding and angle == angle:
            told = phi
            phi, mu = phi_from_sliding(phi, angle, self._flag.on, acc, self._mu_used, self._t_used, t, cfg,
                                       self._yaw_acc.rate, est.steering_angle, rate, braked, used=self._used,
                                       per_mu=self._gate.peak_per_mu, gaining=self._gaining(t, angle, rate, slip))
            self._mu_used, self._t_used = mu, (t if mu == mu else None)
            if phi != told:  # the sliding rear axle's friction in use: a reading of the road's
                self._phi_source, self._phi_std = PhiSource.LEARNED, cfg.friction_peak_std
                if cfg.learn_friction:
                    self._grip.read(phi, cfg.friction_peak_std, self._grip_dt, True, cfg.friction_bound_share)
        if not estimating and (phi != est.phi or informed != est.phi_informed):
            est.set_phi(phi, informed)
        return phi

    def _gaining(self, t: float, angle: float, rate: float, slip: float) -> bool:
        """The rear axle still gains force with its slip angle ``angle`` (rad) rising at ``rate``
        (rad/s): the friction in use (low-passed, last cycle's) rises faster than GAIN_SHARE of its
        secant μ_used/α times that rate. At the top of its curve more slip angle buys no more force;
        below it, it does, whatever the default tyre says (a grippy road's tyre at 4°). Not with a drive
        or brake slip ``slip`` beyond half gate_slip_ratio: then the force that grows is the wheels'
        longitudinal one (a lift-off locking the rear), not the side force of the curve."""
        mu = self._mu_used
        if mu != mu:
            return False
        mu_rate = self._used_rate.update(t, mu)
        return (rate > GAIN_RATE_MIN and angle > 0.0 and abs(slip) < 0.5 * self.cfg.gate_slip_ratio
                and mu_rate > GAIN_SHARE * mu / angle * rate)

    def _read_curves(self, dt: float, acc: tuple[float, float], angle: float, slip: float) -> None:
        """The tyre curves' readings over the last ``dt`` s (every CURVE_EVERY: the bisection's cost, the
        same information): the driven axle's slip slope while its drive slip ``slip`` has settled and
        the car runs nearly straight, and the rear side force along its curve at the rear slip angle
        ``angle`` (rad), from the accelerations ``acc`` (m/s²)."""
        cfg, view, grip = self.cfg, self._gate.view, self._grip
        u_x, u_y = rear_utilisation(acc, self._yaw_acc.rate, self.est.steering_angle, cfg)
        side = abs(u_y)
        if slip > SLIP_MIN and cfg.rear_drive and cfg.slip_stiffness > 0.0 and abs(view.slip_rate) < SLIP_RATE_MAX \
                and side < SLIP_SIDE_MAX:  # settled (the force caught up), straight (little combined slip)
            z, sd = slip_friction(slip / (1.0 - slip), u_x, side, cfg.slip_stiffness, cfg.slip_shape,
                                  cfg.slip_curvature, SLIP_FORCE_SD, SLIP_KAPPA_SD)
            grip.read(z, sd, dt)
        if cfg.friction_side_curve and angle > PEAK_ANGLE_MIN and self.est.x.item(0) > SIDE_SPEED_MIN \
                and abs(slip) < 0.5 * cfg.gate_slip_ratio:  # the rear axle's side force along its tyre curve
            est = cfg.estimator
            z, sd = slip_friction(math.tan(angle), side, 0.0, est.c_norm, est.shape, 0.0, SIDE_FORCE_SD,
                                  SIDE_ANGLE_SD)
            grip.read(z, sd, dt, counted=False)  # the filter's angle is computed with the φ in use: not counted

    def _learn(self, t: float, angle: float, rate: float, braked: bool, acc: tuple[float, float] | None,
               slip: float) -> float:
        """The friction learned from the drive at ``t`` (s) (grip.FrictionEstimator), its σ and source
        set: the memory toward the prior ``phi``, the friction used without sliding (the lower bound)
        while the flag is down, the driven axle's slip slope in traction (``slip`` S_x, ``acc`` the
        accelerations), and the rear tyre's peak slip angle from steady holds of the rear slip angle
        ``angle`` (rad) at its ``rate`` (rad/s). With ``friction.learn`` off: the parameter phi."""
        cfg, grip, view = self.cfg, self._grip, self._gate.view
        prior, prior_std = cfg.phi, cfg.estimator.mu0_std * cfg.phi
        if not cfg.learn_friction:
            self._used = None
            self._phi_source, self._phi_std = PhiSource.PRIOR, prior_std
            return prior
        self._grip_dt = dt = grip.advance(t, prior, prior_std)
        yaw, steer = self._yaw_acc.rate, self.est.steering_angle
        used = friction_used(acc, yaw, steer, cfg, braked)
        self._used = used
        free = not (self._flag.on or view.kinematic)
        grip.utilise(t, used if free else _NAN, cfg.friction_bound_tau)
        if free and view.front_slip > _FRONT_AT_PEAK * view.front_threshold and grip.used > SLIP_FORCE_MIN \
                and self.est.x.item(0) > FRONT_SPEED_MIN:  # the front axle at the top of its curve uses all the
            # road has (a force too small to be measured, a stuck accelerometer's, is no reading; nor a
            # slip angle at parking speed, which is the steering geometry's)
            grip.read(grip.used, cfg.friction_peak_std, dt, True, cfg.friction_bound_share)
        if acc is not None and free and t - self._t_curves >= CURVE_EVERY - TIME_EPS:
            self._read_curves(t - self._t_curves if self._t_curves > _NINF else dt, acc, angle, slip)
            self._t_curves = t
        value, std, learned = grip.reading(cfg.friction_bound_share)
        low = MU_MIN if prior > MU_MIN else prior  # a prior below the learned range is the user's to set
        value = low if value < low else (MU_MAX if value > MU_MAX else value)
        if cfg.learn_peak_slip and angle == angle:
            steady = (not self._flag.on and not view.kinematic and angle > 0.5 * cfg.gate_slip_angle
                      and abs(rate) < PEAK_RATE and abs(view.yaw_excess) < SIDESLIP_GROWTH
                      and slip < 0.5 * cfg.gate_slip_ratio)
            mu = used if used > value else value  # nan keeps the estimate
            self._gate.peak_per_mu = self._peak.update(t, cfg.gate_peak_share * angle, steady, mu)
        self._phi_source, self._phi_std = (PhiSource.LEARNED if learned else PhiSource.PRIOR), std
        return value

    def _evaluate(self, t: float) -> CycleResult:
        """The outputs at cycle time ``t`` (s) from the filter state after this cycle's samples."""
        est, cfg = self.est, self.cfg
        stale = stale_inputs(t, self._last, cfg.input_timeout, cfg.estimator.use_acceleration)
        if not self._any:
            return _invalid(t, self._decide_phi(t, _NAN), Status.NO_DATA, Level.STALE, "no input received yet",
                            stale)
        if not est.initialised:
            return _invalid(t, self._decide_phi(t, _NAN), Status.STALE, Level.STALE,
                            "waiting for wheel speeds: " + ", ".join(stale), stale)
        x = est.state()
        vx, vy, r = x[0], x[1], x[2]
        no_wheels = speed_only(t, self._last, cfg.input_timeout)  # V from vehicle_speed alone
        v_circ = _NAN if no_wheels else cfg.vehicle.wheel_radius * self._inputs.w_rear
        circ_ok = _isfinite(v_circ) and v_circ > 0.1
        s_x = drive_slip(vx, v_circ) if circ_ok else 0.0
        est.set_drive_slip(s_x)
        if not (_isfinite(vx) and _isfinite(vy) and _isfinite(r)) or vx <= 0.0:
            return self._unevaluated(t, vx, vy, r, stale)
        if cfg.phi_from_sliding:  # ṙ for the rear axle's side force (monitor.phi_from_sliding)
            self._yaw_acc.update(t, r)
        sign = 1.0 if r >= 0.0 else -1.0
        delta1 = front_slip_angle(vx, vy, r, cfg.vehicle.a, sign)
        delta2 = rear_slip_angle(vx, vy, r, cfg.vehicle.wheelbase - cfg.vehicle.a, sign)
        # the gate watches the rear axle sliding outwards; below estimator.model_speed the filter follows
        # the kinematic single track, its slip angles the geometry's, not measured (Gate.rear_angle)
        angle, rate = self._gate.rear_angle(t, delta2, vx < cfg.estimator.model_speed)
        s_gate = self._rear_slip(vx, v_circ, s_x) if circ_ok else s_x
        acc = est.acceleration_in_use()  # a braked rear axle's brake force counts in the friction in use
        phi = self._decide_phi(t, angle, rate, s_x < 0.0 and s_gate > cfg.gate_slip_ratio, acc, s_x)
        gate = self._gate.decide(t, phi, s_gate, acc, vx, vy, r)
        res = self._judge(t, stale, x, phi, s_x, delta1, delta2, gate, no_wheels)
        res.slip_ratio_std = res.v_x_std / v_circ if circ_ok else _NAN
        res.extras["v_circ"] = v_circ if _isfinite(v_circ) else _NAN
        return res

    def _rear_slip(self, vx: float, v_circ: float, s_x: float) -> float:
        """The gate's rear slip (drive or brake), spike-proof over the last two wheel samples (rear_slip)."""
        v_prev = self.cfg.vehicle.wheel_radius * self._inputs.w_rear_prev
        if not (_isfinite(v_prev) and v_prev > 0.1):
            v_prev = _NAN
        return rear_slip(s_x, drive_slip(vx, v_prev), vx, v_circ, v_prev)

    def _judge(self, t: float, stale: tuple[str, ...], x: StateEstimate, phi: float, s_x: float, delta1: float,
               delta2: float, gate: GateDecision, no_wheels: bool) -> CycleResult:
        """Eq. (23) and V_Xstab at the state ``x``, the flag from them and the ``gate``, the status: the
        cycle's result (the caller adds S_x's σ and the rim speed)."""
        cfg, model, est = self.cfg, self.model, self.est
        vx, vy, r = x[0], x[1], x[2]
        s_eval, mode = clamp_slip(s_x)
        ev = model.evaluate(vx, r, phi, s_eval, delta1)
        moving = vx >= cfg.v_min
        rotating = abs(r) >= cfg.omega_min
        vxs = _NAN
        raw = False
        if moving and rotating:
            vxs = model.v_xstab(r, phi, s_eval, delta1)
            raw = vx > vxs
        eps = cast(float, ev.epsilon_z)
        block = block_reason(bool(stale), moving, rotating, cfg.rear_drive, eps)  # incl. the singular rule
        before = self._flag
        self._flag = flag = update_flag(before, t, block != "", raw, vx, vxs, gate.sliding, gate.holding, cfg)
        status, level, msg = cycle_status(stale, t - self._t_reset, cfg.drive, bool(ev.singular), moving, rotating,
                                          mode, vx, r, s_x, no_wheels)
        view = self._gate.view
        if view.plowing and not flag.on and status in _UNDERSTEER_OVER:
            status, level, msg = understeer_status(view.front_slip, view.front_threshold, view.angle)
        vstd, beta_std, d1_std = est.stds(cfg.vehicle.a)
        # positional in CycleResult's field order (t … valid, v_x_std … sideslip_angle_std, extras, reason)
        return CycleResult(
            t, vx, r, s_x, delta1, delta2, sideslip(vx, vy), phi, eps, vxs, raw, flag.on, status, level,
            msg, stale, True, vstd, _NAN, d1_std, beta_std,
            {"v_y": vy, "gyro_bias": x[3], "accel_scale": x[4], "steering": est.steering_angle,
             "gate_sliding": float(gate.sliding), "v_circ": _NAN, "front_tyre_slip": view.front_slip},
            flag_reason(before, flag, t, block, raw, gate, cfg),
        )

    def _unevaluated(self, t: float, vx: float, vy: float, r: float, stale: tuple[str, ...]) -> CycleResult:
        """A state that eq. (23) cannot take: standing or reversing (v_x ≤ 0), or not finite (restarts the filter)."""
        est = self.est
        phi = self._decide_phi(t, _NAN)
        finite = _isfinite(vx) and _isfinite(vy) and _isfinite(r)
        if not finite:
            est.restart(est.t)
            self._t_reset = t
        if _isfinite(vx) and vx <= 0.0:
            return self._result_standstill(t, vx, r, phi, stale)
        return _invalid(t, phi, Status.INVALID, Level.ERROR, "estimator state not finite", stale)

    def _result_standstill(self, t: float, vx: float, r: float, phi: float, stale: tuple[str, ...]) -> CycleResult:
        status, level, msg = standstill_status(stale, vx)
        self._flag = lowered(self._flag)
        return CycleResult(t=t, v_x=vx, omega_z=r, slip_ratio=0.0, front_slip_angle=0.0,
                           rear_slip_angle=0.0, sideslip_angle=0.0, phi=phi, epsilon_z=_NAN,
                           v_xstab=_NAN, raw_risk=False, skid_risk=False, status=status, level=level,
                           message=msg, stale=stale, reason=Status.STALE if stale else Status.NOT_MOVING)


def _stamp(s: Sample) -> tuple[float, int]:
    return (s.t, int(s.channel))


def _invalid(t: float, phi: float, status: str, level: Level, msg: str, stale: tuple[str, ...]) -> CycleResult:
    return CycleResult(t=t, v_x=_NAN, omega_z=_NAN, slip_ratio=_NAN, front_slip_angle=_NAN,
                       rear_slip_angle=_NAN, sideslip_angle=_NAN, phi=phi, epsilon_z=_NAN, v_xstab=_NAN,
                       raw_risk=False, skid_risk=False, status=status, level=level, message=msg,
                       stale=stale, valid=False, reason=status)  # the flag is down: no state to judge
