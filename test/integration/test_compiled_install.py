"""``estimator.backend: compiled`` as an install runs it: read-only (a copy of the package, and a colcon
install tree), started twice with HOME and XDG_CACHE_HOME in a fresh folder.

The first start compiles the kernels and caches them in ``$XDG_CACHE_HOME/skid_monitor/numba`` (the
package folder cannot take them), the second loads them from there without writing; both replays'
result tables equal the fast backend's (flags and text identical, numbers within 1e-9 relative,
V_Xstab within its search's resolution XTOL). As root (who writes anywhere), the replays run
without CAP_DAC_OVERRIDE (setpriv), so that the read-only bits hold for them. And a start with any
other backend imports no numba.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from skid_monitor.core.model import XTOL

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "skid_monitor" / "data"
TOL = 1e-9
NO_OVERRIDE = ["setpriv", "--bounding-set", "-dac_override,-dac_read_search,-fowner", "--"]


def _read_only(root: Path) -> None:
    for path in [root, *root.rglob("*")]:
        mode = path.stat().st_mode
        path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def _params(tmp: Path, backend: str) -> Path:
    doc = yaml.safe_load((DATA / "sample_drive.yaml").read_text(encoding="utf-8"))
    doc["/**/skid_monitor"]["ros__parameters"]["estimator"] = {"backend": backend}
    path = tmp / f"{backend}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _replay(site: Path, base: dict[str, str], tmp: Path, backend: str, out: Path,
            prefix: list[str]) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in base.items() if not k.startswith(("NUMBA_", "SKID_MONITOR_CACHE"))}
    env.update(PYTHONPATH=str(site), HOME=str(tmp / "home"), XDG_CACHE_HOME=str(tmp / "cache"))
    code = "import skid_monitor, sys; print('PACKAGE', skid_monitor.__file__); from skid_monitor.cli import main; " \
           "sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run([*prefix, sys.executable, "-c", code, "replay", str(DATA / "sample_drive.mcap"), "--params",
                           str(_params(tmp, backend)), "--out", str(out), "--no-bag"],
                          env=env, capture_output=True, text=True, timeout=240, check=False, cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"PACKAGE {site / 'skid_monitor' / '__init__.py'}" in proc.stdout
    return proc


def _monitor_compiles_v_xstab() -> bool:
    """Whether the monitor builds its StabilityModel on the compiled V_Xstab with estimator.backend:
    compiled (then core/model/kernels.py's kernels are cached too)."""
    from skid_monitor.core.monitor import Monitor

    return Monitor({"estimator.backend": "compiled"}).model.backend == "compiled"


def _table(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _same_table(got: list[dict[str, str]], ref: list[dict[str, str]]) -> None:
    assert len(got) == len(ref) > 1000
    for a, b in zip(got, ref, strict=True):
        for key, want in b.items():
            try:
                x, y = float(a[key]), float(want)
            except ValueError:
                assert a[key] == want, (key, a["t"])
                continue
            if not math.isfinite(y):
                assert a[key] == want, (key, a["t"])
            else:  # V_Xstab: the root its search brackets to XTOL, from inputs 1e-9 apart
                tol = XTOL if key == "v_xstab" else TOL * max(1.0, abs(y))
                assert abs(x - y) <= tol, (key, a["t"], x, y)
        assert (a["skid_risk"], a["status"], a["reason"]) == (b["skid_risk"], b["status"], b["reason"])


def _writable_again(root: Path) -> None:
    for path in [root, *root.rglob("*")]:
        if path.is_dir():
            path.chmod(path.stat().st_mode | stat.S_IWUSR)


@pytest.mark.parametrize("install", ["copy", "colcon"])
def test_read_only_install_caches_in_the_users_folder_and_replays_like_the_reference(
        install: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    """``copy``: the package's folder copied; ``colcon``: the colcon install tree of the
    ``colcon_install`` fixture (its environment, from its setup.sh), made read-only for this test."""
    prefix: list[str] = []
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            pytest.skip("root ignores read-only bits, and setpriv (util-linux) to drop that is not installed")
        if subprocess.run([*NO_OVERRIDE, "true"], capture_output=True, check=False).returncode != 0:
            pytest.skip("root ignores read-only bits, and this root may not drop CAP_DAC_OVERRIDE (setpriv failed)")
        prefix = NO_OVERRIDE
    if install == "copy":
        site = tmp_path / "site"
        shutil.copytree(REPO / "skid_monitor", site / "skid_monitor", ignore=shutil.ignore_patterns("__pycache__"))
        base, root = dict(os.environ), site
    else:
        colcon = request.getfixturevalue("colcon_install")
        site = next(colcon.prefix.glob("lib/python3*/site-packages"))
        base, root = dict(colcon.env), colcon.prefix
        assert not list((site / "skid_monitor").rglob("kernels*.nb[ic]"))
    _read_only(root)
    (tmp_path / "home").mkdir()
    try:
        first = _replay(site, base, tmp_path, "compiled", tmp_path / "first", prefix)
        cache = tmp_path / "cache" / "skid_monitor" / "numba"
        entries = sorted(p for p in cache.rglob("*") if p.is_file())
        kinds = {p.suffix for p in entries}
        assert kinds == {".nbi", ".nbc"}, entries  # index and code of each kernel
        kernels = {"_propagate", "_joseph_update", "_gated_update", "_peaks", "_forces", "_derivatives", "_predict",
                   "_transition", "_forecast"}
        if _monitor_compiles_v_xstab():
            kernels |= {"_v_xstab", "_qmin", "_n"}  # core/model/kernels.py's
        assert {p.name.split(".")[1].split("-")[0] for p in entries} == kernels
        assert not (tmp_path / "home" / ".cache").exists()  # not numba's own fallback folder
        assert not list((site / "skid_monitor").rglob("kernels*.nb[ic]"))
        stamps = {p: p.stat().st_mtime_ns for p in entries}

        second = _replay(site, base, tmp_path, "compiled", tmp_path / "second", prefix)
        assert {p: p.stat().st_mtime_ns for p in sorted(p for p in cache.rglob("*") if p.is_file())} == stamps

        _replay(site, base, tmp_path, "fast", tmp_path / "fast", prefix)
        ref = _table(tmp_path / "fast" / "result.csv")
        _same_table(_table(tmp_path / "first" / "result.csv"), ref)
        _same_table(_table(tmp_path / "second" / "result.csv"), ref)
        assert first.stdout.count("\n") == second.stdout.count("\n")
    finally:
        _writable_again(root)


RUNNER = """\
import sys
from skid_monitor.core.monitor import Monitor
m = Monitor({{"estimator.backend": {backend!r}}})
print("NUMBA", "numba" in sys.modules, type(m.est._backend).__name__)
"""


@pytest.mark.parametrize(("backend", "imported"), [("fast", False), ("filterpy", False), ("compiled", True)])
def test_only_the_compiled_backend_imports_numba(backend: str, imported: bool) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", RUNNER.format(backend=backend)], env=env, capture_output=True,
                          text=True, timeout=120, check=True)
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("NUMBA "))
    assert line.split()[1] == str(imported), line


def test_without_numba_a_compiled_replay_is_refused_in_one_line(tmp_path: Path) -> None:
    """numba missing (an install without the requirement): one line naming what to install, no traceback."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    code = "import sys; sys.modules['numba'] = None; from skid_monitor.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run([sys.executable, "-c", code, "replay", str(DATA / "sample_drive.mcap"), "--params",
                           str(_params(tmp_path, "compiled")), "--out", str(tmp_path / "out"), "--no-bag"],
                          env=env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "numba" in ln]
    assert len(lines) == 1 and "estimator.backend: compiled needs numba" in lines[0], proc.stderr
