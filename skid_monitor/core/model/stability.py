"""The one V_Xstab API: :class:`StabilityModel` and the module functions built on it.

Every function takes SI floats or numpy arrays (broadcast): ``v`` m/s, ``omega_z`` rad/s (only
|ω_z| enters), ``phi``, ``s_x`` (clamped to [0, 1]), ``delta1`` rad (oriented, MODEL.md). Floats give
floats (a pure-``math`` path), arrays give arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from functools import lru_cache
from math import tan
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike

from skid_monitor.core.model.equations import Array, Constants, Evaluation, eq23, evaluate_vec, terms
from skid_monitor.core.model.search import XTOL, check_range, fallback, fast_path, v_xstab_vec
from skid_monitor.core.model.vehicle import VehicleParams
from skid_monitor.errors import ParameterError

PAPER = VehicleParams.paper()


def _all_scalar(*xs: Any) -> bool:
    return all(isinstance(x, (float, int)) or np.ndim(x) == 0 for x in xs)


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


class StabilityModel:
    """Eq. (23) and V_Xstab for one vehicle, constants computed once: what the monitor holds.

    ``vehicle`` (default: the paper's), ``equations`` ``"corrected"`` | ``"printed"``, the V_Xstab
    search range [``v_lo``, ``v_hi``] (m/s) and its resolution ``xtol`` (m/s); ``backend`` as
    ``estimator.backend``: ``"compiled"`` takes the scalar V_Xstab's fast path as one compiled call
    (``kernels.py``, numba imported then), any other the Python one (the reference).
    """

    __slots__ = ("_c", "_kernel", "backend", "equations", "k", "v_hi", "v_lo", "vehicle", "xtol")

    def __init__(self, vehicle: VehicleParams | None = None, equations: str = "corrected",
                 v_lo: float = 0.1, v_hi: float = 100.0, xtol: float = XTOL, backend: str = "fast") -> None:
        check_range(v_lo, v_hi)
        self.vehicle = PAPER if vehicle is None else vehicle
        self.equations = equations
        self.k = Constants(self.vehicle, equations)
        self.v_lo = float(v_lo)
        self.v_hi = float(v_hi)
        self.xtol = float(xtol)
        self.backend = backend
        self._kernel: Callable[[Array, float, float, float, float, float, float, float], float] | None = None
        if backend == "compiled":
            try:
                from skid_monitor.core.model import kernels
            except ImportError as exc:
                raise ParameterError(f"estimator.backend: compiled needs numba (pip install numba, or rosdep key "
                                     f"python3-numba): {exc}") from exc
            self._c = kernels.constants(self.k)
            self._kernel = kernels.VXSTAB

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> StabilityModel:
        """From the flat parameter dict of :mod:`skid_monitor.core.params` (vehicle.*, air_density,
        gravity, model.equations, model.v_lo, model.v_hi, estimator.backend; missing keys keep their
        defaults)."""
        return cls(VehicleParams.from_params(values), str(values.get("model.equations", "corrected")),
                   float(values.get("model.v_lo", 0.1)), float(values.get("model.v_hi", 100.0)),
                   backend=str(values.get("estimator.backend", "fast")))

    @overload
    def evaluate(self, v: float, omega_z: float, phi: float, s_x: float, delta1: float) -> Evaluation: ...

    @overload
    def evaluate(self, v: ArrayLike, omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike,
                 delta1: ArrayLike) -> Evaluation: ...

    def evaluate(self, v: Any, omega_z: Any, phi: Any, s_x: Any, delta1: Any) -> Evaluation:
        """Eq. (23): ``Evaluation(n, d, epsilon_z, singular)``: N (m²/s²), D (m²), ε_z (rad/s²; nan
        where D ≤ 0, 0 at ω_z = 0), D ≤ 0. The rules: :mod:`skid_monitor.core.model.equations`."""
        try:  # one sum: a float only when every input is a Python float, finite only when all are
            total = v + omega_z + phi + s_x + delta1
        except TypeError:  # e.g. lists
            total = None
        if type(total) is not float:
            if not _all_scalar(v, omega_z, phi, s_x, delta1):
                return evaluate_vec(self.k, v, omega_z, phi, s_x, delta1)
            v, omega_z, phi, s_x, delta1 = (float(x) for x in (v, omega_z, phi, s_x, delta1))
            total = v + omega_z + phi + s_x + delta1
        if total - total != 0.0 and not _finite(v, omega_z, phi, s_x, delta1):
            return Evaluation(math.nan, math.nan, math.nan, False)
        w = abs(omega_z)
        s = 0.0 if s_x < 0.0 else (1.0 if s_x > 1.0 else s_x)
        n, wd = eq23(terms(self.k, w, phi, s, tan(delta1)), v)
        if w > 0.0:
            if wd > 0.0:
                return Evaluation(n, wd / w, w * n / wd, False)
            return Evaluation(n, wd / w, math.nan, True)
        if wd == 0.0:  # ω = 0: ω·D = V·(a·tan δ1 + Ω)
            return Evaluation(n, self.k.izz, 0.0, False)
        if wd > 0.0:
            return Evaluation(n, math.inf, 0.0, False)
        return Evaluation(n, -math.inf, math.nan, True)

    @overload
    def v_xstab(self, omega_z: float, phi: float, s_x: float, delta1: float) -> float: ...

    @overload
    def v_xstab(self, omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike, delta1: ArrayLike) -> float | Array: ...

    def v_xstab(self, omega_z: Any, phi: Any, s_x: Any, delta1: Any) -> float | Array:
        """V_Xstab, m/s: the smallest V in [v_lo, v_hi] where N turns positive (v_lo if N > 0 there,
        +inf if never, nan for non-finite input), resolution ``xtol``."""
        try:  # one sum: a float only when every input is a Python float, finite only when all are
            total = omega_z + phi + s_x + delta1
        except TypeError:  # e.g. lists
            total = None
        if type(total) is not float:
            if not _all_scalar(omega_z, phi, s_x, delta1):
                return v_xstab_vec(self.k, omega_z, phi, s_x, delta1, self.v_lo, self.v_hi, self.xtol)
            omega_z, phi, s_x, delta1 = (float(x) for x in (omega_z, phi, s_x, delta1))
            total = omega_z + phi + s_x + delta1
        if total - total != 0.0 and not _finite(omega_z, phi, s_x, delta1):
            return math.nan
        kernel = self._kernel
        if kernel is not None:  # the lines below up to the fallback, one compiled call
            vs = kernel(self._c, omega_z, phi, s_x, delta1, self.v_lo, self.v_hi, self.xtol)
            if vs == vs:
                return vs
        w = abs(omega_z)
        s = 0.0 if s_x < 0.0 else (1.0 if s_x > 1.0 else s_x)
        t1 = tan(delta1)
        if kernel is None:
            vs = fast_path(terms(self.k, w, phi, s, t1), self.v_lo, self.v_hi, self.xtol)
            if vs == vs:
                return vs
        one = np.array
        return float(fallback(self.k, self.v_lo, self.v_hi, self.xtol, one([w]), one([phi]), one([s]), one([t1]))[0])


@lru_cache(maxsize=32)
def _model(vehicle: VehicleParams, equations: str, v_lo: float, v_hi: float) -> StabilityModel:
    return StabilityModel(vehicle, equations, v_lo, v_hi)


def evaluate(v: ArrayLike, omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike, delta1: ArrayLike,
             params: VehicleParams | None = None, equations: str = "corrected") -> Evaluation:
    """Eq. (23) (see :meth:`StabilityModel.evaluate`) for ``params`` (default: the paper's vehicle)."""
    return _model(PAPER if params is None else params, equations, 0.1, 100.0).evaluate(v, omega_z, phi, s_x, delta1)


def epsilon_z(v: ArrayLike, omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike, delta1: ArrayLike,
              params: VehicleParams | None = None, equations: str = "corrected") -> float | Array:
    """ε_z = dω_z/dt of eq. (23), rad/s²; nan where D ≤ 0, 0 at ω_z = 0."""
    return evaluate(v, omega_z, phi, s_x, delta1, params, equations).epsilon_z


def v_xstab(omega_z: ArrayLike, phi: ArrayLike, s_x: ArrayLike, delta1: ArrayLike,
            params: VehicleParams | None = None, equations: str = "corrected", v_lo: float = 0.1,
            v_hi: float = 100.0) -> float | Array:
    """V_Xstab, m/s (see :meth:`StabilityModel.v_xstab`) for ``params`` (default: the paper's vehicle)
    over the search range [v_lo, v_hi] (m/s)."""
    model = _model(PAPER if params is None else params, equations, float(v_lo), float(v_hi))
    return model.v_xstab(omega_z, phi, s_x, delta1)
