"""Reading ahead in batches: the offline pipelines' one trick against interleaving costs.

Pulling one sample at a time from a reader generator into the monitor, and pushing one cycle at a
time into the writers, switches between two stages' code and data for every item; taking them in
batches of a few hundred keeps the interpreter in one stage at a time. Measured (best of 7,
process time, ``python -m benchmarks``'s drives): the 60 s candump log through read +
monitor 512 → 458 ms with 256-sample batches, the bundled bag replay 333 → 288 ms. The items,
their order and the results are the same; an error of the source comes after the items before it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")

READ_BATCH = 256  # samples read ahead of the monitor at a time
WRITE_BATCH = 256  # cycles computed before they are written


def batched(items: Iterable[T], n: int) -> Iterator[list[T]]:
    """Lists of up to ``n`` items; when ``items`` raises, the items before come first, then the error."""
    it = iter(items)
    while True:
        batch: list[T] = []
        try:
            for _ in range(n):
                batch.append(next(it))
        except StopIteration:
            if batch:
                yield batch
            return
        except BaseException:
            if batch:
                yield batch
            raise
        yield batch


def read_ahead(items: Iterable[T], n: int = READ_BATCH) -> Iterator[T]:
    """``items`` one by one, read ``n`` at a time (see the module docstring)."""
    for batch in batched(items, n):
        yield from batch
