"""The base of the log readers, and the reader of every format through python-can.

A reader turns one log file into monitor samples (file order) and counts every frame in its
decoder's :class:`~skid_monitor.can.decoder.Accounting`. A damaged record (malformed line, cut-off
file) is one ``rejected['unreadable']``; python-can's readers stop there, what came before is kept.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, ClassVar

from skid_monitor.can.decoder import Decoder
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
