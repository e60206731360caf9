"""The road's friction learned from the drive (pure): value, σ and source every cycle.

No car is told its road's grip. ``FrictionEstimator`` keeps a belief about μ: a Gaussian (the prior
``phi`` ± ``estimator.friction_prior_std``·phi, moved by readings) and a lower bound, the friction
the car has used without sliding. Its value is the mean of that Gaussian truncated at the bound.

- **Utilisation without sliding** (``friction_used``, low-passed over ``friction.bound_tau``): the
  road delivers at least what the tyres use, so the bound only ever raises the estimate (a car
  cornering at 1.7 g is on a road of at least 1.7).
- **Slip slope** of the driven axle in traction (``slip_friction``): the measured drive slip κ
  against the force per load it transmits, inverted through the tyre's longitudinal curve
  μ_x = D·sin(C·atan(B·κ − E·(B·κ − atan(B·κ)))), B·C·D = K_x (slip stiffness per load): the peak D
  is what the curve's bend at that slip says (Gustafsson 1997; Müller, Uchanski, Hedrick 2003);
  with the side force the axle carries too, μ = hypot(D, μ_y) (the friction circle). In the linear
  range the reading says nothing (its σ is then large): it weighs itself.
- **An axle at its peak** (the rear at the top of its curve, ``phi_from_sliding``): the friction it
  uses is the road's; it lowers or raises the Gaussian and caps the bound (the road has changed).
- **Memory**: without readings the Gaussian relaxes toward the prior and the bound toward zero
  over ``friction.memory`` (an Ornstein–Uhlenbeck process: σ grows back to the prior's).

The tyre's peak slip angle per unit μ is learned too (``PeakSlip``): a rear axle that holds a slip
angle steadily without the body's sideslip growing is on the rising side of its curve (past the
peak the rear axle's force falls with more angle and the car diverges), so its peak is beyond that
angle on a road of the friction in use. docs/MODEL.md, "The friction estimate".
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["MU_MAX", "MU_MIN", "SLIP_FORCE_MIN", "SLIP_MIN", "TIME_EPS", "FrictionEstimator", "FrictionReading",
           "PeakSlip", "longitudinal_curve", "slip_friction", "truncated_normal"]

MU_MIN, MU_MAX = 0.05, 2.5  # the range of the learned friction
LEARNED_SHARE = 0.9  # the estimate counts as learned while its σ is below this share of the prior's
READING_TAU = 0.2  # s, readings of consecutive cycles are one independent reading per this long
TIME_EPS = 1e-6  # s, times closer than this count as equal (a node's cycle time comes through ns)
SLIP_MIN = 0.01  # the slip slope reads nothing below this drive slip (the wheel-speed noise's)
SLIP_FORCE_MIN = 0.1  # ... nor below this force per load (its relative error)
SLIP_SD_MAX = 1.0  # a slip-slope reading with a σ beyond this is no reading
_SQRT2 = math.sqrt(2.0)
_SQRT2PI = math.sqrt(2.0 * math.pi)


class FrictionReading(NamedTuple):
    """The estimate of one cycle."""

    value: float  # μ, 1
    std: float  # its σ, 1
    learned: bool  # the drive has told the estimate more than the prior


def truncated_normal(mean: float, std: float, bound: float) -> tuple[float, float]:
    """(mean, σ) of N(``mean``, ``std``²) truncated below at ``bound``: the Gaussian belief about μ
    given that the road delivers at least ``bound``."""
    if not std > 0.0:
        return (mean if mean > bound else bound), 0.0
    a = (bound - mean) / std
    if a < -8.0:
        return mean, std
    tail = 0.5 * math.erfc(a / _SQRT2)  # 1 − Φ(a)
    if a > 8.0 or tail < 1e-12:  # the bound far above the belief: its asymptote, bound + σ/a
        return bound + std / a, std / a
    lam = math.exp(-0.5 * a * a) / _SQRT2PI / tail  # the inverse Mills ratio
    var = 1.0 + a * lam - lam * lam
    return mean + std * lam, std * math.sqrt(var if var > 1e-6 else 1e-6)


def longitudinal_curve(kappa: float, peak: float, stiffness: float, shape: float, curvature: float) -> float:
    """Force per load of a tyre at longitudinal slip ``kappa`` (-): ``peak``·sin(C·atan(B·κ − E·(B·κ −
    atan(B·κ)))), B = K/(C·D), K ``stiffness`` per load, C ``shape``, E ``curvature``."""
    x = stiffness / (shape * peak) * kappa
    return peak * math.sin(shape * math.atan(x - curvature * (x - math.atan(x))))


def slip_friction(kappa: float, force: float, side: float, stiffness: float, shape: float, curvature: float,
                  force_sd: float, kappa_sd: float) -> tuple[float, float]:
    """(μ, σ) the driven axle's slip says: the peak D of the longitudinal curve through (``kappa``,
    ``force``) (slip -, force per load -), with the side force per load ``side`` the axle carries,
    hypot(D, side). σ from the readings' ``force_sd`` and ``kappa_sd`` through the curve's slopes; nan
    where the point lies on the curve's linear part (no peak says it), past the peak of the curve
    through it (B·κ beyond tan(π/(2C)), the tail, which tyres differ in most) or beyond any curve's reach."""
    if not (kappa > SLIP_MIN and force > SLIP_FORCE_MIN):
        return math.nan, math.nan
    lo, hi = force, 4.0 * force + 2.0  # the peak lies above the force it transmits
    f_lo = longitudinal_curve(kappa, lo, stiffness, shape, curvature) - force
    f_hi = longitudinal_curve(kappa, hi, stiffness, shape, curvature) - force
    if f_lo > 0.0 or f_hi < 0.0:
        return math.nan, math.nan
    for _ in range(16):  # to 2⁻¹⁶ of the bracket: 1e-4 of μ
        mid = 0.5 * (lo + hi)
        if longitudinal_curve(kappa, mid, stiffness, shape, curvature) < force:
            lo = mid
        else:
            hi = mid
    d = 0.5 * (lo + hi)
    if kappa > math.tan(0.5 * math.pi / shape) * shape * d / stiffness:  # past the peak: the curve's
        return math.nan, math.nan  # tail (a spinning axle) is the least known part of a tyre
    h = 1e-3 * d
    dd = (longitudinal_curve(kappa, d + h, stiffness, shape, curvature)
          - longitudinal_curve(kappa, d - h, stiffness, shape, curvature)) / (2.0 * h)
    dk = (longitudinal_curve(kappa * 1.01, d, stiffness, shape, curvature)
          - longitudinal_curve(kappa * 0.99, d, stiffness, shape, curvature)) / (0.02 * kappa)
    if not dd > 1e-3:
        return math.nan, math.nan
    sd = math.hypot(force_sd, dk * kappa_sd) / dd
    if not sd < SLIP_SD_MAX:
        return math.nan, math.nan
    mu = math.hypot(d, side)
    return mu, sd * d / mu


