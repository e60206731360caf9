"""The user's small text input files (parameter files, signal maps, topic maps): read as UTF-8,
parsed as YAML, every failure one InputFileError line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from skid_monitor.errors import InputFileError

# What PyYAML raises on text it cannot load: its own errors, and its constructors' ValueError
# (2001-13-45, !!int 0x), AttributeError (!!timestamp x), TypeError and RecursionError (aliases).
YAML_ERRORS: tuple[type[Exception], ...] = (yaml.YAMLError, ValueError, TypeError, AttributeError, RecursionError)


def read_text(path: str | Path, what: str) -> str:
    """The text of the ``what`` file ``path`` (e.g. 'parameter file'); InputFileError when missing or unreadable."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{what} not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot read {what} {path}: {exc}") from None


def load_yaml(path: str | Path, what: str) -> Any:
    """The YAML document of the ``what`` file ``path`` (PyYAML's safe loader); InputFileError on failure."""
    text = read_text(path, what)
    try:
        return yaml.safe_load(text)
    except YAML_ERRORS:
        raise InputFileError(f"{path}: not valid YAML") from None
