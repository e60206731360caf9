"""Eq. (23) and V_Xstab against the team's MODEL.md (its reference values), an independent solver of
eq. (23) written here from MODEL.md's formulas (no package code), the paper's published range, and
direct transcriptions."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from skid_monitor.core.model import (
    StabilityModel,
    VehicleParams,
    epsilon_z,
    evaluate,
    v_xstab,
)
from skid_monitor.core.params import defaults
from skid_monitor.errors import ParameterError

CAR = VehicleParams.paper()
KMH = 3.6

# The team's MODEL.md (/work/shared/docs), "Reference values": ω (1/s), φ, S_x, δ1 (deg), V_Xstab (km/h)
REFERENCE = [
    (0.1, 0.2, 0.2, 0.0, 15.75),
    (0.1, 0.2, 0.2, 2.0, 21.00),
    (0.1, 0.5, 0.2, -2.0, 15.72),
    (0.2, 0.5, 0.4, 0.0, 15.33),
    (0.5, 0.8, 0.2, 2.0, 32.49),
]
# docs/MODEL.md "Reference values", the printed equations' column (same states)
PRINTED_KMH = [7.11, 8.15, 9.07, 9.73, 14.74]


# ---------------------------------------------------------------- independent transcriptions


def transcribed_eps(V, w, phi, sx, d1, p=CAR, printed=False):
    """Eq. (4) and eq. (23) typed in from MODEL.md / the paper (no shared code), generic states only."""
    m, a, L, h, rd, iz = p.mass, p.a, p.wheelbase, p.cg_height, p.wheel_radius, p.yaw_radius_of_gyration
    g, kF = p.gravity, p.kF
    P_wy = p.c_y * p.air_density / 2 * p.frontal_area * V**2  # eq. (25)
    tan_theta = math.tan(d1) + L * w / V
    # eq. (4) as printed, or corrected (the factor S_x)
    tan_gamma = (1 / tan_theta) / (1 - sx) if printed else sx * (1 / tan_theta) / (1 - sx)
    gamma = math.atan(tan_gamma)
    Omega = phi * math.cos(gamma) * (h - rd)
    den = a**2 + iz**2 + V / w * (a * math.tan(d1) + Omega)
    bracket = a * w**2 + w * V * math.tan(d1) + kF / m * V**2
    first = a * (w * V + P_wy / m) / den
    if printed:  # eq. (23) as printed: − (agΩ/(h − r_d) − (…)·Ω) / den
        return first - (a * g * Omega / (h - rd) - bracket * Omega) / den
    return first - (a * g * Omega / (h - rd) + bracket * Omega) / den


# ---------------------------------------------------------------- an independent solver of eq. (23)
# Typed in from the team's MODEL.md ("The equations", "V_Xstab and the flag"), plain numpy and
# scipy: none of the package's model code. The vehicle is a plain dict of the paper's constants
# (MODEL.md, "Paper's vehicle"); ``car_of`` only copies the fields of another VehicleParams.

PAPER_CAR = {"m": 1500.0, "a": 1.2, "L": 2.5, "h": 0.5, "rd": 0.29, "iz": 1.3, "kF": 0.58, "cY": 0.0,
             "F": 2.2, "rho": 1.22, "g": 9.81}


def car_of(p: VehicleParams) -> dict[str, float]:
    """The constants of ``p`` as the solver's plain dict (field values only)."""
    return {"m": p.mass, "a": p.a, "L": p.wheelbase, "h": p.cg_height, "rd": p.wheel_radius,
            "iz": p.yaw_radius_of_gyration, "kF": p.kF, "cY": p.c_y, "F": p.frontal_area, "rho": p.air_density,
            "g": p.gravity}


