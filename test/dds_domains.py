"""ROS_DOMAIN_IDs for the tests from one allocator, exclusive across processes on this machine.

Each domain is leased with an exclusive ``fcntl.flock`` on ``<lock dir>/<id>.lock`` (the lock dir is
``skid_monitor_ros_domains`` in the system's temporary directory, shared by every user, test run and
pytest-xdist worker), held until the lease is released; the kernel drops it when the process dies.
So two test runs, or two workers of one run, never share a domain however they are started.

The ids come from :func:`domain_range`: from ``ROS_DOMAIN_ID`` upwards when it is set (a user moves
the tests' domains away from their own by setting it), else :data:`DEFAULT_RANGE`. A domain released
less than ``cooldown`` s ago is taken only when no other is free: a node of the previous test that is
still exiting, or its graph entry in another participant's cache, must not meet the next test.

Valid ids (Fast DDS's and Cyclone's default port mapping, port = 7400 + 250·id + 2·participant + 11
at most): 0–232; on Linux 102–214 map into the ephemeral port range (32768–60999), so the range ends
at 101 (or at 232 when ROS_DOMAIN_ID is 215 or more).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

DEFAULT_RANGE = (10, 101)
LOW_END = 101  # the last id below Linux's ephemeral ports
HIGH_RANGE = (215, 232)  # above them: valid, and the top of the default port mapping
COOLDOWN_S = 15.0
LOCK_DIR = Path(tempfile.gettempdir()) / "skid_monitor_ros_domains"


class DomainError(RuntimeError):
    """No domain can be leased (the range is invalid, or every id in it is held)."""


def domain_range(env: Mapping[str, str] = os.environ) -> tuple[int, int]:
    """(lo, hi) inclusive: ROS_DOMAIN_ID..101 (..232 from 215 on) when it is set, else DEFAULT_RANGE."""
    raw = env.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return DEFAULT_RANGE
    try:
        lo = int(raw)
    except ValueError:
        raise DomainError(f"ROS_DOMAIN_ID={raw!r} is not an integer") from None
    if 0 <= lo <= LOW_END:
        return lo, LOW_END
    if HIGH_RANGE[0] <= lo <= HIGH_RANGE[1]:
        return lo, HIGH_RANGE[1]
    raise DomainError(f"ROS_DOMAIN_ID={lo} is outside 0–{LOW_END} and {HIGH_RANGE[0]}–{HIGH_RANGE[1]} "
                      "(the ids whose DDS ports are neither ephemeral nor above 65535)")


@dataclass
class Lease:
    """One domain held by this process until :meth:`release`."""

    domain: int
    _fd: int | None = field(repr=False)

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            _write(self._fd, f"released {time.time():.3f}\n")
        with contextlib.suppress(OSError):
            fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None


def _write(fd: int, text: str) -> None:
    os.ftruncate(fd, 0)
    os.pwrite(fd, text.encode(), 0)


def _released_at(fd: int) -> float | None:
    """The time the last holder released it (None: never held, or its holder died holding it)."""
    text = os.pread(fd, 64, 0).decode(errors="replace").split()
    if len(text) == 2 and text[0] == "released":
        with contextlib.suppress(ValueError):
            return float(text[1])
    return None


def _try_lock(lock_dir: Path, domain: int) -> int | None:
    path = lock_dir / f"{domain}.lock"
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:  # another user's file that this one cannot write: treat it as held
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    with contextlib.suppress(OSError):
        os.fchmod(fd, 0o666)  # other users' runs lock it too
    return fd


def _lock_dir(lock_dir: Path) -> Path:
    try:
        lock_dir.mkdir(mode=0o777, exist_ok=True)
        if lock_dir.stat().st_uid == os.getuid():
            os.chmod(lock_dir, 0o1777)  # shared by every user, like /tmp
    except OSError as exc:
        raise DomainError(f"cannot create the domain lock dir {lock_dir}: {exc}") from None
    return lock_dir


def lease(lock_dir: Path = LOCK_DIR, env: Mapping[str, str] = os.environ, cooldown: float = COOLDOWN_S,
          timeout: float = 120.0) -> Lease:
    """The first free domain of :func:`domain_range` not released within ``cooldown`` s (else the one
    released longest ago); waits up to ``timeout`` s while every id is held, then raises DomainError."""
    lo, hi = domain_range(env)
    lock_dir = _lock_dir(lock_dir)
    deadline = time.monotonic() + timeout
    while True:
        fallback: tuple[float, int, int] | None = None  # (released at, domain, fd)
        for domain in range(lo, hi + 1):
            fd = _try_lock(lock_dir, domain)
            if fd is None:
                continue
            released = _released_at(fd)
            if released is not None and time.time() - released < cooldown:
                if fallback is None or released < fallback[0]:
                    if fallback is not None:
                        os.close(fallback[2])
                    fallback = (released, domain, fd)
                else:
                    os.close(fd)  # closing drops this process's lock; the content stays as it was
                continue
            if fallback is not None:
                os.close(fallback[2])
            _write(fd, f"held {os.getpid()}\n")
            return Lease(domain, fd)
        if fallback is not None:
            _write(fallback[2], f"held {os.getpid()}\n")
            return Lease(fallback[1], fallback[2])
        if time.monotonic() > deadline:
            raise DomainError(f"every ROS domain {lo}–{hi} is held by other test processes for {timeout:g} s "
                              f"(locks in {lock_dir})")
        time.sleep(0.2)