class PeakSlip:
    """The tyre's peak slip angle per unit μ (rad), learned from steady holds of the rear axle.

    ``update`` each cycle with the rear slip angle (rad, ≥ 0), whether the axle holds it steadily
    (rate small, body's sideslip not growing, no wheel spin, flag down) and the friction in use;
    after ``hold_time`` s of a steady hold at angle α on friction μ, the peak per μ is at least α/μ.
    ``per_mu`` starts at, and never falls below, the tyre model's (``default``)."""

    __slots__ = ("_low", "_since", "default", "hold_time", "per_mu")

    def __init__(self, default: float, hold_time: float) -> None:
        self.default, self.hold_time = default, hold_time
        self.per_mu = default
        self._since = math.inf  # s, since when the hold lasts
        self._low = math.inf  # rad/1, the smallest angle per μ of the hold so far

    def update(self, t: float, angle: float, steady: bool, mu: float) -> float:
        """The peak per μ after this cycle at ``t`` (s)."""
        if not (steady and mu > 0.0):
            self._since, self._low = math.inf, math.inf
            return self.per_mu
        ratio = angle / mu
        if self._since == math.inf:
            self._since = t
        if ratio < self._low:
            self._low = ratio
        if t - self._since >= self.hold_time - TIME_EPS and self._low > self.per_mu:
            self.per_mu = self._low
        return self.per_mu