def ref_numerator(V, w, phi, sx, d1, car=PAPER_CAR, equations="corrected"):
    """N(V) of eq. (23) (the sign of ε_z where D > 0), vectorised over V; ω = |ω_z|, S_x clamped to [0, 1].
    corrected: tan γ_B = S_x·cot Θ_B/(1 − S_x) and −Ω·(…); printed: cot Θ_B/(1 − S_x) and +Ω·(…)."""
    V = np.asarray(V, dtype=float)
    w, s, t1 = abs(w), min(max(sx, 0.0), 1.0), math.tan(d1)
    c = car
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_theta = t1 + c["L"] * w / V
    # tan γ_B = p / q with q = (1 − S_x)·tan Θ_B: cos γ_B = |q| / hypot(p, q), 1 when p = q = 0
    p = s if equations == "corrected" else 1.0
    q = (1.0 - s) * tan_theta
    hyp = np.hypot(p, q)
    cos_g = np.where(hyp > 0, np.abs(q) / np.where(hyp > 0, hyp, 1.0), 1.0)
    omega = phi * cos_g * (c["h"] - c["rd"])
    p_wy = c["cY"] * c["rho"] / 2 * c["F"] * V**2  # eq. (25)
    bracket = c["a"] * w**2 + w * V * t1 + c["kF"] * V**2 / c["m"]
    sign = -1.0 if equations == "corrected" else 1.0
    return c["a"] * (w * V + p_wy / c["m"]) - c["a"] * c["g"] * phi * cos_g + sign * omega * bracket


def ref_v_xstab(w, phi, sx, d1, car=PAPER_CAR, equations="corrected", v_lo=0.1, v_hi=100.0):
    """V_Xstab by its definition: the smallest V in [v_lo, v_hi] with N(V) > 0 (v_lo if N > 0 there,
    +inf if nowhere). A grid of 20 000 geometric and 20 000 linear nodes with V* (tan Θ_B = 0, where N
    can turn positive in a narrow band) added, then brentq to 1e-10 m/s on the first sign change."""
    grid = np.union1d(np.geomspace(v_lo, v_hi, 20_000), np.linspace(v_lo, v_hi, 20_000))
    t1 = math.tan(d1)
    if t1 < 0 and w != 0:
        vstar = -car["L"] * abs(w) / t1
        if v_lo < vstar < v_hi:
            grid = np.union1d(grid, [vstar])
    N = ref_numerator(grid, w, phi, sx, d1, car, equations)
    pos = np.flatnonzero(N > 0)
    if pos.size == 0:
        return math.inf
    j = pos[0]
    if j == 0:
        return v_lo
    return brentq(lambda v: float(ref_numerator(v, w, phi, sx, d1, car, equations)), grid[j - 1], grid[j],
                  xtol=1e-10)


# ---------------------------------------------------------------- MODEL.md reference values


@pytest.mark.parametrize(("w", "phi", "sx", "d_deg", "ref_kmh"), REFERENCE)
def test_reference_table(w, phi, sx, d_deg, ref_kmh):
    d1 = math.radians(d_deg)
    want = ref_v_xstab(w, phi, sx, d1)
    assert want * KMH == pytest.approx(ref_kmh, abs=0.05)  # the independent solver gives the table
    assert abs(v_xstab(w, phi, sx, d1, CAR) - want) <= 2e-5  # the package's resolution: 1e-5 m/s
    assert v_xstab(w, phi, sx, d1, CAR) * KMH == pytest.approx(ref_kmh, abs=0.05)
    assert v_xstab(-w, phi, sx, d1, CAR) * KMH == pytest.approx(ref_kmh, abs=0.05)  # mirror
    assert StabilityModel(CAR).v_xstab(w, phi, sx, d1) * KMH == pytest.approx(ref_kmh, abs=0.05)


@pytest.mark.parametrize(("state", "ref_kmh"), list(zip(REFERENCE, PRINTED_KMH, strict=True)))
def test_reference_table_printed(state, ref_kmh):
    w, phi, sx, d1 = state[0], state[1], state[2], math.radians(state[3])
    want = ref_v_xstab(w, phi, sx, d1, equations="printed")
    assert want * KMH == pytest.approx(ref_kmh, abs=0.05)
    assert abs(v_xstab(w, phi, sx, d1, CAR, "printed") - want) <= 2e-5


def test_reference_table_vectorised():
    w, phi, sx, d, ref = (np.array(c) for c in zip(*REFERENCE, strict=True))
    got = v_xstab(w, phi, sx, np.radians(d), CAR) * KMH
    np.testing.assert_allclose(got, ref, atol=0.05)


