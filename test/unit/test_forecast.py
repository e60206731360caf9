"""The gate's forecast: the filter's tyre model integrated a short time ahead (estimator.forecast)."""

from __future__ import annotations

import math

import pytest
from scipy.optimize import fsolve

from skid_monitor.core.estimator import Estimator, EstimatorConfig, peak_slip_angle
from skid_monitor.core.estimator.forecast import MIN_LOAD_SHARE, load_shares, rear_angle_ahead
from skid_monitor.core.estimator.tyre import TyreModel
from skid_monitor.core.params import defaults

G = 9.81
P = defaults()
CFG = EstimatorConfig.from_params(P)
TYRES = TyreModel(CFG.mass, CFG.a, CFG.wheelbase, CFG.gravity, CFG.c_norm, CFG.shape, CFG.drive)
A, B = TYRES.a, TYRES.b
H = float(P["vehicle.cg_height"])
I_Z = CFG.mass * CFG.i_z**2  # the estimator's yaw inertia (radius of gyration i_z)


def steady_bend(vx: float, delta: float, mu: float) -> tuple[float, float, float]:
    """(v_x, v_y, r) at which the tyre model's v_y' and r' vanish (solved here, not by the forecast)."""
    def rates(u):
        vy, r = u
        f_front, f_rear = TYRES.forces(vx, vy, r, delta, mu, 1.0, False)[:2]
        f_front *= math.cos(delta)
        return [(f_front + f_rear) / CFG.mass - r * vx, (A * f_front - B * f_rear) / I_Z]
    vy, r = fsolve(rates, [0.0, vx * delta / CFG.wheelbase], xtol=1e-12)
    return vx, float(vy), float(r)


def rear_angle(state: tuple[float, float, float]) -> float:
    vx, vy, r = state
    return -math.copysign(1.0, r) * math.atan((vy - B * r) / vx)


def test_load_shares_move_load_to_the_front_under_braking():
    assert load_shares(0.0, H, A, B, G) == (1.0, 1.0)
    front, rear = load_shares(-4.0, H, A, B, G)  # braking: the rear axle unloads
    assert front == pytest.approx(1.0 + 4.0 * H / (G * B)) and rear == pytest.approx(1.0 - 4.0 * H / (G * A))
    front, rear = load_shares(3.0, H, A, B, G)  # accelerating: the rear axle takes load
    assert front < 1.0 < rear
    assert load_shares(-100.0, H, A, B, G)[1] == MIN_LOAD_SHARE  # never below its floor
    assert load_shares(100.0, H, A, B, G)[0] == MIN_LOAD_SHARE


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_steady_bend_stays_where_it_is(side: float):
    """From the tyre model's own steady state nothing changes over the look-ahead."""
    state = steady_bend(20.0, side * 0.02, 0.9)
    now = rear_angle(state)
    assert 0.005 < now < peak_slip_angle(1.0, CFG.shape, CFG.c_norm)  # a real bend, in the linear range
    ahead = rear_angle_ahead(TYRES, CFG.mass, I_Z, state, side * 0.02, 0.9, 1.0, (1.0, 1.0), 0.3,
                             math.copysign(1.0, state[2]))
    assert ahead == pytest.approx(now, abs=1e-5)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_braking_near_the_limit_in_a_bend_slides_the_rear_within_the_look_ahead(side: float):
    """A steady bend at 0.8 of the grip on μ 0.9, the rear at 3°: held as it is the rear stays there;
    braking at 0.4 g unloads the rear axle, and the forecast takes its slip angle past the skid's 5°
    within 0.3 s, the more the further it looks; braking at 0.2 g does not."""
    mu, delta = 0.9, side * 0.045
    state = steady_bend(20.0, delta, mu)
    assert abs(state[2]) * state[0] == pytest.approx(0.8 * mu * G, rel=0.05)
    skid = math.radians(5.0)
    sign = math.copysign(1.0, state[2])
    now = rear_angle(state)

    def ahead(a_x: float, horizon: float = 0.3, capacity: float = 1.0) -> float:
        return rear_angle_ahead(TYRES, CFG.mass, I_Z, state, delta, mu, capacity, load_shares(a_x, H, A, B, G),
                                horizon, sign)

    assert ahead(0.0) == pytest.approx(now, abs=1e-5)
    assert now < ahead(-0.4 * G, 0.1) < skid < ahead(-0.4 * G)
    assert now < ahead(-0.2 * G) < skid
    # a spinning rear axle (drive slip at 0.8 of its peak slip: capacity 0.6) loses its side grip too
    assert ahead(0.0, capacity=0.6) > skid


