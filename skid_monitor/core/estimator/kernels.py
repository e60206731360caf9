"""The compiled kernels of ``estimator.backend: compiled``: numba's nopython mode, cached on disk.

Each kernel works on plain float64 arrays: x (N_STATES, indexed by ``States``) and P (N_STATES²,
C-contiguous), changed in place; no names inside, the backend (``backends.CompiledBackend``) hands
the estimator's own arrays over. The Python functions below are the kernels' source, readable and
typed; the compiled dispatchers are built from them by ``njit(cache=True)`` when this module is
imported, which only ``estimator.backend: compiled`` does (numba's import takes about 0.4 s).

The cache (``cache_location``): numba writes the machine code next to this module (``__pycache__``)
when the install is writable, else into the user's cache folder (``user_cache_dir``:
``$XDG_CACHE_HOME/skid_monitor/numba`` or ``~/.cache/skid_monitor/numba``); a ``NUMBA_CACHE_DIR``
the user set wins. The compile happens once per install (the cache's key is this file's content,
numba's version and the CPU), every later start loads it.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import cast

import numba
import numba.core.config
import numpy as np
import numpy.typing as npt

__all__ = ["CACHE", "CACHE_SUBDIR", "cache_location", "joseph_update", "propagate", "user_cache_dir"]

Array = npt.NDArray[np.float64]
CACHE_SUBDIR = ("skid_monitor", "numba")  # below the user's cache folder


def _propagate(P: Array, F: Array, Q: Array, n: int, T: Array) -> None:
    """P ← F·P·Fᵀ + Q, n times (T: scratch of P's shape). The sums in the order of the fast
    backend's (F·P, then ·Fᵀ, then + Q)."""
    m = P.shape[0]
    for _ in range(n):
        for i in range(m):
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += F[i, k] * P[k, j]
                T[i, j] = s
        for i in range(m):
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += T[i, k] * F[j, k]
                P[i, j] = s + Q[i, j]


def _joseph_update(x: Array, P: Array, ph: Array, S: float, y: float) -> None:
    """The scalar update in Joseph form with ph = P·H, S = H·P·H + var and innovation y = z − h(x):
    K = ph/S; A·P·Aᵀ + var·K·Kᵀ (A = I − K·Hᵀ) = P − K·phᵀ − (ph − S·K)·Kᵀ; x ← x + K·y."""
    m = x.shape[0]
    inv = 1.0 / S
    K = np.empty(m)
    w = np.empty(m)
    for i in range(m):
        K[i] = ph[i] * inv
        w[i] = ph[i] - S * K[i]
    for i in range(m):
        for j in range(m):
            P[i, j] -= K[i] * ph[j] + w[i] * K[j]
        x[i] += y * K[i]


def _writable(folder: Path) -> bool:
    """numba's own test of a cache folder: it can be made and a file written in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def _numba_cache_dir() -> str:
    """numba's CACHE_DIR (from NUMBA_CACHE_DIR; numba.core.config sets it at run time: no typed name)."""
    return str(getattr(numba.core.config, "CACHE_DIR", ""))


def user_cache_dir() -> Path | None:
    """The user's cache folder for the kernels: ``$SKID_MONITOR_CACHE/numba`` when that is set (as the
    DBC cache's), else ``$XDG_CACHE_HOME/skid_monitor/numba``, else ``~/.cache/skid_monitor/numba``;
    None for ``SKID_MONITOR_CACHE=off``."""
    env = os.environ.get("SKID_MONITOR_CACHE", "")
    if env.lower() == "off":
        return None
    if env:
        return Path(env).expanduser() / CACHE_SUBDIR[1]
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base.joinpath(*CACHE_SUBDIR)


def cache_location() -> Path | None:
    """Where the kernels' machine code is cached: the user's NUMBA_CACHE_DIR if set (numba's own
    layout below it), else next to this module (``__pycache__``) when the install is writable, else
    ``user_cache_dir()``; None when none can be written (then compiled at every start)."""
    numba_dir = _numba_cache_dir()
    if numba_dir:
        return Path(numba_dir)
    here = Path(__file__).parent / "__pycache__"
    if _writable(here):
        return here
    user = user_cache_dir()
    return user if user is not None and _writable(user) else None


def _compile() -> tuple[Path | None, Callable[[Array, Array, Array, int, Array], None],
                        Callable[[Array, Array, Array, float, float], None]]:
    """The cache's folder and the dispatchers, compiled (or loaded from the cache) now for the
    estimator's array types, so that no cycle waits for it. numba picks a function's cache folder
    when it is decorated: its own CACHE_DIR first (read from NUMBA_CACHE_DIR at numba's import), then
    the module's __pycache__; CACHE_DIR is set here for these kernels only, then put back."""
    location = cache_location()
    config = numba.core.config
    saved = _numba_cache_dir()
    if location is not None and not saved and location.name != "__pycache__":
        setattr(config, "CACHE_DIR", str(location))  # noqa: B010 (set at run time, not a typed name)
    try:
        cache = location is not None
        mat, vec = numba.float64[:, ::1], numba.float64[::1]  # C-contiguous, as the estimator's arrays
        propagate = numba.njit(numba.void(mat, mat, mat, numba.intp, mat), cache=cache)(_propagate)
        update = numba.njit(numba.void(vec, mat, vec, numba.float64, numba.float64), cache=cache)(_joseph_update)
    finally:
        setattr(config, "CACHE_DIR", saved)  # noqa: B010
    return (location, cast(Callable[[Array, Array, Array, int, Array], None], propagate),
            cast(Callable[[Array, Array, Array, float, float], None], update))


CACHE, propagate, joseph_update = _compile()  # CACHE: the folder of the kernels' cache (None: none)