def test_flag_boundary_is_the_sign_change_of_epsilon():
    """Just below V_Xstab a starting skid damps (ε_z ≤ 0), just above it grows (ε_z > 0)."""
    for w, phi, sx, d_deg, _ in REFERENCE:
        d1 = math.radians(d_deg)
        vs = v_xstab(w, phi, sx, d1)
        assert epsilon_z(vs - 1e-3, w, phi, sx, d1) <= 0 < epsilon_z(vs + 1e-3, w, phi, sx, d1)


def test_paper_range_at_omega_01_on_slippery_road():
    """Paper: V_Xstab = 0…24 km/h at ω_z = 0.1 1/s depending on the slip angle (here φ = 0.2, S_x = 0.2,
    δ1 from −6° to 3°); V_Xstab rises with δ1."""
    d = np.radians(np.arange(-6.0, 3.01, 0.5))
    for vs in (v_xstab(0.1, 0.2, 0.2, d) * KMH, np.array([ref_v_xstab(0.1, 0.2, 0.2, x) for x in d]) * KMH):
        assert np.all(vs > 0) and np.all(vs < 24.5)
        assert np.all(np.diff(vs) > 0)
        assert vs[-1] > 23.0  # "0…24 km/h": the top of the range is reached at δ1 = 3°


# ---------------------------------------------------------------- against the independent solver

EXTRA = [
    # (ω, φ, S_x, δ1 rad, equations): ordinary, printed, clamped slip, V* inside the range (narrow band),
    # V* below v_lo (fallback), side wind, a different car
    (0.1, 0.2, 0.2, 0.0, "printed"),
    (0.3, 0.8, 0.05, 0.02, "corrected"),
    (0.3, 0.8, 0.05, 0.02, "printed"),
    (0.05, 1.0, 0.0, 0.05, "corrected"),
    (0.2, 0.6, -0.3, 0.01, "corrected"),
    (0.2, 0.6, 1.4, 0.01, "corrected"),
    (0.5, 0.9, 0.01, -0.5, "corrected"),
    (0.05, 0.7, 0.003, -0.39, "corrected"),
    (0.01, 0.9, 0.3, -0.3, "corrected"),
    (0.02, 0.4, 0.1, -0.6, "printed"),
    (0.15, 0.3, 0.25, -0.05, "corrected"),
    (0.0, 0.5, 0.2, 0.0, "corrected"),
    (0.4, 0.05, 0.5, 0.1, "corrected"),
]


@pytest.mark.parametrize(("w", "phi", "sx", "d1", "eq"), EXTRA)
def test_against_the_independent_solver(w, phi, sx, d1, eq):
    want = ref_v_xstab(w, phi, sx, d1, equations=eq)
    got = v_xstab(w, phi, sx, d1, equations=eq)
    got_vec = v_xstab(np.array([w, w]), phi, sx, d1, equations=eq)
    for g in (got, *got_vec):
        if math.isinf(want):
            assert math.isinf(g)
        else:
            assert abs(g - want) <= 2e-5


@pytest.mark.parametrize("equations", ["corrected", "printed"])
def test_random_states_agree_with_the_independent_solver(equations):
    """150 random states per form (ω 0–0.8 1/s, φ 0.05–1, S_x −0.1–1.1, δ1 −0.5–0.3 rad): the package's V_Xstab
    within 2e-5 m/s of the independent solver's (measured: at most 1.7e-5 relative, 8.9e-6 m/s)."""
    rng = np.random.default_rng(1)
    finite = 0
    for _ in range(150):
        w, phi = rng.uniform(0.0, 0.8), rng.uniform(0.05, 1.0)
        sx, d1 = rng.uniform(-0.1, 1.1), rng.uniform(-0.5, 0.3)
        want = ref_v_xstab(w, phi, sx, d1, equations=equations)
        got = v_xstab(w, phi, sx, d1, equations=equations)
        if math.isinf(want):
            assert math.isinf(got), (w, phi, sx, d1)
            continue
        assert abs(got - want) <= 2e-5, (w, phi, sx, d1, got, want)
        finite += 1
    assert finite > 100


