"""``skid-monitor canlog``: files written per log, summaries, parallel jobs, one-line errors."""

from __future__ import annotations

import json

import can
import pytest

from skid_monitor.can.profiles import opendbc_dir
from skid_monitor.cli import main
from skid_monitor.io.table import COLUMNS, read_csv
from skid_monitor.sim.can_drive import simulated_drive

INTERFACE_COLUMNS = ["t", "v_x", "omega_z", "slip_ratio", "front_slip_angle", "sideslip_angle", "phi",
                     "epsilon_z", "v_xstab", "skid_risk", "status"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    _, _, frames = simulated_drive("bmw_e9x", seed=3, traffic_hz=200.0)
    paths = []
    for name in ("drive.log", "drive.blf"):
        with can.Logger(str(d / name)) as w:
            for m in frames:
                w.on_message_received(m)
        paths.append(d / name)
    return paths


def test_canlog_writes_csv_png_and_summaries_for_each_log(logs, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["canlog", *map(str, logs), "--profile", "bmw_e9x", "--out", str(out), "--jobs", "2", "--plot"])
    assert rc == 0
    text = capsys.readouterr()
    assert "assumed" in text.err  # the BMW yaw-rate scale warning
    assert text.out.count("frames read") == 2 and "skid-risk event" in text.out
    for stem in ("drive", "drive_2"):  # same stem twice: the second gets a suffix
        rows = read_csv(out / f"{stem}.csv")
        assert list(rows[0])[: len(INTERFACE_COLUMNS)] == INTERFACE_COLUMNS and tuple(rows[0]) == COLUMNS
        assert any(r["skid_risk"] == "1" for r in rows)  # the simulated power oversteer skids
        assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        summary = json.loads((out / f"{stem}.summary.json").read_text())
        acc = summary["accounting"]
        assert acc["frames_read"] == acc["decoded"] + acc["ignored"] + acc["rejected_total"] + \
            acc["error_frames"] + acc["remote_frames"]
        assert summary["events"] and "0x0CE" in acc["per_id"]
        by_t = {float(r["t"]): r for r in rows}
        for e in summary["events"]:  # the φ in use at the event's first cycle, its σ and source (a number or "nan")
            r = by_t[e["start"]]
            assert (e["phi"], e["phi_source"], str(e["phi_std"])) == (float(r["phi"]), r["phi_source"],
                                                                      r["phi_std"]), (e, r)
        assert "skid-risk event" in (out / f"{stem}.summary.txt").read_text()


def test_canlog_with_own_dbc_and_signal_map_and_params(logs, tmp_path, capsys):
    smap = tmp_path / "map.yaml"
    smap.write_text("signals:\n"
                    + "".join(f"  - {{message: WheelSpeeds, signal: Wheel_{w}, input: wheel_{w.lower()}}}\n"
                              for w in ("FL", "FR", "RL", "RR"))
                    + "  - {message: 0x1A0, signal: YawRate, input: yaw_rate, unit: deg/s, factor: 0.05}\n"
                    + "  - {message: 0xC4, signal: SteeringPosition, input: steering_wheel_angle, unit: deg}\n")
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    steering_ratio: 16.0\n    vehicle:\n      wheel_radius: 0.31\n")
    rc = main(["canlog", str(logs[0]), "--dbc", str(opendbc_dir() / "bmw_e9x_e8x.dbc"), "--signals", str(smap),
               "--params", str(params), "--phi", "0.3", "--out", str(tmp_path / "o"), "--no-plot"])
    assert rc == 0
    assert "phi 0.3" in capsys.readouterr().out
    assert not (tmp_path / "o" / "drive.png").exists() and (tmp_path / "o" / "drive.csv").exists()


@pytest.mark.parametrize("argv, match", [
    (["/nonexistent/x.log", "--profile", "toyota"], "log file not found"),
    (["LOG", "--dbc", "x.dbc"], "--dbc and --signals go together"),
    (["LOG"], "no CAN signal source"),
    (["LOG", "--profile", "toyota", "--phi", "7"], "phi"),
    (["LOG.txt", "--profile", "toyota"], "unknown log format"),
])
def test_canlog_mistakes_are_one_line_and_exit_2(logs, tmp_path, capsys, argv, match):
    """INTERFACE.md: a mistake is one line on stderr starting `skid-monitor COMMAND: error:`, exit status 2."""
    txt = tmp_path / "x.txt"
    txt.write_text("(1.0) can0 0AA#00\n")
    argv = [{"LOG": str(logs[0]), "LOG.txt": str(txt)}.get(a, a) for a in argv]
    rc = main(["canlog", *argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert len(err) == 1 and err[0].startswith("skid-monitor canlog: error: ") and match in err[0], err
    assert not (tmp_path / "o").exists()  # refused before any work: nothing written


def test_one_unreadable_log_among_several_is_reported_the_others_written(logs, tmp_path, capsys):
    bad = tmp_path / "bad.log"
    bad.write_text("not a candump line\n")
    rc = main(["canlog", str(logs[0]), str(bad), "--profile", "bmw_e9x", "--out", str(tmp_path / "o"),
               "--no-plot"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and err[1:] == [f"skid-monitor canlog: error: {bad}: no CAN frames could be read"], err  # once
    assert (tmp_path / "o" / "drive.csv").exists()


def test_log_without_a_mapped_frame_says_so_and_keeps_its_summary(tmp_path, capsys):
    """Frames that give no sample at all (here: one of an id the map does not use) are no cycles to
    judge: one error line that points to the summary with the frame accounting, no plot."""
    log = tmp_path / "other.log"
    log.write_text("(1.000000) can0 123#00\n")
    rc = main(["canlog", str(log), "--profile", "bmw_e9x", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    summary = tmp_path / "o" / "other.summary.txt"
    assert rc == 2 and err[-1] == (f"skid-monitor canlog: error: {log}: no monitor cycles: no frame of it gave a "
                                   f"monitor sample (frames and ids counted in {summary})"), err
    assert "ignored (unmapped id) 1" in summary.read_text() and not (tmp_path / "o" / "other.png").exists()


def test_timeline_draws_inf_nan_and_flag_spans_and_refuses_nothing(tmp_path):
    from skid_monitor.core.result import CycleResult
    from skid_monitor.errors import UserError
    from skid_monitor.io.timeline import plot_timeline

    def r(t, v, vs, flag):
        return CycleResult(t=t, v_x=v, omega_z=0.1, slip_ratio=0.1, front_slip_angle=0.0, rear_slip_angle=0.0,
                           sideslip_angle=0.0, phi=0.5, epsilon_z=float("nan") if vs != vs else 0.1, v_xstab=vs,
                           raw_risk=flag, skid_risk=flag)

    res = [r(i * 0.01, 10.0, float("inf") if i < 50 else (float("nan") if i < 60 else 5.0), 60 <= i < 80)
           for i in range(100)]
    plot_timeline(res, tmp_path / "t.png", title="x")
    assert (tmp_path / "t.png").stat().st_size > 10_000
    with pytest.raises(UserError):
        plot_timeline([], tmp_path / "e.png")


def test_timeline_draws_beta_and_the_rear_slip_angle_against_the_5_degree_skid_line(tmp_path):
    """The angle panel shows β, δ1 and α_r in degrees, with the |α_r| = 5° line of a skid."""
    import math

    from skid_monitor.core.result import CycleResult
    from skid_monitor.io.timeline import plot_timeline

    beta = [0.002 * i for i in range(100)]  # rad: up to 11.3°
    res = [CycleResult(t=100.0 + i * 0.01, v_x=15.0, omega_z=0.3, slip_ratio=0.05, front_slip_angle=-b / 2,
                       rear_slip_angle=1.5 * b, sideslip_angle=b, phi=0.5, epsilon_z=0.1, v_xstab=12.0,
                       raw_risk=True, skid_risk=i > 50) for i, b in enumerate(beta)]
    drawn = plot_timeline(res, tmp_path / "a.png")
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    angles = drawn["angle (°)"]
    assert angles["β"] == pytest.approx([math.degrees(b) for b in beta])
    assert angles["α_r"] == pytest.approx([math.degrees(1.5 * b) for b in beta])
    assert angles["δ1"] == pytest.approx([-math.degrees(b / 2) for b in beta])
    skid_lines = [ys for label, ys in angles.items() if label not in ("β", "α_r", "δ1")]
    assert sorted(ys[0] for ys in skid_lines) == [-5.0, 5.0] and all(ys[0] == ys[-1] for ys in skid_lines)
    assert drawn["km/h"]["V (km/h)"][0] == pytest.approx(54.0)


def test_logs_with_clashing_names_never_overwrite_each_other(logs, tmp_path, capsys):
    """x.log, sub/x.log and x_2.log: three output sets; x_2.log's are its own, not the second x.log's."""
    text = logs[0].read_text()
    (tmp_path / "sub").mkdir()
    (tmp_path / "x.log").write_text(text)
    (tmp_path / "sub" / "x.log").write_text(text)
    lines = text.splitlines(keepends=True)
    (tmp_path / "x_2.log").write_text("".join(lines[: len(lines) // 2]))  # half the drive
    out = tmp_path / "o"
    rc = main(["canlog", str(tmp_path / "x.log"), str(tmp_path / "sub" / "x.log"), str(tmp_path / "x_2.log"),
               "--profile", "bmw_e9x", "--out", str(out), "--no-plot"])
    assert rc == 0, capsys.readouterr().err
    full, half = len(read_csv(out / "x.csv")), len(read_csv(out / "x_2.csv"))
    assert len(read_csv(out / "x_3.csv")) == full and half < 0.6 * full
    assert sorted(p.name for p in out.glob("*.csv")) == ["x.csv", "x_2.csv", "x_3.csv"]
