"""Benchmarks, one module per area, each with ``run(quick: bool = False) -> list[BenchRow]``.

``skid-monitor bench`` runs them all side by side with their baselines; each module also runs alone:
``python -m benchmarks.<area>``. Benchmarks are measurements, never pass/fail tests.
"""

from __future__ import annotations

import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(slots=True)
class BenchRow:
    """One measured figure, optionally next to the baseline it is compared with."""

    area: str
    name: str
    value: float
    unit: str
    baseline: str = ""
    baseline_value: float = math.nan
    target: str = ""

    @property
    def ratio(self) -> float:
        """value / baseline_value (nan without a baseline)."""
        if not self.baseline_value or math.isnan(self.baseline_value):
            return math.nan
        return self.value / self.baseline_value


def time_call(fn: Callable[[], object], repeat: int = 2000, warmup: int = 50) -> list[float]:
    """Seconds per call of ``fn``, one entry per call, after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    out = []
    clock = time.perf_counter
    for _ in range(repeat):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return out


def best_of(fn: Callable[[], object], repeat: int) -> float:
    """The shortest of ``repeat`` wall-clock runs of ``fn``, s (the least disturbed by other load)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


def machine() -> str:
    """One line naming the machine and Python, for every benchmark table."""
    import os

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {sys.version.split()[0]}, {platform.system()} {platform.machine()}"


def print_rows(rows: list[BenchRow]) -> None:
    for r in rows:
        base = ""
        if r.baseline:
            base = f"   vs {r.baseline}: {r.baseline_value:.4g} {r.unit} (ratio {r.ratio:.3f})"
        tgt = f"   [target {r.target}]" if r.target else ""
        print(f"{r.area:10s} {r.name:48s} {r.value:12.4g} {r.unit}{base}{tgt}")