def test_other_vehicles_against_the_independent_solver():
    cars = [
        VehicleParams(mass=900, a=1.0, wheelbase=2.3, cg_height=0.6, wheel_radius=0.28, kF=0.4),
        VehicleParams(c_y=1.2, frontal_area=2.5),  # side wind pushing
        VehicleParams(c_y=-0.8, frontal_area=2.5),  # side wind the other way
        VehicleParams(cg_height=0.29),  # h = r_d
        VehicleParams(cg_height=0.2),  # h < r_d
        VehicleParams(mass=12000, a=3.0, wheelbase=5.0, cg_height=1.4, wheel_radius=0.5, kF=4.0,
                      yaw_radius_of_gyration=2.2),
    ]
    for car in cars:
        for w, phi, sx, d1 in [(0.1, 0.3, 0.2, 0.01), (0.3, 0.8, 0.1, -0.1), (0.05, 0.5, 0.4, 0.05)]:
            for eq in ("corrected", "printed"):
                want = ref_v_xstab(w, phi, sx, d1, car_of(car), eq)
                got = v_xstab(w, phi, sx, d1, car, eq)
                assert (math.isinf(want) and math.isinf(got)) or abs(got - want) <= 2e-5, (car, w, phi, sx, d1)


def test_search_range_ends():
    # N > 0 already at v_lo → v_lo; N ≤ 0 everywhere → +inf (ω = 0 and no side wind: no yaw drive)
    assert v_xstab(0.5, 0.001, 0.2, 0.0) == pytest.approx(0.1)
    assert v_xstab(0.5, 0.5, 1.0, 0.0) == pytest.approx(0.1)  # full spin: no rear lateral grip
    assert v_xstab(0.5, 0.001, 0.2, 0.0, v_lo=2.0, v_hi=50.0) == pytest.approx(2.0)
    assert v_xstab(0.0, 0.5, 0.2, 0.0) == math.inf
    vs = v_xstab(0.1, 0.2, 0.2, 0.0, v_lo=0.5, v_hi=3.0)  # true value 4.37 m/s lies above the range
    assert vs == math.inf
    with pytest.raises(ParameterError):
        v_xstab(0.1, 0.2, 0.2, 0.0, v_lo=5.0, v_hi=1.0)


# ---------------------------------------------------------------- formulas


@pytest.mark.parametrize("printed", [False, True])
def test_matches_direct_transcription(printed):
    eq = "printed" if printed else "corrected"
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        V, w = rng.uniform(1, 40), rng.uniform(0.02, 0.8)
        phi, sx, d1 = rng.uniform(0.1, 1), rng.uniform(0.01, 0.9), rng.uniform(-0.1, 0.2)
        want = transcribed_eps(V, w, phi, sx, d1, printed=printed)
        ev = evaluate(V, w, phi, sx, d1, CAR, eq)
        if ev.singular:
            continue
        assert ev.epsilon_z == pytest.approx(want, rel=1e-9, abs=1e-12)
        checked += 1
    assert checked > 200


def test_variants_differ_as_documented():
    """Printed eq. (4) loses rear lateral grip when rolling freely (S_x = 0): an ordinary bend on a dry
    road is flagged at town speed; the corrected model keeps it stable well beyond."""
    for w in (0.1, 0.2, 0.3, 0.5):
        assert v_xstab(w, 0.8, 0.0, 0.02, equations="printed") < 6.0
        assert v_xstab(w, 0.8, 0.0, 0.02) > 15.0
    # the sign fix of eq. (23) alone (S_x = 0.99 makes eq. (4) nearly the same) is small
    e_c = transcribed_eps(20.0, 0.2, 0.5, 0.99, 0.02)
    e_p = transcribed_eps(20.0, 0.2, 0.5, 0.99, 0.02, printed=True)
    assert e_c != e_p and abs(e_c - e_p) < 0.05 * abs(e_c)


def test_sign_of_epsilon_is_sign_of_numerator_where_d_positive():
    V = np.linspace(0.5, 60, 200)[:, None]
    ev = evaluate(V, 0.2, 0.4, 0.2, np.radians(np.linspace(-3, 8, 12))[None, :])
    ok = ~ev.singular
    assert ok.sum() > 1000
    assert np.all(np.sign(ev.epsilon_z[ok]) == np.sign(ev.n[ok]))
    assert np.all(ev.d[ok] > 0)


