"""``skid-monitor bench``: run every benchmark area in this one process and print one table.

Areas are the modules ``benchmarks.<area>`` (see ``AREAS``) of the repository's ``benchmarks/``
folder, which is not installed: the command runs from a checkout (an installed copy without the
folder says so in one line). A missing area, or one that fails, is skipped with a note, never a
crash. ``--markdown`` prints a Markdown table; ``--markdown FILE`` writes it, headed by the command,
the machine, the date and the machine's load, as the ``bench`` section of FILE (docs/BENCHMARKS.md).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from skid_monitor.errors import UserError

AREAS: tuple[str, ...] = ("model", "estimator", "can", "replay", "node", "soak", "fleet")

# distribution names shown in the header (import name in brackets where it differs)
VERSIONS: tuple[str, ...] = ("numpy", "scipy", "filterpy", "cantools", "python-can", "rosbags", "rclpy")

COLUMNS: tuple[str, ...] = ("area", "figure", "value", "unit", "baseline", "baseline value", "ratio", "target")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="short runs (seconds, less precise)")
    parser.add_argument("--only", nargs="+", metavar="AREA", choices=AREAS, default=None,
                        help=f"run only these areas ({', '.join(AREAS)})")
    parser.add_argument("--markdown", nargs="?", const="-", default=None, metavar="FILE",
                        help="a Markdown table: printed, or with FILE written as the 'bench' section of that "
                        "document (docs/BENCHMARKS.md) with the command, machine, date and load")


def versions() -> list[tuple[str, str]]:
    """(distribution, version) of the packages the figures depend on; 'not installed' when absent."""
    from importlib import metadata

    out = []
    for dist in VERSIONS:
        try:
            out.append((dist, metadata.version(dist)))
        except metadata.PackageNotFoundError:
            out.append((dist, "not installed"))
    return out


def _num(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return ""
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.4g}"


def cells(row: Any) -> list[str]:
    """The table cells of one BenchRow."""
    ratio = row.ratio
    return [row.area, row.name, _num(float(row.value)), row.unit, row.baseline,
            _num(float(row.baseline_value)), _num(ratio), row.target]


def run_areas(areas: tuple[str, ...] | list[str], quick: bool) -> tuple[list[Any], list[str]]:
    """Run each area's ``run(quick)``; return all rows and one note per area skipped or failed."""
    import importlib

    rows: list[Any] = []
    notes: list[str] = []
    for area in areas:
        name = f"benchmarks.{area}"
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                notes.append(f"{area}: skipped (no module {name})")
            else:
                notes.append(f"{area}: skipped (import failed: {exc})")
            continue
        except Exception as exc:  # deliberate: an area that fails to import is a note; the others still run
            notes.append(f"{area}: skipped (import failed: {type(exc).__name__}: {exc})")
            continue
        fn = getattr(module, "run", None)
        if not callable(fn):
            notes.append(f"{area}: skipped ({name} has no run())")
            continue
        t0 = time.perf_counter()
        try:
            got = list(fn(quick=quick))
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # deliberate, SystemExit of a helper included: a note; the others run
            notes.append(f"{area}: failed after {time.perf_counter() - t0:.1f} s ({type(exc).__name__}: {exc})")
            continue
        bad = [r for r in got if not all(hasattr(r, k) for k in ("area", "name", "value", "unit"))]
        if bad:
            notes.append(f"{area}: {len(bad)} malformed row(s) ignored")
        rows.extend(r for r in got if r not in bad)
        notes.append(f"{area}: {len(got) - len(bad)} figure(s) in {time.perf_counter() - t0:.1f} s")
    return rows, notes