def model_a_y(state: tuple[float, float, float], delta: float, mu: float, loads=(1.0, 1.0)) -> float:
    f_front, f_rear = TYRES.forces(*state, delta, mu, 1.0, False)[:2]
    return (f_front * loads[0] * math.cos(delta) + f_rear * loads[1]) / CFG.mass


def test_the_estimator_forecasts_from_its_state_with_the_drive_part_of_a_x():
    """Cornering at constant speed the accelerometer reads the front tyres' drag, −F_yf·sin δ/m: no load
    moves, and the estimator's forecast is the model's with the static loads; a brake force moves it."""
    mu, delta = 0.9, 0.035
    state = steady_bend(20.0, delta, mu)
    est = Estimator(CFG)
    est.x[:3] = state
    est.steering_angle = delta
    drag = -TYRES.forces(*state, delta, mu, 1.0, False)[0] * math.sin(delta) / CFG.mass
    a_y = model_a_y(state, delta, mu)
    static = rear_angle_ahead(TYRES, CFG.mass, I_Z, state, delta, mu, 1.0, (1.0, 1.0), 0.3, 1.0)
    assert est.forecast_rear_angle(0.3, mu, drag, a_y, H, 0.0) == pytest.approx(static, abs=1e-9)
    braked = load_shares(-4.0, H, A, B, G)
    expected = rear_angle_ahead(TYRES, CFG.mass, I_Z, state, delta, mu, 1.0, braked, 0.3, 1.0)
    assert est.forecast_rear_angle(0.3, mu, drag - 4.0, model_a_y(state, delta, mu, braked), H, 0.0) == \
        pytest.approx(expected, abs=1e-9)
    assert expected > static
    assert est.forecast_rear_angle(0.3, mu, drag, a_y, 0.0, 0.0) == pytest.approx(static, abs=1e-9)  # h = 0


def test_the_forecast_adds_what_the_accelerometer_says_beyond_the_models_forces():
    """The car is not the model: where the accelerometer reads more lateral acceleration than the model's
    present forces give, the rear carries more than the model thinks and the forecast rises less; where
    it reads less, more. Read equal to the model's, the forecast is the model's own."""
    mu, delta = 0.9, 0.045
    state = steady_bend(20.0, delta, mu)
    est = Estimator(CFG)
    est.x[:3] = state
    est.steering_angle = delta
    a_y = model_a_y(state, delta, mu, load_shares(-0.3 * G, H, A, B, G))
    drag = -TYRES.forces(*state, delta, mu, 1.0, False)[0] * math.sin(delta) / CFG.mass

    def forecast(extra: float) -> float:
        return est.forecast_rear_angle(0.3, mu, drag - 0.3 * G, a_y + extra, H, 0.0)

    loads = load_shares(-0.3 * G, H, A, B, G)
    for extra in (-0.5, 0.5):
        assert forecast(extra) == pytest.approx(
            rear_angle_ahead(TYRES, CFG.mass, I_Z, state, delta, mu, 1.0, loads, 0.3, 1.0, extra), abs=1e-9)
    assert forecast(0.5) < forecast(0.0) < forecast(-0.5)
    assert forecast(0.0) - rear_angle(state) > math.radians(0.5)


@pytest.mark.parametrize("drive", ["rear", "front", "all"])
def test_the_forecasts_lateral_forces_are_the_tyre_models_own_to_the_last_bit(drive):
    """``TyreModel.lateral`` (the forecast's step, peaks held) gives exactly ``forces``' F_yf, F_yr
    over states from standstill to 40 m/s, both turn senses, μ 0.1–2 and the drive's capacity."""
    import random

    tyres = TyreModel(CFG.mass, CFG.a, CFG.wheelbase, CFG.gravity, CFG.c_norm, CFG.shape, drive)
    rng = random.Random(7)
    for _ in range(20_000):
        vx, vy, r = rng.uniform(-2.0, 40.0), rng.uniform(-6.0, 6.0), rng.uniform(-1.5, 1.5)
        delta, mu, cap = rng.uniform(-0.6, 0.6), rng.uniform(0.1, 2.0), rng.uniform(0.1, 1.0)
        f = tyres.forces(vx, vy, r, delta, mu, cap, False)
        assert tyres.lateral(vx, vy, r, delta, tyres.peaks(mu, cap)) == (f[0], f[1]), (vx, vy, r, delta, mu, cap)
