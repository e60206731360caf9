"""The two implementations of the filter's covariance prediction and measurement update.

Both work on the same state x (N_STATES) and covariance P (N_STATES²) arrays, owned by the
estimator and changed in place; the estimator predicts the state, builds F, Q, H, R and gates.

- ``filterpy``: the reference. filterpy's ``ExtendedKalmanFilter.predict`` (P ← F·P·Fᵀ + Q; the
  state was already predicted by the process model) and ``.update`` (Joseph form).
- ``fast``: the same equations on preallocated arrays; the Joseph update exploits that H is one
  row (A = I − K·Hᵀ, S = H·P·H + R: A·P·Aᵀ + R·K·Kᵀ = P − K·(P·H)ᵀ − (P·H − S·K)·Kᵀ, one
  rank-2 product).
- ``compiled``: the fast backend's equations as numba kernels (``kernels.py``), one compiled call
  per propagation and per measurement (P·H, S, the estimator's gate and the update: ``gated``), and
  the process model's (``make_process``); numba is imported when the first one is built.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from skid_monitor.core.estimator.config import BACKENDS
from skid_monitor.core.estimator.process import ProcessModel
from skid_monitor.core.estimator.states import N_STATES
from skid_monitor.core.estimator.tyre import TyreModel
from skid_monitor.errors import ParameterError

if TYPE_CHECKING:  # imported when the compiled backend is built (numba with it)
    from skid_monitor.core.estimator.kernels import CompiledProcessModel, Kernels

__all__ = ["Backend", "CompiledBackend", "FastBackend", "FilterpyBackend", "Forecast", "make_backend", "make_forecast",
           "make_process", "state_arrays"]

Array = npt.NDArray[np.float64]
# (v_x, v_y, r, δ, μ, rear slip, slip peak, a_x, a_y, CG height, g, horizon) -> the forecast rear angle (rad)
Forecast = Callable[[float, float, float, float, float, float, float, float, float, float, float, float], float]


def state_arrays() -> tuple[Array, Array]:
    """Zero x (N_STATES) and P (N_STATES²), C-contiguous, P followed by x in one buffer (one
    subtraction updates both in the fast backend)."""
    n = N_STATES
    buf = np.zeros(n * n + n)
    return buf[n * n:], buf[:n * n].reshape(n, n)


def _joint(x: Array, P: Array) -> Array | None:
    """The one buffer [P | x] when x and P are the arrays of ``state_arrays``, else None."""
    base = P.base
    if not (isinstance(base, np.ndarray) and x.base is base and base.ndim == 1 and base.size == P.size + x.size):
        return None
    start = base.ctypes.data
    if P.flags.c_contiguous and P.ctypes.data == start and x.ctypes.data == start + P.nbytes:
        return base
    return None


class Backend(Protocol):
    """Covariance prediction and scalar update on the estimator's x and P."""

    ph: Array  # scratch for P·H, filled by the estimator's gate
    # P·H, S, the gate and the update in one call, (H, z, hx, var, gate²) -> False if gated out; None:
    # the estimator computes P·H and S and gates, then calls update
    gated: Callable[[Array, float, float, float, float], bool] | None

    def propagate(self, F: Array, Q: Array, n: int) -> None:
        """P ← F·P·Fᵀ + Q, n times."""

    def update(self, H: Array, ph: list[float], S: float, z: float, hx: float, var: float) -> None:
        """Scalar update with row H, measurement z, prediction hx, variance var (unit of z squared).

        ``ph`` = P·H (also in ``self.ph``) and ``S`` = H·P·H + var, as the gate computed them.
        """


class FastBackend:
    """Preallocated numpy; one rank-2 product gives the updates of both P and x."""

    __slots__ = ("P", "_B", "_D", "_T", "_TT", "_U", "_V", "_dP", "_dx", "_flat", "_joint", "_kw", "gated", "ph", "x")

    def __init__(self, x: Array, P: Array) -> None:
        self.x, self.P = x, P
        self.gated: Callable[[Array, float, float, float, float], bool] | None = None
        n = N_STATES
        self._T = np.zeros((n, n))
        self._TT = np.zeros((n, n))
        self._B = np.zeros((3, n + 1))  # rows [P·H | 0], [K | 0], [w | −y] with w = P·H − S·K
        self.ph = self._B[0, :n]
        self._kw = self._B[1:].reshape(-1)  # [K | 0 | w | −y]: one contiguous run, filled at once
        self._U = self._B[1:].T  # columns [K | 0], [w | −y] …
        self._V = self._B[:2, :n]  # … times rows P·H, K:
        self._D = np.zeros((n + 1, n))  # U·V = rows K_i·(P·H)ᵀ + w_i·Kᵀ (i < n), then −y·Kᵀ
        self._dP = self._D[:n]
        self._dx = self._D[n]
        self._flat = self._D.reshape(-1)
        self._joint = _joint(x, P)  # x and P in one buffer: subtract D from it at once

    def propagate(self, F: Array, Q: Array, n: int) -> None:
        P, T, FT = self.P, self._T, F.T
        T2 = self._TT
        for _ in range(n):
            F.dot(P, out=T)
            T.dot(FT, out=T2)
            np.add(T2, Q, out=P)

    def update(self, H: Array, ph: list[float], S: float, z: float, hx: float, var: float) -> None:
        inv = 1.0 / S
        p0, p1, p2, p3, p4, p5 = ph  # six floats: plain arithmetic beats ufunc calls
        k0, k1, k2, k3, k4, k5 = p0 * inv, p1 * inv, p2 * inv, p3 * inv, p4 * inv, p5 * inv
        # Joseph form A·P·Aᵀ + var·K·Kᵀ, A = I − K·Hᵀ, expanded: P − K·(P·H)ᵀ − (P·H − S·K)·Kᵀ; x + K·y
        self._kw[:] = (k0, k1, k2, k3, k4, k5, 0.0,
                       p0 - S * k0, p1 - S * k1, p2 - S * k2, p3 - S * k3, p4 - S * k4, p5 - S * k5, hx - z)
        self._U.dot(self._V, out=self._D)
        joint = self._joint
        if joint is not None:
            joint -= self._flat
        else:
            self.P -= self._dP
            self.x -= self._dx


