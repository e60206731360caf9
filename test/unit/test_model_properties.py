"""Property tests: the paper's trends (Fig. 2, Conclusions) in the region where the model shows them.

Region (paper's car, corrected equations): V ∈ [1, 40] m/s, |ω_z| ∈ [0.01, 0.5] 1/s, φ ∈ [0.1, 1],
S_x ∈ [0, 0.6], δ1 ∈ [0°, 10°] (tan Θ_B > 0: the rear axle drifts to the same side as the front one).
There D > 0 everywhere, and
- ε_z grows with V, grows as φ falls, grows as S_x grows (everywhere in the region);
- ε_z falls with δ1 and grows with ω where the skid grows (ε_z > 0 at the larger δ1 / ω); where it
  damps (ε_z < 0) the larger D of a larger δ1 or the smaller one of a larger ω can shrink |ε_z|;
- N (the stability margin's sign) falls with δ1 everywhere in the region.
For δ1 < 0 the trends fail near V* (tan Θ_B = 0, where cos γ_B dips to 0), so they are not claimed.
V_Xstab rises with φ and falls with S_x for any δ1 ∈ [−5°, 10°] (cos γ_B falls with S_x for every
tan Θ_B), and no speed below V_Xstab has N > 0.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skid_monitor.core.model import epsilon_z, evaluate, v_xstab

V = st.floats(1.0, 40.0)
W = st.floats(0.01, 0.5)
PHI = st.floats(0.1, 1.0)
SX = st.floats(0.0, 0.6)
D1 = st.floats(0.0, math.radians(10.0))
D1_WIDE = st.floats(math.radians(-5.0), math.radians(10.0))
SIGN = st.sampled_from([1.0, -1.0])

FAST = settings(max_examples=150, deadline=None)


def ordered(strategy):
    return st.tuples(strategy, strategy).map(sorted).filter(lambda t: t[1] - t[0] > 1e-6)


@FAST
@given(V, W, PHI, SX, D1)
def test_region_is_regular(v, w, phi, sx, d1):
    ev = evaluate(v, w, phi, sx, d1)
    assert not ev.singular and ev.d > 0 and math.isfinite(ev.epsilon_z)


@FAST
@given(ordered(V), W, PHI, SX, D1)
def test_epsilon_grows_with_speed(vv, w, phi, sx, d1):
    assert epsilon_z(vv[1], w, phi, sx, d1) > epsilon_z(vv[0], w, phi, sx, d1)


@FAST
@given(V, W, ordered(PHI), SX, D1)
def test_epsilon_grows_as_grip_falls(v, w, pp, sx, d1):
    assert epsilon_z(v, w, pp[0], sx, d1) > epsilon_z(v, w, pp[1], sx, d1)


@FAST
@given(V, W, PHI, ordered(SX), D1)
def test_epsilon_grows_with_drive_slip(v, w, phi, ss, d1):
    assert epsilon_z(v, w, phi, ss[1], d1) > epsilon_z(v, w, phi, ss[0], d1)


@FAST
@given(V, W, PHI, SX, ordered(D1))
def test_epsilon_falls_with_slip_angle_while_skid_grows(v, w, phi, sx, dd):
    n_lo, n_hi = evaluate(v, w, phi, sx, dd[0]).n, evaluate(v, w, phi, sx, dd[1]).n
    assert n_hi < n_lo
    e_hi = epsilon_z(v, w, phi, sx, dd[1])
    if e_hi > 0:
        assert e_hi < epsilon_z(v, w, phi, sx, dd[0])


@FAST
@given(V, ordered(W), PHI, SX, D1)
def test_epsilon_grows_with_yaw_rate_while_skid_grows(v, ww, phi, sx, d1):
    e_hi = epsilon_z(v, ww[1], phi, sx, d1)
    if e_hi > 0:
        assert e_hi > epsilon_z(v, ww[0], phi, sx, d1)


@FAST
@given(V, W, PHI, st.floats(-0.5, 1.5), D1_WIDE)
def test_mirror_symmetry(v, w, phi, sx, d1):
    a, b = evaluate(v, w, phi, sx, d1), evaluate(v, -w, phi, sx, d1)
    assert a.n == b.n and a.singular == b.singular
    assert a.epsilon_z == b.epsilon_z or (math.isnan(a.epsilon_z) and math.isnan(b.epsilon_z))
    assert v_xstab(w, phi, sx, d1) == v_xstab(-w, phi, sx, d1)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.02, 0.5), ordered(PHI), ordered(SX), D1_WIDE)
def test_v_xstab_monotone_in_grip_and_slip(w, pp, ss, d1):
    base = v_xstab(w, pp[0], ss[0], d1)
    assert v_xstab(w, pp[1], ss[0], d1) >= base - 1e-4  # more grip: stable up to a higher speed
    assert v_xstab(w, pp[0], ss[1], d1) <= base + 1e-4  # more drive slip: unstable earlier


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 1.0), PHI, st.floats(-0.1, 1.1), st.floats(-0.6, 0.6),
       st.sampled_from(["corrected", "printed"]), st.randoms(use_true_random=False))
def test_no_positive_numerator_below_v_xstab(w, phi, sx, d1, eq, rnd):
    vs = v_xstab(w, phi, sx, d1, equations=eq)
    assert vs >= 0.1
    top = min(vs, 100.0)
    below = np.array([0.1 + (top - 0.1) * rnd.random() for _ in range(64)] + [max(0.1, top - 2e-4)])
    below = below[below < vs - 1e-4]
    assert np.all(evaluate(below, w, phi, sx, d1, equations=eq).n <= 0)
    if math.isfinite(vs) and vs > 0.1:
        assert evaluate(vs, w, phi, sx, d1, equations=eq).n > -1e-9  # N turns positive at vs
