"""test/dds_domains.py, the tests' one ROS domain allocator: exclusive leases (an flock per id, the
same as another process holding it), ROS_DOMAIN_ID honoured, a just-released id not handed out
again while another is free, and a clear error when every id is held."""

from __future__ import annotations

import fcntl
import os

import pytest
from dds_domains import DEFAULT_RANGE, DomainError, domain_range, lease


def _hold(lock_dir, domain: int) -> int:
    """An exclusive flock on the id's lock file through its own open file (another holder)."""
    lock_dir.mkdir(exist_ok=True)
    fd = os.open(lock_dir / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def test_range_follows_ros_domain_id():
    assert domain_range({}) == DEFAULT_RANGE
    assert domain_range({"ROS_DOMAIN_ID": "42"}) == (42, 101)
    assert domain_range({"ROS_DOMAIN_ID": " 0 "}) == (0, 101)
    assert domain_range({"ROS_DOMAIN_ID": "220"}) == (220, 232)
    for bad, says in (("150", "outside 0–101 and 215–232"), ("233", "outside"), ("-1", "outside"),
                      ("ten", "not an integer")):
        with pytest.raises(DomainError, match=says):
            domain_range({"ROS_DOMAIN_ID": bad})


def test_leases_are_exclusive_and_skip_ids_another_process_holds(tmp_path):
    env = {"ROS_DOMAIN_ID": "40"}
    other = _hold(tmp_path, 40)
    try:
        a = lease(tmp_path, env)
        b = lease(tmp_path, env)
        assert (a.domain, b.domain) == (41, 42)
        a.release()
        b.release()
    finally:
        os.close(other)
    c = lease(tmp_path, env, cooldown=0.0)
    assert c.domain == 40  # the other holder is gone: its id is free again
    c.release()


def test_a_just_released_id_waits_while_another_is_free(tmp_path):
    env = {"ROS_DOMAIN_ID": "100"}  # ids 100 and 101
    first = lease(tmp_path, env)
    assert first.domain == 100
    first.release()
    second = lease(tmp_path, env)
    assert second.domain == 101  # 100 was released a moment ago
    third = lease(tmp_path, env)
    assert third.domain == 100  # none free but the cooling one: it is taken rather than waiting
    third.release()
    second.release()


def test_every_id_held_is_a_clear_error_after_the_timeout(tmp_path):
    env = {"ROS_DOMAIN_ID": "100"}
    held = [_hold(tmp_path, 100), _hold(tmp_path, 101)]
    try:
        with pytest.raises(DomainError, match=r"every ROS domain 100–101 is held by other test processes"):
            lease(tmp_path, env, timeout=0.3)
    finally:
        for fd in held:
            os.close(fd)
