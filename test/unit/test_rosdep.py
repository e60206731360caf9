"""``rosdep install --from-paths . --ignore-src`` can succeed: every dependency key of package.xml
resolves on each distro, held against rosdistro's own data (``../shared/data/rosdep/``: base.yaml,
python.yaml and each distro's released packages), without a network.

A key resolves when it is a top-level key of base.yaml or python.yaml, or a package released in
the distro's distribution.yaml. An ``exec_depend`` that is not released on a distro must carry a
``condition`` that excludes that distro (``condition="$ROS_DISTRO != humble"``).
"""

from __future__ import annotations

import functools
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
ROSDEP = REPO.parent / "shared" / "data" / "rosdep"
DISTROS = ("humble", "jazzy", "kilted", "rolling")
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml where present: the files are large
DEPEND_TAGS = ("depend", "build_depend", "buildtool_depend", "build_export_depend", "exec_depend",
               "test_depend", "doc_depend")


def _needs_data() -> None:
    missing = [n for n in ("base.yaml", "python.yaml", "released_packages.json") if not (ROSDEP / n).is_file()]
    if missing:
        pytest.skip(f"rosdistro data not present: {ROSDEP} lacks {', '.join(missing)}")


@functools.cache
def rosdep_keys() -> frozenset[str]:
    """The top-level keys of rosdistro's base.yaml and python.yaml."""
    keys: set[str] = set()
    for name in ("base.yaml", "python.yaml"):
        keys |= set(yaml.load((ROSDEP / name).read_text(encoding="utf-8"), Loader=_LOADER))
    return frozenset(keys)


@functools.cache
def released() -> dict[str, frozenset[str]]:
    """Distro → the ROS package names released in it."""
    data = json.loads((ROSDEP / "released_packages.json").read_text(encoding="utf-8"))
    return {distro: frozenset(data[distro]) for distro in DISTROS}


def dependencies(path: Path) -> list[tuple[str, str, str | None]]:
    """(tag, key, condition) of every dependency element of a package.xml."""
    root = ET.parse(path).getroot()
    return [(el.tag, (el.text or "").strip(), el.get("condition")) for el in root if el.tag in DEPEND_TAGS]


def applies(condition: str | None, distro: str) -> bool:
    """A package.xml ``condition`` of the simple form ``$ROS_DISTRO == x`` / ``!= x`` (joined by and/or)."""
    if not condition:
        return True
    parts = re.split(r"\s+(and|or)\s+", condition.strip())
    result: bool | None = None
    op = "and"
    for i, part in enumerate(parts):
        if i % 2:
            op = part
            continue
        m = re.fullmatch(r"\$ROS_DISTRO\s*(==|!=)\s*(\w+)", part.strip())
        assert m, f"condition this test does not read: {condition!r}"
        value = (distro == m.group(2)) == (m.group(1) == "==")
        result = value if result is None else (result and value if op == "and" else result or value)
    return bool(result)


def unresolved(path: Path) -> dict[str, list[str]]:
    """Distro → the keys of ``path`` (those whose condition applies there) that rosdep cannot resolve."""
    keys, by_distro = rosdep_keys(), released()
    out: dict[str, list[str]] = {}
    for distro in DISTROS:
        bad = [f"{tag} {key}" for tag, key, cond in dependencies(path)
               if applies(cond, distro) and key not in keys and key not in by_distro[distro]]
        if bad:
            out[distro] = bad
    return out


def test_every_package_xml_key_resolves_on_each_distro():
    _needs_data()
    deps = dependencies(REPO / "package.xml")
    assert len(deps) > 20, "package.xml lost its dependencies"
    assert unresolved(REPO / "package.xml") == {}


def test_the_check_finds_a_key_rosdep_does_not_have_and_honours_conditions(tmp_path):
    """The same check on a package.xml with the keys the issue named: each is reported; a
    condition excludes a distro where a package is not released."""
    _needs_data()
    xml = tmp_path / "package.xml"
    xml.write_text(
        '<package format="3"><name>x</name>'
        "<exec_depend>rclpy</exec_depend>"
        "<exec_depend>python3-opendbc-pip</exec_depend>"
        "<test_depend>python3-pytest-rerunfailures</test_depend>"
        "<test_depend>python3-colcon-core</test_depend>"
        '<exec_depend condition="$ROS_DISTRO != humble">not_a_released_package</exec_depend>'
        "</package>")
    found = unresolved(xml)
    assert set(found) == set(DISTROS)
    assert found["humble"] == ["exec_depend python3-opendbc-pip", "test_depend python3-pytest-rerunfailures",
                               "test_depend python3-colcon-core"]
    assert found["jazzy"][-1] == "exec_depend not_a_released_package"
    assert applies("$ROS_DISTRO != humble and $ROS_DISTRO != jazzy", "kilted")
    assert not applies("$ROS_DISTRO != humble and $ROS_DISTRO != jazzy", "jazzy")


def test_the_ros_packages_the_node_needs_are_released_on_every_distro():
    """can_msgs (can.from_topic) and ros2launch (the launch file) are named without a condition:
    both must be released on each distro, or the element needs one."""
    _needs_data()
    by_distro = released()
    conditions = {key: cond for _, key, cond in dependencies(REPO / "package.xml")}
    for key in ("can_msgs", "ros2launch", "rclpy", "diagnostic_msgs"):
        assert key in conditions, key
        for distro in DISTROS:
            assert key in by_distro[distro] or not applies(conditions[key], distro), (key, distro)