def test_mirror_symmetry():
    rng = np.random.default_rng(3)
    V, w = rng.uniform(1, 40, 500), rng.uniform(0.02, 0.6, 500)
    phi, sx, d1 = rng.uniform(0.1, 1, 500), rng.uniform(0, 0.6, 500), rng.uniform(-0.1, 0.1, 500)
    np.testing.assert_array_equal(epsilon_z(V, w, phi, sx, d1), epsilon_z(V, -w, phi, sx, d1))
    np.testing.assert_array_equal(v_xstab(w, phi, sx, d1), v_xstab(-w, phi, sx, d1))


def test_vectorised_equals_scalar_and_broadcasts():
    V = np.array([0.0, 1.0, 7.5, 30.0])[:, None, None]
    w = np.array([0.0, 0.05, -0.3])[None, :, None]
    d1 = np.array([-0.2, 0.0, 0.03])
    eps = epsilon_z(V, w, 0.6, 0.15, d1)
    vs = v_xstab(w[0], 0.6, 0.15, d1)
    assert eps.shape == (4, 3, 3) and vs.shape == (3, 3)
    for i, j, k in np.ndindex(eps.shape):
        e = epsilon_z(float(V[i, 0, 0]), float(w[0, j, 0]), 0.6, 0.15, float(d1[k]))
        assert isinstance(e, float)
        assert e == pytest.approx(eps[i, j, k], rel=1e-12, abs=1e-15) or (math.isnan(e) and math.isnan(eps[i, j, k]))
    for j, k in np.ndindex(vs.shape):
        s = v_xstab(float(w[0, j, 0]), 0.6, 0.15, float(d1[k]))
        assert isinstance(s, float)
        assert s == pytest.approx(vs[j, k], abs=2e-5)
        assert StabilityModel().v_xstab(float(w[0, j, 0]), 0.6, 0.15, float(d1[k])) == s


# ---------------------------------------------------------------- singular cases


def test_singular_cases_are_defined_and_silent():
    wb = CAR.wheelbase
    cases = {
        "omega 0": (10.0, 0.0, 0.5, 0.2, 0.02),
        "omega tiny": (10.0, 1e-300, 0.5, 0.2, 0.02),
        "V 0": (0.0, 0.2, 0.5, 0.2, 0.02),
        "V tiny": (1e-300, 0.2, 0.5, 0.2, 0.02),
        "V and omega 0": (0.0, 0.0, 0.5, 0.2, 0.02),
        "full spin": (10.0, 0.2, 0.5, 1.0, 0.02),
        "beyond spin": (10.0, 0.2, 0.5, 3.0, 0.02),
        "braking": (10.0, 0.2, 0.5, -0.5, 0.02),
        "tan theta_B = 0": (wb * 0.2 / math.tan(0.1), 0.2, 0.5, 0.2, -0.1),
        "S_x 0 and tan theta_B 0": (wb * 0.2 / math.tan(0.1), 0.2, 0.5, 0.0, -0.1),
        "D <= 0": (40.0, 0.2, 0.5, 0.2, -0.3),
    }
    car_h = VehicleParams(cg_height=CAR.wheel_radius)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        for name, (V, w, phi, sx, d1) in cases.items():
            for car in (CAR, car_h):
                for eq in ("corrected", "printed"):
                    ev = evaluate(V, w, phi, sx, d1, car, eq)
                    vec = evaluate(np.array([V]), np.array([w]), phi, sx, d1, car, eq)
                    assert math.isfinite(ev.n), name
                    assert ev.singular == (not ev.d > 0), name
                    assert math.isnan(ev.epsilon_z) == ev.singular, name
                    assert bool(vec.singular[0]) == ev.singular, name
                    if not ev.singular:
                        assert vec.epsilon_z[0] == pytest.approx(ev.epsilon_z, rel=1e-12, abs=1e-300), name
                    vs = v_xstab(w, phi, sx, d1, car, eq)
                    assert vs >= 0.1 and not math.isnan(vs), name
                    assert v_xstab(np.array([w]), phi, sx, d1, car, eq)[0] == pytest.approx(vs, abs=2e-5)


