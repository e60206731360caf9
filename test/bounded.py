"""A time bound for fuzz examples: a hang fails the test instead of stalling the suite."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def bounded(seconds: float = 10.0) -> Iterator[None]:
    """Fail (TimeoutError) instead of hanging when one example runs longer than ``seconds``."""
    def _alarm(signum, frame):
        raise TimeoutError(f"example ran longer than {seconds} s")
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
