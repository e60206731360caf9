"""The monitor pipeline: samples in, one CycleResult per cycle out (contract: docs/ARCHITECTURE.md).

STUB — being implemented (issue 3). The public API below is fixed; adapters may rely on it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

from .params import Value
from .result import CycleResult
from .samples import Sample


class Monitor:
    """Estimator → ε_z, V_Xstab → gated flag with hysteresis → status, for one vehicle."""

    def __init__(self, params: Mapping[str, Value] | None = None) -> None:
        raise NotImplementedError

    def push(self, sample: Sample) -> None:
        """Buffer one sample; it is used by the first cycle whose time is ≥ its stamp."""
        raise NotImplementedError

    def cycle(self, t: float) -> CycleResult:
        """Consume buffered samples with stamp ≤ t in time order and evaluate at t."""
        raise NotImplementedError

    def set_params(self, params: Mapping[str, Value]) -> None:
        """Apply validated parameters mid-drive (the node's ros2 param set)."""
        raise NotImplementedError

    def reset(self) -> None:
        """Forget the filter state and buffered samples (time jumped back, bag loop)."""
        raise NotImplementedError

    def counts(self) -> dict[str, dict[str, int]]:
        """Per channel name: {'received': n, 'used': n, 'rejected_<reason>': n, ...}."""
        raise NotImplementedError


def run_offline(samples: Iterable[Sample], params: Mapping[str, Value] | None = None,
                monitor: Monitor | None = None) -> Iterator[CycleResult]:
    """Run time-ordered samples through a Monitor, one cycle per tick of the grid k / rate_hz."""
    raise NotImplementedError
