"""Every rclpy name the package uses exists in Humble's and Jazzy's rclpy, or sits behind a fallback
(``skid_monitor.ros.compat.FEATURES``) that a named test runs.

Humble has no wheels to run the node on, so its API is checked here against the list of rclpy's
Python names per distro in the team's data (``ros_api/rclpy_<distro>.json``, generated from rclpy's
branches; the C extension ``_rclpy`` is not listed, so the names used on it are not checked). The
names the package uses are found with ``ast`` in skid_monitor/**/*.py: ``import rclpy.x`` /
``from rclpy.x import Y``, ``rclpy.x.y`` attribute chains, and the methods a ``Node`` subclass
calls on ``self`` or a function calls on a parameter annotated ``Node``.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from skid_monitor.ros.compat import FEATURES

REPO = Path(__file__).resolve().parents[2]
API_DIR = REPO.parent / "shared" / "data" / "ros_api"
DISTROS = ("humble", "jazzy")


def _api(distro: str) -> dict:
    path = API_DIR / f"rclpy_{distro}.json"
    if not path.is_file():
        pytest.skip(f"no rclpy API list for {distro} (team data {path} absent)")
    return json.loads(path.read_text())["modules"]


def _dotted(node: ast.AST) -> str | None:
    """``a.b.c`` for an attribute chain on a name, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return ".".join([node.id, *reversed(parts)])
    return None


def _node_names(cls: ast.ClassDef) -> set[str]:
    """Methods the class defines itself (a call to them on ``self`` is not rclpy's)."""
    return {f.name for f in cls.body if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)}


def used_names(tree: ast.AST) -> set[str]:
    """The rclpy names ``tree`` uses: modules ("rclpy.qos"), module names ("rclpy.qos.QoSProfile")
    and Node methods ("rclpy.node.Node.create_timer")."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "rclpy")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "rclpy":
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Attribute):
            dotted = _dotted(node)
            if dotted and dotted.split(".")[0] == "rclpy":
                out.add(dotted)
        elif isinstance(node, ast.ClassDef) and any(_dotted(b) in ("Node", "rclpy.node.Node") for b in node.bases):
            own = _node_names(node)
            for sub in ast.walk(node):
                if (isinstance(sub, ast.Call) and isinstance(sub.func, ast.Attribute)
                        and isinstance(sub.func.value, ast.Name) and sub.func.value.id == "self"
                        and sub.func.attr not in own):
                    out.add(f"rclpy.node.Node.{sub.func.attr}")
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            typed = {a.arg for a in node.args.args + node.args.kwonlyargs
                     if a.annotation is not None and _dotted(a.annotation) in ("Node", "rclpy.node.Node")}
            for sub in ast.walk(node):
                if (isinstance(sub, ast.Call) and isinstance(sub.func, ast.Attribute)
                        and isinstance(sub.func.value, ast.Name) and sub.func.value.id in typed):
                    out.add(f"rclpy.node.Node.{sub.func.attr}")
    return out


def package_names() -> dict[str, set[str]]:
    """Each rclpy name the package uses → the files using it."""
    where: dict[str, set[str]] = {}
    for path in sorted((REPO / "skid_monitor").rglob("*.py")):
        for name in used_names(ast.parse(path.read_text(), str(path))):
            where.setdefault(name, set()).add(str(path.relative_to(REPO)))
    return where


def exists(name: str, modules: dict) -> bool:
    """True when ``name`` is a module of rclpy, a name in one, or a class attribute/method of one."""
    if name in modules:
        return True
    parts = name.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        module = ".".join(parts[:cut])
        if module not in modules:
            continue
        rest = parts[cut:]
        names = modules[module]
        if rest[0] not in names:
            return False
        if len(rest) == 1:
            return True
        members = names[rest[0]]
        # a class: its methods and class attributes; an attribute of anything else is not listed
        return members is None or rest[1] in members
    return False


def guarded() -> dict[str, str]:
    """rclpy name → the file allowed to use it behind the probe of the compat feature whose fallback
    runs where the name is missing."""
    return {name: f.module for f in FEATURES.values() for name in f.guards}


def fallback_only(modules: dict) -> set[str]:
    """The names only fallbacks use whose feature the distro has (there they run only when forced,
    on the distros the tests run on)."""
    return {name for f in FEATURES.values() if all(exists(g, modules) for g in f.guards) for name in f.fallback_uses}


def test_the_scan_finds_the_three_kinds_of_use():
    code = """
import rclpy
from rclpy.qos import QoSProfile
from rclpy.node import Node

class N(Node):
    def own(self): pass
    def __init__(self):
        self.add_pre_set_parameters_callback(self.own)
        self.own()

def f(node: Node):
    node.count_publishers("x")
    rclpy.executors.SingleThreadedExecutor()
"""
    names = used_names(ast.parse(code))
    assert {"rclpy", "rclpy.qos.QoSProfile", "rclpy.node.Node", "rclpy.node.Node.add_pre_set_parameters_callback",
            "rclpy.node.Node.count_publishers", "rclpy.executors.SingleThreadedExecutor"} <= names
    assert "rclpy.node.Node.own" not in names
    humble = _api("humble")
    assert not exists("rclpy.node.Node.add_pre_set_parameters_callback", humble)  # Humble lacks it
    assert not exists("rclpy.clock_type.ClockType", humble)
    assert exists("rclpy.clock.ClockType", humble) and exists("rclpy.node.Node.create_timer", humble)


def test_the_package_uses_rclpy_names():
    names = package_names()
    # the scan sees the node's use of rclpy (else the check below would pass on nothing)
    assert "rclpy.node.Node.create_publisher" in names and "rclpy.qos.QoSProfile" in names
    assert any(n.startswith("rclpy.experimental") for n in names)


@pytest.mark.parametrize("distro", DISTROS)
def test_every_rclpy_name_exists_on_the_distro_or_has_a_fallback(distro):
    modules = _api(distro)
    guards, excused = guarded(), fallback_only(modules)
    missing = {name: sorted(files) for name, files in package_names().items()
               if not exists(name, modules) and name not in excused
               and not (name in guards and files == {guards[name]})}
    assert not missing, f"rclpy names that {distro} lacks, used without a fallback (compat.FEATURES): {missing}"


def test_every_fallback_is_run_by_the_test_it_names():
    for feature, f in FEATURES.items():
        path, _, function = f.test.partition("::")
        source = REPO / path
        assert source.is_file(), f"{feature}: {f.test} does not exist"
        tests = {n.name for n in ast.walk(ast.parse(source.read_text())) if isinstance(n, ast.FunctionDef)}
        assert function in tests, f"{feature}: {f.test} does not exist"
        # and that test forces the fallbacks (all of them, or this one by name)
        text = source.read_text()
        assert "SKID_MONITOR_FALLBACKS" in text and ('"all"' in text or feature in text), feature


def test_the_guards_name_what_the_package_uses():
    """A guard naming something the package does not use (a typo, a rename) would excuse nothing."""
    used = package_names()
    for feature, f in FEATURES.items():
        unused = [n for n in (*f.guards, *f.fallback_uses) if n not in used]
        assert not unused, f"{feature} names rclpy names the package does not use: {unused}"


@pytest.mark.parametrize("distro", DISTROS)
def test_a_fallback_uses_only_what_the_distro_that_needs_it_has(distro):
    modules = _api(distro)
    for feature, f in FEATURES.items():
        if all(exists(g, modules) for g in f.guards):
            continue
        lacking = [n for n in f.fallback_uses if not exists(n, modules)]
        assert not lacking, f"{distro} lacks what the {feature} fallback uses: {lacking}"
