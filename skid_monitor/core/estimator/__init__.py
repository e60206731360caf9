"""Vehicle state estimator: an extended Kalman filter over v_x, v_y, yaw rate r, gyro bias b_g,
the lateral accelerometer's scale error k and (optionally) the road's grip μ.

State ``x = [v_x, v_y, r, b_g, k, μ]`` (m/s, m/s, rad/s, rad/s, 1, 1), body frame REP-103 at the
centre of mass. k models the roll leakage of a body-fixed IMU: the body rolls out of the bend by an
angle proportional to a_y, so the sensor reads ``a_y·(1 + k)`` (k ≈ g·roll gradient, 0.05–0.12
for cars); it is learnt where the tyre model anchors v_y and keeps the integration honest where it
cannot (in a skid). μ is frozen at φ (parameter or road_friction topic) unless
``estimator.estimate_friction`` is set (experimental, off by default): then it is a random walk
starting at φ and is observed through the a_y pseudo-measurement where the tyre curve bends
(∂F/∂μ is zero in its linear range).

Process model (single track, explicit Euler in sub-steps of at most ``MAX_STEP`` s; the state is
predicted to every measurement's stamp, the covariance in steps of at least ``P_STEP`` = 5 ms, so
that the 1–3 ms phase offsets between sensors cost one covariance propagation per cycle, not four):

- ``v_x' = a_x + r·v_y`` with ``a_x`` the accelerometer when it is fresh, else 0 (random walk
  driven by ``estimator.process_accel``);
- without a fresh accelerometer: ``v_y' = (F_yf·cos δ + F_yr)/m − r·v_x`` and
  ``r' = (a·F_yf·cos δ − b·F_yr)/I_z`` (tyre model), b = L − a, I_z = m·i_z²;
- with it: ``v_y' = a_y,meas/(1 + k) − r·v_x`` and, while the gyro is fresh too, ``r' = 0``
  (random walk ``estimator.process_yaw_accel``, corrected by the gyro; without the gyro r follows the tyre
  model's yaw moment; the velocities' process noise is then ``estimator.accel_noise``); the
  tyre model enters through the a_y pseudo-measurement only, so a wrong tyre model or a wrong φ
  (an unannounced ice patch) biases v_y slowly instead of pinning it;
- ``b_g' = 0`` (random walk ``estimator.gyro_bias_walk``), ``k' = 0``
  (``estimator.accel_scale_walk``), ``μ' = 0`` (``estimator.friction_walk``).

Tyre model per axle (simplified magic formula): ``F_y = −D·sin(C·atan(B·α))`` with the static
axle load F_z, peak ``D = μ·F_z`` (μ = φ unless estimated), shape ``C = estimator.tyre_shape`` and ``B = C_α/(C·D)``,
``C_α = estimator.cornering_stiffness·F_z``; on the driven axle the peak shrinks with the drive
slip S_x (friction circle, ``D = φ·F_z·sqrt(1 − min(S_x/estimator.slip_peak, 1)²)``, at least
10 %). Slip angles
``α_f = atan((v_y + a·r)/v_x) − δ``, ``α_r = atan((v_y − b·r)/v_x)``. Below
``estimator.model_speed`` the lateral states relax to the kinematic single track instead (the tyre
model is stiff and meaningless at walking pace).

Measurements (sequential scalar updates, each gated by its innovation χ²):

- gyro: ``z = r + b_g``;
- the undriven axle's wheel speeds (front for rear drive, rear for front drive, both axles with
  inflated noise for all-wheel drive), as the mean of the axle's two wheels along their heading:
  ``r_d·(ω_l + ω_r)/2 = v_x·cos δ + (v_y + a·r)·sin δ`` (front), ``v_x`` (rear); with one wheel
  only, that wheel: ``(v_x ∓ r·track/2)·cos δ + (v_y + a·r)·sin δ``. The left-right difference is
  not used for r: rolling-radius tolerances and the 0.0625 km/h quantisation of CAN wheel speeds
  make it a biased yaw-rate sensor (0.1 % radius error is 0.01 rad/s at 15 m/s), worse than a gyro;
- all wheels at rest: ``v_y = r = 0`` (this is where the gyro bias is learnt);
- accelerometer a_y when fresh and above ``model_speed``: ``z = (F_yf·cos δ + F_yr)/m`` with the
  noise ``accel_noise² + tyre_model_noise²`` per 10 ms — a pseudo-measurement that ties v_y to
  the tyre model while the integrated ``a_y`` carries the transients. It is a slow anchor, so it
  is applied every ``ANCHOR_DT`` = 50 ms with the variance scaled to the time it stands for (the
  same information at any IMU rate), and skipped where the tyre curve is flat (near its peak)
  unless μ is estimated;
- a reported vehicle speed: ``z = v_x``.

Why an EKF and not a UKF: the model is smooth and only mildly nonlinear, its Jacobian is cheap in
closed form, and an UKF needs 2n+1 = 13 model evaluations per prediction — far more than the
40 µs cycle budget in Python (``python -m benchmarks.estimator`` measures both filterpy classes).
filterpy's ``ExtendedKalmanFilter`` is the filter object (x, P, Q, R live in it, and
``update_filterpy`` runs filterpy's own update for cross-checks); the per-sample predict/update use
the same equations on preallocated arrays, because filterpy's generic methods allocate and invert
per call (measured in the benchmark).

Time: the filter predicts to each measurement's own stamp (the steering angle, a held process
input, is applied at the filter time without a prediction of its own). A sample older than the
filter time by at most ``estimator.max_sample_age`` is applied at the filter time without
predicting backwards; an older one is rejected (``too_old``). A clock that jumps back by more
than ``estimator.time_jump_back`` (a bag loop) is detected by the monitor from its cycle times and
resets the filter; a single stray old stamp does not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from skid_monitor.core.params import Value, defaults

MAX_STEP = 0.01  # s, longest explicit Euler step of the process model
P_STEP = 0.005  # s, the covariance is propagated in steps of at least this (state: to every stamp)
MAX_GAP = 2.0  # s, a longer silence is propagated in one coarse step (covariance only grows)
BIAS0 = 0.01  # rad/s, prior σ of the gyro bias
SCALE0 = 0.1  # prior σ of the lateral accelerometer's scale error k
K_MAX = 0.3  # |k| used at most
MU_MIN, MU_MAX = 0.05, 1.5  # range of the estimated grip coefficient
STANDSTILL = 0.02  # m/s, all wheels slower than this: the car stands still
SAT_MAX = 0.7  # tyre slope below 30 % of the linear one: no a_y pseudo-measurement
SAT_GAIN = 4.0  # the pseudo-measurement's σ grows by this factor times the saturation
GYRO_HOLD = 0.03  # s, without a gyro sample for longer, r follows the tyre model again
ANCHOR_DT = 0.05  # s, the a_y pseudo-measurement is applied at most this often …
NOISE_DT = 0.01  # s, … with its noise (tyre_model_noise) defined per this much time
KIN_TAU = 0.1  # s, relaxation time to the kinematic single track at low speed
_isfinite = math.isfinite
_H_GYRO = np.array([0.0, 0.0, 1.0, 1.0, 0.0, 0.0])  # measurement row of the gyro: z = r + b_g

# Reasons a measurement can be refused (the Monitor's rejected_<reason> counts).
ACCEPTED = ""
REJECT_OUTLIER = "outlier"
REJECT_TOO_OLD = "too_old"
REJECT_NONFINITE = "nonfinite"


@dataclass(slots=True)
class EstimatorConfig:
    """Everything the filter needs from the parameter table, SI units."""

    mass: float
    a: float
    wheelbase: float
    wheel_radius: float
    track: float
    i_z: float
    drive: str
    wheel_noise: float  # m/s at the rim
    yaw_noise: float
    accel_noise: float
    q_accel: float
    q_yaw: float
    q_bias: float
    q_scale: float
    estimate_mu: bool
    q_mu: float
    mu0_std: float
    gate2: float  # innovation gate squared (χ², one degree of freedom)
    max_sample_age: float
    time_jump_back: float
    c_norm: float  # cornering stiffness per unit axle load, 1/rad
    shape: float  # magic-formula shape factor C of the lateral tyre curve
    slip_peak: float
    model_noise: float
    model_speed: float
    gravity: float

    @classmethod
    def from_params(cls, p: Mapping[str, Value]) -> EstimatorConfig:
        d = defaults()
        d.update(p)
        r_d = float(d["vehicle.wheel_radius"])
        return cls(
            mass=float(d["vehicle.mass"]), a=float(d["vehicle.a"]), wheelbase=float(d["vehicle.wheelbase"]),
            wheel_radius=r_d, track=float(d["vehicle.track_width"]),
            i_z=float(d["vehicle.yaw_radius_of_gyration"]), drive=str(d["drive"]),
            wheel_noise=float(d["estimator.wheel_speed_noise"]) * r_d,
            yaw_noise=float(d["estimator.yaw_rate_noise"]), accel_noise=float(d["estimator.accel_noise"]),
            q_accel=float(d["estimator.process_accel"]), q_yaw=float(d["estimator.process_yaw_accel"]),
            q_bias=float(d["estimator.gyro_bias_walk"]), q_scale=float(d["estimator.accel_scale_walk"]),
            estimate_mu=bool(d["estimator.estimate_friction"]), q_mu=float(d["estimator.friction_walk"]),
            mu0_std=float(d["estimator.friction_prior_std"]),
            gate2=float(d["estimator.innovation_gate"]) ** 2,
            max_sample_age=float(d["estimator.max_sample_age"]),
            time_jump_back=float(d["estimator.time_jump_back"]),
            c_norm=float(d["estimator.cornering_stiffness"]), shape=float(d["estimator.tyre_shape"]),
            slip_peak=float(d["estimator.slip_peak"]),
            model_noise=float(d["estimator.tyre_model_noise"]), model_speed=float(d["estimator.model_speed"]),
            gravity=float(d["gravity"]),
        )


def _side(left: float, right: float, half: float) -> float | None:
    """Lateral offset of the measured point of an axle: 0 for the mean of both wheels, ∓half for one."""
    fl, fr = math.isfinite(left), math.isfinite(right)
    if fl and fr:
        return 0.0
    if fl:
        return -half
    if fr:
        return half
    return None


class Estimator:
    """EKF over [v_x, v_y, r, b_g]; feed it samples in time order, read the state any time."""

    N = 6

    def __init__(self, cfg: EstimatorConfig) -> None:
        self.kf = ExtendedKalmanFilter(dim_x=self.N, dim_z=1)
        self.kf.x = np.zeros(self.N)
        self._F = np.eye(self.N)
        self._F_kinematic = False  # _F holds the pure-kinematics pattern (rows 1–2 as written there)
        self._FT = self._F.T  # a view: follows _F
        self._T = np.zeros((self.N, self.N))
        self._h = np.zeros(self.N)
        self._ph = np.zeros(self.N)
        self._K = np.zeros(self.N)
        self._phc = self._ph.reshape(self.N, 1)
        self._phr = self._ph.reshape(1, self.N)
        self._hph = 0.0
        self._q = np.zeros(self.N)
        self._J = np.zeros((self.N, self.N))
        self._Q = np.zeros((self.N, self.N))
        self._Qh = np.zeros((self.N, self.N))
        self._p_dt = 0.0
        self._I = np.eye(self.N)
        self._qh_h = -1.0  # h for which _Qh = Q·h holds
        self._qh_acc = False
        self._diag = np.arange(self.N) * (self.N + 1)  # flat indices of the diagonal
        self.phi = 0.8
        self.phi_informed = False
        self.set_config(cfg)
        self.reset()

    # ---------------------------------------------------------------- configuration
    def set_config(self, cfg: EstimatorConfig) -> None:
        """Apply new parameters; the state and covariance are kept."""
        self.cfg = cfg
        self._b = cfg.wheelbase - cfg.a
        g = cfg.gravity
        self._fzf = cfg.mass * g * self._b / cfg.wheelbase
        self._fzr = cfg.mass * g * cfg.a / cfg.wheelbase
        self._iz = cfg.mass * cfg.i_z**2
        self._shape = cfg.shape
        self._sat = 0.0
        self._q[:] = (cfg.q_accel**2, cfg.q_accel**2, cfg.q_yaw**2, cfg.q_bias**2, cfg.q_scale**2,
                      cfg.q_mu**2 if cfg.estimate_mu else 0.0)
        self.kf.Q = np.diag(self._q)
        self._Q[:] = self.kf.Q
        # with the IMU as process input the velocities only carry the accelerometer's noise
        self._Q_acc = self._Q.copy()
        self._Q_acc[0, 0] = self._Q_acc[1, 1] = cfg.accel_noise**2
        self._qh_h = -1.0
        self._wheel_var = cfg.wheel_noise**2 * (9.0 if cfg.drive == "all" else 1.0)
        self._yaw_var = cfg.yaw_noise**2

    def reset(self) -> None:
        """Forget the state: the next wheel-speed sample initialises v_x."""
        self.kf.x[:] = 0.0
        self.kf.P = np.diag([100.0, 4.0, 1.0, BIAS0**2, SCALE0**2, 0.0])
        self.kf.x[5] = self.phi
        self.t: float | None = None  # filter time, s
        self._p_dt = 0.0  # s of prediction not yet applied to the covariance
        self.initialised = False
        self.delta = 0.0  # road-wheel steering angle, rad (held)
        self.t_delta = -math.inf
        self.ax = math.nan  # accelerometer (held), m/s²
        self.ay = math.nan
        self.t_acc = -math.inf
        self._t_anchor = -math.inf  # last a_y pseudo-measurement
        self.t_gyro = -math.inf  # last gyro sample
        self.acc_timeout = 0.25
        self.use_acc = True
        self.s_x = 0.0  # drive slip, fed back by the monitor for the driven axle's capacity
        self.wheel_reject_streak = 0.0  # s of consecutive wheel rejections
        self._last_wheel_t: float | None = None  # s, last wheel sample used (init or update)
        self.resets = 0
        self.reset_pending = False  # set on a divergence reset; the monitor reads and clears it

    # ---------------------------------------------------------------- time handling
    def _time(self, t: float) -> str:
        """Bring the filter to time t for a sample stamped t; return '' or a rejection reason."""
        if self.t is None:
            self.t = t
            return ACCEPTED
        dt = t - self.t
        if dt >= 0.0:
            if dt > 0.0:
                self.predict(dt)
                self.t = t
            return ACCEPTED
        if -dt <= self.cfg.max_sample_age:
            return ACCEPTED  # late: applied at the filter time, no prediction backwards
        # Older still: rejected. A clock that really jumped back (bag loop) is seen by the monitor
        # as a cycle time going back, which resets the filter; one stray old stamp must not.
        return REJECT_TOO_OLD

    def _diverged(self, t: float | None = None) -> None:
        self.reset()
        self.t = t
        self.resets += 1
        self.reset_pending = True

    def _mu(self) -> float:
        """Grip coefficient used by the tyre model: the estimated one, or the given φ."""
        if not self.cfg.estimate_mu or self.phi_informed:
            return self.phi
        mu = float(self.kf.x[5])
        return MU_MIN if mu < MU_MIN else (MU_MAX if mu > MU_MAX else mu)

    def set_phi(self, phi: float, informed: bool) -> None:
        """φ from the parameter or a fresh road_friction topic (informed); restarts the μ state
        from it when the source or value changes."""
        if phi == self.phi and informed == self.phi_informed:
            return
        self.phi, self.phi_informed = phi, informed
        self.kf.x[5] = phi
        P = self.kf.P
        P[5, :] = 0.0
        P[:, 5] = 0.0
        if self.cfg.estimate_mu and not informed:
            P[5, 5] = (self.cfg.mu0_std * phi) ** 2

    @property
    def mu(self) -> float:
        """The grip coefficient the filter works with (estimated when estimator.estimate_friction)."""
        return self._mu()

    def _acc_fresh(self) -> bool:
        return self.use_acc and self.t is not None and self.t - self.t_acc <= self.acc_timeout

    # ---------------------------------------------------------------- process model
    def _tyres(self, vx: float, vy: float, r: float, J: bool):
        """Axle lateral forces (N) and, if J, their partials (F, d/dv_x, d/dv_y, d/dr) per axle."""
        cfg = self.cfg
        a, b = cfg.a, self._b
        vxe = vx if vx > 1.0 else 1.0
        phi = self._mu()
        uf = vy + a * r
        ur = vy - b * r
        c = self._shape
        c_f = cfg.c_norm * self._fzf
        c_r = cfg.c_norm * self._fzr
        cap = self._cap
        fmax_f = phi * self._fzf
        if cfg.drive != "rear":
            fmax_f *= cap
        fmax_r = phi * self._fzr
        if cfg.drive != "front":
            fmax_r *= cap
        af = math.atan2(uf, vxe) - self.delta
        ar = math.atan2(ur, vxe)
        # simplified magic formula F = -D·sin(C·atan(B·α)), B = C_α / (C·D)
        bf = c_f / (c * fmax_f)
        br = c_r / (c * fmax_r)
        xf = bf * af
        xr = br * ar
        uf_ = c * math.atan(xf)
        ur_ = c * math.atan(xr)
        Ff = -fmax_f * math.sin(uf_)
        Fr = -fmax_r * math.sin(ur_)
        if not J:
            return Ff, Fr, None
        kf = -c_f * math.cos(uf_) / (1.0 + xf * xf)  # dF/dα
        kr = -c_r * math.cos(ur_) / (1.0 + xr * xr)
        # dF/dμ (D = μ·F_z·cap, B ∝ 1/D): zero in the linear range, large at the peak
        self._dF_dmu = (
            (fmax_f / phi) * (-math.sin(uf_) + c * math.cos(uf_) * xf / (1.0 + xf * xf)),
            (fmax_r / phi) * (-math.sin(ur_) + c * math.cos(ur_) * xr / (1.0 + xr * xr)),
        )
        self._sat = max(1.0 + kf / c_f, 1.0 + kr / c_r)  # 0 linear … 1 at the peak
        nf = vxe * vxe + uf * uf
        nr = vxe * vxe + ur * ur
        dvx = vx > 1.0
        d = (
            kf * (-uf / nf if dvx else 0.0), kf * vxe / nf, kf * a * vxe / nf,
            kr * (-ur / nr if dvx else 0.0), kr * vxe / nr, -kr * b * vxe / nr,
        )
        return Ff, Fr, d

    @property
    def s_x(self) -> float:
        """Drive slip of the driven axle, fed back by the monitor (shrinks its lateral capacity)."""
        return self._s_x

    @s_x.setter
    def s_x(self, value: float) -> None:
        self._s_x = value
        s = value / self.cfg.slip_peak if value > 0.0 else 0.0
        self._cap = 0.1 if s >= 0.995 else max(math.sqrt(1.0 - s * s), 0.1)

    def predict(self, dt: float) -> None:
        """Propagate the state by dt seconds (sub-stepped); the covariance follows in steps ≥ P_STEP."""
        x = self.kf.x
        vx, vy, r = float(x[0]), float(x[1]), float(x[2])
        if dt > MAX_GAP:
            n, h = 1, dt
        else:
            n = math.ceil(dt / MAX_STEP - 1e-9) if dt > MAX_STEP else 1
            h = dt / n
        t = self.t
        ay_in = self.ay
        if (self.use_acc and t is not None and t - self.t_acc <= self.acc_timeout and t - self.t_gyro <= GYRO_HOLD
                and _isfinite(ay_in)):
            # fresh accelerometer and gyro: _deriv's pure-kinematics branch, inlined (same arithmetic)
            ax = self.ax if _isfinite(self.ax) else 0.0
            k = float(x[4])
            k = K_MAX if k > K_MAX else (-K_MAX if k < -K_MAX else k)
            ay = ay_in / (1.0 + k)
            ms = self.cfg.model_speed
            for _ in range(n):
                if vx < ms:
                    dvx, dvy, dr = self._deriv(vx, vy, r, None)
                    r += h * dr
                else:  # r' = 0
                    dvx, dvy = ax + r * vy, ay - r * vx
                vx += h * dvx
                vy += h * dvy
        else:
            deriv = self._deriv
            for _ in range(n):
                dvx, dvy, dr = deriv(vx, vy, r, None)
                vx += h * dvx
                vy += h * dvy
                r += h * dr
        x[0], x[1], x[2] = vx, vy, r
        self._p_dt += dt
        if self._p_dt >= P_STEP:
            self._propagate_cov()

    def _propagate_cov(self) -> None:
        """P ← F·P·Fᵀ + Q·dt over the time accumulated since the last propagation."""
        dt, self._p_dt = self._p_dt, 0.0
        P = self.kf.P
        if dt > MAX_GAP:  # a long silence: the dynamics are not trusted, only the noise grows
            P.flat[self._diag] += self._q * dt
        else:
            vx, vy, r, _b, k, _m = self.kf.x.tolist()
            n = math.ceil(dt / MAX_STEP - 1e-9) if dt > MAX_STEP else 1
            h = dt / n
            F, T, Qh = self._F, self._T, self._Qh
            t = self.t
            acc = self._acc_fresh() and _isfinite(self.ay)
            if acc and t - self.t_gyro <= GYRO_HOLD and vx >= self.cfg.model_speed:
                # _deriv's pure-kinematics Jacobian written straight into F = I + h·J (same values;
                # the entries outside these stay those of I in every branch)
                k = K_MAX if k > K_MAX else (-K_MAX if k < -K_MAX else k)
                day_dk = -(self.ay / (1.0 + k)) / (1.0 + k)
                F[0, 1] = r * h
                F[0, 2] = vy * h
                F[1, 0] = -r * h
                F[1, 2] = -vx * h
                F[1, 4] = day_dk * h
                if not self._F_kinematic:  # the model branch filled these; in this one they are those of I
                    F[1, 1] = 1.0
                    F[2, 0] = F[2, 1] = 0.0
                    F[2, 2] = 1.0
                    self._F_kinematic = True
            else:
                J = self._J
                self._deriv(vx, vy, r, J)
                np.multiply(J, h, out=F)
                F += self._I
                self._F_kinematic = False
            if h != self._qh_h or acc != self._qh_acc:
                np.multiply(self._Q_acc if acc else self._Q, h, out=Qh)
                self._qh_h, self._qh_acc = h, acc
            for _ in range(n):
                np.dot(F, P, out=T)
                np.dot(T, self._FT, out=P)
                P += Qh
        p00 = P[0, 0]
        if not (p00 < 1e6 and _isfinite(p00 + P[1, 1] + P[2, 2])):
            self._diverged(self.t)

    def _deriv(self, vx: float, vy: float, r: float, J: np.ndarray | None) -> tuple[float, float, float]:
        """dv_x/dt, dv_y/dt, dr/dt of the process model; fills the Jacobian J (4×4) if given.

        With a fresh accelerometer the velocities integrate it and r is a random walk (the gyro
        corrects it at 100 Hz; the tyre model's yaw moment is wrong exactly when it matters, in a
        skid), so the tyre model only enters through the a_y pseudo-measurement.
        """
        cfg = self.cfg
        ay_meas = False
        ax = 0.0
        if self.use_acc and self.t is not None and self.t - self.t_acc <= self.acc_timeout:
            ay_meas = math.isfinite(self.ay)
            if math.isfinite(self.ax):
                ax = self.ax
        ms = cfg.model_speed
        gyro = self.t is not None and self.t - self.t_gyro <= GYRO_HOLD
        if ay_meas:  # the accelerometer reads a_y·(1 + k): roll leakage
            k = float(self.kf.x[4])
            k = K_MAX if k > K_MAX else (-K_MAX if k < -K_MAX else k)
            ay = self.ay / (1.0 + k)
            day_dk = -ay / (1.0 + k)
        else:
            ay = day_dk = 0.0
        if J is not None:
            J[1, 4] = day_dk
        if ay_meas and gyro and vx >= ms:  # fast path: pure kinematics
            if J is not None:
                J[0, 1] = r
                J[0, 2] = vy
                J[1, 0], J[1, 1], J[1, 2] = -r, 0.0, -vx
                J[2, 0], J[2, 1], J[2, 2] = 0.0, 0.0, 0.0
            return ax + r * vy, ay - r * vx, 0.0
        # blend weight: tyre model above model_speed, kinematic relaxation below half of it
        v1 = 0.5 * ms
        w = 1.0 if vx >= ms else (0.0 if vx <= v1 else (vx - v1) / (ms - v1))
        m, a, b, iz = cfg.mass, cfg.a, self._b, self._iz
        if ay_meas and gyro:
            vy_dot = ay - r * vx
            r_dot = 0.0
            if J is not None:
                dvy = (-r, 0.0, -vx)
                dr = (0.0, 0.0, 0.0)
        elif ay_meas:  # no gyro: the yaw moment of the tyre model carries r
            cd = math.cos(self.delta)
            Ff, Fr, d = self._tyres(vx, vy, r, J is not None)
            vy_dot = ay - r * vx
            r_dot = (a * Ff * cd - b * Fr) / iz
            if J is not None:
                dvy = (-r, 0.0, -vx)
                dr = ((a * d[0] * cd - b * d[3]) / iz, (a * d[1] * cd - b * d[4]) / iz,
                      (a * d[2] * cd - b * d[5]) / iz)
        else:
            cd = math.cos(self.delta)
            Ff, Fr, d = self._tyres(vx, vy, r, J is not None)
            vy_dot = (Ff * cd + Fr) / m - r * vx
            r_dot = (a * Ff * cd - b * Fr) / iz
            if J is not None:
                # partials of the model part, rows v_y and r, columns v_x, v_y, r
                dvy = ((d[0] * cd + d[3]) / m - r, (d[1] * cd + d[4]) / m, (d[2] * cd + d[5]) / m - vx)
                dr = ((a * d[0] * cd - b * d[3]) / iz, (a * d[1] * cd - b * d[4]) / iz,
                      (a * d[2] * cd - b * d[5]) / iz)
        if w < 1.0:
            tan_d = math.tan(self.delta)
            kl = tan_d / cfg.wheelbase
            r_kin = vx * kl
            k = 1.0 / KIN_TAU
            vy_dot = w * vy_dot + (1.0 - w) * (-(vy - b * r_kin) * k)
            r_dot = w * r_dot + (1.0 - w) * (-(r - r_kin) * k)
            if J is not None:
                dvy = tuple(w * p + (1.0 - w) * q for p, q in zip(dvy, (k * b * kl, -k, 0.0), strict=True))
                dr = tuple(w * p + (1.0 - w) * q for p, q in zip(dr, (k * kl, 0.0, -k), strict=True))
        if J is not None:
            J[0, 1] = r
            J[0, 2] = vy
            J[1, 0], J[1, 1], J[1, 2] = dvy
            J[2, 0], J[2, 1], J[2, 2] = dr
        return ax + r * vy, vy_dot, r_dot

    # ---------------------------------------------------------------- measurement update
    def _update(self, z: float, hx: float, var: float, ph_ready: bool = False) -> bool:
        """Scalar EKF update with the row self._h; False if the innovation is gated out.

        ``ph_ready``: the caller has already put P·h into self._ph and h·P·h into self._hph.
        """
        P = self.kf.P
        ph = self._ph
        if ph_ready:
            S = self._hph + var
        else:
            np.dot(P, self._h, out=ph)
            S = ph.dot(self._h) + var
        y = z - hx
        if y * y > self.cfg.gate2 * S:
            return False
        K = self._K
        np.multiply(ph, y / S, out=K)  # K·y
        self.kf.x += K
        np.dot(self._phc, self._phr, out=self._T)  # outer product (dot: half the time of broadcasting)
        self._T *= 1.0 / S  # K·Hᵀ·P = ph·phᵀ / S
        P -= self._T
        return True

    def update_filterpy(self, z: float, H: np.ndarray, hx: float, var: float) -> None:
        """The same scalar update through filterpy's ExtendedKalmanFilter.update (reference)."""
        Hm = np.asarray(H, float).reshape(1, self.N)
        self.kf.update(np.array([z]), lambda _x: Hm, lambda _x: np.array([hx]), R=var)
        self.kf.x = np.asarray(self.kf.x, float).reshape(self.N)

    # ---------------------------------------------------------------- samples
    def steering(self, t: float, delta: float) -> str:
        """Road-wheel steering angle δ (rad), held until the next one.

        A process input, not a measurement: it does not move the filter time (no prediction to
        its stamp), so the next prediction uses it from the filter time on — at most one sample
        period (≈ 10 ms) early, far below the steering's own bandwidth. Older than the filter time
        by more than ``max_sample_age``: rejected (``too_old``) like any sample.
        """
        if self.t is None:
            self.t = t
        elif t < self.t - self.cfg.max_sample_age:
            return REJECT_TOO_OLD
        if t >= self.t_delta:
            self.delta = delta
            self.t_delta = t
        return ACCEPTED

    def acceleration(self, t: float, ax: float, ay: float) -> str:
        """Accelerometer sample: held as process input; a_y also as a tyre-model pseudo-measurement."""
        why = self._time(t)
        if why:
            return why
        self.ax, self.ay, self.t_acc = ax, ay, max(self.t_acc, t)
        if not (self.initialised and self.use_acc and math.isfinite(ay)):
            return ACCEPTED
        cfg = self.cfg
        x = self.kf.x
        if x[0] < cfg.model_speed:
            return ACCEPTED
        elapsed = t - self._t_anchor
        if 0.0 <= elapsed < ANCHOR_DT:
            return ACCEPTED
        self._t_anchor = t
        Ff, Fr, d = self._tyres(float(x[0]), float(x[1]), float(x[2]), True)
        cd = math.cos(self.delta)
        m = cfg.mass
        k = float(x[4])
        k = K_MAX if k > K_MAX else (-K_MAX if k < -K_MAX else k)
        g = 1.0 + k
        ay_mod = (Ff * cd + Fr) / m
        h = self._h
        h[0] = g * (d[0] * cd + d[3]) / m
        h[1] = g * (d[1] * cd + d[4]) / m
        h[2] = g * (d[2] * cd + d[5]) / m
        h[3] = 0.0
        h[4] = ay_mod
        est_mu = cfg.estimate_mu and not self.phi_informed
        h[5] = g * (self._dF_dmu[0] * cd + self._dF_dmu[1]) / m if est_mu else 0.0
        if self._sat > SAT_MAX and not est_mu:  # near the peak the model says nothing about α …
            return ACCEPTED  # … but with μ estimated, exactly there it says something about μ
        sig = cfg.model_noise * (1.0 + SAT_GAIN * self._sat)
        # the noise is defined per NOISE_DT of anchoring: scale by the time this update stands for
        share = NOISE_DT / min(max(elapsed, NOISE_DT), 0.5)
        ok = self._update(ay, g * ay_mod, (cfg.accel_noise**2 + sig * sig) * share)
        return ACCEPTED if ok else REJECT_OUTLIER

    def yaw_rate(self, t: float, r: float) -> str:
        """Gyro sample z = r + b_g (rad/s)."""
        why = self._time(t)
        if why:
            return why
        x = self.kf.x
        if not self.initialised:
            x[2] = r - x[3]
        if t > self.t_gyro:
            self.t_gyro = t
        ph = self._ph
        np.dot(self.kf.P, _H_GYRO, out=ph)
        _, _, p2, p3, _, _ = ph.tolist()
        self._hph = p2 + p3
        _, _, x2, x3, _, _ = x.tolist()
        ok = self._update(r, x2 + x3, self._yaw_var, True)
        return ACCEPTED if ok else REJECT_OUTLIER

    def vehicle_speed(self, t: float, v: float, var: float = 0.3**2) -> str:
        """A speed the car reports itself, m/s: z = v_x."""
        why = self._time(t)
        if why:
            return why
        h = self._h
        h[:] = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if not self.initialised:
            self.kf.x[0] = v
            return ACCEPTED
        ok = self._update(v, float(self.kf.x[0]), var)
        return ACCEPTED if ok else REJECT_OUTLIER

    def wheels(self, t: float, fl: float, fr: float, rl: float, rr: float) -> str:
        """Wheel angular speeds (rad/s, nan = not measured); updates with the undriven wheels."""
        why = self._time(t)
        if why:
            return why
        cfg = self.cfg
        rd = cfg.wheel_radius
        drive = cfg.drive
        x = self.kf.x
        if not self.initialised:
            use = (fl, fr) if drive == "rear" else ((rl, rr) if drive == "front" else (fl, fr, rl, rr))
            vals = [w for w in use if math.isfinite(w)]
            if not vals:
                vals = [w for w in (fl, fr, rl, rr) if math.isfinite(w)]
            if not vals:
                return REJECT_NONFINITE
            x[0] = rd * (min(vals) if drive == "all" else sum(vals) / len(vals))
            x[1] = 0.0
            self.initialised = True
            self._last_wheel_t = t
            return ACCEPTED
        h = self._h
        half = 0.5 * cfg.track
        tried = accepted = 0
        var = self._wheel_var
        if drive != "front":  # front wheels undriven (or all driven)
            cd, sd = math.cos(self.delta), math.sin(self.delta)
            side = _side(fl, fr, half)
            if side is not None:
                tried += 1
                z = rd * (0.5 * (fl + fr) if side == 0.0 else (fl if side < 0.0 else fr))
                vx, vy, r = float(x[0]), float(x[1]), float(x[2])
                h[:] = (cd, sd, side * cd + cfg.a * sd, 0.0, 0.0, 0.0)
                hx = (vx + side * r) * cd + (vy + cfg.a * r) * sd
                accepted += self._update(z, hx, var if side else 0.5 * var)
        if drive != "rear":
            side = _side(rl, rr, half)
            if side is not None:
                tried += 1
                z = rd * (0.5 * (rl + rr) if side == 0.0 else (rl if side < 0.0 else rr))
                vx, r = float(x[0]), float(x[2])
                h[:] = (1.0, 0.0, side, 0.0, 0.0, 0.0)
                accepted += self._update(z, vx + side * r, var if side else 0.5 * var)
        if tried and not accepted:
            return self._wheel_rejected(t)
        self.wheel_reject_streak = 0.0
        self._last_wheel_t = t
        lim, inf = STANDSTILL, math.inf  # standstill: every measured (finite) wheel below STANDSTILL
        if not (lim <= abs(fl) * rd < inf or lim <= abs(fr) * rd < inf or lim <= abs(rl) * rd < inf
                or lim <= abs(rr) * rd < inf) and (_isfinite(fl) or _isfinite(fr) or _isfinite(rl)
                                                   or _isfinite(rr)):
            self._standstill()
        return ACCEPTED

    def _standstill(self) -> None:
        """All wheels at rest: the car does not move or turn (v_y = r = 0), which fixes the gyro bias."""
        h = self._h
        for i in (1, 2):
            h[:] = 0.0
            h[i] = 1.0
            self._update(0.0, float(self.kf.x[i]), 1e-6)

    def _wheel_rejected(self, t: float) -> str:
        last = t if self._last_wheel_t is None else self._last_wheel_t
        self.wheel_reject_streak = t - last
        if self.wheel_reject_streak > 0.5:  # the filter has lost v_x: start again from the wheels
            self._diverged(t)
        return REJECT_OUTLIER

    # ---------------------------------------------------------------- outputs
    def peak_slip_angle(self, mu: float | None = None) -> float:
        """Slip angle (rad) at which the tyre model's lateral force peaks at grip mu (default: φ)."""
        c = self._shape
        return math.tan(0.5 * math.pi / c) * c * (self.phi if mu is None else mu) / self.cfg.c_norm

    @property
    def v_x(self) -> float:
        return float(self.kf.x[0])

    @property
    def v_y(self) -> float:
        return float(self.kf.x[1])

    @property
    def r(self) -> float:
        return float(self.kf.x[2])

    @property
    def gyro_bias(self) -> float:
        return float(self.kf.x[3])

    @property
    def accel_scale(self) -> float:
        """Estimated scale error k of the lateral accelerometer (roll leakage: it reads a_y·(1 + k))."""
        return float(self.kf.x[4])

    def stds(self, lever: float) -> tuple[float, float, float]:
        """σ of v_x (m/s), of β = atan(v_y/v_x) and of atan((v_y + lever·r)/v_x) (rad), from P."""
        vx, vy, r = self.kf.x[:3].tolist()
        P = self.kf.P.ravel().tolist()  # row-major 6×6: one conversion, then plain floats
        p00, p01, p02, p11, p12, p22 = P[0], P[1], P[2], P[7], P[8], P[14]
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
