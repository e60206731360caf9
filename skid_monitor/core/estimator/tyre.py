"""Lateral tyre model of the filter: a simplified magic formula per axle, and its peak slip angle."""

from __future__ import annotations

import math
from typing import NamedTuple

_sin, _atan, _atan2 = math.sin, math.atan, math.atan2

__all__ = ["AxleForces", "TyreModel", "drive_capacity", "peak_slip_angle"]


def peak_slip_angle(mu: float, shape: float, cornering_stiffness: float) -> float:
    """Slip angle (rad) where the tyre curve peaks: tan(π/(2·shape))·shape·mu/cornering_stiffness.

    ``cornering_stiffness`` is per unit axle load (1/rad), ``shape`` the magic-formula factor C.
    """
    return math.tan(0.5 * math.pi / shape) * shape * mu / cornering_stiffness


def drive_capacity(s_x: float, slip_peak: float) -> float:
    """Share (0.1 … 1) of its lateral peak the driven axle keeps at drive slip s_x (friction circle)."""
    s = s_x / slip_peak if s_x > 0.0 else 0.0
    return 0.1 if s >= 0.995 else max(math.sqrt(1.0 - s * s), 0.1)


class AxleForces(NamedTuple):
    """Axle lateral forces (N) and, when asked for, their partial derivatives."""

    front: float  # F_yf, N
    rear: float  # F_yr, N
    partials: tuple[float, ...]  # ∂F_yf/∂(v_x, v_y, r), ∂F_yr/∂(v_x, v_y, r) (N·s/m, N·s/m, N·s); () if not asked
    d_mu: tuple[float, float]  # ∂F_yf/∂μ, ∂F_yr/∂μ, N
    saturation: float  # 0 in the linear range … 1 at the peak (the steeper axle)
    saturation_rear: float = 0.0  # the same for the rear axle alone


class TyreModel:
    """F_y = −D·sin(C·atan(B·α)) per axle, D = μ·F_z·(capacity), B = C_α/(C·D), C_α = c·F_z.

    Slip angles α_f = atan((v_y + a·r)/v_x) − δ, α_r = atan((v_y − b·r)/v_x), with v_x ≥ 1 m/s.
    """

    __slots__ = (
        "a",
        "b",
        "c_front",
        "c_rear",
        "driven_front",
        "driven_rear",
        "load_front",
        "load_rear",
        "shape",
    )

    def __init__(self, mass: float, a: float, wheelbase: float, gravity: float, cornering_stiffness: float,
                 shape: float, drive: str) -> None:
        """Static axle loads from mass (kg), a and wheelbase (m), gravity (m/s²); stiffness per unit load (1/rad)."""
        self.a = a
        self.b = wheelbase - a
        self.load_front = mass * gravity * self.b / wheelbase  # N
        self.load_rear = mass * gravity * a / wheelbase
        self.c_front = cornering_stiffness * self.load_front  # N/rad
        self.c_rear = cornering_stiffness * self.load_rear
        self.shape = shape
        self.driven_front = drive != "rear"
        self.driven_rear = drive != "front"

    def peaks(self, mu: float, capacity: float) -> tuple[float, float, float, float]:
        """(D_f, D_r, B_f, B_r): each axle's peak force (N) at grip ``mu`` and the driven axle's
        ``capacity``, and its shape factor B (1/rad), C·B·D being the axle's cornering stiffness."""
        fmax_f = mu * self.load_front
        if self.driven_front:
            fmax_f *= capacity
        fmax_r = mu * self.load_rear
        if self.driven_rear:
            fmax_r *= capacity
        c = self.shape
        return fmax_f, fmax_r, self.c_front / (c * fmax_f), self.c_rear / (c * fmax_r)

    def lateral(self, vx: float, vy: float, r: float, delta: float,
                peaks: tuple[float, float, float, float]) -> tuple[float, float]:
        """(F_yf, F_yr) in N at the state (m/s, m/s, rad/s) and road-wheel angle δ (rad), with the axles'
        ``peaks`` (``peaks``: held over a forecast); the same numbers as ``forces``' first two."""
        fmax_f, fmax_r, b_f, b_r = peaks
        vxe = vx if vx > 1.0 else 1.0
        c = self.shape
        return (-fmax_f * _sin(c * _atan(b_f * (_atan2(vy + self.a * r, vxe) - delta))),
                -fmax_r * _sin(c * _atan(b_r * _atan2(vy - self.b * r, vxe))))

    def forces(self, vx: float, vy: float, r: float, delta: float, mu: float, capacity: float,
               partials: bool) -> AxleForces:
        """Axle forces at the state (m/s, m/s, rad/s), road-wheel angle δ (rad) and grip μ.

        ``capacity`` (0.1 … 1) shrinks the driven axle's peak (drive slip); with ``partials`` the
        derivatives and the saturation are filled in too.
        """
        a, b = self.a, self.b
        vxe = vx if vx > 1.0 else 1.0
        uf = vy + a * r
        ur = vy - b * r
        c = self.shape
        c_f, c_r = self.c_front, self.c_rear
        fmax_f, fmax_r, b_f, b_r = self.peaks(mu, capacity)
        xf = b_f * (math.atan2(uf, vxe) - delta)  # B·α
        xr = b_r * math.atan2(ur, vxe)
        arg_f = c * math.atan(xf)
        arg_r = c * math.atan(xr)
        f_front = -fmax_f * math.sin(arg_f)
        f_rear = -fmax_r * math.sin(arg_r)
        if not partials:
            return AxleForces(f_front, f_rear, (), (0.0, 0.0), 0.0)
        kf = -c_f * math.cos(arg_f) / (1.0 + xf * xf)  # dF/dα, N/rad
        kr = -c_r * math.cos(arg_r) / (1.0 + xr * xr)
        # dF/dμ (D ∝ μ, B ∝ 1/D): zero in the linear range, large at the peak
        d_mu = ((fmax_f / mu) * (-math.sin(arg_f) + c * math.cos(arg_f) * xf / (1.0 + xf * xf)),
                (fmax_r / mu) * (-math.sin(arg_r) + c * math.cos(arg_r) * xr / (1.0 + xr * xr)))
        sat_rear = 1.0 + kr / c_r
        saturation = max(1.0 + kf / c_f, sat_rear)
        nf = vxe * vxe + uf * uf
        nr = vxe * vxe + ur * ur
        moving = vx > 1.0
        d = (kf * (-uf / nf if moving else 0.0), kf * vxe / nf, kf * a * vxe / nf,
             kr * (-ur / nr if moving else 0.0), kr * vxe / nr, -kr * b * vxe / nr)
        return AxleForces(f_front, f_rear, d, d_mu, saturation, sat_rear)
