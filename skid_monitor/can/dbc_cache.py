"""The parsed DBC, cached on disk: what the decoder reads of it, without importing cantools.

cantools parses a DBC in 0.05–0.1 s, but importing it costs about 0.5 s (it imports python-can,
which imports asammdf and pandas), and a CAN log of a fleet pays that once per process. The decoder
reads little of the database: per message its name, frame id, length and whether it is multiplexed;
per signal its bit layout, scale, offset and unit. :class:`DbcLayout` holds exactly that, with the
lookups of cantools' ``Database`` the decoder uses (``get_message_by_frame_id``,
``get_message_by_name``, ``Message.get_signal_by_name``), and is kept as JSON in the cache
directory, keyed by the SHA-256 of the DBC file's bytes, the cantools version and
:data:`FORMAT`. A message whose frames need cantools' own decoding (multiplexed or float signals,
or ``Decoder(fast=False)``) loads the full database on first use, from the same file.

The cache directory (:func:`cache_dir`): ``$SKID_MONITOR_CACHE`` when set (``off`` disables the
disk cache), else ``$XDG_CACHE_HOME/skid_monitor``, else ``~/.cache/skid_monitor``; when that
cannot be written, a per-user directory in the system's temporary directory; when neither can, the
DBC is parsed every time. A cache entry that cannot be read as a layout is ignored and rewritten.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["CACHE_ENV", "FORMAT", "DbcLayout", "MessageLayout", "SignalLayout", "cache_dir", "layout_of",
           "load_layout"]

CACHE_ENV = "SKID_MONITOR_CACHE"
FORMAT = 1  # the layout's JSON format; a change makes new cache entries


@dataclass(frozen=True, slots=True)
class SignalLayout:
    """One DBC signal as the decoder reads it (cantools' ``Signal`` attributes of the same names)."""

    name: str
    start: int
    length: int
    byte_order: str  # 'little_endian' or 'big_endian'
    is_signed: bool
    is_float: bool
    scale: float
    offset: float
    unit: str | None


@dataclass(slots=True)
class MessageLayout:
    """One DBC message: its name, frame id, length, signals; ``decode`` goes to cantools."""

    index: int  # position in the DBC's message list
    name: str
    frame_id: int
    is_extended_frame: bool
    length: int
    multiplexed: bool
    signals: list[SignalLayout]
    source: Path | None = field(default=None, compare=False)  # the DBC file, for ``decode``
    _full: Any = field(default=None, compare=False, repr=False)

    def is_multiplexed(self) -> bool:
        return self.multiplexed

    def get_signal_by_name(self, name: str) -> SignalLayout:
        """The signal called ``name``; KeyError when the message has none (as cantools)."""
        for sig in self.signals:
            if sig.name == name:
                return sig
        raise KeyError(name)

    def cantools_message(self) -> Any:
        """cantools' ``Message`` of this message (loads the full database once)."""
        if self._full is None:
            from skid_monitor.can.profiles import load_dbc
            from skid_monitor.errors import InputFileError

            if self.source is None:
                raise InputFileError(f"DBC message {self.name}: no DBC file to decode it with")
            messages = load_dbc(self.source).messages
            full = messages[self.index] if self.index < len(messages) else None
            if full is None or full.name != self.name or full.frame_id != self.frame_id:
                raise InputFileError(f"{self.source}: the DBC changed while it was in use (message {self.name})")
            self._full = full
        return self._full

    def decode(self, data: bytes, decode_choices: bool = True) -> dict[str, Any]:
        """cantools' ``Message.decode`` of ``data`` (the reference path; loads cantools)."""
        return dict(self.cantools_message().decode(data, decode_choices=decode_choices))


@dataclass(slots=True)
class DbcLayout:
    """What the decoder reads of a DBC, with cantools' lookups by frame id and by name."""

    messages: list[MessageLayout]
    frame_id_mask: int
    by_key: dict[int, int]  # masked frame id (| 0x80000000 when extended) → index, as cantools
    by_name: dict[str, int]

    def get_message_by_frame_id(self, frame_id: int, force_extended_id: bool = False) -> MessageLayout:
        """As cantools' ``Database.get_message_by_frame_id``; KeyError when there is none."""
        if force_extended_id or frame_id > 0x7FF:
            frame_id |= 0x80000000
        return self.messages[self.by_key[frame_id & (0x80000000 | self.frame_id_mask)]]

    def get_message_by_name(self, name: str) -> MessageLayout:
        """As cantools' ``Database.get_message_by_name``; KeyError when there is none."""
        return self.messages[self.by_name[name]]

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "frame_id_mask": self.frame_id_mask,
                "messages": [[m.name, m.frame_id, m.is_extended_frame, m.length, m.multiplexed,
                              [[s.name, s.start, s.length, s.byte_order, s.is_signed, s.is_float, s.scale,
                                s.offset, s.unit] for s in m.signals]] for m in self.messages]}

    @classmethod
    def from_json(cls, d: dict[str, Any], source: Path | None = None) -> DbcLayout:
        """The layout of ``to_json``; ValueError (or KeyError, TypeError) when ``d`` is not one."""
        if d.get("format") != FORMAT:
            raise ValueError("another format")
        messages = []
        for i, (name, fid, ext, length, mux, sigs) in enumerate(d["messages"]):
            signals = [SignalLayout(str(n), int(st), int(ln), str(bo), bool(sg), bool(fl), sc, of,
                                    None if u is None else str(u)) for n, st, ln, bo, sg, fl, sc, of, u in sigs]
            for s in signals:
                if not (isinstance(s.scale, (int, float)) and isinstance(s.offset, (int, float))):
                    raise ValueError("scale and offset must be numbers")
            messages.append(MessageLayout(i, str(name), int(fid), bool(ext), int(length), bool(mux), signals, source))
        return cls.build(messages, int(d["frame_id_mask"]))

    @classmethod
    def build(cls, messages: list[MessageLayout], frame_id_mask: int) -> DbcLayout:
        """The layout with cantools' indexes: a later message of the same name or id wins."""
        by_key: dict[int, int] = {}
        by_name: dict[str, int] = {}
        for i, m in enumerate(messages):
            key = (m.frame_id & frame_id_mask) | (0x80000000 if m.is_extended_frame else 0)
            by_key[key] = i
            by_name[m.name] = i
        return cls(messages, frame_id_mask, by_key, by_name)


