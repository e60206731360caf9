#!/usr/bin/env python3
"""Print the parameter table of docs/INTERFACE.md (Markdown) from ``skid_monitor.core.params.PARAMS``.

    python tools/param_table.py            # the table, to paste between the markers of INTERFACE.md
    python tools/param_table.py --check    # exit 1 if docs/INTERFACE.md holds another table

The table in INTERFACE.md sits between ``<!-- param-table:start -->`` and ``<!-- param-table:end -->``;
``test/unit/test_docs.py`` runs ``--check`` logic so that the document cannot drift from the code.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run from a checkout without an install
    sys.path.insert(0, str(ROOT))

from skid_monitor.core.params import PARAMS, ParamSpec  # noqa: E402

START = "<!-- param-table:start -->"
END = "<!-- param-table:end -->"
DOC = ROOT / "docs" / "INTERFACE.md"


def _num(x: float) -> str:
    """A bound or default as text: integers in full, others in %g with a short exponent."""
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == int(x) and abs(x) < 1e12:
        return str(int(x))
    mant, _, exp = f"{x:g}".partition("e")
    return mant + (f"e{int(exp)}" if exp else "")


TYPES = {float: "double", int: "integer", bool: "bool", str: "string"}


def _default(p: ParamSpec) -> str:
    d = p.default
    if isinstance(d, bool):
        return "`true`" if d else "`false`"
    if isinstance(d, str):
        return f"`{d}`" if d else '`""`'
    if isinstance(d, (int, float)):
        return f"`{_num(float(d))}`"
    return f"`{d}`"


def _range(p: ParamSpec) -> str:
    if p.choices:
        return " \\| ".join(f"`{c}`" for c in p.choices)
    if p.lo is None and p.hi is None:
        return ""
    lo = "" if p.lo is None else ("(" if p.lo_open else "[") + _num(p.lo)
    hi = "" if p.hi is None else _num(p.hi) + "]"
    if p.lo is None:
        return "≤ " + _num(p.hi)  # type: ignore[arg-type]
    if p.hi is None:
        return ("> " if p.lo_open else "≥ ") + _num(p.lo)
    return f"{lo}, {hi}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table() -> str:
    """The Markdown table: one row per parameter, in the order of PARAMS."""
    lines = ["| name | type | default | unit | range | description |", "| --- | --- | --- | --- | --- | --- |"]
    for p in PARAMS:
        desc = _cell(p.description) + (" (read-only: set at start-up)" if p.read_only else "")
        kind = TYPES.get(p.kind, p.kind.__name__)
        lines.append(f"| `{p.name}` | {kind} | {_default(p)} | {_cell(p.unit)} | {_range(p)} | {desc} |")
    return "\n".join(lines) + "\n"


def table_in_doc(text: str) -> str | None:
    """The text between the markers of INTERFACE.md (without them), or None if they are missing."""
    if START not in text or END not in text:
        return None
    return text.split(START, 1)[1].split(END, 1)[0].strip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help=f"compare with the table in {DOC.relative_to(ROOT)}")
    parser.add_argument("--write", action="store_true", help=f"replace the table in {DOC.relative_to(ROOT)}")
    args = parser.parse_args(argv)
    fresh = table()
    if args.check or args.write:
        text = DOC.read_text(encoding="utf-8")
        current = table_in_doc(text)
        if current is None:
            print(f"{DOC}: markers {START} / {END} not found", file=sys.stderr)
            return 1
        if args.write:
            head, rest = text.split(START, 1)
            tail = rest.split(END, 1)[1]
            DOC.write_text(f"{head}{START}\n{fresh}{END}{tail}", encoding="utf-8")
            return 0
        if current != fresh:
            print(f"{DOC}: the parameter table is out of date; run python tools/param_table.py --write",
                  file=sys.stderr)
            return 1
        return 0
    sys.stdout.write(fresh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
