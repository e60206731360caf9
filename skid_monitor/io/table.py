"""The result table (CSV, INTERFACE.md columns), shared by replay, canlog and scenarios.

One row per cycle, written by :func:`csv.writer`; floats go to it as Python floats, which it writes
with ``repr`` (the shortest text that reads back as the same value; ``nan``, ``inf``, ``-inf``).
:meth:`TableWriter.write_batch` writes the same text for many rows at once: the numbers' ``repr``
(never quoted), each text as :func:`csv.writer` writes that field (found once per distinct text),
one join per row and one write per batch.
"""

from __future__ import annotations

import csv
import io
import itertools
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO

from skid_monitor.core.result import CycleResult
from skid_monitor.io.batches import number_texts

__all__ = ["COLUMNS", "TableWriter", "read_csv", "row", "write_csv"]

# INTERFACE.md columns first (a contract), then extras users asked for, each appended at the end so
# that a reader taking columns by position keeps its columns (phi_std, phi_source: the φ's σ and source).
COLUMNS: tuple[str, ...] = (
    "t", "v_x", "omega_z", "slip_ratio", "front_slip_angle", "sideslip_angle", "phi",
    "epsilon_z", "v_xstab", "skid_risk", "status",
    "raw_risk", "rear_slip_angle", "level", "message", "reason", "phi_std", "phi_source",
)


def row(r: CycleResult) -> list[float | str]:
    """One row as :func:`csv.writer` takes it: the numbers as floats, the flags as '1'/'0', the texts."""
    return [
        float(r.t), float(r.v_x), float(r.omega_z), float(r.slip_ratio), float(r.front_slip_angle),
        float(r.sideslip_angle), float(r.phi), float(r.epsilon_z), float(r.v_xstab),
        "1" if r.skid_risk else "0", r.status,
        "1" if r.raw_risk else "0", float(r.rear_slip_angle), r.level.name, r.message, r.reason,
        float(r.phi_std), r.phi_source,
    ]


class _Fields(dict[str, str]):
    """Text → the field as :func:`csv.writer` writes it in a row (quoted where it must be), found once."""

    def __missing__(self, s: str) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([s, ""])
        f = buf.getvalue()[:-2]
        if len(self) < 4096:
            self[s] = f
        return f


class TableWriter:
    """Writes cycle results to ``stream`` as the result table, the header first, one row per cycle."""

    def __init__(self, stream: IO[str]) -> None:
        w = csv.writer(stream, lineterminator="\n")
        w.writerow(COLUMNS)
        self._writerow = w.writerow
        self._stream = stream
        self._fields = _Fields()

    def write(self, r: CycleResult) -> None:
        """Append the row of cycle ``r``."""
        self._writerow(row(r))

    def write_batch(self, results: Sequence[CycleResult]) -> None:
        """Append the rows of ``results``, in order: the text :meth:`write` of each would write."""
        f = self._fields
        lines = [",".join([
            *n[:9], "1" if r.skid_risk else "0", f[r.status], "1" if r.raw_risk else "0", n[9],
            f[r.level.name], f[r.message], f[r.reason], n[10], f[r.phi_source]])
            for r, n in zip(results, number_texts(results), strict=True)]
        if lines:
            lines.append("")
            self._stream.write("\n".join(lines))


def write_csv(path: str | Path, results: Iterable[CycleResult]) -> int:
    """Write all results to ``path`` (in batches of 1024 rows); return the number of rows."""
    n = 0
    it = iter(results)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = TableWriter(f)
        while batch := list(itertools.islice(it, 1024)):
            w.write_batch(batch)
            n += len(batch)
    return n


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Read a result table back as dicts of strings (for tests and tools)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