def format_plain(rows: list[Any]) -> list[str]:
    """A fixed-width text table."""
    table = [list(COLUMNS)] + [cells(r) for r in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(COLUMNS))]
    numeric = {2, 5, 6}
    out = []
    for k, line in enumerate(table):
        pairs = enumerate(zip(line, widths, strict=True))
        parts = [c.rjust(w) if i in numeric and k else c.ljust(w) for i, (c, w) in pairs]
        out.append("  ".join(parts).rstrip())
        if k == 0:
            out.append("  ".join("-" * w for w in widths))
    return out


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def format_markdown(rows: list[Any]) -> list[str]:
    """A Markdown (GitHub) table."""
    out = ["| " + " | ".join(COLUMNS) + " |", "|" + "|".join([" --- "] * 2 + [" ---: ", " --- ", " --- "]
                                                             + [" ---: "] * 2 + [" --- "]) + "|"]
    out.extend("| " + " | ".join(_md(c) for c in cells(r)) + " |" for r in rows)
    return out


def header(quick: bool) -> list[str]:
    """Machine, date, Python and package versions."""
    from benchmarks import machine

    vers = ", ".join(f"{d} {v}" for d, v in versions())
    return [
        f"machine: {machine()}",
        f"date: {time.strftime('%Y-%m-%d %H:%M:%S %Z')}" + ("   (--quick: short runs)" if quick else ""),
        f"python: {sys.version.split()[0]} ({sys.executable})",
        f"packages: {vers}",
    ]


def checkout_root() -> Path:
    """The repository checkout whose ``benchmarks/`` this command runs (put on ``sys.path``)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / "benchmarks" / "__init__.py").is_file():
        raise UserError(f"skid-monitor bench runs from a checkout of the repository: no benchmarks/ beside {root}")
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return root


BENCHMARKS_TITLE = "Benchmarks"


def command_line(args: argparse.Namespace) -> str:
    """The ``skid-monitor bench`` command of this run (options in a fixed order)."""
    parts = ["skid-monitor", "bench"] + (["--quick"] if args.quick else [])
    parts += ["--only", *dict.fromkeys(args.only)] if args.only else []
    return " ".join([*parts, "--markdown", args.markdown])


def load() -> str:
    """The 1-minute load average ('unknown' where the OS has none)."""
    import os

    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "unknown"


def document_section(args: argparse.Namespace, rows: list[Any], notes: list[str], load_start: str) -> str:
    """The ``bench`` section of docs/BENCHMARKS.md: header, the table, one note per area."""
    import os

    from skid_monitor.io.generated_docs import header, versions

    how = (f"Wall-clock and CPU times on this machine: load average {load_start} at the start and {load()} at "
           f"the end, on {os.cpu_count()} cores; other load on the machine slows every figure and its baseline "
           "(ratios are of the same run).")
    if args.quick:
        how += ("\n- **A smoke run (`--quick`: short runs, less precise), not figures to quote: regenerate with "
                f"`./run bench --markdown {args.markdown}`.**")
    lines = ["## Performance, side by side with the baselines", "",
             *header(command_line(args), versions(("skid_monitor", *VERSIONS)), how), "",
             "Each area is a module of `benchmarks/` (`python -m benchmarks.<area>` runs one alone); "
             "a figure's target is in its last column.", "",
             *format_markdown(rows), "", *("- " + n for n in notes)]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    checkout_root()
    areas = tuple(dict.fromkeys(args.only)) if args.only else AREAS
    to_file = args.markdown not in (None, "-")
    if to_file:
        from skid_monitor.io.generated_docs import check_writable

        check_writable(args.markdown)
    load_start = load()
    rows, notes = run_areas(areas, quick=args.quick)
    if to_file:
        from skid_monitor.io.generated_docs import write_section

        write_section(args.markdown, BENCHMARKS_TITLE, "bench", document_section(args, rows, notes, load_start))
    bullet, table, note = ("- ", format_markdown, "- ") if args.markdown else ("", format_plain, "note: ")
    print("\n".join(bullet + line for line in header(args.quick)), end="\n\n")
    print("\n".join(table(rows)))
    if notes:
        print("\n" + "\n".join(note + n for n in notes))
    if to_file:
        print(f"\nwrote section 'bench' of {args.markdown}")
    sys.stdout.flush()
    return 0
