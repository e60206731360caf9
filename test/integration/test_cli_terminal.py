"""The command line as a terminal user meets it (INTERFACE.md, "Command line"): Ctrl-C exits with 130
in one line, never a traceback; a progress bar is shown only on a terminal. Real processes, a real
SIGINT to the process group (what the terminal sends on Ctrl-C), a real pseudo-terminal."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "skid_monitor" / "data" / "sample_drive.mcap"


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                PYTHONUNBUFFERED="1")


def _wait_for(pred, limit: float, proc: subprocess.Popen, what: str) -> None:
    """Poll ``pred`` until true; ``limit`` s guards against a hang (it is not a measurement)."""
    deadline = time.monotonic() + limit
    while not pred():
        if proc.poll() is not None:
            pytest.fail(f"{what}: the command ended first ({proc.returncode}): {proc.communicate()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"{what}: not within {limit:g} s")
        time.sleep(0.05)


def test_ctrl_c_exits_130_with_one_line(tmp_path):
    """``scenarios`` (minutes of simulation) interrupted once it is running: status 130, one line on
    stderr naming the command, no traceback, and no table printed as if it had finished."""
    out = tmp_path / "scen"
    # SIGINT at its default in the child, as under a terminal: a shell's background job (a CI runner's,
    # say) starts with SIGINT ignored, Python then installs no KeyboardInterrupt, and it would finish
    proc = subprocess.Popen([sys.executable, "-m", "skid_monitor", "scenarios", "--out", str(out)], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for(out.is_dir, 120.0, proc, "scenarios creates its --out folder (it is running)")
        time.sleep(0.5)  # into the simulation
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, (proc.returncode, stdout, stderr)
    assert stderr == "skid-monitor scenarios: interrupted\n", stderr
    assert "Traceback" not in stdout and not (out / "scenarios.csv").exists()


def _run_on_pty(argv: list[str]) -> tuple[int, str, str]:
    """Run ``argv`` with stderr on a pseudo-terminal (stdout a pipe): (status, stdout, stderr as shown).
    The terminal gets a size: on a 0 × 0 one tqdm draws an empty bar."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 24 × 100, as a terminal has
    proc = subprocess.Popen(argv, env=_env(), stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    shown = b""
    stdout = b""
    assert proc.stdout is not None
    streams = [master, proc.stdout]
    while streams:
        ready, _, _ = select.select(streams, [], [], 120)
        if not ready:
            proc.kill()
            pytest.fail(f"{argv}: no output for 120 s")
        if master in ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the terminal's other end is closed (the process ended)
                chunk = b""
            shown += chunk
            if not chunk:
                streams.remove(master)
        if proc.stdout in ready:
            chunk = proc.stdout.read1(65536)  # type: ignore[attr-defined]
            stdout += chunk
            if not chunk:
                streams.remove(proc.stdout)
    os.close(master)
    return proc.wait(timeout=60), stdout.decode(), shown.decode(errors="replace")


def test_progress_bar_only_on_a_terminal(tmp_path):
    """The same replay with stderr on a pseudo-terminal draws the bar (bag seconds); with stderr a pipe
    it writes nothing there; the report on stdout is the same."""
    def argv(out: str) -> list[str]:
        return [sys.executable, "-m", "skid_monitor", "replay", str(SAMPLE_BAG), "--out", str(tmp_path / out),
                "--no-bag"]

    rc_tty, out_tty, err_tty = _run_on_pty(argv("tty"))
    piped = subprocess.run(argv("pipe"), env=_env(), capture_output=True, text=True, timeout=120)
    assert rc_tty == 0 and piped.returncode == 0, (err_tty, piped.stderr)
    assert re.search(r"replay:.*\| [\d.]+/28\.0 s bag time", err_tty), err_tty
    assert piped.stderr == ""

    def report(text: str, out: str) -> str:  # the wall time and the folder are the runs' own
        return re.sub(r"in [\d.]+ s\n", "in … s\n", text).replace(str(tmp_path / out), "OUT")

    assert report(out_tty, "tty") == report(piped.stdout, "pipe")
    assert "1 skid-risk event(s)" in piped.stdout
