"""The Estimator: an extended Kalman filter over the States, fed one sample at a time.

Table-driven, as openpilot's car_kf: ``SAMPLES`` says for each ``ObservationKind`` whether the
sample is predicted to and which method applies it (``predict_and_observe`` dispatches on it), and
every scalar update goes through the observation table ``OBSERVATIONS`` (h, H and R by name).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from skid_monitor.core.estimator.backends import Array, Backend, make_backend, make_forecast, make_process, state_arrays
from skid_monitor.core.estimator.config import EstimatorConfig
from skid_monitor.core.estimator.forecast import load_shares, rear_angle_ahead
from skid_monitor.core.estimator.observations import (
    ANCHOR_DT,
    ANCHOR_GAP,
    OBSERVATIONS,
    SAT_MAX,
    STEADY_AY,
    STEADY_DDOT,
    STEADY_RDOT,
    STEADY_TAU,
    STEADY_TIME,
    Observation,
    ObservationKind,
    ObservationModel,
    ObservationNoise,
)
from skid_monitor.core.estimator.process import (
    GYRO_HOLD,
    MAX_GAP,
    ONE_STEP,
    ProcessInput,
    process_noise,
    substeps,
)
from skid_monitor.core.estimator.states import N_STATES, P0, Row, States
from skid_monitor.core.estimator.tyre import TyreModel, drive_capacity

__all__ = ["ACCEPTED", "K_MAX", "REJECT_NONFINITE", "REJECT_OUTLIER", "REJECT_TOO_OLD", "SAMPLES", "Estimator",
           "Intake", "StateEstimate"]

P_STEP = 0.005  # s, the covariance is propagated in steps of at least this (the state: to every stamp)
K_MAX = 0.3  # |k| used at most
MU_MIN, MU_MAX = 0.05, 1.5  # range of the estimated grip coefficient
STANDSTILL = 0.02  # m/s, all wheels slower than this: the car stands still
WHEEL_LOST = 0.5  # s of consecutive wheel rejections after which the filter restarts from the wheels

# Reasons a measurement can be refused (the Monitor's rejected_<reason> counts).
ACCEPTED = ""
REJECT_OUTLIER = "outlier"
REJECT_TOO_OLD = "too_old"
REJECT_NONFINITE = "nonfinite"

_isfinite = math.isfinite
_WHEELS, _YAW_RATE, _STEERING = ObservationKind.WHEELS, ObservationKind.YAW_RATE, ObservationKind.STEERING
_ACCELERATION, _VEHICLE_SPEED = ObservationKind.ACCELERATION, ObservationKind.VEHICLE_SPEED
# the rows of the observation table
_FRONT, _REAR = OBSERVATIONS[Observation.FRONT_AXLE_SPEED], OBSERVATIONS[Observation.REAR_AXLE_SPEED]
_GYRO, _LATERAL = OBSERVATIONS[Observation.GYRO], OBSERVATIONS[Observation.LATERAL_ACCELERATION]
_STEADY, _STANDSTILL = OBSERVATIONS[Observation.STEADY_CORNERING], OBSERVATIONS[Observation.STANDSTILL]
_SPEED = OBSERVATIONS[Observation.VEHICLE_SPEED]
_VX, _VY, _R, _BG, _K, _MU = (States.V_X, States.V_Y, States.YAW_RATE, States.GYRO_BIAS, States.ACCEL_SCALE,
                              States.FRICTION)


class StateEstimate(NamedTuple):
    """The filter state x."""

    v_x: float  # m/s
    v_y: float  # m/s
    r: float  # yaw rate, rad/s
    gyro_bias: float  # rad/s
    accel_scale: float  # k, 1
    mu: float  # grip coefficient, 1


def _clamp_k(k: float) -> float:
    """The accelerometer scale error k as the filter uses it: within ±K_MAX."""
    return K_MAX if k > K_MAX else (-K_MAX if k < -K_MAX else k)


def _side(left: float, right: float, half: float) -> float | None:
    """Lateral offset (m) of an axle's measured point: 0 for the mean of both wheels, ∓half for one."""
    fl, fr = _isfinite(left), _isfinite(right)
    if fl and fr:
        return 0.0
    if fl:
        return -half
    if fr:
        return half
    return None


