"""The Toyota profile on a real RAV4 recording (115 s city drive, no skid): signs agree with REP-103,
every frame is accounted for, and the monitor stays quiet. Skipped when the data is absent."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from skid_monitor.can.config import resolve
from skid_monitor.can.logs import read_samples
from skid_monitor.can.offline import process_log
from skid_monitor.core.result import Status
from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

LOG = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "toyota_rav4_2020_city_drive.log"
pytestmark = pytest.mark.skipif(not LOG.is_file(), reason=f"real log not present: {LOG}")


@pytest.fixture(scope="module")
def series():
    setup = resolve(profile="toyota")
    dec = setup.decoder()
    out: dict[type, list] = {}
    for s in read_samples(LOG, dec):
        out.setdefault(type(s), []).append(s)
    return setup, dec.acc, out


def _smooth(x: np.ndarray, n: int = 10) -> np.ndarray:
    return np.convolve(x, np.ones(n) / n, mode="same")


def test_every_frame_is_accounted_and_the_mapped_ids_decode(series):
    _, acc, out = series
    assert acc.balanced() and acc.read == 39331  # lines in the file (README: one frame per line)
    assert acc.total_rejected() == 0 and acc.decoded > 9000
    assert {WheelSpeeds, YawRate, Steering, Acceleration} <= set(out)
    v = np.array([(s.fl + s.fr) / 2 for s in out[WheelSpeeds]]) * 0.35 * 3.6
    assert 40 < v.max() < 50  # README: 0-47 km/h


def test_signs_agree_with_rep103(series):
    """Left turn = positive yaw: the gyro must rise with the steering angle, with the right-minus-left
    wheel speed difference (right wheels run faster in a left turn), and a_y with yaw × speed."""
    setup, _, out = series
    g = np.arange(out[WheelSpeeds][0].t + 1, out[WheelSpeeds][-1].t - 1, 0.1)

    def on_grid(kind, fn):
        ss = out[kind]
        return np.interp(g, [s.t for s in ss], [fn(s) for s in ss])

    r = setup.params["vehicle.wheel_radius"]
    yaw = _smooth(on_grid(YawRate, lambda s: s.r))
    steer = _smooth(on_grid(Steering, lambda s: s.angle))
    v = on_grid(WheelSpeeds, lambda s: (s.fl + s.fr) / 2 * r)
    dfront = _smooth(on_grid(WheelSpeeds, lambda s: (s.fr - s.fl) * r))
    ay = _smooth(on_grid(Acceleration, lambda s: s.ay))
    ax = _smooth(on_grid(Acceleration, lambda s: s.ax))
    moving = v > 5.0
    assert np.corrcoef(yaw[moving], steer[moving])[0, 1] > 0.5
    assert np.corrcoef(yaw[moving], dfront[moving])[0, 1] > 0.2
    assert np.corrcoef(ay[moving], (yaw * v)[moving])[0, 1] > 0.1
    dv = np.gradient(_smooth(v), 0.1)
    # a_x positive forward: strongest in the stop and the start (v < 5 m/s), clear while moving too
    assert np.corrcoef(ax[5:-5], dv[5:-5])[0, 1] > 0.8 and np.corrcoef(ax[moving], dv[moving])[0, 1] > 0.3


@pytest.mark.parametrize("drive", ["profile", "rear"])
def test_monitor_stays_quiet_on_the_real_drive(drive):
    setup = resolve(profile="toyota", overrides={} if drive == "profile" else {"drive": "rear"})
    run = process_log(LOG, setup)
    assert run.span == pytest.approx(115, abs=2)
    assert not run.events and not any(r.skid_risk for r in run.results)
    if drive == "profile":  # the RAV4 is not rear-drive: said as outside_model whenever it moves
        assert run.statuses.get(Status.OUTSIDE_MODEL, 0) > 0.5 * len(run.results)
        assert any("outside_model" in line for line in run.summary_lines(setup))
    else:
        assert Status.OUTSIDE_MODEL not in run.statuses
        assert all(math.isfinite(r.v_x) for r in run.results if r.valid)
