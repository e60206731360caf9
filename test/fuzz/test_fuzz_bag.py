"""Fuzz: truncated, corrupted and emptied bags (mcap, sqlite3, ROS 1) through the bag reader.

Properties: ``BagInput`` raises nothing but UserError, never hangs; what it yields are samples with
finite stamps; every message read is counted as converted or rejected; the samples run through the
Monitor without an exception. SKID_LONG=1 runs longer.
"""

from __future__ import annotations

import math
import os
import shutil
from functools import cache
from pathlib import Path

import pytest
from bounded import bounded
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from skid_monitor.core.params import validate
from skid_monitor.errors import UserError

settings.register_profile("skid_fuzz_bag", max_examples=25, deadline=None, derandomize=True,
                          phases=[Phase.explicit, Phase.reuse, Phase.generate],
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
settings.register_profile("skid_long_bag", max_examples=600, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
PROFILE = settings.get_profile("skid_long_bag" if os.environ.get("SKID_LONG") else "skid_fuzz_bag")
FORMATS = ("mcap", "sqlite3", "ros1")





@cache
def pristine(fmt: str) -> Path:
    """A 2 s input bag of a simulated drive, written once per format."""
    import tempfile

    from skid_monitor.bag.inputbag import write_input_bag
    from skid_monitor.sim.simulator import simulate, standard_steady_bend

    run = simulate(standard_steady_bend())
    d = Path(tempfile.mkdtemp(prefix="skid_fuzz_bag_"))
    return write_input_bag(d / ("drive.bag" if fmt == "ros1" else "drive"), [s for s in run.samples if s.t < 2.0], fmt)


def data_file(bag: Path) -> Path:
    if bag.is_file():
        return bag
    return next(p for p in sorted(bag.iterdir()) if p.name != "metadata.yaml")


def read_all(path: Path):
    """Open, read every sample, run them through a Monitor; return (samples, counts, bag)."""
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.core.monitor import run_offline

    with BagInput(path, validate({})) as bag:
        samples = list(bag.samples())
        counts = bag.counts().as_dict()
        lines = bag.report_lines()
    assert all(isinstance(x, str) for x in lines)
    for s in samples:
        assert math.isfinite(s.t)
    for r in run_offline(samples, {}):
        assert not (r.skid_risk and not r.valid)
    return samples, counts, bag


def check_counts(counts: dict[str, dict[str, int]]) -> None:
    for topic, c in counts.items():
        rejected = sum(v for k, v in c.items() if k.startswith("rejected_"))
        assert c.get("read", 0) == c.get("converted", 0) + rejected, (topic, c)


@pytest.mark.parametrize("fmt", FORMATS)
def test_pristine_bag_reads_completely(fmt):
    samples, counts, bag = read_all(pristine(fmt))
    assert len(samples) > 500 and not bag.truncated
    check_counts(counts)


@PROFILE
@given(fmt=st.sampled_from(FORMATS), data=st.data())
def test_corrupted_bags_only_user_errors(fmt, data, tmp_path_factory):
    src = pristine(fmt)
    dst = tmp_path_factory.mktemp("bag") / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    target = data_file(dst)
    raw = bytearray(target.read_bytes())
    op = data.draw(st.sampled_from(["truncate", "truncate", "flip", "zero_block", "empty", "metadata"]))
    if op == "truncate":
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    elif op == "flip":
        for _ in range(data.draw(st.integers(1, 20))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
    elif op == "zero_block":
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i: i + data.draw(st.integers(1, 4096))] = b"\0" * len(raw[i: i + 4096])
    elif op == "empty":
        raw = bytearray()
    target.write_bytes(bytes(raw))
    if op == "metadata" and dst.is_dir():
        meta = dst / "metadata.yaml"
        text = meta.read_text()
        meta.write_text(text[: data.draw(st.integers(0, len(text)))] + data.draw(st.sampled_from(["", ":", "{", "\t"])))
    with bounded(15.0):
        try:
            _samples, counts, _bag = read_all(dst)
        except UserError as exc:
            assert str(exc)
            return
    check_counts(counts)


def test_empty_and_missing_bags_are_one_user_error(tmp_path):
    with pytest.raises(UserError, match="not found"):
        read_all(tmp_path / "nope")
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(UserError):
        read_all(tmp_path / "empty_dir")
    (tmp_path / "empty.bag").write_bytes(b"")
    with pytest.raises(UserError):
        read_all(tmp_path / "empty.bag")
    (tmp_path / "text.mcap").write_text("not a bag\n")
    with pytest.raises(UserError):
        read_all(tmp_path / "text.mcap")
