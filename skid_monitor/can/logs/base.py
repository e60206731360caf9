"""The base of the log readers, and the reader of every format through python-can.

A reader turns one log file into monitor samples (file order) and counts every frame in its
decoder's :class:`~skid_monitor.can.decoder.Accounting`. A damaged record (malformed line, cut-off
file) is one ``rejected['unreadable']``; python-can's readers stop there, what came before is kept;
our text readers (:class:`TextLogReader`: candump, ASC, CSV) count the damaged line and read on.
"""

from __future__ import annotations

import gc
import sys
from collections import Counter
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass
from io import BufferedReader, TextIOWrapper
from pathlib import Path
from typing import Any, ClassVar

from skid_monitor.can.decoder import Decoder, Plan
from skid_monitor.core.samples import Sample
from skid_monitor.errors import InputFileError

Progress = Callable[[int], None]  # called with the bytes (or frames) done since the last call


class LogFileReader:
    """One CAN log file → samples. A subclass names its format's ``suffix`` (a class keyword) and
    implements :meth:`samples`.

    ``reference``: the reader the tests hold this one to (same samples, same accounting), None
    for a reader that is python-can's own.
    """

    suffix: ClassVar[str] = ""
    reference: ClassVar[type[LogFileReader] | None] = None

    def __init_subclass__(cls, suffix: str = "", **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if suffix:
            cls.suffix = suffix

    def __init__(self, path: Path, decoder: Decoder, progress: Progress | None = None) -> None:
        self.path = path
        self.decoder = decoder
        self.progress = progress

    @classmethod
    def check(cls, path: Path) -> None:
        """InputFileError when this format cannot be read here (a missing optional package)."""

    def samples(self) -> Iterator[Sample]:
        """The log's samples in file order; every frame read is counted in ``decoder.acc``."""
        raise NotImplementedError


class PythonCanReader(LogFileReader):
    """A format read by python-can's reader class ``python_can`` (a class keyword: its name in ``can``)."""

    python_can: ClassVar[str] = ""

    def __init_subclass__(cls, python_can: str = "", **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if python_can:
            cls.python_can = python_can

    def open(self) -> Any:
        """python-can's reader on the file; InputFileError when it refuses the file (bad header)."""
        import can

        try:
            return getattr(can, self.python_can)(str(self.path))
        except Exception as exc:  # python-can raises format-specific errors on a bad header
            why = first_line(exc)
        raise InputFileError(f"{self.path}: cannot open as a CAN log: {why}")

    def samples(self) -> Iterator[Sample]:
        dec, progress, name = self.decoder, self.progress, self.path.name
        acc = dec.acc
        n = 0
        reader = self.open()
        try:
            with reader:
                it = iter(reader)
                while True:
                    try:
                        msg = next(it)
                    except StopIteration:
                        break
                    except Exception as exc:  # python-can's parsers: a damaged record ends what is readable
                        acc.reject(None, "unreadable")
                        acc.notes.append(f"{name}: unreadable after frame {acc.read - 1}: {first_line(exc)}")
                        break
                    n += 1
                    if progress is not None and n % 4096 == 0:
                        progress(4096)
                    out = dec.message(msg)
                    if out:
                        yield from out
        except InputFileError:
            raise
        except Exception as exc:  # python-can's readers, closing a cut-off file
            acc.notes.append(f"{name}: {first_line(exc)}")


@dataclass(slots=True)
class IdCount:
    """What one id text of a text log stands for, and how many of its frames wait to be counted."""

    plan: Plan | None  # the mapped message of a data frame, else None (unmapped id, not a data frame)
    kind: str  # 'data', 'remote' (a remote frame), 'error' (a bus-error frame) or 'bad' (not an id)
    key: int = 0  # frame key (``decoder.frame_key``) of a 'data' or 'remote' id
    count: int = 0  # frames of it not yet in the accounting (unmapped data, remote, error, bad)


class TextLogReader(LogFileReader):
    """A text log read by our own code: a damaged line is counted and reading goes on; the frames of
    unmapped ids (and remote frames) are counted per id text, added to the accounting by :meth:`fold`.

    ``reference``: python-can's reader of the same format, which the tests hold this one to.
    """

    def __init__(self, path: Path, decoder: Decoder, progress: Progress | None = None) -> None:
        super().__init__(path, decoder, progress)
        self._ids: dict[Hashable, IdCount] = {}  # id text (and frame flags) → its entry
        self._remote: Counter[int] = Counter()  # remote frames per frame key, not yet counted

    def decoded(self, plan: Plan, frame: tuple[float, bytes] | None) -> list[Sample]:
        """The samples of one frame of a mapped id (``frame``: stamp in s and payload), none when it is
        rejected; a frame whose text could not be read (``frame`` None) is one ``rejected['unreadable']``."""
        if frame is None:
            self.decoder.acc.reject(plan.key, "unreadable")
            return []
        return self.decoder.decode(plan, *frame) or []

    def fold(self) -> None:
        """Add the counts kept per id text and the remote frames to the accounting."""
        acc = self.decoder.acc
        for ent in self._ids.values():
            n = ent.count
            if not n:
                continue
            ent.count = 0
            acc.read += n
            if ent.kind == "error":
                acc.error_frames += n
            elif ent.kind == "bad":
                acc.rejected["unreadable"] += n
            elif ent.kind == "remote":
                acc.remote_frames += n
                acc.per_id.setdefault(ent.key, Counter())["remote"] += n
            else:
                acc.ignored += n
                acc.per_id.setdefault(ent.key, Counter())["ignored"] += n
        for key, n in self._remote.items():
            acc.read += n
            acc.remote_frames += n
            acc.per_id.setdefault(key, Counter())["remote"] += n
        self._remote.clear()


def open_text(path: Path) -> tuple[BufferedReader, TextIOWrapper]:
    """The log as a binary file and as ASCII text on it (other bytes replaced, newlines as text mode
    reads them); InputFileError when it cannot be opened."""
    try:
        raw = open(path, "rb")  # noqa: SIM115 (closed with the text file on it)
    except OSError as exc:
        raise InputFileError(f"cannot read {path}: {exc}") from None
    return raw, TextIOWrapper(raw, encoding="ascii", errors="replace")


class QuietDestructorReader(PythonCanReader):
    """A python-can reader whose half-built object, when the file is refused, must go silently.

    asammdf's ``MDF4.__del__`` on a file it could not open raises ``AttributeError: 'MDF4' object
    has no attribute '_file'``, which Python prints as a traceback after the user's one-line error.
    """

    def open(self) -> Any:
        hook = sys.unraisablehook
        sys.unraisablehook = _quiet_asammdf(hook)
        try:
            return super().open()
        except InputFileError:
            gc.collect()  # the half-built reader goes now, its destructor's error unprinted
            raise
        finally:
            sys.unraisablehook = hook


def _quiet_asammdf(hook: Callable[[Any], object]) -> Callable[[Any], object]:
    """An unraisable-exception hook that drops asammdf's destructor errors, passes the rest to ``hook``."""
    def quiet(u: Any) -> None:
        if not (issubclass(u.exc_type, AttributeError)
                and getattr(u.object, "__module__", "").startswith("asammdf")):
            hook(u)
    return quiet


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
