"""Shipped signal maps (``--profile NAME``, parameter ``can.profile``) and DBC loading.

A profile is ``profiles/<name>.yaml``: a signal map plus ``dbc`` (``opendbc:<path inside
opendbc/dbc>`` or a file path), a ``params`` overlay (steering ratio, drive, typical vehicle data)
that is applied under the user's own parameters, and ``notes`` on units, signs and what is assumed.
"""

from __future__ import annotations

import functools
import importlib.resources
from pathlib import Path
from typing import Any

import yaml

from skid_monitor.can.signal_map import SignalMap, parse_signal_map
from skid_monitor.errors import InputFileError, UserError


def profile_names() -> list[str]:
    """Names of the shipped profiles."""
    root = importlib.resources.files(__package__) / "profiles"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_profile(name: str) -> SignalMap:
    """The shipped profile ``name``; an unknown name raises UserError listing the known ones."""
    names = profile_names()
    if name not in names:
        raise UserError(f"unknown CAN profile {name!r} (shipped: {', '.join(names)})")
    text = (importlib.resources.files(__package__) / "profiles" / f"{name}.yaml").read_text(encoding="utf-8")
    smap = parse_signal_map(yaml.safe_load(text), f"profile {name}")
    if not smap.dbc:
        raise UserError(f"profile {name}: no 'dbc'")
    return smap


OPENDBC_EXTRA = "opendbc"  # setup.py's extra with the opendbc package (PyPI only, no rosdep key)
CLI_DBC = "--dbc FILE with --signals MAP.yaml"  # how a command line names a DBC of its own


def opendbc_dir(needed_by: str = "the opendbc: DBC", instead: str = CLI_DBC) -> Path:
    """The ``dbc`` folder of the installed opendbc package; UserError in one line without it, naming
    ``needed_by``, the pip package and the alternative ``instead`` (the DBC file given directly)."""
    try:
        import opendbc
    except ImportError:
        raise UserError(f"{needed_by} needs the opendbc package, which is not installed: pip install opendbc "
                        f"(setup.py's extra {OPENDBC_EXTRA!r}), or give the DBC file: {instead}") from None
    return Path(opendbc.__file__).resolve().parent / "dbc"


def resolve_dbc(spec: str, needed_by: str = "", instead: str = CLI_DBC) -> Path:
    """``opendbc:<relative path>`` → the file in the opendbc package; anything else is a path."""
    if spec.startswith("opendbc:"):
        path = opendbc_dir(needed_by or f"the DBC {spec}", instead) / spec[len("opendbc:"):]
    else:
        path = Path(spec).expanduser()
    if not path.is_file():
        raise InputFileError(f"DBC file not found: {path}")
    return path


@functools.lru_cache(maxsize=8)
def _load_dbc_cached(path: str, mtime: float) -> Any:
    import cantools

    try:
        # strict=False: opendbc's Toyota DBC has overlapping signals and fails strict loading
        return cantools.database.load_file(path, database_format="dbc", strict=False)
    except Exception as exc:  # cantools' parsers (several formats tried) raise errors of their own kinds
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputFileError(f"cannot load DBC {path}: {first}") from None


def load_dbc(spec: str | Path) -> Any:
    """A cantools database from a DBC file or ``opendbc:`` spec (loaded non-strict, cached)."""
    path = resolve_dbc(str(spec))
    return _load_dbc_cached(str(path), path.stat().st_mtime)
