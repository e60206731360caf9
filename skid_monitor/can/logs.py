"""CAN log files → samples: every format python-can reads, and faster readers for .log, .asc, .csv.

``read_samples(path, decoder)`` yields the samples of a log in file order and counts every frame in
``decoder.acc``. A damaged record (malformed line, truncated file) is counted as
``rejected['unreadable']`` and, where the format allows, reading goes on; a log of which nothing at
all can be read raises UserError. The fast readers (candump .log, Vector .asc, python-can .csv)
skip unmapped ids before converting anything (.asc/.csv: one dict lookup per frame; .log: the
lines of unmapped ids are found and counted per id with numpy, see ``_candump``) and are checked
against python-can's ``LogReader`` in the tests (identical samples and accounting), the .log one
also against reading line by line; ``fast=False`` uses python-can's readers for every format.
"""

from __future__ import annotations

import gc
import math
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from skid_monitor.can.decoder import EXT_FLAG, Decoder
from skid_monitor.core.samples import Sample
from skid_monitor.errors import UserError

SUFFIXES = (".asc", ".blf", ".log", ".trc", ".csv", ".mf4")
_CAN_ERR_FLAG = 0x20000000
_CAN_ERR_BUSERROR = 0x00000080

Progress = Callable[[int], None]  # called with bytes (or frames) done since the last call


def check_log(path: str | Path) -> Path:
    """The log's path, or UserError when it does not exist or its format is unknown."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"log file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UserError(f"{path}: unknown log format {suffix!r} (python-can reads {' '.join(SUFFIXES)})")
    if suffix == ".mf4":
        try:
            import asammdf  # noqa: F401
        except ImportError:
            raise UserError(f"{path}: reading .mf4 needs asammdf (pip install asammdf)") from None
    return path


def read_samples(path: str | Path, decoder: Decoder, *, fast: bool = True,
                 progress: Progress | None = None) -> Iterator[Sample]:
    """Samples of one log (file order). ``fast=False`` forces python-can's LogReader for .log too."""
    path = check_log(path)
    reader = _FAST.get(path.suffix.lower()) if fast else None
    if reader is not None:
        yield from reader(path, decoder, progress)
    else:
        yield from _generic(path, decoder, progress)
    acc = decoder.finish()
    if acc.read == 0 or acc.read == acc.rejected.get("unreadable", 0):
        raise UserError(f"{path}: no CAN frames could be read" + (f" ({acc.notes[0]})" if acc.notes else ""))


def _generic(path: Path, dec: Decoder, progress: Progress | None) -> Iterator[Sample]:
    import can

    acc = dec.acc
    n = 0
    reader = why = None
    hook = sys.unraisablehook
    sys.unraisablehook = _quiet_asammdf(hook)
    try:
        try:
            reader = can.LogReader(str(path))
        except Exception as exc:  # python-can raises format-specific errors on a bad header
            why = _first_line(exc)
        if reader is None:
            gc.collect()  # the half-built reader goes now, its destructor's error unprinted
    finally:
        sys.unraisablehook = hook
    if reader is None:
        raise UserError(f"{path}: cannot open as a CAN log: {why}")
    try:
        with reader:
            it = iter(reader)
            while True:
                try:
                    msg = next(it)
                except StopIteration:
                    break
                except Exception as exc:  # a damaged record ends what this format can read
                    acc.reject(None, "unreadable")
                    acc.notes.append(f"{path.name}: unreadable after frame {acc.read - 1}: {_first_line(exc)}")
                    break
                n += 1
                if progress is not None and n % 4096 == 0:
                    progress(4096)
                out = dec.message(msg)
                if out:
                    yield from out
    except UserError:
        raise
    except Exception as exc:  # errors while closing a truncated file
        acc.notes.append(f"{path.name}: {_first_line(exc)}")


def _quiet_asammdf(hook: Callable[[Any], object]) -> Callable[[Any], object]:
    """An unraisable-exception hook that drops the error of asammdf's ``MDF4.__del__`` on a file it
    could not open (``AttributeError: 'MDF4' object has no attribute '_file'``, printed as a
    traceback after the user's one-line error) and passes everything else to ``hook``."""
    def quiet(u: Any) -> None:
        if not (issubclass(u.exc_type, AttributeError)
                and getattr(u.object, "__module__", "").startswith("asammdf")):
            hook(u)
    return quiet


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _classify(ids: str, dec: Decoder) -> list:
    """Cache entry for the id text of a candump line: [plan | None, key, kind, count]."""
    try:
        can_id = int(ids, 16)
    except ValueError:
        return [None, None, "bad", 0]
    if can_id & _CAN_ERR_FLAG and can_id & _CAN_ERR_BUSERROR:
        return [None, None, "error", 0]
    key = (can_id & 0x1FFFFFFF) | (EXT_FLAG if len(ids) > 3 else 0)
    return [dec.plans.get(key), key, "data", 0]


