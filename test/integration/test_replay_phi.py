"""The φ in use as an output: its value, σ and source (``told`` by road_friction, ``learned`` from the
drive, the ``prior``) in every place a user reads a cycle of a replay of the bundled drive: the CSV,
``skid_state`` and ``/diagnostics`` of the output bag, the printed events and the timeline's φ panel.

Held to docs/INTERFACE.md and MODEL.md ("The φ in use"): with the road_friction topic left out, φ is the
parameter ``phi`` with σ = ``estimator.friction_prior_std``·φ (``prior``), except where the sliding rear
axle lowers it (``learned``, σ unknown: nan, or an estimator's); with it, φ is the topic's last value
while it is fresher than ``friction_timeout``, σ 0 (``told``).
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path

import pytest

from skid_monitor.bag.replay import replay_bag
from skid_monitor.io.param_files import load_params_file
from skid_monitor.io.table import read_csv
from skid_monitor.io.timeline import PHI_PANEL, plot_timeline

DATA = Path(__file__).resolve().parents[2] / "skid_monitor" / "data"
SAMPLE_BAG, SAMPLE_PARAMS = DATA / "sample_drive.mcap", DATA / "sample_drive.yaml"
SOURCES = {"told", "learned", "prior"}


def _run(out: Path, topic_map: dict[str, str] | None):
    """The replay with ``friction.learn`` off: the outputs' plumbing with the parameter as the prior
    (what the learned estimate does is test_friction_learned.py's)."""
    params = {**load_params_file(SAMPLE_PARAMS), "friction.learn": False}
    rep = replay_bag(SAMPLE_BAG, out, params, topic_map, plot=False, progress=False, keep_results=True)
    return params, rep, read_csv(out / "result.csv"), _bag(out / "output_bag")


def _bag(path: Path) -> dict[str, list[tuple[int, dict[str, str]]]]:
    """skid_state and /diagnostics of an output bag: [(record time ns, {key: value})] each."""
    from rosbags.highlevel import AnyReader

    got: dict[str, list[tuple[int, dict[str, str]]]] = {"/skid_state": [], "/diagnostics": []}
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic in got]
        for c, t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            got[c.topic].append((t, {kv.key: kv.value for kv in m.status[0].values}))
    return got


@pytest.fixture(scope="module")
def prior(tmp_path_factory):
    """The bundled drive with its road_friction topic mapped to one that is not in the bag."""
    return _run(tmp_path_factory.mktemp("prior"), {"road_friction": "/not_in_the_bag"})


@pytest.fixture(scope="module")
def told(tmp_path_factory):
    """The bundled drive as it is: its road_friction topic (μ 0.9, 0.45 on its low-grip patch)."""
    return _run(tmp_path_factory.mktemp("told"), None)


def _same(text: str, x: float) -> bool:
    y = float(text)
    return (math.isnan(x) and math.isnan(y)) or y == x


def test_without_road_friction_the_csv_has_the_prior_and_what_the_sliding_axle_learned(prior):
    params, _, rows, _ = prior
    phi, share = float(params["phi"]), float(params["estimator.friction_prior_std"])
    assert rows and list(rows[0])[-2:] == ["phi_std", "phi_source"]  # appended: positions of the others kept
    assert {r["phi_source"] for r in rows} == {"prior", "learned"}
    assert rows[0]["phi_source"] == "prior"
    for r in rows:
        if r["phi_source"] == "prior":
            assert (float(r["phi"]), float(r["phi_std"])) == (phi, share * phi), r
        else:  # the friction the sliding rear axle uses (monitor.phi_from_sliding): below phi, σ unknown (nan)
            std = float(r["phi_std"])
            assert float(r["phi"]) < phi and (math.isnan(std) or std > 0.0), r
    assert sum(r["phi_source"] == "prior" for r in rows) > 0.8 * len(rows)


def test_skid_state_and_diagnostics_carry_the_phi_of_each_cycle(prior, told):
    for _, _, rows, bag in (prior, told):
        by_t = {round(float(r["t"]) * 1e9): r for r in rows}
        state = bag["/skid_state"]
        assert len(state) == len(rows)
        for t, kv in state:  # the CSV's text: the same shortest repr of the same double
            r = by_t[t]
            assert (kv["phi"], kv["phi_std"], kv["phi_source"]) == (r["phi"], r["phi_std"], r["phi_source"]), t
        diag = bag["/diagnostics"]
        assert len(diag) > 10
        for t, kv in diag:  # 6 significant digits there
            r = by_t[t]
            assert kv["phi_source"] == r["phi_source"]
            std, want = float(kv["phi_std"]), float(r["phi_std"])
            assert (math.isnan(std) and math.isnan(want)) or std == pytest.approx(want, rel=1e-5), (t, kv, r)
        assert {kv["phi_source"] for _, kv in state} <= SOURCES