def test_limits_are_continuous():
    # ω → 0: ε_z → 0 ; V → 0: ε_z → the V = 0 value ; S_x → 1 and S_x clamp ; braking = free rolling
    assert epsilon_z(10.0, 0.0, 0.5, 0.2, 0.02) == 0.0
    assert abs(epsilon_z(10.0, 1e-9, 0.5, 0.2, 0.02)) < 1e-8
    assert epsilon_z(1e-9, 0.2, 0.5, 0.2, 0.02) == pytest.approx(epsilon_z(0.0, 0.2, 0.5, 0.2, 0.02), abs=1e-6)
    assert epsilon_z(10.0, 0.2, 0.5, 1 - 1e-12, 0.02) == pytest.approx(epsilon_z(10.0, 0.2, 0.5, 1.0, 0.02))
    assert epsilon_z(10.0, 0.2, 0.5, 2.0, 0.02) == epsilon_z(10.0, 0.2, 0.5, 1.0, 0.02)
    assert epsilon_z(10.0, 0.2, 0.5, -0.4, 0.02) == epsilon_z(10.0, 0.2, 0.5, 0.0, 0.02)
    assert v_xstab(0.2, 0.5, -0.4, 0.02) == v_xstab(0.2, 0.5, 0.0, 0.02)
    # h = r_d: Ω = 0, and a·g·Ω/(h − r_d) is a·g·φ·cos γ_B (MODEL.md)
    car = VehicleParams(cg_height=0.29)
    V, w, phi, sx, d1 = 12.0, 0.2, 0.5, 0.3, 0.02
    tan_theta = math.tan(d1) + car.wheelbase * w / V
    cos_g = math.cos(math.atan(sx / tan_theta / (1 - sx)))
    want = (car.a * w * V - car.a * car.gravity * phi * cos_g) / (
        car.a**2 + car.yaw_radius_of_gyration**2 + V / w * car.a * math.tan(d1))
    assert epsilon_z(V, w, phi, sx, d1, car) == pytest.approx(want, rel=1e-12)


def test_d_nonpositive_is_flagged():
    ev = evaluate(40.0, 0.2, 0.5, 0.2, -0.3)
    assert ev.singular and ev.d <= 0 and math.isnan(ev.epsilon_z) and math.isfinite(ev.n)
    assert not evaluate(10.0, 0.2, 0.5, 0.2, 0.05).singular


def test_non_finite_inputs_give_nan():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert math.isnan(epsilon_z(math.nan, 0.1, 0.5, 0.2, 0.0))
        assert math.isnan(v_xstab(0.1, math.inf, 0.2, 0.0))
        out = v_xstab(np.array([0.1, math.nan]), 0.5, 0.2, 0.0)
        assert math.isnan(out[1]) and math.isfinite(out[0])


# ---------------------------------------------------------------- parameters


def test_paper_vehicle_and_from_params():
    p = VehicleParams.paper()
    assert (p.mass, p.a, p.wheelbase, p.cg_height, p.wheel_radius, p.yaw_radius_of_gyration) == (
        1500.0, 1.2, 2.5, 0.5, 0.29, 1.3)
    assert (p.kF, p.c_y, p.air_density, p.gravity) == (0.58, 0.0, 1.22, 9.81)
    assert VehicleParams.from_params(defaults()) == p
    q = VehicleParams.from_params({**defaults(), "vehicle.mass": 2000.0, "gravity": 9.8})
    assert q.mass == 2000.0 and q.gravity == 9.8 and q.a == 1.2
    with pytest.raises(AttributeError):
        p.mass = 1.0  # frozen
    sol = StabilityModel.from_params({**defaults(), "model.equations": "printed", "model.v_lo": 0.5})
    assert (sol.equations, sol.v_lo, sol.v_hi, sol.vehicle) == ("printed", 0.5, 100.0, p)
    assert sol.v_xstab(0.1, 0.2, 0.2, 0.0) == pytest.approx(v_xstab(0.1, 0.2, 0.2, 0.0, p, "printed", 0.5))


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"mass": 0.0}, "vehicle.mass"),
    ({"mass": -5.0}, "vehicle.mass"),
    ({"a": 0.0}, "vehicle.a"),
    ({"wheelbase": -1.0}, "vehicle.wheelbase"),
    ({"a": 2.5}, "vehicle.a"),
    ({"a": 3.0}, "vehicle.a"),
    ({"cg_height": -0.1}, "vehicle.cg_height"),
    ({"wheel_radius": 0.0}, "vehicle.wheel_radius"),
    ({"yaw_radius_of_gyration": 0.0}, "vehicle.yaw_radius_of_gyration"),
    ({"kF": -0.1}, "vehicle.kF"),
    ({"frontal_area": -1.0}, "vehicle.frontal_area"),
    ({"air_density": -1.0}, "air_density"),
    ({"gravity": 0.0}, "gravity"),
    ({"mass": math.nan}, "vehicle.mass"),
    ({"c_y": math.inf}, "vehicle.c_y"),
    ({"mass": "heavy"}, "vehicle.mass"),
])
def test_bad_params_one_clear_error(kwargs, name):
    with pytest.raises(ParameterError) as exc:
        VehicleParams(**kwargs)
    msg = str(exc.value)
    assert msg.startswith(name) and "\n" not in msg