@functools.cache
def _covariance_ekf() -> type[Any]:
    """filterpy's EKF whose predict moves P only: the state is predicted to each sample's stamp
    by the process model before (filterpy: override predict_x to compute the next state yourself).

    Built on first use: filterpy imports scipy.stats (about 1 s), which only ``estimator.backend:
    filterpy`` needs."""
    from filterpy.kalman import ExtendedKalmanFilter

    class _CovarianceEKF(ExtendedKalmanFilter):  # type: ignore[misc]
        def predict_x(self, u: object = 0) -> None:
            return None

    return _CovarianceEKF


class FilterpyBackend:
    """filterpy's ExtendedKalmanFilter.predict and .update (Joseph form)."""

    __slots__ = ("P", "gated", "kf", "ph", "x")

    def __init__(self, x: Array, P: Array) -> None:
        self.x, self.P = x, P
        self.gated: Callable[[Array, float, float, float, float], bool] | None = None
        self.ph = np.zeros(N_STATES)
        self.kf = _covariance_ekf()(dim_x=N_STATES, dim_z=1)
        self.kf.x, self.kf.P = x, P

    def _take_back(self) -> None:
        """Copy filterpy's new x, P into the estimator's arrays and hand those back to it."""
        kf = self.kf
        self.x[:] = kf.x
        self.P[:] = kf.P
        kf.x, kf.P = self.x, self.P

    def propagate(self, F: Array, Q: Array, n: int) -> None:
        kf = self.kf
        kf.F, kf.Q = F, Q
        for _ in range(n):
            kf.predict()
        self._take_back()

    def update(self, H: Array, ph: list[float], S: float, z: float, hx: float, var: float) -> None:
        row = H.reshape(1, N_STATES).copy()
        pred = np.array([hx])
        self.kf.update(z, lambda _x: row, lambda _x: pred, R=var)
        self._take_back()


def _compiled() -> tuple[Kernels, type[CompiledProcessModel]]:
    """The compiled kernels and process model (numba imported, the kernels compiled or loaded from
    the cache); a ParameterError naming what to install when numba is missing."""
    try:
        from skid_monitor.core.estimator import kernels
    except ImportError as exc:
        raise ParameterError(f"estimator.backend: compiled needs numba (pip install numba, or rosdep key "
                             f"python3-numba): {exc}") from exc
    return kernels.KERNELS, kernels.CompiledProcessModel


class CompiledBackend:
    """The numba kernels of ``kernels.py`` on the estimator's x and P (imported on first use: numba
    and the kernels' cache load only for ``estimator.backend: compiled``)."""

    __slots__ = ("P", "_T", "_gated", "_propagate", "_update", "gated", "ph", "x")

    def __init__(self, x: Array, P: Array) -> None:
        kernels = _compiled()[0]
        self.x, self.P = x, P
        self.ph = np.zeros(N_STATES)
        self._T = np.zeros((N_STATES, N_STATES))
        self._propagate, self._update, self._gated = kernels.propagate, kernels.joseph_update, kernels.gated_update
        self.gated: Callable[[Array, float, float, float, float], bool] | None = self.gate_and_update

    def propagate(self, F: Array, Q: Array, n: int) -> None:
        self._propagate(self.P, F, Q, n, self._T)

    def update(self, H: Array, ph: list[float], S: float, z: float, hx: float, var: float) -> None:
        self._update(self.x, self.P, self.ph, S, z - hx)

    def gate_and_update(self, H: Array, z: float, hx: float, var: float, gate2: float) -> bool:
        """P·H (into ``ph``), S, the estimator's gate (z − hx)² ≤ gate2·S and the update, one compiled call."""
        return self._gated(self.x, self.P, H, self.ph, z, hx, var, gate2)


def make_backend(name: str, x: Array, P: Array) -> Backend:
    """The backend called ``name`` (one of BACKENDS) working on x and P."""
    if name == "fast":
        return FastBackend(x, P)
    if name == "filterpy":
        return FilterpyBackend(x, P)
    if name == "compiled":
        return CompiledBackend(x, P)
    raise ParameterError(f"estimator.backend: must be one of {', '.join(BACKENDS)}, got {name!r}")


def make_process(name: str, tyres: TyreModel, mass: float, wheelbase: float, yaw_radius: float,
                 model_speed: float) -> ProcessModel:
    """The process model of backend ``name``: the compiled one (``kernels.CompiledProcessModel``) for
    ``compiled``, else ``ProcessModel`` (arguments as ProcessModel's)."""
    if name == "compiled":
        return _compiled()[1](tyres, mass, wheelbase, yaw_radius, model_speed)
    return ProcessModel(tyres, mass, wheelbase, yaw_radius, model_speed)


def make_forecast(name: str, process: ProcessModel) -> Forecast | None:
    """The gate's forecast as one compiled call (``CompiledProcessModel.forecast``) for backend
    ``compiled`` (``process`` from ``make_process``), else None: ``forecast.rear_angle_ahead``."""
    if name == "compiled":
        from skid_monitor.core.estimator.kernels import CompiledProcessModel

        if isinstance(process, CompiledProcessModel):
            return process.forecast
    return None
