"""The drives of a fleet: paths, globs and manifests (YAML or CSV) → :class:`Drive` entries.

A manifest lists one drive per entry (YAML: a list of mappings, or ``{defaults: {...}, drives:
[...]}``; CSV: a header row) with the keys ``path`` (required; a path, URL or glob, relative to the
manifest's folder), ``vehicle``, ``profile``, ``dbc`` + ``signals``, ``params`` (a ROS 2 parameter
file), ``phi``. What an entry leaves out comes from the command line. The vehicle id defaults to
the name of the drive's parent folder.
"""

from __future__ import annotations

import csv
import io
import posixpath
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

from skid_monitor.errors import InputFileError, UserError

__all__ = ["BAG_SUFFIXES", "CAN_SUFFIXES", "KEYS", "Drive", "drive_kind", "expand", "read_manifest"]

CAN_SUFFIXES = (".asc", ".blf", ".log", ".trc", ".csv", ".mf4")  # what canlog reads (can.logs.SUFFIXES)
BAG_SUFFIXES = (".mcap", ".db3", ".bag")  # and rosbag2 folders (with metadata.yaml)
KEYS = ("path", "vehicle", "profile", "dbc", "signals", "params", "phi")
_GLOB = re.compile(r"[*?\[]")


@dataclass(frozen=True)
class Drive:
    """One drive to run: its URL and how to read it (the manifest's row, defaults filled in)."""

    path: str  # fsspec URL or local path of the log or bag
    vehicle: str = ""
    profile: str = ""
    dbc: str = ""
    signals: str = ""
    params: str = ""
    phi: float | None = None

    def config(self) -> dict[str, Any]:
        """How the drive is read, without its path (what the parameters hash covers)."""
        return {"profile": self.profile, "dbc": self.dbc, "signals": self.signals, "params": self.params,
                "phi": self.phi}


def drive_kind(path: str, is_dir: bool = False) -> str:
    """``can`` or ``bag`` from the name (a folder is a rosbag2 bag); UserError for anything else."""
    low = path.rstrip("/").lower()
    if is_dir or low.endswith(BAG_SUFFIXES):
        return "bag"
    if low.endswith(CAN_SUFFIXES):
        return "can"
    raise UserError(f"{path}: neither a CAN log ({' '.join(CAN_SUFFIXES)}) nor a bag "
                    f"({' '.join(BAG_SUFFIXES)} or a rosbag2 folder)")


def _default_vehicle(path: str) -> str:
    parent = posixpath.basename(posixpath.dirname(path.rstrip("/").split("://", 1)[-1]))
    return parent or "unknown"


def expand(patterns: Iterable[str], defaults: Drive | None = None) -> list[Drive]:
    """Drives of paths and globs (fsspec URLs too), with ``defaults`` for the rest; UserError when a
    path does not exist or a glob matches nothing. Duplicates are listed once."""
    import fsspec

    base = defaults or Drive("")
    out: list[Drive] = []
    seen: set[str] = set()
    for pat in patterns:
        fs, _ = fsspec.core.url_to_fs(pat)
        protocol = fs.protocol if isinstance(fs.protocol, str) else fs.protocol[0]
        prefix = "" if protocol in ("file", "local") else f"{protocol}://"
        if _GLOB.search(pat):
            found = sorted(fs.glob(pat))
            if not found:
                raise UserError(f"{pat}: no file matches")
        else:
            if not fs.exists(pat):
                raise InputFileError(f"drive not found: {pat}")
            found = [fs._strip_protocol(pat)]
        for p in found:
            url = p if "://" in p or not prefix else prefix + p
            if url in seen:
                continue
            seen.add(url)
            out.append(replace(base, path=url, vehicle=base.vehicle or _default_vehicle(url)))
    return out


def _entries(text: str, name: str) -> list[Mapping[str, Any]]:
    """The manifest's rows, each a mapping of KEYS (defaults applied)."""
    if name.lower().endswith(".csv"):
        rows = list(csv.DictReader(io.StringIO(text)))
        return [{k: v for k, v in r.items() if k and v not in (None, "")} for r in rows]
    import yaml

    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputFileError(f"{name}: not YAML: {str(exc).splitlines()[0]}") from None
    defaults: Mapping[str, Any] = {}
    if isinstance(doc, Mapping):
        defaults = doc.get("defaults") or {}
        doc = doc.get("drives")
    if not isinstance(doc, list) or not all(isinstance(e, (Mapping, str)) for e in doc):
        raise InputFileError(f"{name}: a manifest is a list of drives (mappings with 'path'), "
                             "or 'defaults:' and 'drives:'")
    if not isinstance(defaults, Mapping):
        raise InputFileError(f"{name}: 'defaults' must be a mapping")
    return [{**defaults, **({"path": e} if isinstance(e, str) else e)} for e in doc]


def read_manifest(url: str, defaults: Drive | None = None) -> list[Drive]:
    """The drives a manifest lists (YAML, or CSV by its suffix); InputFileError for a malformed one."""
    import fsspec

    base = defaults or Drive("")
    try:
        with fsspec.open(url, "r", encoding="utf-8") as f:
            text = f.read()
    except FileNotFoundError:
        raise InputFileError(f"manifest not found: {url}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{url}: cannot read the manifest: {exc}") from None
    folder = posixpath.dirname(url)
    out: list[Drive] = []
    seen: set[str] = set()
    for n, e in enumerate(_entries(text, url), 1):
        unknown = sorted(set(e) - set(KEYS))
        if unknown:
            raise InputFileError(f"{url}: drive {n}: unknown key(s) {', '.join(map(str, unknown))} "
                                 f"(known: {', '.join(KEYS)})")
        if not e.get("path"):
            raise InputFileError(f"{url}: drive {n}: no 'path'")
        path = str(e["path"])
        if "://" not in path and not posixpath.isabs(path) and folder:
            path = posixpath.join(folder, path)

        def rel(key: str, e: Mapping[str, Any] = e) -> str:
            v = str(e.get(key) or "")
            if key in ("dbc", "signals", "params") and v and "://" not in v and not posixpath.isabs(v) and folder:
                return posixpath.join(folder, v)
            return v

        phi = e.get("phi")
        try:
            phi_v = float(phi) if phi not in (None, "") else base.phi
        except (TypeError, ValueError):
            raise InputFileError(f"{url}: drive {n}: phi must be a number, got {phi!r}") from None
        own_source = any(e.get(k) for k in ("profile", "dbc", "signals"))  # replaces the command line's
        row = Drive("", vehicle=str(e.get("vehicle") or base.vehicle),
                    profile=rel("profile") if own_source else base.profile,
                    dbc=rel("dbc") if own_source else base.dbc, signals=rel("signals") if own_source else base.signals,
                    params=rel("params") or base.params, phi=phi_v)
        for d in expand([path], row):
            if d.path not in seen:
                seen.add(d.path)
                out.append(d)
    return out