class Estimator:
    """EKF over the States; feed it samples in time order (``predict_and_observe`` or the per-sample
    wrappers), read ``state()`` any time. ``x`` and ``P`` are the live state and covariance arrays
    (indexed by ``States``); the backend (``cfg.backend``) updates them in place."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        n = N_STATES
        # the state (States) and its covariance, changed in place by the backend (P C-contiguous: a
        # strided view doubles the cost of P·Fᵀ)
        self.x, self.P = state_arrays()
        self._F = np.eye(n)
        self._eye = np.eye(n)
        self._H = np.zeros(n)  # the row of the current update, unless it is one of the prebuilt:
        gyro_row = _GYRO.h([0.0] * n)[1]  # the gyro's (the most frequent) does not depend on x
        self._H_fixed: dict[Observation, Array] = {_GYRO.name: np.array(gyro_row)}
        self._Qh = np.zeros((n, n))
        self._qh_h, self._qh_acc = -1.0, False  # step (s) and process-noise kind for which _Qh holds
        self._u = ProcessInput()
        self._backend: Backend = make_backend(cfg.backend, self.x, self.P)
        self._backend_name = cfg.backend
        self.phi = 0.8
        self.phi_informed = False
        self.set_config(cfg)
        self.reset()

    # ---------------------------------------------------------------- configuration
    def set_config(self, cfg: EstimatorConfig) -> None:
        """Apply new parameters; the state and covariance are kept."""
        self.cfg = cfg
        self._tyres = TyreModel(cfg.mass, cfg.a, cfg.wheelbase, cfg.gravity, cfg.c_norm, cfg.shape, cfg.drive)
        self._process = make_process(cfg.backend, self._tyres, cfg.mass, cfg.wheelbase, cfg.i_z, cfg.model_speed)
        self._ahead = make_forecast(cfg.backend, self._process)  # None: forecast.rear_angle_ahead
        self._noise = ObservationNoise.from_config(cfg)
        self._Q, self._Q_acc = process_noise(cfg)  # per s; _Q_acc: the IMU as process input
        self._qh_h = -1.0
        self._set_mu_source()
        if cfg.backend != self._backend_name:
            self._backend = make_backend(cfg.backend, self.x, self.P)
            self._backend_name = cfg.backend

    def reset(self) -> None:
        """Forget the state: the next wheel-speed sample initialises v_x."""
        self.x[:] = 0.0
        self.x[_K] = self.cfg.k0
        self.x[_MU] = self.phi
        self.P[:] = np.diag(P0)
        self.t: float | None = None  # filter time, s
        self._p_dt = 0.0  # s of prediction not yet applied to the covariance
        self.initialised = False
        self._u.delta = 0.0  # steering_angle: road-wheel angle, rad (held)
        self._t_delta = -math.inf
        self._ax = math.nan  # accelerometer (held), m/s²
        self._ay = math.nan
        self._t_acc = -math.inf
        self._t_anchor = -math.inf  # last a_y pseudo-measurement
        self._r_anchor = self._d_anchor = 0.0  # rad/s, rad: yaw rate and steering angle at it
        self._rdot = self._ddot = 0.0  # rad/s², rad/s: their smoothed rates
        self._steady = 0.0  # s of steady cornering so far
        self._t_gyro = -math.inf  # last gyro sample
        self.set_drive_slip(0.0)
        self._wheel_reject_streak = 0.0  # s of consecutive wheel rejections
        self._last_wheel_t: float | None = None  # s, last wheel sample used (init or update)
        self.undriven_time = -math.inf  # s, last wheel sample whose undriven axle gave v_x (never: drive all)
        self.resets = 0
        self._reset_pending = False

    def restart(self, t: float | None) -> None:
        """Reset, set the filter time to t (s), count it in ``resets`` and mark a reset pending."""
        resets = self.resets
        self.reset()
        self.t = t
        self.resets = resets + 1
        self._reset_pending = True

    def take_reset(self) -> bool:
        """True once after a restart (clears it)."""
        pending, self._reset_pending = self._reset_pending, False
        return pending

    # ---------------------------------------------------------------- friction and drive slip
    @property
    def estimates_friction(self) -> bool:
        """μ is a filter state (estimator.estimate_friction)."""
        return self.cfg.estimate_mu

    @property
    def mu(self) -> float:
        """Grip coefficient the tyre model uses: the estimate (clamped), or φ when not estimated or informed."""
        if not self._mu_live:
            return self.phi
        mu = self.x.item(_MU)
        return MU_MIN if mu < MU_MIN else (MU_MAX if mu > MU_MAX else mu)

    @property
    def mu_std(self) -> float:
        """σ of ``mu`` (nan when μ is not estimated)."""
        if not self._mu_live:
            return math.nan
        var = self.P.item(_MU, _MU)
        return math.sqrt(var) if var > 0.0 else 0.0

    def _set_mu_source(self) -> None:
        """The tyre model's μ: the live estimate, or φ held in the process inputs."""
        self._mu_live = self.cfg.estimate_mu and not self.phi_informed
        self._u.mu = self.phi

    def set_phi(self, phi: float, informed: bool) -> None:
        """φ from the parameter or a fresh road_friction topic (informed); restarts the μ state
        from it when the source or value changes."""
        if phi == self.phi and informed == self.phi_informed:
            return
        self.phi, self.phi_informed = phi, informed
        self._set_mu_source()
        self.x[_MU] = phi
        if not self.cfg.estimate_mu and not self.P.item(_MU, _MU):  # no μ state: its row and column stay 0
            return
        P = self.P
        P[_MU, :] = 0.0
        P[:, _MU] = 0.0
        if self.cfg.estimate_mu and not informed:
            P[_MU, _MU] = (self.cfg.mu0_std * phi) ** 2

    def set_drive_slip(self, s_x: float) -> None:
        """Drive slip of the driven axle (1), fed back by the monitor: it shrinks the axle's lateral peak."""
        self._u.capacity = drive_capacity(s_x, self.cfg.slip_peak)

    @property
    def steering_angle(self) -> float:
        """The held road-wheel angle δ, rad."""
        return self._u.delta

    @steering_angle.setter
    def steering_angle(self, delta: float) -> None:
        self._u.delta = delta

    # ---------------------------------------------------------------- the one entry point
    def predict_and_observe(self, t: float, kind: ObservationKind, z: tuple[float, ...]) -> str:
        """Predict to t (s) and apply the sample z of the given kind; '' if used, else the rejection reason.

        A sample older than the filter time by at most max_sample_age is applied at the filter
        time (no prediction backwards); an older one is rejected. A clock that jumped back is the
        monitor's to detect (restart): a single stray old stamp must not reset the filter. How the
        kind is applied is its row of ``SAMPLES``.
        """
        intake = SAMPLES[kind]
        if self.t is None:
            self.t = t
        elif not intake.predict:  # a held input, applied from the filter time on: no prediction to its stamp
            if t < self.t - self.cfg.max_sample_age:
                return REJECT_TOO_OLD
        else:
            dt = t - self.t
            if dt > 0.0:
                self.predict(dt)
                self.t = t
            elif dt < 0.0 and -dt > self.cfg.max_sample_age:
                return REJECT_TOO_OLD
        return intake.apply(self, t, z)

    def wheels(self, t: float, fl: float, fr: float, rl: float, rr: float) -> str:
        """Wheel angular speeds (rad/s, nan = not measured)."""
        return self.predict_and_observe(t, _WHEELS, (fl, fr, rl, rr))

    def yaw_rate(self, t: float, r: float) -> str:
        """Gyro sample (rad/s)."""
        return self.predict_and_observe(t, _YAW_RATE, (r,))

    def steering(self, t: float, delta: float) -> str:
        """Road-wheel steering angle δ (rad), held until the next one (at most one sample period early)."""
        return self.predict_and_observe(t, _STEERING, (delta,))

    def acceleration(self, t: float, ax: float, ay: float) -> str:
        """Accelerometer sample a_x, a_y (m/s²)."""
        return self.predict_and_observe(t, _ACCELERATION, (ax, ay))

    def vehicle_speed(self, t: float, v: float, var: float | None = None) -> str:
        """A speed the car reports itself (m/s), with variance var ((m/s)²; None: the
        configuration's, ``estimator.vehicle_speed_noise``²)."""
        return self.predict_and_observe(t, _VEHICLE_SPEED, (v,) if var is None else (v, var))

    # ---------------------------------------------------------------- time and prediction
    def _inputs(self) -> ProcessInput:
        """The process inputs held at the filter time (δ, capacity and a given μ are set where they change)."""
        u, cfg, t = self._u, self.cfg, self.t
        if t is None:
            u.acc = u.gyro = False
            u.a_x = u.a_y = u.day_dk = 0.0
        else:
            fresh = cfg.use_acceleration and t - self._t_acc <= cfg.acc_timeout
            ay = self._ay
            u.acc = acc = fresh and _isfinite(ay)
            ax = self._ax
            u.a_x = ax if fresh and _isfinite(ax) else 0.0
            if acc:  # the accelerometer reads a_y·(1 + k): roll leakage; k clamped to ±K_MAX
                k = self.x.item(_K)
                g = 1.0 + (K_MAX if k > K_MAX else (-K_MAX if k < -K_MAX else k))
                u.a_y = a_y = ay / g
                u.day_dk = -a_y / g
            else:
                u.a_y = u.day_dk = 0.0
            u.gyro = t - self._t_gyro <= GYRO_HOLD
        if self._mu_live:
            mu = self.x.item(_MU)
            u.mu = MU_MIN if mu < MU_MIN else (MU_MAX if mu > MU_MAX else mu)
        return u

    def predict(self, dt: float) -> None:
        """Move the state by dt seconds; the covariance follows in steps of at least P_STEP."""
        u = self._inputs()
        self._process.predict(self.x, dt, u)
        self._p_dt += dt
        if self._p_dt >= P_STEP:
            self._propagate(u)

    def _propagate(self, u: ProcessInput) -> None:
        """P ← F·P·Fᵀ + Q·h in the Euler steps of the time accumulated since the last propagation."""
        dt, self._p_dt = self._p_dt, 0.0
        n, h = (1, dt) if dt <= ONE_STEP else substeps(dt)
        Qh = self._Qh
        if dt > MAX_GAP:  # a long silence: the dynamics are not trusted, only the noise grows
            F = self._eye
            np.multiply(self._Q, h, out=Qh)
            self._qh_h = -1.0
        else:
            F = self._F
            self._process.transition(F, self.x, h, u)
            if h != self._qh_h or u.acc is not self._qh_acc:
                np.multiply(self._Q_acc if u.acc else self._Q, h, out=Qh)
                self._qh_h, self._qh_acc = h, u.acc
        self._backend.propagate(F, Qh, n)
        item = self.P.item
        p00 = item(_VX, _VX)
        if not (p00 < 1e6 and _isfinite(p00 + item(_VY, _VY) + item(_R, _R))):
            self.restart(self.t)

    # ---------------------------------------------------------------- measurement update
    def _observe(self, obs: ObservationModel, z: float, predicted: tuple[float, Row], var: float) -> bool:
        """Scalar update z ≈ h(x) with one row ``obs`` of the observation table: ``predicted`` =
        ``obs.h(x, …)`` = (h(x), H) and ``var`` = ``obs.variance(noise, …)``, R in z's unit squared.
        False if the row does not admit z or the innovation χ² is beyond the gate."""
        hx, row = predicted
        admits = obs.admits
        if admits is not None and not admits(z, hx, var):
            return False
        backend = self._backend
        ph = backend.ph
        H = self._H_fixed.get(obs.name)  # the same row, prebuilt (the gyro's)
        if H is None:
            H = self._H
            H[:] = row
        gated = backend.gated
        if gated is not None:  # the compiled backend: P·H, S, this gate and the update in one call
            return gated(H, z, hx, var, self.cfg.gate2)
        self.P.dot(H, out=ph)
        p = ph.tolist()
        h0, h1, h2, h3, h4, h5 = row
        S = p[0] * h0 + p[1] * h1 + p[2] * h2 + p[3] * h3 + p[4] * h4 + p[5] * h5 + var
        y = z - hx
        if y * y > self.cfg.gate2 * S:
            return False
        backend.update(H, p, S, z, hx, var)
        return True

    # ---------------------------------------------------------------- samples
    def _steering(self, t: float, z: tuple[float, ...]) -> str:
        """δ (rad) held as process input from the filter time on (the newest stamp wins)."""
        if t >= self._t_delta:
            self._u.delta = z[0]
            self._t_delta = t
        return ACCEPTED

    def _acceleration(self, t: float, z: tuple[float, ...]) -> str:
        """Held as process input; a_y also anchors v_y to the tyre model every ANCHOR_DT."""
        ax, ay = z[0], z[1]
        self._ax, self._ay, self._t_acc = ax, ay, max(self._t_acc, t)
        cfg = self.cfg
        if not (self.initialised and cfg.use_acceleration and _isfinite(ay)):
            return ACCEPTED
        if self.x.item(_VX) < cfg.model_speed:
            return ACCEPTED
        elapsed = t - self._t_anchor
        if 0.0 <= elapsed < ANCHOR_DT:
            return ACCEPTED
        self._t_anchor = t
        x = self.x.tolist()
        u = self._u
        self._steady_anchor(x, ay, elapsed)  # k from steady cornering, then the tyre model's anchor
        x = self.x.tolist()
        forces = self._tyres.forces(x[_VX], x[_VY], x[_R], u.delta, self.mu, u.capacity, True)
        est_mu = cfg.estimate_mu and not self.phi_informed
        if forces.saturation > SAT_MAX and not est_mu:  # near the peak the model says nothing about α …
            return ACCEPTED  # … but with μ estimated, exactly there it says something about μ
        ok = self._observe(_LATERAL, ay, _LATERAL.h(x, forces, math.cos(u.delta), cfg.mass, _clamp_k(x[_K]), est_mu),
                           _LATERAL.variance(self._noise, forces.saturation, elapsed))
        return ACCEPTED if ok else REJECT_OUTLIER

    def _steady_anchor(self, x: list[float], ay: float, elapsed: float) -> None:
        """In steady cornering v_y is constant, so the accelerometer reads (1 + k)·r·v_x: learns k.

        Steady: the yaw rate's and the steering angle's rates (smoothed over STEADY_TAU) within
        STEADY_RDOT and STEADY_DDOT for STEADY_TIME and |a_y| at least STEADY_AY — at any utilisation
        of the tyres: near the limit, where the tyre model's anchor stops (SAT_MAX), this is what keeps
        v_y from drifting on a gyro bias or an accelerometer offset. A rear axle sliding out reads less
        than r·v_x (v_y grows outwards) and is left out, one-sided (roll leakage only ever adds). The
        variance adds (b·ṙ)², the v_y' a yaw rate still changing that fast could come with.
        """
        r, delta = x[_R], self._u.delta
        r_prev, d_prev = self._r_anchor, self._d_anchor
        self._r_anchor, self._d_anchor = r, delta
        if not 0.0 < elapsed <= ANCHOR_GAP:
            self._steady = self._rdot = self._ddot = 0.0
            return
        w = min(elapsed / STEADY_TAU, 1.0)
        self._rdot = rdot = self._rdot + w * ((r - r_prev) / elapsed - self._rdot)
        self._ddot = ddot = self._ddot + w * ((delta - d_prev) / elapsed - self._ddot)
        self._steady = self._steady + elapsed if abs(rdot) < STEADY_RDOT and abs(ddot) < STEADY_DDOT else 0.0
        if self._steady < STEADY_TIME or abs(ay) < STEADY_AY:
            return
        cfg = self.cfg  # one-sided (the table's admits): a reading clearly less than r·v_x leaves k alone
        self._observe(_STEADY, ay, _STEADY.h(x, _clamp_k(x[_K])),
                      _STEADY.variance(self._noise, elapsed, (cfg.wheelbase - cfg.a) * rdot))

    def _gyro(self, t: float, z: tuple[float, ...]) -> str:
        """r + b_g (rad/s) observed; the first sample initialises r."""
        r = z[0]
        x = self.x
        if not self.initialised:
            x[_R] = r - x[_BG]
        if t > self._t_gyro:
            self._t_gyro = t
        ok = self._observe(_GYRO, r, _GYRO.h(x.tolist()), _GYRO.variance(self._noise))
        return ACCEPTED if ok else REJECT_OUTLIER

    def _vehicle_speed(self, _t: float, z: tuple[float, ...]) -> str:
        """v_x observed, with z's own variance if it has one; the first speed before any wheel speeds
        initialises v_x (v_y = 0), as those would."""
        v = z[0]
        if not self.initialised:
            self.x[_VX] = v
            self.x[_VY] = 0.0
            self.initialised = True
            return ACCEPTED
        var = _SPEED.variance(self._noise, None if len(z) < 2 else z[1])
        ok = self._observe(_SPEED, v, _SPEED.h(self.x.tolist()), var)
        return ACCEPTED if ok else REJECT_OUTLIER

    def _wheels(self, t: float, z: tuple[float, ...]) -> str:
        """Updates with the undriven axle(s): the mean of an axle's wheels, or the one measured."""
        fl, fr, rl, rr = z[0], z[1], z[2], z[3]
        cfg = self.cfg
        rd = cfg.wheel_radius
        drive = cfg.drive
        if not self.initialised:
            return self._first_wheels(t, fl, fr, rl, rr)
        half = 0.5 * cfg.track
        tried = accepted = 0
        if drive != "front":  # front wheels undriven (or all driven)
            side = _side(fl, fr, half)
            if side is not None:
                tried += 1
                v = rd * (0.5 * (fl + fr) if side == 0.0 else (fl if side < 0.0 else fr))
                delta = self._u.delta
                predicted = _FRONT.h(self.x.tolist(), math.cos(delta), math.sin(delta), side, cfg.a)
                accepted += self._observe(_FRONT, v, predicted, _FRONT.variance(self._noise, side))
        if drive != "rear":
            side = _side(rl, rr, half)
            if side is not None:
                tried += 1
                v = rd * (0.5 * (rl + rr) if side == 0.0 else (rl if side < 0.0 else rr))
                accepted += self._observe(_REAR, v, _REAR.h(self.x.tolist(), side), _REAR.variance(self._noise, side))
        if tried and not accepted:
            return self._wheels_rejected(t)
        if accepted and drive != "all":
            self.undriven_time = t
        self._wheel_reject_streak = 0.0
        self._last_wheel_t = t
        lim, inf = STANDSTILL, math.inf  # standstill: every measured (finite) wheel below STANDSTILL
        if not (lim <= abs(fl) * rd < inf or lim <= abs(fr) * rd < inf or lim <= abs(rl) * rd < inf
                or lim <= abs(rr) * rd < inf) and (_isfinite(fl) or _isfinite(fr) or _isfinite(rl)
                                                   or _isfinite(rr)):
            for state in (_VY, _R):  # at rest the car neither moves sideways nor turns: learns b_g
                predicted = _STANDSTILL.h(self.x.tolist(), state)
                self._observe(_STANDSTILL, 0.0, predicted, _STANDSTILL.variance(self._noise))
        return ACCEPTED

    def _first_wheels(self, t: float, fl: float, fr: float, rl: float, rr: float) -> str:
        """Initialise v_x from the undriven wheels (any finite ones if none), the slowest for all-wheel drive."""
        drive = self.cfg.drive
        use = (fl, fr) if drive == "rear" else ((rl, rr) if drive == "front" else (fl, fr, rl, rr))
        vals = [w for w in use if _isfinite(w)]
        if vals and drive != "all":
            self.undriven_time = t
        vals = vals or [w for w in (fl, fr, rl, rr) if _isfinite(w)]
        if not vals:
            return REJECT_NONFINITE
        self.x[_VX] = self.cfg.wheel_radius * (min(vals) if drive == "all" else sum(vals) / len(vals))
        self.x[_VY] = 0.0
        self.initialised = True
        self._last_wheel_t = t
        return ACCEPTED

    def _wheels_rejected(self, t: float) -> str:
        last = t if self._last_wheel_t is None else self._last_wheel_t
        self._wheel_reject_streak = t - last
        if self._wheel_reject_streak > WHEEL_LOST:  # the filter has lost v_x: start again from the wheels
            self.restart(t)
        return REJECT_OUTLIER

    # ---------------------------------------------------------------- outputs
    def state(self) -> StateEstimate:
        """The state (v_x, v_y, r, gyro_bias, accel_scale, mu)."""
        return StateEstimate(*self.x.tolist())

    def acceleration_in_use(self) -> tuple[float, float] | None:
        """(a_x, a_y) in m/s² as the process model uses them (a_y without roll leakage), or None
        when the accelerometer is not fresh or a_y not finite."""
        u = self._inputs()
        return (u.a_x, u.a_y) if u.acc else None

    def forecast_rear_angle(self, horizon: float, mu: float, a_x: float, a_y: float, cg_height: float,
                            rear_slip: float) -> float:
        """The largest rear slip angle (rad, > 0 sliding outwards: MODEL.md's δ2) the filter's tyre
        model reaches within ``horizon`` s from the present state (``forecast.rear_angle_ahead``) at grip
        ``mu``, the steering and v_x held, the rear axle's grip shrunk by its slip ``rear_slip`` (-).

        ``a_x``, ``a_y``: the measured accelerations (m/s², roll leakage removed). The drive or brake
        part of a_x (the front tyres' drag in a bend, F_yf·sin δ/m, taken out) moves load between the
        axles at CG height ``cg_height`` (m); what a_y says beyond the model's present lateral force is
        added to v_y' over the whole horizon, so that the forecast starts from what the car does now.
        """
        x = self.x.tolist()
        vx, vy, r = state = (x[_VX], x[_VY], x[_R])
        tyres, cfg, delta = self._tyres, self.cfg, self._u.delta
        if self._ahead is not None:  # the compiled backend: the lines below as one call
            return self._ahead(vx, vy, r, delta, mu, rear_slip, cfg.slip_peak, a_x, a_y, cg_height, cfg.gravity,
                               horizon)
        capacity = drive_capacity(abs(rear_slip), cfg.slip_peak)
        present = f_front, f_rear = tyres.forces(vx, vy, r, delta, mu, capacity, False)[:2]
        loads = load_shares(a_x + f_front * math.sin(delta) / cfg.mass, cg_height, tyres.a, tyres.b, cfg.gravity)
        offset = a_y - (f_front * loads[0] * math.cos(delta) + f_rear * loads[1]) / cfg.mass
        return rear_angle_ahead(tyres, cfg.mass, self._process.i_z, state, delta, mu, capacity, loads, horizon,
                                1.0 if r >= 0.0 else -1.0, offset, present=present)

    def stds(self, lever: float) -> tuple[float, float, float]:
        """σ of v_x (m/s), of β = atan(v_y/v_x) and of atan((v_y + lever·r)/v_x) (rad; lever in m)."""
        x = self.x.tolist()
        vx, vy, r = x[_VX], x[_VY], x[_R]
        P = self.P.ravel().tolist()  # row-major: one conversion, then plain floats
        c = N_STATES  # row length
        p00, p01, p02 = P[_VX * c + _VX], P[_VX * c + _VY], P[_VX * c + _R]
        p11, p12, p22 = P[_VY * c + _VY], P[_VY * c + _R], P[_R * c + _R]
        out = [math.sqrt(p00) if p00 > 0.0 else 0.0]
        for lv in (0.0, lever):
            u = vy + lv * r
            n = vx * vx + u * u
            if n <= 0.0:
                out.append(math.nan)
                continue
            g0, g1, g2 = -u / n, vx / n, lv * vx / n
            var = (g0 * g0 * p00 + g1 * g1 * p11 + g2 * g2 * p22
                   + 2.0 * (g0 * g1 * p01 + g0 * g2 * p02 + g1 * g2 * p12))
            out.append(math.sqrt(var) if var > 0.0 else 0.0)
        return out[0], out[1], out[2]


class Intake(NamedTuple):
    """How a kind of sample enters the filter: one row of ``SAMPLES``."""

    predict: bool  # the filter predicts to the sample's stamp first (else a held input, from the filter time on)
    apply: Callable[[Estimator, float, tuple[float, ...]], str]  # (estimator, t, z) -> '' or the rejection reason


# The dispatch of predict_and_observe: each kind's z layout is ObservationKind's, the scalar
# observations it gives are the rows of OBSERVATIONS naming it.
SAMPLES: dict[ObservationKind, Intake] = {
    _WHEELS: Intake(True, Estimator._wheels),  # front/rear axle speed, standstill
    _YAW_RATE: Intake(True, Estimator._gyro),  # gyro
    _STEERING: Intake(False, Estimator._steering),  # a held process input, no observation
    _ACCELERATION: Intake(True, Estimator._acceleration),  # process input; lateral acceleration, steady cornering
    _VEHICLE_SPEED: Intake(True, Estimator._vehicle_speed),  # vehicle speed
}
