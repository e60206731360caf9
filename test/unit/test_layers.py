"""The rooms of the package and what each may import (docs/ARCHITECTURE.md, "The rooms").

Read from the source with ``ast``, imports inside functions included: a rule is about the room, not
about when the import runs. The few exceptions the code has today are listed in ``KNOWN`` with the
reason; a new one fails here, and so does an exception that has gone (remove it from the list).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "skid_monitor"
ROS = {"rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs", "rcl_interfaces", "rosgraph_msgs",
       "builtin_interfaces", "geometry_msgs", "ament_index_python", "rosidl_runtime_py", "launch", "launch_ros"}
STDLIB = set(sys.stdlib_module_names) | {"__future__"}

# room → (rooms of skid_monitor it may import, third-party packages it may import (None: any but ROS),
#         ROS allowed)
RULES: dict[str, tuple[set[str] | None, set[str] | None, bool]] = {
    "core": ({"core", "errors"}, {"numpy", "filterpy"}, False),
    "io": ({"core", "errors", "io"}, None, False),
    "ros": ({"core", "errors", "io", "ros", "bag", "can"}, None, True),  # adapters: the node's CAN input, bag playback
    "bag": ({"core", "errors", "io", "bag", "ros.messages"}, None, False),
    "can": ({"core", "errors", "io", "can"}, None, False),
    "sim": ({"core", "errors", "sim", "fleet.engine"}, None, False),  # fleet.engine: scenarios --jobs on Dask
    # fleet: canlog's and replay's code (can, bag) on many drives; its records carry the package's version
    "fleet": ({"core", "errors", "io", "can", "bag", "fleet", "__version__"}, None, False),
    "cli": (None, None, True),
    "errors": (set(), set(), False),
    "model": ({"core"}, set(), False),
    "__init__": (set(), set(), False),
    "__main__": ({"cli"}, set(), False),
}
# What cli/ may import at module level; every other room only inside the function that needs it.
CLI_EAGER = {"core", "errors", "io", "cli"}

# Exceptions the code has today: (file, what it imports) → why. Each is an open point.
KNOWN: dict[tuple[str, str], str] = {
    ("can/encode.py", "skid_monitor.sim"): "simulated_drive, a CAN drive for tests and benchmarks (lazy)",
}


def _room(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _is_type_checking(node: ast.stmt) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(path: Path) -> list[tuple[str, bool]]:
    """(module, at import time) for every import of ``path`` that runs (``if TYPE_CHECKING:`` blocks
    do not); ``from skid_monitor.x import y`` gives ``skid_monitor.x.y``, so that a submodule
    imported by name is seen."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = {id(c) for n in tree.body if _is_type_checking(n) for c in ast.walk(n)}
    eager = {id(c) for n in tree.body if not _is_type_checking(n) and not isinstance(n, (ast.FunctionDef,
             ast.AsyncFunctionDef, ast.ClassDef)) for c in ast.walk(n)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        now = id(node) in eager
        if isinstance(node, ast.Import):
            out += [(a.name, now) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                out.append(("." * node.level + (node.module or ""), now))
            elif node.module and node.module.startswith("skid_monitor"):
                out += [(f"{node.module}.{a.name}", now) for a in node.names]
            elif node.module:
                out.append((node.module, now))
    return out


def _allowed_room(module: str, rooms: set[str]) -> bool:
    """``skid_monitor.<room>…`` is in ``rooms`` (a room, or a module such as ``ros.messages``)."""
    rest = module.split(".")[1:]
    return any(".".join(rest[:n]) in rooms for n in range(1, len(rest) + 1))


def _violations() -> dict[tuple[str, str], str]:
    """(file, imported module) → the rule it breaks."""
    found: dict[tuple[str, str], str] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        room = _room(path)
        rel = str(path.relative_to(PACKAGE))
        rooms, third, ros_ok = RULES[room]
        for module, now in _imports(path):
            top = module.split(".")[0]
            if module.startswith("."):
                found[(rel, module)] = "relative import (the package uses absolute imports)"
            elif top == "skid_monitor":
                if rooms is not None and not _allowed_room(module, rooms):
                    found[(rel, module)] = f"{room}/ may not import {module}"
                elif room == "cli" and now and not _allowed_room(module, CLI_EAGER):
                    found[(rel, module)] = f"cli/ imports {module} at import time (import it in the command)"
            elif top in ROS:
                if not ros_ok:
                    found[(rel, module)] = f"{room}/ may not import ROS ({module})"
            elif top not in STDLIB and third is not None and top not in third:
                found[(rel, module)] = f"{room}/ may not import {module}"
    return found


def _known(key: tuple[str, str]) -> tuple[str, str] | None:
    """The KNOWN entry covering (file, module): the same module or a package above it."""
    rel, module = key
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        if (rel, ".".join(parts[:n])) in KNOWN:
            return rel, ".".join(parts[:n])
    return None


def test_every_room_imports_only_what_its_rule_allows() -> None:
    new = {k: v for k, v in _violations().items() if _known(k) is None}
    assert not new, "import rules broken:\n" + "\n".join(f"skid_monitor/{f}: {why}" for (f, _), why in new.items())


def test_known_exceptions_still_exist() -> None:
    """An exception that has been removed from the code is removed from KNOWN (and the docs)."""
    seen = {_known(k) for k in _violations()}
    gone = [k for k in KNOWN if k not in seen]
    assert not gone, f"no longer imported, drop from KNOWN and docs/ARCHITECTURE.md: {gone}"


def test_every_package_file_belongs_to_a_room() -> None:
    rooms = {_room(p) for p in PACKAGE.rglob("*.py")}
    assert rooms <= set(RULES), f"modules outside the known rooms: {sorted(rooms - set(RULES))}"
