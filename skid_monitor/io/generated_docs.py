"""Markdown documents written by commands (docs/RESULTS.md, docs/BENCHMARKS.md), never by hand.

A document is a title, one paragraph saying how it is made, and sections, each between the markers
``<!-- generated: KEY -->`` and ``<!-- end generated: KEY -->``. A command rewrites its own section
whole (or appends it) and leaves the others as they are; each section starts with the command that
wrote it, the machine (CPU model from /proc/cpuinfo, cores, Python, OS) and the date, once.
"""

from __future__ import annotations

import os
import platform
import re
import sys
import time
from importlib import metadata
from pathlib import Path

from skid_monitor.errors import OutputError

BEGIN = "<!-- generated: {key} -->"
END = "<!-- end generated: {key} -->"
INTRO = ("Every section below is written by the command it names, which replaces that section and "
         "leaves the others; rerun the command to regenerate it. Nothing here is typed by hand. "
         "Earlier versions are in this file's git history.")


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (platform's processor or machine where there is none)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> str:
    """One line: CPU model, cores, Python version, OS and architecture."""
    return (f"{cpu_model()}, {os.cpu_count()} cores, Python {sys.version.split()[0]}, "
            f"{platform.system()} {platform.machine()}")


def versions(distributions: tuple[str, ...]) -> str:
    """'name version, ...' of installed distributions ('name not installed' where absent)."""
    out = []
    for dist in distributions:
        try:
            out.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            out.append(f"{dist} not installed")
    return ", ".join(out)


def today() -> str:
    """The UTC date, YYYY-MM-DD."""
    return time.strftime("%Y-%m-%d", time.gmtime())


def header(command: str, packages: str, how: str) -> list[str]:
    """A section's first lines: the command, the machine and date, the packages, and ``how`` (what
    the figures depend on: timing or not, the machine's load)."""
    return [f"Written by `{command}` on {today()} (UTC).", "",
            f"- machine: {machine()}", f"- packages: {packages}", f"- {how}"]


def _file_title(text: str) -> str | None:
    m = re.match(r"# (.+)\n", text)
    return m.group(1) if m else None


def replace_section(text: str, key: str, body: str) -> str:
    """``text`` with the section ``key`` replaced by ``body`` (appended when absent)."""
    begin, end = BEGIN.format(key=key), END.format(key=key)
    block = f"{begin}\n{body.strip()}\n{end}\n"
    i = text.find(begin)
    if i >= 0:
        j = text.find(end, i)
        if j < 0:
            raise OutputError(f"section {key!r} has a begin marker but no end marker ({end})")
        rest = text[j + len(end):].lstrip("\n")
        return text[:i] + block + ("\n" + rest if rest else "")
    return text.rstrip("\n") + "\n\n" + block


def _read(path: Path) -> str:
    """The document's text ('' when absent); OutputError when it is unreadable or not a generated one."""
    try:
        text = path.read_text(encoding="utf-8") if path.exists() else ""
    except (OSError, UnicodeDecodeError) as exc:
        raise OutputError(f"cannot read {path}: {exc}") from None
    if text.strip() and _file_title(text) is None:
        raise OutputError(f"{path} exists and is not a generated document (no '# title' line): not overwritten")
    return text


def check_writable(path: str | Path) -> None:
    """Before a long run: OutputError (one line) when ``path`` could not be written as a document."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path} is a directory, not a Markdown file")
    _read(path)
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write {path}: no directory {parent}")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise OutputError(f"cannot write {path}: permission denied")


def write_section(path: str | Path, title: str, key: str, body: str) -> Path:
    """Write section ``key`` of the document ``path`` (created with ``title`` and INTRO if absent);
    written to a temporary file and renamed into place. OutputError (one line) when it cannot be."""
    path = Path(path)
    text = _read(path) or f"# {title}\n\n{INTRO}\n"
    new = replace_section(text, key, body)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(new, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def md_cell(text: object) -> str:
    """A Markdown table cell: '|' escaped, newlines as spaces."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def md_table(head: list[str], rows: list[list[str]], right: set[int] | None = None) -> list[str]:
    """A GitHub Markdown table; columns in ``right`` right-aligned."""
    right = right or set()
    out = ["| " + " | ".join(md_cell(h) for h in head) + " |",
           "|" + "|".join(" ---: " if i in right else " --- " for i in range(len(head))) + "|"]
    out += ["| " + " | ".join(md_cell(c) for c in row) + " |" for row in rows]
    return out