def test_bad_equations_name():
    with pytest.raises(ParameterError, match="equations"):
        epsilon_z(10.0, 0.1, 0.5, 0.2, 0.0, equations="paper")


# ---------------------------------------------------------------- one kernel, scalar and vectorised


def _random_states(rng, n):
    """(V, ω, φ, S_x, δ1) with a share of the singular cases of the equations module: V = 0, ω = 0,
    S_x ∈ {0, 1} and beyond, tan Θ_B = 0, D ≤ 0."""
    V, w = rng.uniform(0.0, 60.0, n), rng.uniform(-0.8, 0.8, n)
    phi, sx, d1 = rng.uniform(0.0, 1.2, n), rng.uniform(-0.3, 1.3, n), rng.uniform(-0.6, 0.4, n)
    k = np.arange(n)
    V[k % 7 == 0] = 0.0
    w[k % 11 == 0] = 0.0
    sx[k % 13 == 0] = 0.0
    sx[k % 17 == 0] = 1.0
    vstar = k % 19 == 0  # tan Θ_B = 0 exactly at V*
    d1[vstar] = -0.1
    V[vstar] = CAR.wheelbase * np.abs(w[vstar]) / math.tan(0.1)
    return V, w, phi, sx, d1


@pytest.mark.parametrize("equations", ["corrected", "printed"])
@pytest.mark.parametrize("car", [CAR, VehicleParams(cg_height=0.29, c_y=0.9)], ids=["paper", "h=r_d+wind"])
def test_scalar_and_vector_kernels_agree(equations, car):
    from skid_monitor.core.model.equations import Constants, eq23, eq23_vec, terms

    k = Constants(car, equations)
    V, w, phi, sx, d1 = _random_states(np.random.default_rng(11), 3000)
    aw, s, t1 = np.abs(w), np.clip(sx, 0.0, 1.0), np.tan(d1)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        n_vec, wd_vec = eq23_vec(terms(k, aw, phi, s, t1), V)
        for i in range(V.size):
            n, wd = eq23(terms(k, float(aw[i]), float(phi[i]), float(s[i]), float(t1[i])), float(V[i]))
            assert n == pytest.approx(n_vec[i], rel=1e-12, abs=1e-12), i
            assert wd == pytest.approx(wd_vec[i], rel=1e-12, abs=1e-12), i
    ev = evaluate(V, w, phi, sx, d1, car, equations)
    for i in range(0, V.size, 7):
        e = evaluate(float(V[i]), float(w[i]), float(phi[i]), float(sx[i]), float(d1[i]), car, equations)
        assert e.singular == ev.singular[i]
        for a, b in ((e.n, ev.n[i]), (e.d, ev.d[i]), (e.epsilon_z, ev.epsilon_z[i])):
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=1e-12), i


