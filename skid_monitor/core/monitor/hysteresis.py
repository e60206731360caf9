"""The published flag: raised on the gated raw risk, held by hysteresis and min_on_time (pure)."""

from __future__ import annotations

import math
from typing import NamedTuple

from skid_monitor.core.monitor.config import MonitorConfig
from skid_monitor.core.monitor.gate import GateDecision


class FlagState(NamedTuple):
    """The flag and when it was last raised."""

    on: bool
    t_on: float  # s, time of the last rise (-inf: never)


FLAG_DOWN = FlagState(False, -math.inf)


def lowered(state: FlagState) -> FlagState:
    """The flag forced down (the time of its last rise kept)."""
    return FlagState(False, state.t_on) if state.on else state


def block_reason(stale: bool, moving: bool, rotating: bool, rear_drive: bool, epsilon_z: float) -> str:
    """The first condition that forces the flag down this cycle, named as its status ('' none): an
    input ``stale``, the car not ``moving`` or not ``rotating``, not ``rear_drive``
    (``outside_model``), or the singular rule (MODEL.md): ε_z (rad/s²) not finite, which the model
    gives where D ≤ 0 — a state in which the rear axle rolls along its path instead of sliding
    (tan Θ_B < (a·b − i_z²)·ω / (a·V)), outside eq. (21)'s assumption."""
    if stale:
        return "stale"
    if not moving:
        return "not_moving"
    if not rotating:
        return "not_rotating"
    if not rear_drive:
        return "outside_model"
    return "" if math.isfinite(epsilon_z) else "singular"


def flag_blocked(stale: bool, moving: bool, rotating: bool, rear_drive: bool, epsilon_z: float) -> bool:
    """Whether the flag is forced down this cycle (``block_reason`` names a condition)."""
    return block_reason(stale, moving, rotating, rear_drive, epsilon_z) != ""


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


def flag_reason(before: FlagState, flag: FlagState, t: float, block: str, raw: bool, gate: GateDecision,
                cfg: MonitorConfig) -> str:
    """Why the flag is as it is at ``t`` (s), after ``update_flag`` took it from ``before`` to ``flag``:
    up, the gate's rule that raised it (on its rise) or holds it (``gate.reason``), ``min_on_time``
    within that time of its rise, ``ungated`` with monitor.gate none; down, the ``block`` condition
    (``block_reason``), the gate's veto that cleared a rise on the raw risk ``raw``, ``rear_gripping``
    for a raw risk with no raise rule, else ''."""
    if block:
        return block
    if flag.on:
        if not cfg.gated:
            return "ungated"
        if before.on and t - flag.t_on < cfg.min_on_time:
            return "min_on_time"
        return gate.reason
    if raw and cfg.gated and not gate.sliding:
        return gate.veto or "rear_gripping"
    return ""