def _entry(dec: Decoder, ids: str) -> list:
    ent = dec.str_cache.get(ids)
    if ent is None:
        ent = dec.str_cache[ids] = _classify(ids, dec)
    return ent


def _candump(path: Path, dec: Decoder, progress: Progress | None) -> Iterator[Sample]:
    """candump -l/-L lines ``(timestamp) channel id#data`` (python-can's CanutilsLogWriter too).

    Per chunk of whole lines, ``_plain_lines`` finds with numpy the lines of the plain form and
    their id texts; those of unmapped ids are counted per id text in bulk, and only the other lines
    (mapped ids, and anything not plain) go through ``_candump_line``, in file order.
    """
    remote_ids: Counter = Counter()
    for text in _text_chunks(path, progress):
        for line in _python_lines(text, dec):
            out = _candump_line(line, dec, remote_ids)
            if out:
                yield from out
    _fold(dec, dec.str_cache, remote_ids)


def _candump_line(line: str, dec: Decoder, remote_ids: Counter) -> list[Sample] | None:
    """One candump line, counted in ``dec.acc`` (or in the cache entry of its id): its samples or None."""
    acc = dec.acc
    parts = line.split()
    if len(parts) < 3:
        if parts:
            acc.reject(None, "unreadable")
        return None
    frame = parts[2]
    h = frame.find("#")
    if h <= 0:
        acc.reject(None, "unreadable")
        return None
    ent = _entry(dec, frame[:h])
    plan = ent[0]
    if plan is None:
        kind = ent[2]
        if kind == "data":
            if "R" in frame or "r" in frame:
                remote_ids[ent[1]] += 1
            else:
                ent[3] += 1
        elif kind == "error":
            ent[3] += 1
        else:
            acc.reject(None, "unreadable")
        return None
    data_s = frame[h + 1:]
    if data_s[:1] in ("R", "r"):
        remote_ids[ent[1]] += 1
        return None
    if data_s[:1] == "#":  # CAN FD: '##<flags><data>'
        data_s = data_s[2:]
    try:
        t = float(parts[0][1:-1])
        data = bytes.fromhex(data_s)
    except ValueError:
        acc.reject(ent[1], "unreadable")
        return None
    return dec._decode(plan, t, data)


def _python_lines(text: str, dec: Decoder) -> list[str]:
    """The lines of ``text`` (whole lines, each ending in a newline) that need ``_candump_line``, in
    file order; the plain lines of unmapped ids (or of id texts that are not hex) are counted here."""
    b = _ascii(text)
    start, end, plain, ids_at, ids_len = _plain_lines(b)
    acc = dec.acc
    codes = _pack8(b, ids_at[plain], ids_len[plain])
    values, counts = np.unique(codes, return_counts=True)
    mapped = []
    for value, n in zip(values.tolist(), counts.tolist(), strict=True):
        ent = _entry(dec, value.to_bytes(8, "little").rstrip(b"\0").decode("ascii"))
        if ent[0] is not None:
            mapped.append(value)
        elif ent[2] == "bad":  # as acc.reject(None, "unreadable"), n times
            acc.read += n
            acc.rejected["unreadable"] += n
        else:  # unmapped data frames (no 'R' in the frame) and error frames
            ent[3] += n
    slow = ~plain
    if mapped:
        slow[np.flatnonzero(plain)[np.isin(codes, mapped)]] = True
    rows = np.flatnonzero(slow)
    return [text[i:j] for i, j in zip(start[rows].tolist(), end[rows].tolist(), strict=True)]


_MASKS = np.array([(1 << 8 * n) - 1 for n in range(9)], dtype=np.uint64)
_PAD = b"\0" * 8


def _ascii(text: str) -> bytes:
    """``text`` as bytes of the same length; a replaced (non-ASCII) byte becomes NUL, a control character."""
    return (text if text.isascii() else text.replace("\ufffd", "\0")).encode("ascii")


