"""The process model f(x, u) of the filter and its Jacobian ∂f/∂x: one function for both.

Single track at the centre of mass, explicit Euler in sub-steps of at most ``MAX_STEP``:

- ``v_x' = a_x + r·v_y`` (a_x the fresh accelerometer, else 0);
- with a fresh accelerometer: ``v_y' = a_y/(1 + k) − r·v_x``; ``r' = 0`` while the gyro is fresh,
  else the tyre model's yaw moment ``(a·F_yf·cos δ − b·F_yr)/I_z``;
- without it: ``v_y' = (F_yf·cos δ + F_yr)/m − r·v_x`` and the same ``r'``;
- below ``model_speed`` the lateral states relax (time constant ``KIN_TAU``) to the kinematic
  single track, blended in between half of it and it: ``v_y = b·r`` about the gyro's r while the gyro
  is fresh and turns the way the steering does, else ``r = v_x·tan δ/L``, ``v_y = b·r``;
- ``b_g' = k' = μ' = 0`` (random walks).

``process_noise`` gives the process noise Q per second, written by state name.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from skid_monitor.core.estimator.config import EstimatorConfig
from skid_monitor.core.estimator.states import States, row
from skid_monitor.core.estimator.tyre import TyreModel

__all__ = ["GYRO_HOLD", "KIN_TAU", "MAX_GAP", "MAX_STEP", "ONE_STEP", "Jacobian", "ProcessInput", "ProcessModel",
           "process_noise", "substeps"]

MAX_STEP = 0.01  # s, longest explicit Euler step
ONE_STEP = MAX_STEP * (1.0 + 0.5e-9)  # s, up to this one step (inside substeps' tolerance: rounding splits none)
MAX_GAP = 2.0  # s, a longer silence is propagated in one coarse step
GYRO_HOLD = 0.03  # s, without a gyro sample for longer r follows the tyre model again
KIN_TAU = 0.1  # s, relaxation time to the kinematic single track at low speed

_VX, _VY, _R, _K = States.V_X, States.V_Y, States.YAW_RATE, States.ACCEL_SCALE

Matrix = npt.NDArray[np.float64]
Jacobian = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def process_noise(cfg: EstimatorConfig) -> tuple[Matrix, Matrix]:
    """The diagonal process noise Q per second (unit² of each state per s), by state: without the
    accelerometer, and with it as the process input (then the velocities carry its noise only).

    v_x, v_y: ``estimator.process_accel``² (``estimator.accel_noise``² with the accelerometer);
    r: ``process_yaw_accel``²; b_g, k, μ: their random walks (μ's 0 unless estimated).
    """
    walks = {"yaw_rate": cfg.q_yaw**2, "gyro_bias": cfg.q_bias**2, "accel_scale": cfg.q_scale**2,
             "friction": cfg.q_mu**2 if cfg.estimate_mu else 0.0}
    q = row(v_x=cfg.q_accel**2, v_y=cfg.q_accel**2, **walks)
    q_acc = row(v_x=cfg.accel_noise**2, v_y=cfg.accel_noise**2, **walks)
    return np.diag(q), np.diag(q_acc)


def substeps(dt: float) -> tuple[int, float]:
    """Number and length (s) of the Euler steps over dt seconds."""
    if dt > MAX_GAP:
        return 1, dt
    n = math.ceil(dt / MAX_STEP - 1e-9) if dt > MAX_STEP else 1
    return n, dt / n


class ProcessInput:
    """The held inputs u of the process model at the filter time."""

    __slots__ = ("a_x", "a_y", "acc", "capacity", "day_dk", "delta", "gyro", "mu")

    def __init__(self) -> None:
        self.acc = False  # accelerometer fresh with a finite a_y: it drives v_x, v_y
        self.gyro = False  # gyro fresh: r is a random walk
        self.a_x = 0.0  # m/s² (0 unless fresh and finite)
        self.a_y = 0.0  # m/s², roll leakage removed: a_y,meas/(1 + k)
        self.day_dk = 0.0  # ∂a_y/∂k, m/s²
        self.delta = 0.0  # road-wheel angle, rad
        self.mu = 0.8  # grip of the tyre model
        self.capacity = 1.0  # share of the driven axle's peak left by the drive slip


class ProcessModel:
    """f(x, u) for v_x, v_y, r (the other states are random walks) and ∂f/∂x."""

    __slots__ = ("_held", "a", "b", "i_z", "mass", "model_speed", "tyres", "wheelbase")

    def __init__(self, tyres: TyreModel, mass: float, wheelbase: float, yaw_radius: float,
                 model_speed: float) -> None:
        """mass kg, wheelbase m, yaw radius of gyration m (I_z = m·i_z²), model_speed m/s."""
        self.tyres = tyres
        self.mass = mass
        self.a, self.b = tyres.a, tyres.b
        self.i_z = mass * yaw_radius**2
        self.wheelbase = wheelbase
        self.model_speed = model_speed
        self._held: tuple[Matrix | None, tuple[float, ...]] = (None, ())  # see transition

    def derivatives(self, vx: float, vy: float, r: float, u: ProcessInput,
                    jac: bool = False) -> tuple[float, float, float, Jacobian | None]:
        """(v_x', v_y', r') in m/s², m/s², rad/s² and, with ``jac``, ∂(v_x', v_y', r')/∂(v_x, v_y, r).

        The remaining partial, ∂v_y'/∂k, is ``u.day_dk``; the other states do not enter f.
        """
        ms = self.model_speed
        kinematic = u.acc and u.gyro
        if kinematic and vx >= ms:  # pure kinematics
            dvx = u.a_x + r * vy
            if jac:
                return dvx, u.a_y - r * vx, 0.0, ((0.0, r, vy), (-r, 0.0, -vx), (0.0, 0.0, 0.0))
            return dvx, u.a_y - r * vx, 0.0, None
        v1 = 0.5 * ms  # blend weight: tyre model above model_speed, kinematic relaxation below v1
        w = 1.0 if vx >= ms else (0.0 if vx <= v1 else (vx - v1) / (ms - v1))
        m, a, b, iz = self.mass, self.a, self.b, self.i_z
        dvy: tuple[float, ...]
        dr: tuple[float, ...]
        if kinematic:
            vy_dot, r_dot = u.a_y - r * vx, 0.0
            dvy, dr = (-r, 0.0, -vx), (0.0, 0.0, 0.0)
        else:
            cd = math.cos(u.delta)
            f_front, f_rear, d = self.tyres.forces(vx, vy, r, u.delta, u.mu, u.capacity, jac)[:3]
            r_dot = (a * f_front * cd - b * f_rear) / iz
            dr = ((a * d[0] * cd - b * d[3]) / iz, (a * d[1] * cd - b * d[4]) / iz,
                  (a * d[2] * cd - b * d[5]) / iz) if jac else ()
            if u.acc:  # no gyro: the tyre model's yaw moment carries r
                vy_dot = u.a_y - r * vx
                dvy = (-r, 0.0, -vx)
            else:
                vy_dot = (f_front * cd + f_rear) / m - r * vx
                dvy = ((d[0] * cd + d[3]) / m - r, (d[1] * cd + d[4]) / m,
                       (d[2] * cd + d[5]) / m - vx) if jac else ()
        if w < 1.0:
            k = 1.0 / KIN_TAU
            kl = math.tan(u.delta) / self.wheelbase
            if u.gyro and r * kl > 0.0:  # the rear axle rolls without slip about the measured yaw rate: v_y → b·r
                vy_dot = w * vy_dot + (1.0 - w) * (-(vy - b * r) * k)
                r_dot = w * r_dot
                if jac:
                    dvy = tuple(w * p + (1.0 - w) * q for p, q in zip(dvy, (0.0, -k, k * b), strict=True))
                    dr = tuple(w * p for p in dr)
            else:  # r from the steering angle as well (no gyro, or it turns against the steering: reversing)
                r_kin = vx * kl
                vy_dot = w * vy_dot + (1.0 - w) * (-(vy - b * r_kin) * k)
                r_dot = w * r_dot + (1.0 - w) * (-(r - r_kin) * k)
                if jac:
                    dvy = tuple(w * p + (1.0 - w) * q for p, q in zip(dvy, (k * b * kl, -k, 0.0), strict=True))
                    dr = tuple(w * p + (1.0 - w) * q for p, q in zip(dr, (k * kl, 0.0, -k), strict=True))
        if not jac:
            return u.a_x + r * vy, vy_dot, r_dot, None
        return u.a_x + r * vy, vy_dot, r_dot, ((0.0, r, vy), (dvy[0], dvy[1], dvy[2]), (dr[0], dr[1], dr[2]))

    def predict(self, x: Matrix, dt: float, u: ProcessInput) -> None:
        """Move x (in place) by dt seconds: Euler sub-steps of v_x, v_y, r."""
        s = x.tolist()
        vx, vy, r = s[_VX], s[_VY], s[_R]
        f = self.derivatives
        if dt <= ONE_STEP:  # the common case: one step
            dvx, dvy, dr, _j = f(vx, vy, r, u)
            x[_VX], x[_VY], x[_R] = vx + dt * dvx, vy + dt * dvy, r + dt * dr
            return
        n, h = substeps(dt)
        for _ in range(n):
            dvx, dvy, dr, _j = f(vx, vy, r, u)
            vx += h * dvx
            vy += h * dvy
            r += h * dr
        x[_VX], x[_VY], x[_R] = vx, vy, r

    def transition(self, F: Matrix, x: Matrix, h: float, u: ProcessInput) -> None:
        """F = I + h·∂f/∂x at x for one Euler step of h seconds (entries outside rows v_x, v_y, r stay I).

        F is the caller's own, written only here: the five entries that stay those of I in the pure
        kinematics are written only when they change.
        """
        s = x.tolist()
        _, _, _, J = self.derivatives(s[_VX], s[_VY], s[_R], u, True)
        assert J is not None
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = J
        F[_VX, _VY], F[_VX, _R] = h * a1, h * a2
        F[_VY, _VX], F[_VY, _R], F[_VY, _K] = h * b0, h * b2, h * u.day_dk
        rest = (1.0 + h * a0, 1.0 + h * b1, h * c0, h * c1, 1.0 + h * c2)
        if F is not self._held[0] or rest != self._held[1]:
            F[_VX, _VX], F[_VY, _VY], F[_R, _VX], F[_R, _VY], F[_R, _R] = rest
            self._held = (F, rest)
