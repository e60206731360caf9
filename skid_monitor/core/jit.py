"""Where numba caches the package's compiled kernels (``estimator.backend: compiled``), for each
module of kernels (``core/estimator/kernels.py``, ``core/model/kernels.py``); imported by them only,
so numba is loaded with the compiled path alone.

The cache: next to the kernels' module (its ``__pycache__``) when the install is writable, else the
user's cache folder (``user_cache_dir``: ``$XDG_CACHE_HOME/skid_monitor/numba`` or
``~/.cache/skid_monitor/numba``; ``$SKID_MONITOR_CACHE/numba`` when that is set); a
``NUMBA_CACHE_DIR`` the user set wins.
"""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numba
import numba.core.config

__all__ = ["CACHE_SUBDIR", "cache_location", "compiling", "user_cache_dir"]

CACHE_SUBDIR = ("skid_monitor", "numba")  # below the user's cache folder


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


def cache_location(in_tree: Path) -> Path | None:
    """Where a kernels' module caches its machine code: the user's NUMBA_CACHE_DIR if set (numba's own
    layout below it), else ``in_tree`` (the module's ``__pycache__``) when the install is writable, else
    ``user_cache_dir()``; None when none can be written (then compiled at every start)."""
    numba_dir = _numba_cache_dir()
    if numba_dir:
        return Path(numba_dir)
    if _writable(in_tree):
        return in_tree
    user = user_cache_dir()
    return user if user is not None and _writable(user) else None


@contextmanager
def compiling(in_tree: Path) -> Iterator[tuple[Path | None, Callable[..., Any]]]:
    """(the cache's folder, ``numba.njit`` with the cache on where one is writable) for the kernels of the
    module whose ``__pycache__`` is ``in_tree``, to decorate them inside the ``with``. numba picks a
    function's cache folder when it is decorated: its own CACHE_DIR first (read from NUMBA_CACHE_DIR at
    numba's import), then the module's __pycache__; CACHE_DIR is set here for these kernels only, then
    put back."""
    location = cache_location(in_tree)
    config = numba.core.config
    saved = _numba_cache_dir()
    if location is not None and not saved and location != in_tree:
        setattr(config, "CACHE_DIR", str(location))  # noqa: B010 (set at run time, not a typed name)
    try:
        yield location, functools.partial(numba.njit, cache=location is not None)
    finally:
        setattr(config, "CACHE_DIR", saved)  # noqa: B010