def _plain_lines(b: bytes) -> tuple[np.ndarray, ...]:
    """Per line of ``b`` (whole lines, each ending in a newline): start and end offsets, whether it is
    plain, and where its id text starts and how long it is (meaningful for plain lines only).

    A line is plain when, looking only at its special characters (whitespace, control characters,
    ``! " # R r``), it starts ``<tok> <tok> <id>#`` with one space between non-empty tokens, the id
    has 1 to 8 characters and the frame's next special character after the ``#`` (or after one more
    ``#``, CAN FD) is a space or the line end. Then ``line.split()[2]`` is that frame, its text
    before the first ``#`` is the id, and it holds no ``R``/``r``: ``_candump_line`` would only add
    one to the id's count (or reject the line as unreadable, for an id that is not hex), which is
    what ``_python_lines`` does in bulk. Anything else is not plain and is read line by line.
    """
    n = len(b)
    v = np.frombuffer(b, np.uint8)
    pos = np.flatnonzero((v <= 35) | ((v | 32) == 114))  # offsets of the special characters
    sym = v[pos]
    eol = np.flatnonzero(sym == 10)  # index in pos of each line's newline
    first = np.zeros(len(eol), np.intp)  # index in pos of each line's first special character
    first[1:] = eol[:-1] + 1
    end = pos[eol]
    start = np.zeros(len(eol), np.intp)
    start[1:] = end[:-1] + 1
    pos = np.concatenate((pos, np.full(4, n)))  # so that first + 4 is an index for every line
    sym = np.concatenate((sym, np.full(4, 10, np.uint8)))
    sp1, sp2, hash_at = pos[first], pos[first + 1], pos[first + 2]
    after, after2 = sym[first + 3], sym[first + 4]
    ids_len = hash_at - sp2 - 1
    frame_end = (after == 32) | (after == 10) | ((after == 35) & ((after2 == 32) | (after2 == 10)))
    plain = ((sym[first] == 32) & (sym[first + 1] == 32) & (sym[first + 2] == 35) & frame_end
             & (sp1 > start) & (sp2 > sp1 + 1) & (ids_len >= 1) & (ids_len <= 8))
    return start, end, plain, sp2 + 1, ids_len


def _pack8(b: bytes, at: np.ndarray, length: np.ndarray) -> np.ndarray:
    """The texts ``b[at:at + length]`` (1 to 8 bytes, none NUL) as little-endian uint64 values."""
    windows = np.lib.stride_tricks.sliding_window_view(np.frombuffer(b + _PAD, np.uint8), 8)
    return windows[at].view("<u8")[:, 0] & _MASKS[length]


def _fold(dec: Decoder, cache: dict, remote_ids: Counter) -> None:
    """Add the per-id counters kept in a fast reader's cache to the accounting."""
    acc = dec.acc
    for ent in cache.values():
        n = ent[3]
        if not n:
            continue
        ent[3] = 0
        acc.read += n
        if ent[2] == "error":
            acc.error_frames += n
        else:
            acc.ignored += n
            acc.per_id.setdefault(ent[1], Counter())["ignored"] += n
    for key, n in remote_ids.items():
        acc.read += n
        acc.remote_frames += n
        acc.per_id.setdefault(key, Counter())["remote"] += n


def _text_chunks(path: Path, progress: Progress | None) -> Iterator[str]:
    """The file's text in chunks of about 1 MB of whole lines, each ending in a newline (one is added
    to a truncated last line), reporting bytes read to ``progress``; newlines as ``_lines`` reads them."""
    f = _open_text(path)
    last = 0
    rest: list[str] = []
    with f:
        while True:
            block = f.read(1 << 20)
            if progress is not None:
                pos = f.buffer.tell()
                progress(pos - last)
                last = pos
            if not block:
                if rest:
                    yield "".join(rest) + "\n"
                return
            cut = block.rfind("\n") + 1
            if cut == 0:  # no line end in this block (a very long line)
                rest.append(block)
                continue
            rest.append(block[:cut])
            yield "".join(rest)
            rest = [block[cut:]] if cut < len(block) else []


def _open_text(path: Path) -> Any:
    try:
        return open(path, encoding="ascii", errors="replace")
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc}") from None


def _lines(path: Path, progress: Progress | None) -> Iterator[list[str]]:
    """The file's lines in chunks of about 1 MB, reporting bytes read to ``progress``."""
    f = _open_text(path)
    last = 0
    with f:
        while True:
            lines = f.readlines(1 << 20)
            if not lines:
                return
            if progress is not None:
                pos = f.buffer.tell()
                progress(pos - last)
                last = pos
            yield lines


def _asc(path: Path, dec: Decoder, progress: Progress | None) -> Iterator[Sample]:
    """Vector ASC as python-can's ASCReader reads it (relative timestamps, header via python-can)."""
    import can
    from can.util import dlc2len

    cache: dict[str, list] = {}
    remote_ids: Counter = Counter()
    try:
        f = open(path, encoding="ascii", errors="replace")  # noqa: SIM115 (closed by the with below)
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc}") from None
    with f:
        # python-can's header parser and CAN FD line parser on the same file object: identical results
        helper = can.ASCReader(f)
        helper._extract_header()
        base = helper._converted_base
        start = helper.start_time
        yield from _asc_lines(f, dec, helper, base, start, cache, remote_ids, dlc2len)
    if progress is not None:
        progress(path.stat().st_size)
    _fold(dec, cache, remote_ids)


