"""The drive pipeline hands its sinks whole batches of cycles (``write_batch``): the files are those of
the cycle-by-cycle path, whatever the drive's length against the batch; a Ctrl-C before, inside or
between batches closes every sink with every counted cycle; an empty drive writes empty files."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from skid_monitor.bag.reader import BagInput
from skid_monitor.bag.replay import OutputBagSink, replay_bag
from skid_monitor.io.batches import WRITE_BATCH
from skid_monitor.io.drive import EventSink, ResultsSink, TableSink, run_drive
from skid_monitor.io.param_files import load_params_file
from skid_monitor.io.table import read_csv

DATA = Path(__file__).resolve().parents[2] / "skid_monitor" / "data"
BAG = DATA / "sample_drive.mcap"


@pytest.fixture(scope="module")
def params():
    return load_params_file(DATA / "sample_drive.yaml")


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _skid_states(bag: Path) -> list[int]:
    """The stamps (ns) of the output bag's skid_state messages, read back with rosbags."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/skid_state"]
        return [reader.deserialize(raw, c.msgtype).header.stamp.sec * 10**9
                + reader.deserialize(raw, c.msgtype).header.stamp.nanosec
                for c, _, raw in reader.messages(connections=conns)]


def test_batched_replay_writes_the_files_of_the_cycle_by_cycle_replay(params, tmp_path):
    """The bundled drive (2801 cycles: 10 batches and 241) batch by batch and cycle by cycle (an
    ``on_result`` makes the pipeline go cycle by cycle): result.csv and the output bag byte for byte."""
    seen = []
    batched = replay_bag(BAG, tmp_path / "batched", params, plot=False, progress=False)
    cycles = replay_bag(BAG, tmp_path / "cycles", params, plot=False, progress=False, on_result=seen.append)
    assert batched.cycles == cycles.cycles == len(seen) and batched.cycles % WRITE_BATCH != 0
    assert batched.cycles > 2 * WRITE_BATCH
    # the bag's own name is inside its files: compare the files of bags of the same name
    assert _files(tmp_path / "batched") == _files(tmp_path / "cycles")
    assert len(read_csv(tmp_path / "batched" / "result.csv")) == batched.cycles
    assert len(_skid_states(tmp_path / "batched" / "output_bag")) == batched.cycles
    assert (batched.t_first, batched.t_last) == (seen[0].t, seen[-1].t)


class _Counting:
    """A sink that takes batches and counts the cycles it got; ``signal_at``: sends itself SIGINT
    inside its write of that batch (1-based), as a Ctrl-C landing while the sinks write."""

    def __init__(self, signal_at: int = 0) -> None:
        self.files, self.notes = {}, []
        self.cycles, self.batches, self.closed = 0, 0, None
        self.signal_at = signal_at

    def write(self, r) -> None:
        self.cycles += 1

    def write_batch(self, results) -> None:
        self.batches += 1
        if self.batches == self.signal_at:
            os.kill(os.getpid(), signal.SIGINT)
        self.cycles += len(results)

    def close(self, interrupted: bool) -> None:
        self.closed = interrupted


class _StopAfter:
    """BagInput whose samples stop with a Ctrl-C after ``n`` samples."""

    def __init__(self, source, n: int) -> None:
        self._source, self._n = source, n

    def __getattr__(self, name):
        return getattr(self._source, name)

    def samples(self):
        for i, s in enumerate(self._source.samples()):
            if i == self._n:
                raise KeyboardInterrupt
            yield s


def _sinks(out: Path, params, first: _Counting):
    return [first, TableSink(out / "result.csv"), OutputBagSink(out / "output_bag", params, lazy=True),
            EventSink(), ResultsSink()]


@pytest.mark.parametrize("where", ["reading", "writing"])
def test_ctrl_c_mid_drive_closes_every_sink_with_every_counted_cycle(params, tmp_path, where):
    """Ctrl-C while the samples are read (in the middle of a batch's cycles) or while the sinks write
    the 3rd batch: every sink is closed as interrupted and holds exactly the report's cycles, the
    CSV's rows and the output bag's cycles (valid, read back) among them."""
    out = tmp_path / where
    out.mkdir()
    counting = _Counting(signal_at=3 if where == "writing" else 0)
    with BagInput(BAG, params) as bag:
        source = _StopAfter(bag, 2000) if where == "reading" else bag
        sinks = _sinks(out, params, counting)
        report = run_drive(source, sinks)
    assert report.interrupted and counting.closed is True
    n = report.cycles
    if where == "writing":
        assert n == 3 * WRITE_BATCH  # the batch being written when the signal came is written whole
    else:
        assert 0 < n < 1000 and n % WRITE_BATCH != 0  # the cycles of the samples read, not a whole batch
    assert counting.cycles == len(sinks[4].results) == n
    assert len(read_csv(out / "result.csv")) == n
    assert len(_skid_states(out / "output_bag")) == n
    assert report.t_last == sinks[4].results[-1].t


def test_empty_drive_writes_a_header_and_no_bag(params, tmp_path):
    """A drive that gives no cycle: no batch reaches the sinks, the CSV is its header alone, the
    lazy output bag is not written, the report counts 0 cycles and is not interrupted."""
    counting = _Counting()
    with BagInput(BAG, params) as bag:
        sinks = _sinks(tmp_path, params, counting)
        report = run_drive(_Empty(bag), sinks)
    assert not report.interrupted and report.cycles == 0 and counting.batches == 0
    assert counting.closed is False
    assert (tmp_path / "result.csv").read_text(encoding="utf-8").count("\n") == 1
    assert not (tmp_path / "output_bag").exists() and sinks[2].files == {}


class _Empty(_StopAfter):
    def __init__(self, source) -> None:
        super().__init__(source, 0)

    def samples(self):
        return iter(())
