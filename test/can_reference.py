"""The candump reader's line-by-line reference, shared by the CAN log tests and the CAN fuzz tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from skid_monitor.can.logs.candump import CandumpReader


def line_by_line(path: str | Path, dec: Any) -> tuple[list[Any], dict[str, Any]]:
    """``CandumpReader.line`` on every line of the file (what the bulk reader must equal):
    the samples and the decoder's accounting."""
    reader = CandumpReader(Path(path), dec)
    out: list[Any] = []
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            out.extend(reader.line(line) or [])
    reader.fold()
    return out, dec.finish().as_dict()
