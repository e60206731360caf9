"""The replay's own read of an mcap bag's chunks (``bag.reader.mcap_messages``) yields what rosbags'
``messages()`` yields — the same connections, record times and bytes, in the same order — for a bare
.mcap file and a bag folder, zstd and uncompressed chunks, one chunk or many; where it does not know
the storage (sqlite3, a salvaged file) it stands aside and rosbags reads."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from skid_monitor.bag.inputbag import write_input_bag
from skid_monitor.bag.reader import BagInput, mcap_messages
from skid_monitor.io.param_files import load_params_file

DATA = Path(__file__).resolve().parents[2] / "skid_monitor" / "data"


@pytest.fixture(scope="module")
def samples():
    """A simulated drive long enough for several 1 MiB chunks (the simulated drive 8 times in a row)."""
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    span = run.samples[-1].t - run.samples[0].t + 0.01
    return [replace(s, t=s.t + 1_767_225_600.0 + k * span) for k in range(8) for s in run.samples]


def _both(bag: Path, topics: set[str] | None = None) -> tuple[list, list | None, int]:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        ref = [(c.topic, c.id, t, bytes(d)) for c, t, d in reader.messages(connections=conns)]
        it = mcap_messages(conns)
        got = None if it is None else [(c.topic, c.id, t, bytes(d)) for c, t, d in it]
        chunks = len(getattr(reader.readers[0].storage, "chunks", ())) or \
            sum(len(getattr(s, "chunks", ())) for s in getattr(reader.readers[0].storage, "storages", ()))
    return ref, got, chunks


def test_the_bundled_mcap_file_reads_as_rosbags_reads_it():
    ref, got, _ = _both(DATA / "sample_drive.mcap")
    assert got is not None and len(ref) == 7281 and got == ref
    ref, got, _ = _both(DATA / "sample_drive.mcap", {"/imu", "/steering_angle"})  # some topics only
    assert got is not None and got == ref and {t for t, *_ in got} == {"/imu", "/steering_angle"}


@pytest.mark.parametrize("compress", [False, True])
def test_a_bag_folder_of_many_chunks_reads_as_rosbags_reads_it(samples, tmp_path, compress):
    bag = write_input_bag(tmp_path / "bag", samples, "mcap", compress=compress)
    ref, got, chunks = _both(bag)
    assert chunks > 2, "the bag must have several chunks"
    assert got is not None and len(got) == len(ref) > 1000 and got == ref


def test_replay_reads_the_same_samples_and_counts_as_through_rosbags(samples, tmp_path):
    """BagInput with the fast reads (the default) and without (``fast=False``: rosbags alone)."""
    params = load_params_file(DATA / "sample_drive.yaml")
    bag = write_input_bag(tmp_path / "bag", samples, "mcap", compress=True)
    out = {}
    for fast in (True, False):
        with BagInput(bag, params, fast=fast) as source:
            out[fast] = (list(source.samples()), source.report_lines())
    assert out[True] == out[False] and len(out[True][0]) > 1000


def test_other_storages_are_left_to_rosbags(samples, tmp_path):
    """sqlite3 and a truncated mcap (read by the salvage reader): ``mcap_messages`` stands aside."""
    bag = write_input_bag(tmp_path / "db", samples[:2000], "sqlite3")
    _, got, _ = _both(bag)
    assert got is None
    from skid_monitor.bag.salvage import SalvageReader

    src = write_input_bag(tmp_path / "m", samples[:4000], "mcap")
    mcap = next(src.glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    shutil.copyfile(mcap, cut)
    with open(cut, "r+b") as f:
        f.truncate(mcap.stat().st_size * 2 // 3)
    reader = SalvageReader([cut])
    conns = [c for info in reader.topics.values() for c in info.connections]
    assert conns and mcap_messages(conns) is None