@pytest.mark.parametrize("equations", ["corrected", "printed"])
def test_v_xstab_is_where_the_kernel_turns_positive(equations):
    """The scalar root finder (its N inlined for speed) agrees with the kernel: N > 0 at V_Xstab and
    N ≤ 0 one resolution below; and with the vectorised finder, which calls the vector kernel."""
    from skid_monitor.core.model import XTOL
    from skid_monitor.core.model.equations import Constants, eq23, terms

    k = Constants(CAR, equations)
    model = StabilityModel(CAR, equations)
    rng = np.random.default_rng(5)
    w, phi = rng.uniform(0.0, 0.8, 400), rng.uniform(0.05, 1.0, 400)
    sx, d1 = rng.uniform(-0.1, 1.1, 400), rng.uniform(-0.5, 0.3, 400)
    vec = model.v_xstab(w, phi, sx, d1)
    inside = 0
    for i in range(w.size):
        vs = model.v_xstab(float(w[i]), float(phi[i]), float(sx[i]), float(d1[i]))
        assert vs == pytest.approx(vec[i], rel=1e-12, abs=1e-9) or (math.isinf(vs) and vs == vec[i])
        if not 0.1 < vs < math.inf:
            continue
        t = terms(k, float(w[i]), float(phi[i]), min(max(float(sx[i]), 0.0), 1.0), math.tan(float(d1[i])))
        assert eq23(t, vs)[0] > 0.0
        assert eq23(t, max(0.1, vs - XTOL))[0] <= 0.0
        inside += 1
    assert inside > 200


def test_model_takes_floats_numbers_and_arrays():
    model = StabilityModel()
    ref = model.v_xstab(0.3, 0.8, 0.1, 0.02)
    assert isinstance(ref, float)
    for args in [(0.3, 0.8, 0.1, 0.02), (np.float64(0.3), 0.8, 0.1, 0.02), (np.array(0.3), 0.8, 0.1, 0.02)]:
        got = model.v_xstab(*args)
        assert isinstance(got, float) and got == ref
    assert model.v_xstab(1, 1, 0, 0) == model.v_xstab(1.0, 1.0, 0.0, 0.0)
    np.testing.assert_array_equal(model.v_xstab([0.3, 0.3], 0.8, 0.1, 0.02), [ref, ref])
    ev = model.evaluate(15.0, 0.3, 0.8, 0.1, 0.02)
    assert isinstance(ev.epsilon_z, float)
    assert model.evaluate(15, 0.3, 0.8, 0.1, 0.02) == ev
    vec = model.evaluate([15.0, 15.0], 0.3, 0.8, 0.1, 0.02)
    assert vec.epsilon_z.shape == (2,) and vec.epsilon_z[0] == pytest.approx(ev.epsilon_z, rel=1e-12)
    assert math.isnan(model.v_xstab(0.3, math.nan, 0.1, 0.02))
    assert math.isnan(model.evaluate(math.inf, 0.3, 0.8, 0.1, 0.0).n)
    # finite inputs whose sum overflows are still evaluated (S_x = 1e308 is clamped to 1)
    assert model.evaluate(1.0, 0.3, 0.8, 1e308, 1e308) == model.evaluate(1.0, 0.3, 0.8, 1.0, 1e308)
    assert model.v_xstab(0.3, 0.8, 1e308, 1e308) == model.v_xstab(0.3, 0.8, 1.0, 1e308)
    assert not math.isnan(model.evaluate(1.0, 0.3, 0.8, 1e308, 1e308).n)


def test_vehicle_params_refuse_what_the_parameter_table_refuses():
    """VehicleParams is checked by the parameter table itself: the same values refused, the same message."""
    from skid_monitor.core.model import PARAM_NAMES
    from skid_monitor.core.params import validate

    bad = {"mass": 2e5, "a": 25.0, "cg_height": 11.0, "c_y": -20.0, "gravity": 40.0, "air_density": 11.0}
    for field, value in bad.items():
        with pytest.raises(ParameterError) as table:
            validate({PARAM_NAMES[field]: value})
        with pytest.raises(ParameterError) as vehicle:
            VehicleParams(**{field: value})
        assert str(vehicle.value) == str(table.value)
    with pytest.raises(ParameterError) as table:
        validate({"vehicle.a": 2.6})
    with pytest.raises(ParameterError) as vehicle:
        VehicleParams(a=2.6)
    assert str(vehicle.value) == str(table.value)
    assert VehicleParams(mass=3) == VehicleParams(mass=3.0) and isinstance(VehicleParams(mass=3).mass, float)
