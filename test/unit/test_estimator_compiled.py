"""The compiled estimator backend (numba kernels, ``estimator.backend: compiled``) held to the
filterpy reference: after every monitor cycle x and P within TOL relative (to max(1, |value|)), the
skid-risk flag and status of every cycle and the monitor's counts identical.

The runs: a power-oversteer skid and a straight run without one (the flags compared include raised
ones and a run that raises none), a grip drop with μ estimated (μ's row and column in every update),
the skid on the multi-body simulator too and without the accelerometer (the tyre model drives the
lateral states), and the bundled sample drive. The compiled process model against the Python one
branch by branch; the compiled forecast and V_Xstab against their Python references on random states
(and on every cycle of the runs above: ``backend_pair.kernels_hold``). The read-only install, the
cache folder and what a start imports: test/integration/test_compiled_install.py.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from backend_pair import TOL, check_scenario, compare, deviation, relative
from hypothesis import given, settings
from hypothesis import strategies as st

from skid_monitor.core.estimator import Estimator, EstimatorConfig, States
from skid_monitor.core.estimator.backends import CompiledBackend, FastBackend, state_arrays
from skid_monitor.core.model import EQUATIONS, StabilityModel, VehicleParams
from skid_monitor.core.params import defaults
from skid_monitor.sim.scenarios import catalogue

DATA = Path(__file__).resolve().parents[2] / "skid_monitor" / "data"
SCENARIOS = {s.name: s for s in catalogue()}


@pytest.mark.parametrize(("name", "sim", "overrides", "skid"), [
    pytest.param("power_oversteer_mu0.3", "std", {}, True, id="skid"),
    pytest.param("straight_throttle_mu0.9", "std", {}, False, id="no_skid"),
    pytest.param("mu_drop_0.8_to_0.3", "std", {"estimator.estimate_friction": True}, True, id="mu_estimated"),
    pytest.param("power_oversteer_mu0.3", "mb", {}, True, id="skid_multibody"),
    pytest.param("power_oversteer_mu0.3", "std", {"imu.use_acceleration": False}, None, id="tyre_model_drives"),
])
def test_compiled_follows_filterpy_on_simulated_runs(name: str, sim: str, overrides: dict[str, Any],
                                                     skid: bool | None) -> None:
    flags: list[bool] = []
    check_scenario(SCENARIOS[name], overrides, "compiled", sim, flags)
    if skid is not None:
        assert any(flags) is skid, (name, sum(flags))


def test_compiled_follows_filterpy_on_the_bundled_drive() -> None:
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.io.param_files import load_params_file

    params = load_params_file(DATA / "sample_drive.yaml")
    with BagInput(DATA / "sample_drive.mcap", params) as source:
        samples = list(source.samples())
    n, dx, dp = compare(samples, params, "compiled")
    assert n > 1000
    assert dx < TOL and dp < TOL, (dx, dp)


def test_kernels_agree_with_the_fast_backend_on_one_step() -> None:
    """One propagation over several Euler steps and one update on a random positive-definite P:
    the kernels and the numpy backend's equations give the same numbers."""
    rng = np.random.default_rng(25)
    n = 6
    A = rng.normal(size=(n, n))
    P0 = A @ A.T + n * np.eye(n)
    F = np.eye(n) + 0.01 * rng.normal(size=(n, n))
    Q = np.diag(rng.uniform(1e-4, 1e-2, n))
    H = rng.normal(size=n)
    x0 = rng.normal(size=n)
    pair = []
    for cls in (FastBackend, CompiledBackend):
        x, P = state_arrays()
        x[:], P[:] = x0, P0
        backend = cls(x, P)
        backend.propagate(F, Q, 3)
        P.dot(H, out=backend.ph)
        S = float(H @ P @ H) + 0.5
        backend.update(H, backend.ph.tolist(), S, 1.25, float(H @ x), 0.5)
        pair.append((x, P))
    (xf, Pf), (xc, Pc) = pair
    assert deviation(xc, xf) < TOL and deviation(Pc, Pf) < TOL


