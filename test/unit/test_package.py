"""The package as a ROS 2 user installs it: every import declared (package.xml and setup.py).
The installed share/ directory, the Foxglove layout against a real output bag and a command without
its optional package: test/integration/test_package_install.py.

A new third-party import anywhere in skid_monitor/ (top level or inside a function) fails
``test_every_import_of_the_package_is_declared`` until it is added to ``MODULES`` below, to
package.xml and to setup.py.
"""

from __future__ import annotations

import ast
import importlib.metadata
import re
import runpy
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from skid_monitor.cli import OPTIONAL_MODULES

REPO = Path(__file__).resolve().parents[2]
PACKAGE = "skid_monitor"

# import name → (pip distribution or None when it has no PyPI wheel, rosdep key or None when rosdep
# has none: then it is a pip extra of setup.py only, never in install_requires or package.xml;
# test/unit/test_rosdep.py checks that every key of package.xml resolves)
MODULES: dict[str, tuple[str | None, str | None]] = {
    "numpy": ("numpy", "python3-numpy"),
    "filterpy": ("filterpy", "python3-filterpy-pip"),
    "yaml": ("PyYAML", "python3-yaml"),
    "can": ("python-can", "python3-can"),
    "cantools": ("cantools", "python3-cantools-pip"),
    "opendbc": ("opendbc", None),
    "rosbags": ("rosbags", "python3-rosbags-pip"),
    "matplotlib": ("matplotlib", "python3-matplotlib"),
    "tqdm": ("tqdm", "python3-tqdm"),
    "vehiclemodels": ("commonroad-vehicle-models", None),
    "asammdf": ("asammdf", None),
    "dask": ("dask", None),
    "distributed": ("distributed", None),
    "pyarrow": ("pyarrow", None),
    "duckdb": ("duckdb", None),
    "fsspec": ("fsspec", None),
    "bokeh": ("bokeh", None),  # Dask's dashboard, used where installed; with the fleet extra (pip)
    "scipy": ("scipy", "python3-scipy"),
    "numba": ("numba", "python3-numba"),  # estimator.backend: compiled
    "pytest": ("pytest", "python3-pytest"),
    "hypothesis": ("hypothesis", "python3-hypothesis"),
    "psutil": ("psutil", "python3-psutil"),
    # ROS 2 (PyPI wheels in the extra `ros`; on a ROS machine, the distro's packages)
    "rclpy": ("ros-rclpy", "rclpy"),
    "rcl_interfaces": ("ros-rcl-interfaces", "rcl_interfaces"),
    "builtin_interfaces": ("ros-builtin-interfaces", "builtin_interfaces"),
    "std_msgs": ("ros-std-msgs", "std_msgs"),
    "std_srvs": ("ros-std-srvs", "std_srvs"),
    "lifecycle_msgs": ("ros-lifecycle-msgs", "lifecycle_msgs"),  # rclpy.lifecycle needs it; the tests call its services
    "sensor_msgs": ("ros-sensor-msgs", "sensor_msgs"),
    "geometry_msgs": ("ros-geometry-msgs", "geometry_msgs"),
    "nav_msgs": ("ros-nav-msgs", "nav_msgs"),
    "diagnostic_msgs": ("ros-diagnostic-msgs", "diagnostic_msgs"),
    "rosgraph_msgs": ("ros-rosgraph-msgs", "rosgraph_msgs"),
    "ament_index_python": ("ros-ament-index-python", "ament_index_python"),
    "can_msgs": (None, "can_msgs"),  # live raw CAN where installed; offline its type comes from the .msg text
    "setuptools": (None, "python3-setuptools"),  # setup.py's build backend (pip, colcon): no requirement
}
# Imported, but brought by another requirement (checked against that distribution's metadata),
# or standard library only from a later Python (the code falls back when it is missing).
VIA: dict[str, str] = {"lz4": "rosbags", "backports": "rosbags", "cloudpickle": "distributed"}
LATER_STDLIB = {"compression"}  # compression.zstd: Python ≥ 3.14, else backports.zstd
# Repository code that is not installed: benchmarks/ (`skid-monitor bench` runs from a checkout).
NOT_INSTALLED = {"benchmarks"}
# Requirements of the extra `test` that are tools, not imports, with their rosdep keys (None: pip only).
TOOLS: dict[str, str | None] = {
    "pytest-xdist": "python3-pytest-xdist",
    "ruff": "python3-ruff-pip",
    "mypy": "python3-mypy",
    "types-PyYAML": "python3-types-pyyaml",
    # rosdep has one key for the colcon the tests need: colcon-common-extensions brings all three
    "colcon-core": "python3-colcon-common-extensions",
    "colcon-ros": "python3-colcon-common-extensions",
    "colcon-python-setup-py": "python3-colcon-common-extensions",
}
# package.xml keys needed for something other than an import.
NOT_IMPORTED = {"ros2launch": "the launch file (ros2 launch skid_monitor skid_monitor.launch.xml)"}


