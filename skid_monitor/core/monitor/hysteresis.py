"""The published flag: raised on the gated raw risk, held by hysteresis and min_on_time (pure)."""

from __future__ import annotations

import math
from typing import NamedTuple

from skid_monitor.core.monitor.config import MonitorConfig


class FlagState(NamedTuple):
    """The flag and when it was last raised."""

    on: bool
    t_on: float  # s, time of the last rise (-inf: never)


FLAG_DOWN = FlagState(False, -math.inf)


def lowered(state: FlagState) -> FlagState:
    """The flag forced down (the time of its last rise kept)."""
    return FlagState(False, state.t_on) if state.on else state


def flag_blocked(stale: bool, moving: bool, rotating: bool, rear_drive: bool, epsilon_z: float) -> bool:
    """Whether the flag is forced down this cycle: an input ``stale``, the car not ``moving`` or not
    ``rotating``, not ``rear_drive``, or the singular rule (MODEL.md): ε_z (rad/s²) not finite, which
    the model gives where D ≤ 0 — a state in which the rear axle rolls along its path instead of
    sliding (tan Θ_B < (a·b − i_z²)·ω / (a·V)), outside eq. (21)'s assumption."""
    return stale or not (moving and rotating) or not rear_drive or not math.isfinite(epsilon_z)


def update_flag(state: FlagState, t: float, blocked: bool, raw: bool, v: float, v_xstab: float,
                sliding: bool, still_sliding: bool, cfg: MonitorConfig) -> FlagState:
    """The flag at cycle time ``t`` (s).

    ``blocked`` (flag_blocked: stale input, not moving or rotating, not rear drive, ε_z not
    finite) forces it down. Down, it rises
    on the raw risk ``raw`` (V > V_Xstab) while the gate says ``sliding`` (always with gate none).
    Up, it holds for ``min_on_time`` s after its rise, and then while ``v`` ≥ ``v_xstab`` −
    ``hysteresis`` (m/s) and the gate says ``still_sliding`` (always with gate none).
    """
    if blocked:
        return lowered(state)
    if state.on:
        if t - state.t_on < cfg.min_on_time:
            return state
        if v >= v_xstab - cfg.hysteresis and (still_sliding or not cfg.gated):
            return state
        return FlagState(False, state.t_on)
    if raw and (sliding or not cfg.gated):
        return FlagState(True, t)
    return state