def layout_of(db: Any, source: Path | None = None) -> DbcLayout:
    """The layout of a cantools ``Database``."""
    messages = []
    for i, m in enumerate(db.messages):
        signals = [SignalLayout(s.name, int(s.start), int(s.length), str(s.byte_order), bool(s.is_signed),
                                bool(s.is_float), s.scale, s.offset, s.unit) for s in m.signals]
        messages.append(MessageLayout(i, m.name, int(m.frame_id), bool(m.is_extended_frame), int(m.length),
                                      bool(m.is_multiplexed()), signals, source, m))
    mask = getattr(db, "_frame_id_mask", None)
    return DbcLayout.build(messages, 0xFFFFFFFF if mask is None else int(mask))


def _writable_dir(path: Path) -> Path | None:
    """``path`` created (0700) if missing, when this process can write in it; else None."""
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        if path.is_dir() and os.access(path, os.W_OK | os.X_OK):
            return path
    except OSError:
        pass
    return None


def cache_dir() -> Path | None:
    """The directory of the DBC cache (see the module docstring); None when the disk cache is off
    or no directory can be written."""
    env = os.environ.get(CACHE_ENV, "")
    if env.lower() == "off":
        return None
    if env:
        primary = Path(env).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
        primary = base / "skid_monitor"
    got = _writable_dir(primary)
    if got is not None:
        return got
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    fallback = _writable_dir(Path(tempfile.gettempdir()) / f"skid_monitor-cache-{uid}")
    if fallback is not None and hasattr(os, "getuid") and fallback.stat().st_uid != os.getuid():
        return None  # another user's directory (made before ours): its entries are not to be trusted
    return fallback


@functools.cache
def _cantools_version() -> str:
    """The installed cantools' version, without importing cantools: the name of its one
    ``cantools-<version>.dist-info`` beside it, else from ``importlib.metadata`` (slower to import)."""
    import importlib.util

    spec = importlib.util.find_spec("cantools")
    if spec is not None and spec.origin:
        found = list(Path(spec.origin).parent.parent.glob("cantools-*.dist-info"))
        if len(found) == 1:
            return found[0].name[len("cantools-"):-len(".dist-info")]
    from importlib import metadata

    try:
        return metadata.version("cantools")
    except metadata.PackageNotFoundError:
        return "unknown"


def entry_name(data: bytes) -> str:
    """The cache file name of a DBC with the bytes ``data``."""
    digest = hashlib.sha256(data).hexdigest()[:40]
    return f"dbc-{digest}-cantools{_cantools_version()}-f{FORMAT}.json"


def _read_entry(path: Path, source: Path) -> DbcLayout | None:
    try:
        return DbcLayout.from_json(json.loads(path.read_bytes()), source)
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):  # a damaged entry: rebuilt
        return None


def _write_entry(path: Path, layout: DbcLayout) -> None:
    """Write atomically (a parallel worker sees the old entry or the new one); a failure is ignored:
    the cache only saves time."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".dbc-", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(layout.to_json(), f, separators=(",", ":"))
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass


@functools.lru_cache(maxsize=16)
def _load(path: str, mtime_ns: int, size: int) -> DbcLayout:
    from skid_monitor.can.profiles import load_dbc

    source = Path(path)
    where = cache_dir()
    entry = None
    if where is not None:
        try:
            data = source.read_bytes()
        except OSError as exc:
            from skid_monitor.errors import InputFileError

            raise InputFileError(f"cannot read DBC {source}: {exc.strerror or exc}") from None
        entry = where / entry_name(data)
        layout = _read_entry(entry, source)
        if layout is not None:
            return layout
    layout = layout_of(load_dbc(source), source)
    if entry is not None:
        _write_entry(entry, layout)
    return layout


def load_layout(path: str | Path) -> DbcLayout:
    """The layout of the DBC file ``path``, from the disk cache when it holds this file's bytes,
    else parsed by cantools (InputFileError when it cannot be) and cached."""
    p = Path(path)
    st = p.stat()
    return _load(str(p), st.st_mtime_ns, st.st_size)
