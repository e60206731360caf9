"""Reading ahead in batches: the offline pipelines' one trick against interleaving costs.

Pulling one sample at a time from a reader generator into the monitor, and pushing one cycle at a
time into the writers, switches between two stages' code and data for every item; taking them in
batches of a few hundred keeps the interpreter in one stage at a time. Measured (best of 7,
process time, ``python -m benchmarks``'s drives): the 60 s candump log through read +
monitor 512 → 458 ms with 256-sample batches, the bundled bag replay 333 → 288 ms. The items,
their order and the results are the same; an error of the source comes after the items before it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from skid_monitor.core.result import CycleResult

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


# The numbers of a cycle that the result table and skid_state print (repr), in this order
NUMBER_FIELDS = ("t", "v_x", "omega_z", "slip_ratio", "front_slip_angle", "sideslip_angle", "phi", "epsilon_z",
                 "v_xstab", "rear_slip_angle", "phi_std", "v_y")
_NAN = float("nan")


class CycleBatch(list["CycleResult"]):
    """A batch of cycles as ``io.drive.run_drive`` hands it to every sink: the texts of its numbers
    (:func:`number_texts`) are made at the first sink's call and kept for the others, so that the
    result table and the output bag print each number once. Its cycles must not change meanwhile
    (the pipeline's never do)."""

    __slots__ = ("_texts",)

    def texts(self) -> list[tuple[str, ...]]:
        try:
            return self._texts
        except AttributeError:
            self._texts: list[tuple[str, ...]] = _number_texts(self)
            return self._texts


def number_texts(results: Sequence[CycleResult]) -> list[tuple[str, ...]]:
    """Per cycle, ``repr`` of its numbers (``NUMBER_FIELDS``; v_y from its extras, nan when absent):
    the shortest text that reads back as the same double ('nan', 'inf'). Kept with a :class:`CycleBatch`."""
    if isinstance(results, CycleBatch):
        return results.texts()
    return _number_texts(results)


def _number_texts(results: Iterable[CycleResult]) -> list[tuple[str, ...]]:
    nan = _NAN
    return [tuple(map(repr, map(float, (r.t, r.v_x, r.omega_z, r.slip_ratio, r.front_slip_angle, r.sideslip_angle,
                                        r.phi, r.epsilon_z, r.v_xstab, r.rear_slip_angle, r.phi_std,
                                        r.extras.get("v_y", nan))))) for r in results]