class FrictionEstimator:
    """The belief about the road's μ: a Gaussian (``mean``, ``var``) and a lower ``bound``; the σ reported
    is ``spread``'s, the variance without the readings ``read`` does not count.

    Per cycle: ``advance`` (the memory), then ``utilise`` (the friction used without sliding),
    ``read`` (a reading: slip slope, an axle at its peak), then ``reading`` for the value."""

    __slots__ = ("_dt", "_t_bound", "_w", "bound", "mean", "memory", "prior", "prior_std", "spread", "t", "used",
                 "value", "var")

    def __init__(self, prior: float, prior_std: float, memory: float) -> None:
        self.memory = memory
        self.prior, self.prior_std = prior, prior_std
        self.mean, self.var = prior, prior_std * prior_std
        self.spread = self.var  # the variance reported: var without the readings that are not counted (read)
        self.bound = 0.0  # the friction used without sliding, decaying over memory
        self.used = math.nan  # the friction in use, low-passed (nan: no reading yet)
        self.t = math.nan  # s, the last advance
        self._t_bound = math.nan  # s, the last utilisation
        self._dt, self._w = math.nan, 1.0  # the last step (s) and its memory weight exp(−dt/memory)
        self.value = prior  # the last reading's value

    def set_memory(self, memory: float) -> None:
        """A new ``friction.memory`` (s): what is learned is kept."""
        if memory != self.memory:
            self.memory, self._dt = memory, math.nan

    def advance(self, t: float, prior: float, prior_std: float) -> float:
        """Move the belief on to ``t`` (s) toward the ``prior`` (± ``prior_std``); the step (s, ≥ 0)."""
        if prior != self.prior or prior_std != self.prior_std:  # a new prior: start again from it
            self.prior, self.prior_std = prior, prior_std
            self.mean, self.var, self.bound = prior, prior_std * prior_std, 0.0
            self.spread = self.var
        dt = t - self.t if t > self.t else 0.0  # nan (first call) → 0
        self.t = t
        if dt > 0.0:
            if dt != self._dt:  # the cycle's step is mostly the same: its weight once
                self._dt, self._w = dt, math.exp(-dt / self.memory)
            w = self._w
            self.mean = prior + (self.mean - prior) * w
            w2 = w * w
            grow = prior_std * prior_std * (1.0 - w2)
            self.var = self.var * w2 + grow
            self.spread = self.spread * w2 + grow
            self.bound *= w
        return dt

    def utilise(self, t: float, used: float, tau: float) -> None:
        """The friction in use ``used`` (nan: none) at ``t``, low-passed over ``tau`` s: the bound. After
        a gap the low-pass starts again from 0 (one sample is no bound: a stale signal's first one)."""
        if used != used:
            self.used, self._t_bound = math.nan, math.nan
            return
        if self.used != self.used:
            self.used = 0.0
        elif t > self._t_bound:
            dt = t - self._t_bound
            self.used += dt / (dt + tau) * (used - self.used)
        self._t_bound = t
        if self.used > self.bound:
            self.bound = self.used

    def read(self, z: float, sd: float, dt: float, at_peak: bool = False, share: float = 1.0,
             counted: bool = True) -> None:
        """A reading ``z`` ± ``sd`` of μ over the step ``dt`` (s): a Kalman update, its variance spread
        over READING_TAU (consecutive cycles see the same tyre state). ``at_peak``: the axle is at its
        peak, what it uses is all the road has: the bound comes down to ``share`` of it (``reading``'s
        bound over share is then z). ``counted`` False: a reading that is partly the estimate's own
        value fed back (the rear side force along the filter's tyre curve, whose slip angle the filter
        computes with the φ in use): it moves the mean as any reading, but the σ reported (``spread``)
        does not count it as information about the road."""
        if not (z == z and sd > 0.0 and dt > 0.0):
            return
        r = sd * sd * (READING_TAU / dt if dt < READING_TAU else 1.0)
        var = self.var
        gain = var / (var + r)
        self.mean += gain * (z - self.mean)
        self.var = var * (1.0 - gain)
        if counted:
            spread = self.spread
            self.spread = spread * r / (spread + r)
        if at_peak and z * share < self.bound:
            self.bound = z * share

    def reading(self, share: float = 1.0) -> FrictionReading:
        """The estimate: the Gaussian's mean, or the bound over ``share`` (the most of the road's friction
        a car uses without sliding) where that is higher; its σ, and whether it is learned (the Gaussian's
        σ with every reading, truncated at the bound where it decides, below LEARNED_SHARE of the prior's,
        or the bound above the prior: the drive has moved the estimate). σ is the reported variance's
        (``spread``); where the floor is the value, the root-mean-square distance of the belief (that
        Gaussian truncated at the bound) from it: the floor is the belief's cautious low side (a φ too
        high makes the warning late), its mean lies above it, and σ says how far the road may lie from
        the value reported."""
        std = math.sqrt(self.spread)
        floor = self.bound / share
        limit = LEARNED_SHARE * self.prior_std
        if floor > self.mean:
            mean, std = truncated_normal(self.mean, std, self.bound)
            self.value = floor
            learned = floor > self.prior or (
                (std if self.spread == self.var else truncated_normal(self.mean, math.sqrt(self.var), self.bound)[1])
                < limit)
            off = mean - floor  # the floor is the belief's low side: its σ counts the distance to its mean
            return FrictionReading(floor, math.sqrt(std * std + off * off), learned)
        self.value = self.mean
        return FrictionReading(self.mean, std, self.var < limit * limit)
