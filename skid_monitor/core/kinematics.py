"""The single-track kinematics every part of the monitor shares, each formula once (pure).

From the centre of mass's velocity (v_x, v_y) and the yaw rate r (REP-103: x forwards, y left,
counter-clockwise positive), the car's geometry (a, b: CG to front and rear axle) and the rear
wheels' rim speed: the axles' slip angles α_f, α_r, the oriented slip angles δ1, δ2 of MODEL.md
(eq. 23), the body sideslip β, the drive and brake slip S_x, and the axle loads under the
longitudinal load transfer. Users: the monitor's pipeline and gate, the friction in use, the
gate's forecast, and the simulators' truth.

The angle functions take the arctangent they use (``atan``, ``atan2``): ``math``'s for one state
(the monitor), numpy's for a whole trajectory (the simulators' truth, arrays of v_x, v_y, r).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

__all__ = [
    "axle_angle",
    "axle_loads",
    "brake_slip",
    "drive_slip",
    "front_slip_angle",
    "front_tyre_slip",
    "rear_slip_angle",
    "sideslip",
]

Num = TypeVar("Num", float, npt.NDArray[np.float64])  # one state, or a trajectory (numpy arrays)
_ATAN: Any = math.atan  # the default arctangent: one state (the simulators hand numpy's)
_ATAN2: Any = math.atan2


def axle_angle(v_x: Num, v_y: Num, r: Num, lever: float, atan: Callable[[Num], Num] = _ATAN) -> Num:
    """The angle (rad, REP-103 sign) between the car's axis and the velocity of its point ``lever`` m
    ahead of the CG: atan((v_y + lever·r)/v_x) (m/s, m/s, rad/s; v_x ≠ 0). With ``lever`` = a it is
    the front axle's, with −b the rear axle's slip angle α_r (the wheels of the rear axle point
    along the axis)."""
    return atan((v_y + lever * r) / v_x)


def front_slip_angle(v_x: Num, v_y: Num, r: Num, a: float, sign: Num, atan: Callable[[Num], Num] = _ATAN) -> Num:
    """δ1 (rad), the front axle's velocity angle oriented as in MODEL.md: −sign·atan((v_y + a·r)/v_x),
    ``sign`` = +1 in a left turn (r ≥ 0), −1 in a right one. (``axle_angle`` at lever a, written
    out: the forecast asks it in every step.)"""
    return -sign * atan((v_y + a * r) / v_x)


def rear_slip_angle(v_x: Num, v_y: Num, r: Num, b: float, sign: Num, atan: Callable[[Num], Num] = _ATAN) -> Num:
    """δ2 (rad), the rear slip angle oriented as in MODEL.md: −sign·atan((v_y − b·r)/v_x), > 0 while the
    rear axle slides outwards of the turn (``sign`` as in ``front_slip_angle``; ``axle_angle`` at
    lever −b, written out)."""
    return -sign * atan((v_y - b * r) / v_x)


def front_tyre_slip(vx: float, vy: float, r: float, delta: float, a: float) -> float:
    """|α_f| (rad): the angle between the front wheels' heading, road-wheel angle ``delta`` (rad), and
    the front axle's velocity (v_x, v_y + a·r) (m/s, rad/s, m; v_x > 0): |δ − ``axle_angle`` at lever a|,
    written out (once a cycle on the monitor's path)."""
    return abs(delta - math.atan((vy + a * r) / vx))


def sideslip(v_x: Num, v_y: Num, atan2: Callable[[Num, Num], Num] = _ATAN2) -> Num:
    """β (rad, REP-103 sign): the body's sideslip at the CG, atan2(v_y, v_x)."""
    return atan2(v_y, v_x)


def drive_slip(v_x: Num, v_circ: Num) -> Num:
    """S_x (-), the drive slip of an axle whose wheels' rim speed is ``v_circ``: 1 − v_x/v_circ
    (m/s, v_circ > 0; > 0 while the wheels spin faster than the car moves)."""
    return 1.0 - v_x / v_circ


def brake_slip(v_x: Num, v_circ: Num) -> Num:
    """The brake slip (-) of an axle at rim speed ``v_circ``: 1 − v_circ/v_x (m/s, v_x > 0; > 0 while
    the wheels turn slower than the car moves, 1 locked)."""
    return 1.0 - v_circ / v_x


def axle_loads(a_x: float, cg_height: float, a: float, b: float, gravity: float) -> tuple[float, float]:
    """The front and rear axle loads F_zf·L/m, F_zr·L/m (m²/s²) at the longitudinal acceleration
    ``a_x`` (m/s², + forwards): g·b − a_x·h and g·a + a_x·h, CG height ``cg_height`` h and CG to axle
    ``a``, ``b`` (m). Accelerating moves load to the rear axle, braking to the front; their static
    values (a_x = 0) are g·b and g·a."""
    transfer = a_x * cg_height
    return gravity * b - transfer, gravity * a + transfer
