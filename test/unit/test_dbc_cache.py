"""The parsed-DBC cache on disk (skid_monitor.can.dbc_cache): used, refreshed, rebuilt, and the
same decoding as cantools."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from skid_monitor.can import dbc_cache, profiles
from skid_monitor.can.decoder import Decoder
from skid_monitor.can.profiles import load_profile, opendbc_dir
from skid_monitor.core.params import defaults

BMW_DBC = "bmw_e9x_e8x.dbc"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private cache directory, and no layout or database cached in this process."""
    where = tmp_path / "cache"
    monkeypatch.setenv(dbc_cache.CACHE_ENV, str(where))
    dbc_cache._load.cache_clear()
    profiles._load_dbc_cached.cache_clear()
    yield where
    dbc_cache._load.cache_clear()
    profiles._load_dbc_cached.cache_clear()


@pytest.fixture
def dbc(tmp_path) -> Path:
    path = tmp_path / "car.dbc"
    shutil.copy(opendbc_dir() / BMW_DBC, path)
    return path


def _no_cantools(monkeypatch):
    """Make parsing a DBC fail: what still loads comes from the disk cache."""
    def refuse(_spec):
        raise AssertionError("the DBC was parsed although the cache holds it")
    monkeypatch.setattr(profiles, "load_dbc", refuse)


def _wheel_fl_scale(layout) -> float:
    return layout.get_message_by_name("WheelSpeeds").get_signal_by_name("Wheel_FL").scale


def test_the_cache_is_used_and_refreshed_when_the_dbc_changes(cache, dbc, monkeypatch):
    first = dbc_cache.load_layout(dbc)
    entries = sorted(cache.glob("dbc-*.json"))
    assert len(entries) == 1
    scale = _wheel_fl_scale(first)

    dbc_cache._load.cache_clear()  # a new process: only the disk cache is left
    with monkeypatch.context() as m:
        _no_cantools(m)
        again = dbc_cache.load_layout(dbc)
    assert again == first and sorted(cache.glob("dbc-*.json")) == entries

    # the file changes (the wheel speed scale doubled): a new entry, with the new scale
    text = dbc.read_text(encoding="latin-1")
    line = next(ln for ln in text.splitlines() if "SG_ Wheel_FL " in ln)
    old = line.split("(", 1)[1].split(",", 1)[0]
    dbc.write_text(text.replace(line, line.replace(f"({old},", f"({float(old) * 2!r},")), encoding="latin-1")
    dbc_cache._load.cache_clear()
    changed = dbc_cache.load_layout(dbc)
    assert _wheel_fl_scale(changed) == pytest.approx(2 * scale)
    assert len(list(cache.glob("dbc-*.json"))) == 2


def test_a_corrupt_entry_is_ignored_and_rebuilt(cache, dbc):
    good = dbc_cache.load_layout(dbc)
    (entry,) = cache.glob("dbc-*.json")
    for damage in (b"", b"{not json", json.dumps({"format": dbc_cache.FORMAT, "messages": [[1, 2]]}).encode()):
        entry.write_bytes(damage)
        dbc_cache._load.cache_clear()
        assert dbc_cache.load_layout(dbc) == good
        assert dbc_cache.DbcLayout.from_json(json.loads(entry.read_bytes())) == good  # rewritten whole


def test_an_unwritable_cache_falls_back_to_a_private_temporary_directory(tmp_path, dbc, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    monkeypatch.setenv(dbc_cache.CACHE_ENV, str(blocker / "cache"))  # cannot be created
    monkeypatch.setattr(dbc_cache.tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    dbc_cache._load.cache_clear()
    where = dbc_cache.cache_dir()
    assert where is not None and where.parent == tmp_path / "tmp"
    assert dbc_cache.load_layout(dbc).get_message_by_name("WheelSpeeds").frame_id == 0xCE
    assert list(where.glob("dbc-*.json"))
    monkeypatch.setenv(dbc_cache.CACHE_ENV, "off")
    assert dbc_cache.cache_dir() is None


@pytest.mark.parametrize("profile", ["toyota", "bmw_e9x"])
def test_the_cached_layout_decodes_as_cantools_on_every_mapped_message(cache, profile):
    """A decoder built on the layout read back from disk gives the physical values cantools gives."""
    import random

    smap = load_profile(profile)
    path = profiles.resolve_dbc(smap.dbc)
    db = profiles.load_dbc(path)
    dbc_cache.load_layout(path)
    dbc_cache._load.cache_clear()
    layout = dbc_cache.load_layout(path)  # from the JSON entry
    assert layout.messages[0].source == path and layout.messages[0]._full is None
    params = {**defaults(), **(smap.params or {})}
    dec = Decoder(layout, smap, params)
    rng = random.Random(3)
    for key, plan in dec.plans.items():
        assert not plan.fallback
        for _ in range(50):
            data = bytes(rng.getrandbits(8) for _ in range(plan.length))
            ref = db.decode_message(key, data, decode_choices=False)
            got = dec.physical(key, data)
            assert got == pytest.approx({k: ref[k] for k in got})
    # the reference path (every frame through cantools) loads the full message from the same file
    ref_dec = Decoder(layout, smap, params, fast=False)
    assert all(type(p.message).__module__.startswith("cantools") for p in ref_dec.plans.values())