def imported_modules(root: Path) -> dict[str, set[str]]:
    """Top-level names of every absolute import under ``root`` (module level and inside functions,
    ``__import__("x")`` and ``importlib.import_module("x")`` with a literal name) → the files."""
    found: dict[str, set[str]] = {}
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
                  and isinstance(node.args[0].value, str)
                  and ((isinstance(node.func, ast.Name) and node.func.id == "__import__")
                       or (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module"))):
                names = [node.args[0].value]
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(str(path.relative_to(root.parent)))
    return found


def third_party(found: dict[str, set[str]], local: set[str]) -> dict[str, set[str]]:
    return {m: f for m, f in found.items()
            if m not in sys.stdlib_module_names and m not in local and m not in LATER_STDLIB}


def package_xml() -> dict[str, set[str]]:
    """package.xml: dependency tag → the keys it names (after checking the format-3 basics)."""
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PACKAGE and root.findtext("export/build_type") == "ament_python"
    assert root.findtext("license") and root.find("maintainer") is not None
    deps: dict[str, set[str]] = {}
    for el in root:
        if el.tag.endswith("depend"):
            deps.setdefault(el.tag, set()).add((el.text or "").strip())
    return deps


def setup_kwargs(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """The keyword arguments setup.py gives setuptools.setup (run, with setup captured)."""
    import setuptools

    captured: dict[str, Any] = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kw: captured.update(kw))
    monkeypatch.setattr(sys, "argv", ["setup.py", "--name"])
    monkeypatch.chdir(REPO)
    runpy.run_path(str(REPO / "setup.py"), run_name="__main__")
    assert captured, "setup.py did not call setuptools.setup"
    return captured


def req_name(requirement: str) -> str:
    m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert m, requirement
    return m.group(1).lower().replace("_", "-")


def norm(dist: str) -> str:
    return dist.lower().replace("_", "-")


def test_the_import_scan_sees_imports_in_functions_and_by_name_and_skips_the_stdlib(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "m.py").write_text(
        "import os, json.decoder\nfrom . import sibling\nfrom .x import y\n"
        "def f():\n    import requests.adapters\n    from yaml import safe_load\n"
        "    __import__('lz5')\n    return importlib.import_module('foo.bar')\n"
        "class C:\n    def g(self):\n        from compression import zstd\n")
    found = imported_modules(pkg)
    assert set(found) == {"os", "json", "requests", "yaml", "lz5", "foo", "compression"}
    assert found["requests"] == {"pkg/sub/m.py"}
    assert set(third_party(found, {"pkg"})) == {"requests", "yaml", "lz5", "foo"}
    assert set(third_party(found, {"pkg"})) - set(MODULES) == {"requests", "lz5", "foo"}  # would fail below


def _check_via(found: dict[str, set[str]]) -> None:
    """Each import of ``found`` taken as brought by another requirement (VIA) still is."""
    for module in sorted(set(found) & set(VIA)):
        provider = VIA[module]
        wanted = {req_name(r) for r in importlib.metadata.requires(MODULES[provider][0] or provider) or []}
        assert any(norm(d).split(".")[0] == module for d in wanted), \
            f"{module} ({sorted(found[module])[0]}): {provider} no longer requires it: declare it"


def test_every_import_of_the_package_is_declared(monkeypatch):
    """skid_monitor/: each third-party import in the table, package.xml and setup.py: core needs
    as exec_depend + install_requires; an optional feature (an extra) as test_depend when rosdep
    has a key for it, else as a pip extra only (and never in install_requires)."""
    found = third_party(imported_modules(REPO / PACKAGE), {PACKAGE} | NOT_INSTALLED)
    unknown = {m: sorted(f) for m, f in found.items() if m not in MODULES and m not in VIA}
    assert not unknown, f"imports not in MODULES (add them, package.xml and setup.py): {unknown}"
    deps = package_xml()
    exec_keys = deps.get("exec_depend", set()) | deps.get("depend", set())
    test_keys = deps.get("test_depend", set())
    kw = setup_kwargs(monkeypatch)
    required = {req_name(r) for r in kw["install_requires"]}
    extras = {name: {req_name(r) for r in reqs} for name, reqs in kw["extras_require"].items()}
    problems = []
    _check_via(found)
    for module in sorted({VIA.get(m, m) for m in found}):
        dist, key = MODULES[module]
        where = [name for name, reqs in extras.items() if dist and norm(dist) in reqs]
        if dist and norm(dist) in required:
            if key is None:
                problems.append(f"{module}: rosdep has no key for {dist}: an extra of setup.py, not install_requires")
            elif key not in exec_keys:
                problems.append(f"{module} ({sorted(found[module])[0]}): {key} not an exec_depend")
        elif dist is None or where:
            if key is None and not [name for name in where if name not in ("ros", "test")]:
                problems.append(f"{module}: no rosdep key, so it needs an extra of its own in setup.py")
            elif key is not None and key not in exec_keys | test_keys:
                problems.append(f"{module}: {key} not in package.xml")
            optional = [name for name in where if name not in ("ros", "test")]
            if optional and OPTIONAL_MODULES.get(module) not in optional:
                problems.append(f"{module}: cli.OPTIONAL_MODULES should name its extra ({', '.join(optional)})")
        else:
            problems.append(f"{module}: {dist} neither in install_requires nor in an extra of setup.py")
    assert not problems, "\n".join(problems)


def test_every_test_import_and_tool_is_a_declared_test_dependency(monkeypatch):
    """test/ and benchmarks/: each third-party import in setup.py (install_requires or the extras
    `test`/`ros`) and in package.xml; each requirement of `test` has a package.xml key."""
    local = {PACKAGE, "benchmarks", "test"} | {p.stem for p in (REPO / "test").rglob("*.py")}
    found = third_party({**imported_modules(REPO / "test"), **imported_modules(REPO / "benchmarks")}, local)
    _check_via(found)
    found = {VIA.get(m, m) for m in found}
    unknown = sorted(found - set(MODULES))
    assert not unknown, f"test imports not in MODULES: {unknown}"
    deps = package_xml()
    keys = set().union(*deps.values())
    kw = setup_kwargs(monkeypatch)
    extras = kw["extras_require"]
    pip = {req_name(r) for r in [*kw["install_requires"], *extras["test"], *extras.get("ros", [])]}
    problems = [f"{m}: {MODULES[m][0]} not installed for the tests" for m in sorted(found)
                if MODULES[m][0] and norm(MODULES[m][0] or "") not in pip]
    problems += [f"{m}: {MODULES[m][1]} not in package.xml" for m in sorted(found)
                 if MODULES[m][1] is not None and MODULES[m][1] not in keys]
    by_dist = {norm(d): key for d, key in MODULES.values() if d} | {norm(d): k for d, k in TOOLS.items()}
    for name in sorted({req_name(r) for r in extras["test"]}):
        if name not in by_dist:
            problems.append(f"test requirement {name}: not in MODULES or TOOLS")
        elif by_dist[name] is not None and by_dist[name] not in (deps.get("test_depend", set())
                                                                 | deps.get("exec_depend", set())):
            problems.append(f"test requirement {name}: {by_dist[name]} not in package.xml")
    assert not problems, "\n".join(problems)


def test_package_xml_declares_nothing_that_nothing_needs(monkeypatch):
    """Every key in package.xml is an import of the package or the tests, a requirement in setup.py,
    or one of NOT_IMPORTED; and each table entry's distribution is the one that provides the module."""
    used = set()
    for root in ("skid_monitor", "test", "benchmarks"):
        used |= set(imported_modules(REPO / root))
    used |= {VIA[m] for m in used if m in VIA}
    kw = setup_kwargs(monkeypatch)
    required = {req_name(r) for r in kw["install_requires"]}
    required |= {req_name(r) for reqs in kw["extras_require"].values() for r in reqs}
    by_dist = {norm(d): key for d, key in MODULES.values() if d} | {norm(d): k for d, k in TOOLS.items()}
    needed = {MODULES[m][1] for m in used if m in MODULES} | set(NOT_IMPORTED)
    needed |= {by_dist[d] for d in required if d in by_dist}
    declared = set().union(*package_xml().values())
    assert declared <= needed, f"declared but not needed: {sorted(declared - needed)}"
    provides = importlib.metadata.packages_distributions()
    wrong = {m: (dist, provides[m]) for m, (dist, _) in MODULES.items()
             if dist and m in provides and norm(dist) not in {norm(d) for d in provides[m]}}
    assert not wrong, f"module → distribution table disagrees with what is installed: {wrong}"
