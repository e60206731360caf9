"""What docs/INTERFACE.md promises, parsed from the page itself: tests compare the package with the
documented names instead of with the code that writes them."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

INTERFACE = Path(__file__).resolve().parents[1] / "docs" / "INTERFACE.md"


@cache
def text() -> str:
    return INTERFACE.read_text(encoding="utf-8")


def section(title: str) -> str:
    """The body of the section headed ``title`` (any level), up to the next heading of any level."""
    m = re.search(rf"^#+ {re.escape(title)}\n(.*?)(?=^#+ )", text(), re.M | re.S)
    assert m, f"INTERFACE.md has no section {title!r}"
    return m.group(1)


def _ticks(s: str) -> list[str]:
    return re.findall(r"`([^`]+)`", s)


def _drop_parentheses(s: str) -> str:
    while True:
        t = re.sub(r"\([^()]*\)", "", s)
        if t == s:
            return t
        s = t


def diagnostics_keys() -> tuple[list[str], list[str], list[str]]:
    """The monitor status's key values in /diagnostics ("Key values, in this order: ..."): (the keys
    every status carries, in order; the estimator's, which follow while V > 0; the conditional ones,
    e.g. ``cycles failed``, ``CAN <count>``)."""
    m = re.search(r"^- Key values, in this order: (.*?)(?=\n\n|\n- |\nThe )", section("`/diagnostics`"), re.M | re.S)
    assert m, "INTERFACE.md: no 'Key values, in this order' in /diagnostics"
    body = _drop_parentheses(m.group(1))
    base, sep1, rest = body.partition("; then the estimator's")
    est, sep2, cond = rest.partition("`cycles failed` once")
    assert sep1 and sep2, body
    return _ticks(base), _ticks(est), ["cycles failed", *_ticks(cond)]


def fleet_columns(table: str) -> list[str]:
    """The documented columns of the fleet dataset's ``events`` or ``drives`` table, in order."""
    sec = section("The fleet dataset")
    m = re.search(rf"^- `{table}/<drive>\.parquet`: one row per [^:]*: (.*?)(?=\n- |\Z)", sec, re.M | re.S)
    assert m, f"INTERFACE.md: no bullet for {table}/ in 'The fleet dataset'"
    return [t for t in _ticks(_drop_parentheses(m.group(1))) if re.fullmatch(r"[a-z_]+", t)]


@dataclass(frozen=True)
class DocParam:
    """One row of the parameter table."""

    name: str
    type: str  # double, integer, bool, string
    default: str
    unit: str
    lo: float | None
    lo_open: bool
    hi: float | None
    hi_open: bool
    choices: tuple[str, ...]

    def accepts(self, value: object) -> bool:
        """Whether a value given as ``value`` is of the documented type and inside the documented range
        or choices: a double takes an integer too, nothing takes a bool but a bool parameter."""
        if isinstance(value, bool) or self.type == "bool":
            return self.type == "bool" and isinstance(value, bool)
        if self.type == "string":
            return isinstance(value, str) and (not self.choices or value in self.choices)
        if not (isinstance(value, int) or (self.type == "double" and isinstance(value, float))):
            return False
        x = float(value)
        if math.isnan(x):
            return False
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            return False
        return self.hi is None or x < self.hi or (x == self.hi and not self.hi_open)

    def near_a_bound(self, value: object) -> bool:
        """``value`` is within the table's rounding (6 significant digits) of a documented bound."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        x = float(value)
        return any(b is not None and abs(x - b) <= 1e-5 * max(1.0, abs(b)) for b in (self.lo, self.hi))

    def python_type(self) -> type:
        return {"double": float, "integer": int, "bool": bool, "string": str}[self.type]


def _cells(row: str) -> list[str]:
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", row.strip().strip("|"))]


@cache
def param_table() -> dict[str, DocParam]:
    """The parameter table (between the ``param-table`` markers), name → DocParam."""
    m = re.search(r"<!-- param-table:start -->\n(.*?)<!-- param-table:end -->", text(), re.S)
    assert m, "INTERFACE.md: no parameter table"
    rows = [r for r in m.group(1).splitlines() if r.startswith("|")]
    assert _cells(rows[0])[:5] == ["name", "type", "default", "unit", "range"], rows[0]
    out: dict[str, DocParam] = {}
    for row in rows[2:]:
        name, kind, default, unit, rng = _cells(row)[:5]
        lo = hi = None
        lo_open = hi_open = False
        choices: tuple[str, ...] = ()
        interval = re.fullmatch(r"([\[(])(\S+), (\S+)([\])])", rng)
        if interval:
            lo, hi = float(interval.group(2)), float(interval.group(3))
            lo_open, hi_open = interval.group(1) == "(", interval.group(4) == ")"
        elif rng:
            choices = tuple(_ticks(rng))
            assert choices, (name, rng)
        out[name.strip("`")] = DocParam(name.strip("`"), kind, default.strip("`"), unit, lo, lo_open, hi, hi_open,
                                        choices)
    return out