@pytest.mark.parametrize("acc", [True, False])
@pytest.mark.parametrize("gyro", [True, False])
def test_compiled_process_model_follows_the_python_one(acc: bool, gyro: bool) -> None:
    """predict and transition of ``CompiledProcessModel`` against ``ProcessModel`` over every branch:
    pure kinematics, the tyre model with and without the accelerometer, the low-speed blend about the
    gyro or the steering (both turning directions), one Euler step, sub-steps and a long gap."""
    from skid_monitor.core.estimator.kernels import CompiledProcessModel
    from skid_monitor.core.estimator.process import ProcessInput, ProcessModel
    from skid_monitor.core.estimator.tyre import TyreModel

    cfg = EstimatorConfig.from_params({**defaults(), "drive": "all"})  # capacity on both axles
    tyres = TyreModel(cfg.mass, cfg.a, cfg.wheelbase, cfg.gravity, cfg.c_norm, cfg.shape, cfg.drive)
    models = [cls(tyres, cfg.mass, cfg.wheelbase, cfg.i_z, cfg.model_speed) for cls in (ProcessModel,
                                                                                         CompiledProcessModel)]
    u = ProcessInput()
    u.acc, u.gyro, u.a_x, u.a_y, u.day_dk, u.mu, u.capacity = acc, gyro, 0.7, 3.1, -2.4, 0.55, 0.8
    checked = 0
    for vx in (0.4, 1.2, 2.0, 2.6, 15.0):
        for vy, r, delta in ((0.3, 0.4, 0.05), (-0.2, 0.3, -0.04), (0.5, -0.6, 0.08)):
            for dt in (0.004, 0.027, 2.5):
                u.delta = delta
                x0 = np.array([vx, vy, r, 0.01, 0.02, 0.6])
                xs, Fs = [], []
                for model in models:
                    x = x0.copy()
                    model.predict(x, dt, u)
                    F = np.eye(6)
                    model.transition(F, x0, 0.005, u)
                    xs.append(x)
                    Fs.append(F)
                assert deviation(xs[1], xs[0]) < 1e-12, (vx, vy, r, delta, dt)
                assert deviation(Fs[1], Fs[0]) < 1e-12, (vx, vy, r, delta, dt)
                checked += 1
    assert checked == 45


def _real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@functools.cache
def _estimators(drive: str) -> tuple[Estimator, Estimator]:
    """A Python (``fast``) and a compiled estimator for ``drive``, built once."""
    p = {**defaults(), "drive": drive}
    fast, compiled = (Estimator(EstimatorConfig.from_params({**p, "estimator.backend": b}))
                      for b in ("fast", "compiled"))
    return fast, compiled


@settings(max_examples=400, deadline=None)
@given(drive=st.sampled_from(["rear", "front", "all"]), vx=_real(0.3, 60.0), vy=_real(-6.0, 6.0), r=_real(-2.5, 2.5),
       delta=_real(-0.6, 0.6), mu=_real(0.05, 1.3), rear_slip=_real(-0.6, 0.6), a_x=_real(-12.0, 12.0),
       a_y=_real(-14.0, 14.0), cg_height=_real(0.2, 1.0), horizon=_real(0.0, 0.8))
def test_compiled_forecast_follows_the_python_one(drive: str, vx: float, vy: float, r: float, delta: float, mu: float,
                                                  rear_slip: float, a_x: float, a_y: float, cg_height: float,
                                                  horizon: float) -> None:
    """``Estimator.forecast_rear_angle`` with the compiled backend (one kernel) against the Python
    reference (``forecast.rear_angle_ahead``) at the same state: within TOL relative, both drive
    layouts' capacity, both turning directions, slips past the peak, load shares at their floor."""
    angles = []
    for est in _estimators(drive):
        est.x[States.V_X], est.x[States.V_Y], est.x[States.YAW_RATE] = vx, vy, r
        est._u.delta = delta
        angles.append(est.forecast_rear_angle(horizon, mu, a_x, a_y, cg_height, rear_slip))
    assert _estimators(drive)[1]._ahead is not None and _estimators(drive)[0]._ahead is None
    assert relative(angles[1], angles[0]) < TOL, angles


# the paper's vehicle (no side wind: w_c = 0) and one with side wind of either sign (the a·P_WY1 term)
VEHICLES = {"paper": VehicleParams(), "wind": VehicleParams(c_y=0.9, frontal_area=2.2),
            "wind_against": VehicleParams(c_y=-0.6, frontal_area=2.2)}


@functools.cache
def _models(vehicle: str, equations: str, v_lo: float, v_hi: float) -> tuple[StabilityModel, StabilityModel]:
    return (StabilityModel(VEHICLES[vehicle], equations, v_lo, v_hi),
            StabilityModel(VEHICLES[vehicle], equations, v_lo, v_hi, backend="compiled"))


@settings(max_examples=600, deadline=None)
@given(vehicle=st.sampled_from(sorted(VEHICLES)), equations=st.sampled_from(EQUATIONS),
       span=st.sampled_from([(0.1, 100.0), (0.0, 30.0), (2.0, 60.0)]),
       omega_z=st.one_of(st.just(0.0), _real(-3.0, 3.0)), phi=_real(-0.1, 1.3), s_x=_real(-0.3, 1.3),
       delta1=_real(-0.7, 0.7))
def test_compiled_v_xstab_follows_the_python_one(vehicle: str, equations: str, span: tuple[float, float],
                                                 omega_z: float, phi: float, s_x: float, delta1: float) -> None:
    """``StabilityModel.v_xstab`` with ``backend="compiled"`` (the fast path as one kernel, the grid
    fallback where its premises fail) against the Python one: the same iteration, so within TOL
    relative (the same infinity where N never turns positive)."""
    ref, compiled = _models(vehicle, equations, *span)
    want, got = ref.v_xstab(omega_z, phi, s_x, delta1), compiled.v_xstab(omega_z, phi, s_x, delta1)
    assert relative(got, want) < TOL, (want, got)