def _asc_lines(f: Any, dec: Decoder, helper: Any, base: int, start: float, cache: dict, remote_ids: Counter,
               dlc2len: Callable[[int], int]) -> Iterator[Sample]:
    acc = dec.acc
    plans = dec.plans
    for line in f:
        parts = line.split(None, 4)
        if len(parts) < 3 or not parts[0][:1].isdigit():
            continue  # Begin/End Triggerblock, comments (relative stamps: start_time stays 0)
        ch = parts[1]
        if ch == "CANFD":
            try:
                msg = helper._process_fd_can_frame(line.strip().split(None, 2)[2],
                                                   {"timestamp": float(parts[0]) + start, "is_fd": True})
            except (ValueError, IndexError):
                acc.reject(None, "unreadable")
                continue
            out = dec.message(msg)
            if out:
                yield from out
            continue
        if not ch.isdigit():
            continue  # statistics, J1939 TP and other events
        ids = parts[2]
        if ids[:10].lower() == "errorframe":
            acc.read += 1
            acc.error_frames += 1
            continue
        if len(parts) < 5 or parts[3] not in ("Rx", "Tx", "rx", "tx", "RX", "TX"):
            continue  # not a frame line (python-can's ASC_MESSAGE_REGEX)
        ent = cache.get(ids)
        if ent is None:
            try:
                can_id = int(ids[:-1], base) if ids[-1:] in ("x", "X") else int(ids, base)
                key = (can_id | EXT_FLAG) if ids[-1:] in ("x", "X") else can_id
                ent = cache[ids] = [plans.get(key), key, "data", 0]
            except ValueError:  # python-can's reader stops here; this one counts it and goes on
                acc.reject(None, "unreadable")
                continue
        rest = parts[4]
        if rest[:1] in ("r", "R"):
            remote_ids[ent[1]] += 1
            continue
        plan = ent[0]
        if plan is None:
            ent[3] += 1
            continue
        try:
            t = float(parts[0]) + start
            fields = rest.split(None, 2)
            n = min(8, dlc2len(int(fields[1], base)))
            tokens = fields[2].split()[:n] if len(fields) > 2 else []
            data = bytes.fromhex("".join(tokens)) if base == 16 else bytes(int(b, 10) for b in tokens)
        except (ValueError, IndexError):
            acc.reject(ent[1], "unreadable")
            continue
        out = dec._decode(plan, t, data)
        if out:
            yield from out


def _csv(path: Path, dec: Decoder, progress: Progress | None) -> Iterator[Sample]:
    """python-can's CSV format: timestamp,arbitration_id,extended,remote,error,dlc,data(base64)."""
    from binascii import Error as B64Error
    from binascii import a2b_base64

    acc = dec.acc
    plans = dec.plans
    cache: dict[str, list] = {}
    remote_ids: Counter = Counter()
    first = True
    for lines in _lines(path, progress):
        if first:
            lines = lines[1:]  # the header line
            first = False
        for line in lines:
            f = line.split(",")
            if len(f) != 7:
                if line.strip():
                    acc.reject(None, "unreadable")
                continue
            if f[4] == "1":
                acc.read += 1
                acc.error_frames += 1
                continue
            idk = f[1] + f[2]
            ent = cache.get(idk)
            if ent is None:
                try:
                    can_id = int(f[1], 16)
                except ValueError:
                    acc.reject(None, "unreadable")
                    continue
                key = (can_id | EXT_FLAG) if f[2] == "1" else can_id
                ent = cache[idk] = [plans.get(key), key, "data", 0]
            if f[3] == "1":
                remote_ids[ent[1]] += 1
                continue
            plan = ent[0]
            if plan is None:
                ent[3] += 1
                continue
            try:
                t = float(f[0])
                data = a2b_base64(f[6])
            except (ValueError, B64Error):
                acc.reject(ent[1], "unreadable")
                continue
            out = dec._decode(plan, t, data)
            if out:
                yield from out
    _fold(dec, cache, remote_ids)


_FAST = {".log": _candump, ".asc": _asc, ".csv": _csv}


def time_span(samples: list[Sample]) -> float:
    """Seconds between the first and the last finite sample stamp (0 for fewer than two)."""
    ts = [s.t for s in samples if math.isfinite(s.t)]
    return max(ts) - min(ts) if len(ts) > 1 else 0.0


def frames_of(path: str | Path) -> list[Any]:
    """All python-can Messages of a log (python-can's LogReader; for tests and tools)."""
    import can

    with can.LogReader(str(path)) as reader:
        return list(reader)
