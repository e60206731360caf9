"""The compiled kernels of ``estimator.backend: compiled``: numba's nopython mode, cached on disk.

Each kernel works on plain float64 arrays and floats: x (N_STATES) and P (N_STATES², C-contiguous),
changed in place, the states named once at the module's edge (``_VX`` … from ``States``, constants
to the compiler), the process model's constants in one array (``C_*``); the backend
(``backends.CompiledBackend``) and ``CompiledProcessModel`` hand the estimator's own arrays over.
The Python functions below are the kernels' source, readable and typed; the compiled dispatchers
are built from them by ``njit(cache=True)`` when this module is imported, which only
``estimator.backend: compiled`` does (numba's import and its compiler's set-up on the first cache
load take about 1 s).

The gate's forecast (``Estimator.forecast_rear_angle``, ``forecast.rear_angle_ahead``) is one
kernel too (``_forecast``, through ``CompiledProcessModel.forecast``); V_Xstab's is on the model's
side (``core/model/kernels.py``).

The cache (``cache_location``; the rules are ``core/jit.py``'s, shared with ``core/model/kernels.py``):
numba writes the machine code next to this module (``__pycache__``) when the install is writable,
else into the user's cache folder (``user_cache_dir``: ``$XDG_CACHE_HOME/skid_monitor/numba`` or
``~/.cache/skid_monitor/numba``; ``$SKID_MONITOR_CACHE/numba`` when that is set); a
``NUMBA_CACHE_DIR`` the user set wins. The compile happens once per install (the cache's key is this
file's content, numba's version and the CPU), every later start loads it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from skid_monitor.core.estimator.forecast import FORECAST_STEP, MIN_LOAD_SHARE
from skid_monitor.core.estimator.process import KIN_TAU, MAX_GAP, MAX_STEP, ProcessInput, ProcessModel
from skid_monitor.core.estimator.states import States
from skid_monitor.core.estimator.tyre import TyreModel
from skid_monitor.core.jit import CACHE_SUBDIR, compiling, user_cache_dir
from skid_monitor.core.jit import cache_location as _cache_location

__all__ = ["CACHE", "CACHE_SUBDIR", "IN_TREE", "KERNELS", "CompiledProcessModel", "Kernels", "cache_location",
           "user_cache_dir"]

Array = npt.NDArray[np.float64]
IN_TREE = Path(__file__).parent / "__pycache__"  # numba's own place for the cache, when writable
_VX, _VY, _R, _K = States.V_X, States.V_Y, States.YAW_RATE, States.ACCEL_SCALE  # constants when compiled


def _propagate(P: Array, F: Array, Q: Array, n: int, T: Array) -> None:
    """P ← F·P·Fᵀ + Q, n times (T: scratch of P's shape). The sums in the order of the fast
    backend's (F·P, then ·Fᵀ, then + Q)."""
    m = P.shape[0]
    for _ in range(n):
        for i in range(m):
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += F[i, k] * P[k, j]
                T[i, j] = s
        for i in range(m):
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += T[i, k] * F[j, k]
                P[i, j] = s + Q[i, j]


def _joseph_update(x: Array, P: Array, ph: Array, S: float, y: float) -> None:
    """The scalar update in Joseph form with ph = P·H, S = H·P·H + var and innovation y = z − h(x):
    K = ph/S; A·P·Aᵀ + var·K·Kᵀ (A = I − K·Hᵀ) = P − K·phᵀ − (ph − S·K)·Kᵀ; x ← x + K·y."""
    m = x.shape[0]
    inv = 1.0 / S
    K = np.empty(m)
    w = np.empty(m)
    for i in range(m):
        K[i] = ph[i] * inv
        w[i] = ph[i] - S * K[i]
    for i in range(m):
        for j in range(m):
            P[i, j] -= K[i] * ph[j] + w[i] * K[j]
        x[i] += y * K[i]


def _gated_update(x: Array, P: Array, H: Array, ph: Array, z: float, hx: float, var: float, gate2: float) -> bool:
    """The estimator's gate and the Joseph update in one call: ph ← P·H, S = H·P·H + var (summed in
    the estimator's order); False, x and P untouched, if (z − hx)² > gate2·S."""
    m = x.shape[0]
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += P[i, j] * H[j]
        ph[i] = s
    S = 0.0
    for i in range(m):
        S += ph[i] * H[i]
    S += var
    y = z - hx
    if y * y > gate2 * S:
        return False
    _joseph_update_c(x, P, ph, S, y)
    return True


# ---------------------------------------------------------------- the process model (process.py's)
# Its constants in one array, by these indices (``CompiledProcessModel`` fills it from the TyreModel).
C_A, C_B, C_LOAD_F, C_LOAD_R, C_STIFF_F, C_STIFF_R, C_SHAPE, C_DRIVEN_F, C_DRIVEN_R = range(9)
C_MASS, C_I_Z, C_WHEELBASE, C_MODEL_SPEED = range(9, 13)
N_CONSTANTS = 13
Derivatives = tuple[float, float, float, float, float, float, float, float, float, float, float, float]


def _peaks(c: Array, mu: float, capacity: float) -> tuple[float, float, float, float]:
    """``TyreModel.peaks``: (D_f, D_r, B_f, B_r), each axle's peak force (N) at grip ``mu`` and the
    driven axle's ``capacity``, and its shape factor B (1/rad)."""
    shape = c[C_SHAPE]
    fmax_f = mu * c[C_LOAD_F]
    if c[C_DRIVEN_F] != 0.0:
        fmax_f *= capacity
    fmax_r = mu * c[C_LOAD_R]
    if c[C_DRIVEN_R] != 0.0:
        fmax_r *= capacity
    return fmax_f, fmax_r, c[C_STIFF_F] / (shape * fmax_f), c[C_STIFF_R] / (shape * fmax_r)


def _forces(c: Array, vx: float, vy: float, r: float, delta: float, mu: float,
            capacity: float) -> tuple[float, float, float, float, float, float, float, float]:
    """``TyreModel.forces`` with partials: F_yf, F_yr (N) and ∂F_yf/∂(v_x, v_y, r), ∂F_yr/∂(v_x, v_y, r)."""
    a, b = c[C_A], c[C_B]
    vxe = vx if vx > 1.0 else 1.0
    uf = vy + a * r
    ur = vy - b * r
    shape = c[C_SHAPE]
    fmax_f, fmax_r, b_f, b_r = _peaks_c(c, mu, capacity)
    xf = b_f * (math.atan2(uf, vxe) - delta)
    xr = b_r * math.atan2(ur, vxe)
    arg_f = shape * math.atan(xf)
    arg_r = shape * math.atan(xr)
    f_front = -fmax_f * math.sin(arg_f)
    f_rear = -fmax_r * math.sin(arg_r)
    kf = -c[C_STIFF_F] * math.cos(arg_f) / (1.0 + xf * xf)
    kr = -c[C_STIFF_R] * math.cos(arg_r) / (1.0 + xr * xr)
    nf = vxe * vxe + uf * uf
    nr = vxe * vxe + ur * ur
    moving = vx > 1.0
    return (f_front, f_rear, kf * (-uf / nf if moving else 0.0), kf * vxe / nf, kf * a * vxe / nf,
            kr * (-ur / nr if moving else 0.0), kr * vxe / nr, -kr * b * vxe / nr)


def _derivatives(c: Array, vx: float, vy: float, r: float, acc: bool, gyro: bool, a_x: float, a_y: float,
                 delta: float, mu: float, capacity: float) -> Derivatives:
    """``ProcessModel.derivatives`` with the Jacobian: v_x', v_y', r', then ∂(v_x', v_y', r')/∂(v_x, v_y, r)
    row by row."""
    ms = c[C_MODEL_SPEED]
    kinematic = acc and gyro
    if kinematic and vx >= ms:
        return a_x + r * vy, a_y - r * vx, 0.0, 0.0, r, vy, -r, 0.0, -vx, 0.0, 0.0, 0.0
    v1 = 0.5 * ms
    w = 1.0 if vx >= ms else (0.0 if vx <= v1 else (vx - v1) / (ms - v1))
    m, a, b, iz = c[C_MASS], c[C_A], c[C_B], c[C_I_Z]
    if kinematic:
        vy_dot, r_dot = a_y - r * vx, 0.0
        y0, y1, y2, r0, r1, r2 = -r, 0.0, -vx, 0.0, 0.0, 0.0
    else:
        cd = math.cos(delta)
        f_front, f_rear, d0, d1, d2, d3, d4, d5 = _forces_c(c, vx, vy, r, delta, mu, capacity)
        r_dot = (a * f_front * cd - b * f_rear) / iz
        r0, r1, r2 = (a * d0 * cd - b * d3) / iz, (a * d1 * cd - b * d4) / iz, (a * d2 * cd - b * d5) / iz
        if acc:
            vy_dot = a_y - r * vx
            y0, y1, y2 = -r, 0.0, -vx
        else:
            vy_dot = (f_front * cd + f_rear) / m - r * vx
            y0, y1, y2 = (d0 * cd + d3) / m - r, (d1 * cd + d4) / m, (d2 * cd + d5) / m - vx
    if w < 1.0:
        k = 1.0 / KIN_TAU
        kl = math.tan(delta) / c[C_WHEELBASE]
        u = 1.0 - w
        if gyro and r * kl > 0.0:
            vy_dot = w * vy_dot + u * (-(vy - b * r) * k)
            r_dot = w * r_dot
            y0, y1, y2 = w * y0 + u * 0.0, w * y1 + u * -k, w * y2 + u * (k * b)
            r0, r1, r2 = w * r0, w * r1, w * r2
        else:
            r_kin = vx * kl
            vy_dot = w * vy_dot + u * (-(vy - b * r_kin) * k)
            r_dot = w * r_dot + u * (-(r - r_kin) * k)
            y0, y1, y2 = w * y0 + u * (k * b * kl), w * y1 + u * -k, w * y2 + u * 0.0
            r0, r1, r2 = w * r0 + u * (k * kl), w * r1 + u * 0.0, w * r2 + u * -k
    return a_x + r * vy, vy_dot, r_dot, 0.0, r, vy, y0, y1, y2, r0, r1, r2


def _predict(x: Array, dt: float, c: Array, acc: bool, gyro: bool, a_x: float, a_y: float, delta: float,
             mu: float, capacity: float) -> None:
    """``ProcessModel.predict``: v_x, v_y, r of x moved by dt seconds in Euler sub-steps."""
    vx, vy, r = x[_VX], x[_VY], x[_R]
    if dt <= MAX_STEP:
        f = _derivatives_c(c, vx, vy, r, acc, gyro, a_x, a_y, delta, mu, capacity)
        x[_VX], x[_VY], x[_R] = vx + dt * f[0], vy + dt * f[1], r + dt * f[2]
        return
    if dt > MAX_GAP:
        n, h = 1, dt
    else:
        n = math.ceil(dt / MAX_STEP - 1e-9) if dt > MAX_STEP else 1
        h = dt / n
    for _ in range(n):
        f = _derivatives_c(c, vx, vy, r, acc, gyro, a_x, a_y, delta, mu, capacity)
        vx += h * f[0]
        vy += h * f[1]
        r += h * f[2]
    x[_VX], x[_VY], x[_R] = vx, vy, r


def _transition(F: Array, x: Array, h: float, c: Array, acc: bool, gyro: bool, a_x: float, a_y: float,
                day_dk: float, delta: float, mu: float, capacity: float) -> None:
    """``ProcessModel.transition``: F = I + h·∂f/∂x at x (the entries outside rows v_x, v_y, r untouched)."""
    f = _derivatives_c(c, x[_VX], x[_VY], x[_R], acc, gyro, a_x, a_y, delta, mu, capacity)
    F[_VX, _VX], F[_VX, _VY], F[_VX, _R] = 1.0 + h * f[3], h * f[4], h * f[5]
    F[_VY, _VX], F[_VY, _VY], F[_VY, _R], F[_VY, _K] = h * f[6], 1.0 + h * f[7], h * f[8], h * day_dk
    F[_R, _VX], F[_R, _VY], F[_R, _R] = h * f[9], h * f[10], 1.0 + h * f[11]


# ---------------------------------------------------------------- the gate's forecast (forecast.py's)
def _forecast(c: Array, vx: float, vy: float, r: float, delta: float, mu: float, rear_slip: float,
              slip_peak: float, a_x: float, a_y: float, cg_height: float, gravity: float, horizon: float) -> float:
    """``Estimator.forecast_rear_angle`` in one call: the driven axle's capacity (``drive_capacity``), the
    present axle forces, the load shares (``forecast.load_shares``), the offset and the Euler loop of
    ``forecast.rear_angle_ahead`` (FORECAST_STEP) over ``TyreModel.lateral``; the largest rear slip angle
    within ``horizon`` s (rad), in the reference's order of operations."""
    s = rear_slip if rear_slip >= 0.0 else -rear_slip  # drive_capacity(|s|, slip_peak)
    s = s / slip_peak if s > 0.0 else 0.0
    capacity = 0.1 if s >= 0.995 else max(math.sqrt(1.0 - s * s), 0.1)
    a, b, m, i_z, shape = c[C_A], c[C_B], c[C_MASS], c[C_I_Z], c[C_SHAPE]
    fmax_f, fmax_r, b_f, b_r = _peaks_c(c, mu, capacity)
    vxe = vx if vx > 1.0 else 1.0
    f_front = -fmax_f * math.sin(shape * math.atan(b_f * (math.atan2(vy + a * r, vxe) - delta)))
    f_rear = -fmax_r * math.sin(shape * math.atan(b_r * math.atan2(vy - b * r, vxe)))
    transfer = (a_x + f_front * math.sin(delta) / m) * cg_height  # load_shares
    share_f = (gravity * b - transfer) / (gravity * b)
    share_r = (gravity * a + transfer) / (gravity * a)
    share_f = share_f if share_f > MIN_LOAD_SHARE else MIN_LOAD_SHARE
    share_r = share_r if share_r > MIN_LOAD_SHARE else MIN_LOAD_SHARE
    cd = math.cos(delta)
    offset = a_y - (f_front * share_f * cd + f_rear * share_r) / m
    sign = 1.0 if r >= 0.0 else -1.0
    if not i_z > 0.0:
        return -sign * math.atan((vy - b * r) / vx)
    load_f, load_r, step = share_f * cd, share_r, FORECAST_STEP
    worst, vy_w, r_w = -sign * (vy - b * r), vy, r
    n = round(horizon / step)
    for k in range(n if n > 1 else 1):
        if k > 0:
            f_front = -fmax_f * math.sin(shape * math.atan(b_f * (math.atan2(vy + a * r, vxe) - delta)))
            f_rear = -fmax_r * math.sin(shape * math.atan(b_r * math.atan2(vy - b * r, vxe)))
        f_front *= load_f
        f_rear *= load_r
        vy += step * ((f_front + f_rear) / m + offset - r * vx)
        r += step * (a * f_front - b * f_rear) / i_z
        outward = -sign * (vy - b * r)
        if outward > worst:
            worst, vy_w, r_w = outward, vy, r
    return -sign * math.atan((vy_w - b * r_w) / vx)


# What the kernels call: the Python functions, until _compile binds the compiled ones here.
_peaks_c: Callable[[Array, float, float], tuple[float, float, float, float]] = _peaks
_forces_c: Callable[[Array, float, float, float, float, float, float],
                    tuple[float, float, float, float, float, float, float, float]] = _forces
_derivatives_c: Callable[[Array, float, float, float, bool, bool, float, float, float, float, float],
                         Derivatives] = _derivatives
_joseph_update_c: Callable[[Array, Array, Array, float, float], None] = _joseph_update


def cache_location() -> Path | None:
    """Where these kernels' machine code is cached (``jit.cache_location`` with this module's ``IN_TREE``)."""
    return _cache_location(IN_TREE)


PredictKernel = Callable[[Array, float, Array, bool, bool, float, float, float, float, float], None]
TransitionKernel = Callable[[Array, Array, float, Array, bool, bool, float, float, float, float, float, float], None]
ForecastKernel = Callable[[Array, float, float, float, float, float, float, float, float, float, float, float,
                           float], float]


class Kernels(NamedTuple):
    """The compiled dispatchers, and where their cache is."""

    cache: Path | None  # the cache's folder (None: none writable, compiled at every start)
    propagate: Callable[[Array, Array, Array, int, Array], None]
    joseph_update: Callable[[Array, Array, Array, float, float], None]
    gated_update: Callable[[Array, Array, Array, Array, float, float, float, float], bool]
    predict: PredictKernel
    transition: TransitionKernel
    forecast: ForecastKernel


def _compile() -> Kernels:
    """The dispatchers, compiled (or loaded from the cache, ``jit.compiling``) now for the estimator's
    array types, so that no cycle waits for it."""
    global _peaks_c, _forces_c, _derivatives_c, _joseph_update_c
    with compiling(IN_TREE) as (location, jit):
        f8, b1 = numba.float64, numba.boolean
        mat, vec = f8[:, ::1], f8[::1]  # C-contiguous, as the estimator's arrays
        _peaks_c = jit("UniTuple(float64, 4)(float64[::1], float64, float64)")(_peaks)
        _forces_c = jit("UniTuple(float64, 8)(float64[::1], float64, float64, float64, float64, float64, float64)")(
            _forces)
        _derivatives_c = jit("UniTuple(float64, 12)(float64[::1], float64, float64, float64, boolean, boolean, "
                             "float64, float64, float64, float64, float64)")(_derivatives)
        _joseph_update_c = jit(numba.void(vec, mat, vec, f8, f8))(_joseph_update)
        return Kernels(
            location,
            jit(numba.void(mat, mat, mat, numba.intp, mat))(_propagate),
            _joseph_update_c,
            jit(b1(vec, mat, vec, vec, f8, f8, f8, f8))(_gated_update),
            jit(numba.void(vec, f8, vec, b1, b1, f8, f8, f8, f8, f8))(_predict),
            jit(numba.void(mat, vec, f8, vec, b1, b1, f8, f8, f8, f8, f8, f8))(_transition),
            jit(f8(vec, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8))(_forecast),
        )


KERNELS = _compile()
CACHE = KERNELS.cache


class CompiledProcessModel(ProcessModel):
    """``ProcessModel`` whose predict and transition are one compiled call each (the derivatives,
    the tyre forces and their partials inside); the Python one stays the reference."""

    __slots__ = ("_c",)

    def __init__(self, tyres: TyreModel, mass: float, wheelbase: float, yaw_radius: float,
                 model_speed: float) -> None:
        super().__init__(tyres, mass, wheelbase, yaw_radius, model_speed)
        c = np.zeros(N_CONSTANTS)
        c[C_A], c[C_B], c[C_LOAD_F], c[C_LOAD_R] = tyres.a, tyres.b, tyres.load_front, tyres.load_rear
        c[C_STIFF_F], c[C_STIFF_R], c[C_SHAPE] = tyres.c_front, tyres.c_rear, tyres.shape
        c[C_DRIVEN_F], c[C_DRIVEN_R] = float(tyres.driven_front), float(tyres.driven_rear)
        c[C_MASS], c[C_I_Z], c[C_WHEELBASE], c[C_MODEL_SPEED] = mass, self.i_z, wheelbase, model_speed
        self._c = c

    def predict(self, x: Array, dt: float, u: ProcessInput) -> None:
        KERNELS.predict(x, dt, self._c, u.acc, u.gyro, u.a_x, u.a_y, u.delta, u.mu, u.capacity)

    def transition(self, F: Array, x: Array, h: float, u: ProcessInput) -> None:
        KERNELS.transition(F, x, h, self._c, u.acc, u.gyro, u.a_x, u.a_y, u.day_dk, u.delta, u.mu, u.capacity)

    def forecast(self, vx: float, vy: float, r: float, delta: float, mu: float, rear_slip: float, slip_peak: float,
                 a_x: float, a_y: float, cg_height: float, gravity: float, horizon: float) -> float:
        """``Estimator.forecast_rear_angle`` from the state (v_x, v_y, r) as one compiled call (``_forecast``)."""
        return KERNELS.forecast(self._c, vx, vy, r, delta, mu, rear_slip, slip_peak, a_x, a_y, cg_height, gravity,
                                horizon)
