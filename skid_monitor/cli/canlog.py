"""``skid-monitor canlog LOG [LOG ...]``: CAN logs through the monitor pipeline (same code as the node).

Per log, in ``--out``: ``<stem>.csv`` (the result table), ``<stem>.summary.txt`` and
``<stem>.summary.json`` (skid-risk events and the frame accounting), and with ``--plot``
``<stem>.png`` (timeline). The command imports only what it uses (no matplotlib without
``--plot``, no cantools once the DBC is in the cache of ``skid_monitor.can.dbc_cache``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skid_monitor.errors import UserError, make_output_dir

if TYPE_CHECKING:
    from skid_monitor.can.config import CanSetup


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", metavar="LOG",
                        help="CAN log(s): .asc .blf .log (candump) .trc .csv .mf4, or a rosbag with can_msgs/msg/Frame "
                             "(rosbag2 directory, .mcap, .db3, ROS 1 .bag)")
    src = parser.add_argument_group("signals (one of)")
    src.add_argument("--profile", default="", metavar="NAME",
                     help="shipped signal map with its opendbc DBC (bmw_e9x, toyota)")
    src.add_argument("--dbc", default="", metavar="FILE", help="DBC file (with --signals)")
    src.add_argument("--signals", default="", metavar="MAP", help="YAML signal map (with --dbc)")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory for the written files")
    parser.add_argument("--params", default=None, metavar="FILE",
                        help="ROS 2 parameter file (the node's); overrides the profile's parameters")
    parser.add_argument("--phi", type=float, default=None, help="grip coefficient φ of the road")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="process N logs in parallel")
    parser.add_argument("--plot", action="store_true", help="also draw <stem>.png, the timeline of each log")
    parser.add_argument("--no-plot", action="store_true",
                        help="draw no timeline (the default; kept for scripts written before --plot)")
    parser.add_argument("--python-can-reader", action="store_true",
                        help="read candump .log with python-can's LogReader instead of the faster reader")
    parser.add_argument("--can-topic", default=None, metavar="TOPIC",
                        help="a bag's can_msgs/msg/Frame topic (default: /from_can_bus, else its one Frame topic)")


_SETUPS: dict[tuple[Any, ...], CanSetup] = {}  # resolved once per run and process (run() checks, each log uses)


def _setup(a: dict[str, Any]) -> CanSetup:
    """The CAN setup from the options in ``a`` (UserError for a mistake in them)."""
    from skid_monitor.can.config import resolve

    key = (a["profile"], a["dbc"], a["signals"], a["params"], a["phi"])
    setup = _SETUPS.get(key)
    if setup is None:
        overrides = {"phi": a["phi"]} if a["phi"] is not None else {}
        setup = _SETUPS[key] = resolve(a["profile"], a["dbc"], a["signals"], a["params"], overrides)
    return setup


def _one(a: dict[str, Any], log: str, stem: str, show_progress: bool) -> tuple[list[str], list[str], str]:
    """Process one log (also in a worker process); returns (summary lines, written files, the required
    inputs that never arrived: '' when none)."""
    from skid_monitor.can.offline import process_log, write_outputs
    from skid_monitor.core.monitor.status import never_arrived

    setup = _setup(a)
    bar = None
    progress = None
    if show_progress:
        from tqdm import tqdm

        size = Path(log).stat().st_size if log.lower().endswith(".log") and not a["python_can_reader"] else None
        bar = tqdm(total=size, unit="B" if size else "frame", unit_scale=True, desc=Path(log).name,
                   leave=False, file=sys.stderr)
        progress = bar.update
    try:
        run = process_log(log, setup, fast=not a["python_can_reader"], progress=progress, can_topic=a["can_topic"])
    finally:
        if bar is not None:
            bar.close()
    files = write_outputs(run, a["out"], stem, setup, plot=a["plot"])
    if not run.results:
        raise UserError(f"{log}: no monitor cycles: no frame of it gave a monitor sample "
                        f"(frames and ids counted in {files[1]})")
    missing = never_arrived(run.monitor_counts)
    return run.summary_lines(setup), [str(f) for f in files], missing and f"{missing} (see {files[1]})"


def _failure(log: str, exc: UserError) -> str:
    """The error line of one of several logs, naming the log once."""
    msg = str(exc)
    return msg if msg.startswith(log) else f"{log}: {msg}"


def _stems(logs: list[str]) -> list[str]:
    """One output name per log, all different: the file's stem, else the first free one of the stem
    with _2, _3, ... that is no other log's stem (``x.log sub/x.log x_2.log`` → x, x_3, x_2)."""
    stems = {Path(log).stem for log in logs}
    used: set[str] = set()
    out = []
    for log in logs:
        stem = name = Path(log).stem
        n = 2
        while name in used or (name != stem and name in stems):
            name = f"{stem}_{n}"
            n += 1
        used.add(name)
        out.append(name)
    return out


def run(args: argparse.Namespace) -> int:
    from skid_monitor.can.logs import check_log, is_bag

    if args.jobs < 1:
        raise UserError(f"--jobs must be ≥ 1, got {args.jobs}")
    if args.plot and args.no_plot:
        raise UserError("--plot and --no-plot: give one of them")
    a = {k: getattr(args, k) for k in ("profile", "dbc", "signals", "params", "phi", "out", "plot",
                                        "python_can_reader", "can_topic")}
    if args.can_topic is not None and not any(is_bag(log) for log in args.logs):
        raise UserError("--can-topic: only for a bag (none of the inputs is a rosbag)")
    _SETUPS.clear()  # files may have changed since an earlier run in this process
    setup = _setup(a)  # every configuration mistake is reported once, before any work
    for w in setup.warnings:
        print(f"warning: {w}", file=sys.stderr)
    for log in args.logs:
        check_log(log)
    make_output_dir(args.out)
    stems = _stems(args.logs)
    tty = sys.stderr.isatty()
    failures: list[str] = []

    def report(log: str, lines: list[str], files: list[str], missing: str) -> None:
        print("\n".join(lines))
        print("  wrote: " + ", ".join(files))
        if missing:  # the run is written, but cannot be judged: exit 1 (docs/INTERFACE.md)
            failures.append(f"{log}: {missing}")

    if args.jobs == 1 or len(args.logs) == 1:
        for log, stem in zip(args.logs, stems, strict=True):
            try:
                report(log, *_one(a, log, stem, tty))
            except UserError as exc:
                if len(args.logs) == 1:
                    raise
                failures.append(_failure(log, exc))
    else:
        from skid_monitor.parallel import Star, run_parallel  # Dask: one worker process per job

        bar = None
        if tty:
            from tqdm import tqdm

            bar = tqdm(total=len(args.logs), unit="log", file=sys.stderr, leave=False)
        results = run_parallel(Star(_one), [(a, log, stem, False) for log, stem in zip(args.logs, stems, strict=True)],
                               args.jobs, progress=(lambda _: bar.update(1)) if bar is not None else None,
                               catch=(UserError,))
        done: dict[str, tuple[list[str], list[str], str]] = {}
        for log, res in zip(args.logs, results, strict=True):
            if isinstance(res, UserError):
                failures.append(_failure(log, res))
            elif not isinstance(res, BaseException):
                done[log] = res
        if bar is not None:
            bar.close()
        for log in args.logs:
            if log in done:
                report(log, *done[log])
    for f in failures:
        print(f"skid-monitor canlog: error: {f}", file=sys.stderr)
    return 1 if failures else 0