def _road_friction(bag: Path) -> list[tuple[float, float]]:
    """(record time s, φ) of every road_friction message of the input bag."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/road_friction"]
        return [(t * 1e-9, float(reader.deserialize(raw, c.msgtype).data)) for c, t, raw in reader.messages(conns)]


def test_with_road_friction_the_phi_is_told_with_sigma_0_while_fresh(told):
    params, _, rows, _ = told
    msgs = _road_friction(SAMPLE_BAG)
    assert len({v for _, v in msgs}) >= 2  # the drive's road changes
    times = [t for t, _ in msgs]
    timeout = float(params["friction_timeout"])
    seen = set()
    for r in rows:
        t = float(r["t"])
        i = bisect.bisect_right(times, t + 1e-6) - 1  # the last message the cycle has read
        fresh = i >= 0 and t - times[i] <= timeout
        if r["phi_source"] == "told":
            assert fresh and float(r["phi"]) == msgs[i][1] and float(r["phi_std"]) == 0.0, (r, msgs[i])
            seen.add(msgs[i][1])
        else:  # fresh all along: only the sliding rear axle lowers it
            assert fresh and r["phi_source"] == "learned" and float(r["phi"]) < msgs[i][1], r
    assert seen == {v for _, v in msgs}


def test_events_say_the_phi_at_their_start_and_its_source(prior, told):
    for _, rep, rows, _ in (prior, told):
        assert rep.events
        by_t = {float(r["t"]): r for r in rows}
        lines = rep.lines()
        for e in rep.events:
            r = by_t[e.start]
            assert r["skid_risk"] == "1"
            assert (e.phi_source, e.phi) == (r["phi_source"], float(r["phi"])) and _same(r["phi_std"], e.phi_std)
            sigma = float(r["phi_std"])
            text = f"φ = {float(r['phi']):.2f}" + (f" ± {sigma:.2f}" if sigma > 0 else "") + f" ({r['phi_source']})"
            assert any(text in line for line in lines), (text, lines)
    # the prior run's event starts on the prior: the line says its σ
    assert prior[1].events[0].phi_source == "prior" and "± 0.45 (prior)" in "\n".join(prior[1].lines())


def _source_runs(rows: list[dict[str, str]]) -> dict[str, list[float]]:
    """{"source <name>": [start, end, ...]} of the runs of equal phi_source, s from the first cycle; a run
    ends where the next starts, the last at the last cycle."""
    t0 = float(rows[0]["t"])
    out: dict[str, list[float]] = {}
    start = 0
    for i in range(1, len(rows) + 1):
        if i == len(rows) or rows[i]["phi_source"] != rows[start]["phi_source"]:
            end = float(rows[min(i, len(rows) - 1)]["t"]) - t0
            out.setdefault(f"source {rows[start]['phi_source']}", []).extend((float(rows[start]["t"]) - t0, end))
            start = i
    return out


def test_timeline_draws_phi_with_its_2_sigma_band_and_its_source(prior, told, tmp_path):
    for name, (_, rep, rows, _) in {"prior": prior, "told": told}.items():
        drawn = plot_timeline(rep.results, tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        panel = drawn[PHI_PANEL]
        phi = [float(r["phi"]) for r in rows]
        std = [float(r["phi_std"]) for r in rows]
        assert panel["φ"] == phi
        for label, sign in (("φ + 2σ", 1.0), ("φ − 2σ", -1.0)):
            want = [p + sign * 2.0 * s for p, s in zip(phi, std, strict=True)]
            assert all(_same(repr(w), g) for g, w in zip(panel[label], want, strict=True)), label
        spans = {k: v for k, v in panel.items() if k.startswith("source ")}
        want = _source_runs(rows)
        assert spans.keys() == want.keys() and len(want) >= 2
        for k, edges in want.items():
            assert spans[k] == pytest.approx(edges, abs=1e-9), k
