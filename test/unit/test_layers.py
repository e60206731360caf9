"""The rooms of the package, their floors and what each may import (docs/ARCHITECTURE.md, "The rooms").

The table is read from docs/ARCHITECTURE.md itself, so the rule the document states is the rule
checked here: no room may import sideways or up a floor, and every import of the package is one its
room's row allows. Imports are read from the source with ``ast``, those inside functions included:
a rule is about the room, not about when the import runs. There are no exceptions.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "skid_monitor"
ARCHITECTURE = REPO / "docs" / "ARCHITECTURE.md"
ROS = {"rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs", "rcl_interfaces", "rosgraph_msgs", "nav_msgs",
       "std_srvs", "builtin_interfaces", "geometry_msgs", "autoware_vehicle_msgs", "ament_index_python",
       "rosidl_runtime_py", "launch", "launch_ros"}
STDLIB = set(sys.stdlib_module_names) | {"__future__"}

# Files of the package's root that belong to a room of a package (the rest are rooms of their own).
FILE_ROOMS = {"__main__": "cli", "model": "core"}
# Beyond the rooms they may import, what a room may import otherwise: third-party packages (None:
# any but ROS) and whether ROS. The docs' last column says it in words.
THIRD_PARTY: dict[str, tuple[set[str] | None, bool]] = {
    "cli": (None, True),
    "ros": (None, True),
    "fleet": (None, False),
    "sim": (None, False),
    "bag": (None, False),
    "can": (None, False),
    "io": (None, False),
    "parallel": ({"dask", "distributed"}, False),
    "core": ({"numpy", "filterpy", "numba"}, False),
    "errors": (set(), False),
    "__init__": (set(), False),
}


def _room_name(cell: str) -> str:
    """``core/`` → core, ``errors.py`` → errors."""
    return cell.removesuffix("/").removesuffix(".py")


def read_table(text: str) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """The table of "## The rooms": (room → floor, room → the rooms it may import besides itself, the
    rooms cli/ may import at import time besides itself)."""
    section = text.split("\n## The rooms\n", 1)[1].split("\n## ", 1)[0]
    floors: dict[str, int] = {}
    cells: dict[str, str] = {}
    for line in section.splitlines():
        cols = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cols) != 5 or not cols[0].isdigit():
            continue
        names = [_room_name(n) for n in re.findall(r"`([^`]+)`", cols[1])]
        room = names[0]
        assert all(FILE_ROOMS.get(n) == room for n in names[1:]), f"{cols[1]}: not files of the room {room}"
        floors[room] = int(cols[0])
        cells[room] = cols[3]
    allowed: dict[str, set[str]] = {}
    eager: set[str] = set()
    for room, cell in cells.items():
        if cell.startswith("everything below"):
            allowed[room] = {r for r, f in floors.items() if f < floors[room]}
            beyond = re.search(r"beyond (.*?) only inside", cell)  # "beyond `core`, `io`, `errors` only inside …"
            eager = set(re.findall(r"`([^`]+)`", beyond.group(1))) if beyond else set()
        elif cell == "nothing":
            allowed[room] = set()
        else:
            allowed[room] = set(re.findall(r"`([^`]+)`", cell))
            assert re.fullmatch(r"`[^`]+`(, `[^`]+`)*", cell), f"{room}: list the rooms only, in backticks: {cell!r}"
    return floors, allowed, eager


FLOORS, ALLOWED, CLI_EAGER = read_table(ARCHITECTURE.read_text(encoding="utf-8"))


def _room(path: Path, package: Path = PACKAGE) -> str:
    rel = path.relative_to(package)
    return rel.parts[0] if len(rel.parts) > 1 else FILE_ROOMS.get(rel.stem, rel.stem)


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


def _target(module: str) -> str:
    """The room ``skid_monitor.<x>…`` lies in: a subpackage, a root module, or ``__init__`` for a name
    of the package itself (``from skid_monitor import __version__``)."""
    name = module.split(".")[1] if "." in module else "__init__"
    if name in FLOORS or name in FILE_ROOMS:
        return FILE_ROOMS.get(name, name)
    if (PACKAGE / name).is_dir() or (PACKAGE / f"{name}.py").is_file():
        return name  # a room the table does not know: test_every_package_file_belongs_to_a_room says so
    return "__init__"


def violations(package: Path = PACKAGE) -> dict[tuple[str, str], str]:
    """(file, imported module) → the rule it breaks."""
    found: dict[tuple[str, str], str] = {}
    for path in sorted(package.rglob("*.py")):
        room = _room(path, package)
        rel = str(path.relative_to(package))
        rooms = ALLOWED.get(room, set()) | {room}
        third, ros_ok = THIRD_PARTY.get(room, (set(), False))
        for module, now in _imports(path):
            top = module.split(".")[0]
            if module.startswith("."):
                found[(rel, module)] = "relative import (the package uses absolute imports)"
            elif top == "skid_monitor":
                target = _target(module)
                if target not in rooms:
                    found[(rel, module)] = (f"{room}/ (floor {FLOORS.get(room)}) may not import {module} "
                                            f"({target}, floor {FLOORS.get(target)})")
                elif room == "cli" and now and target not in CLI_EAGER | {"cli"}:
                    found[(rel, module)] = f"cli/ imports {module} at import time (import it in the command)"
            elif top in ROS:
                if not ros_ok:
                    found[(rel, module)] = f"{room}/ may not import ROS ({module})"
            elif top not in STDLIB and third is not None and top not in third:
                found[(rel, module)] = f"{room}/ may not import {module}"
    return found


def test_the_table_lets_no_room_import_sideways_or_up_a_floor() -> None:
    up = {room: sorted(r for r in rooms if FLOORS.get(r, -1) >= FLOORS[room] or r not in FLOORS)
          for room, rooms in ALLOWED.items()}
    bad = {room: rooms for room, rooms in up.items() if rooms}
    assert not bad, f"rooms allowed on the same floor or above (or unknown): {bad}"
    assert set(FLOORS) == set(THIRD_PARTY), "a room of the docs' table without its third-party rule here, or back"
    assert CLI_EAGER and CLI_EAGER.issubset(ALLOWED["cli"]), "cli/'s row names its import-time rooms"


def test_every_room_imports_only_what_its_rule_allows() -> None:
    found = violations()
    assert not found, "import rules broken:\n" + "\n".join(f"skid_monitor/{f}: {why}" for (f, _), why in found.items())


def test_an_import_up_a_floor_or_sideways_is_found(tmp_path: Path) -> None:
    """The check itself: a copy of two rooms with an import added up a floor, and one sideways."""
    for room, text in {"io": "from skid_monitor.bag.reader import BagInput\n",
                       "can": "def f():\n    from skid_monitor.bag import writer\n",
                       "sim": "import skid_monitor.fleet.build\n", "core": "import dask\n"}.items():
        (tmp_path / room).mkdir()
        (tmp_path / room / "x.py").write_text(text, encoding="utf-8")
    assert set(violations(tmp_path)) == {("io/x.py", "skid_monitor.bag.reader.BagInput"),
                                         ("can/x.py", "skid_monitor.bag.writer"),
                                         ("sim/x.py", "skid_monitor.fleet.build"), ("core/x.py", "dask")}


def test_every_package_file_belongs_to_a_room() -> None:
    rooms = {_room(p) for p in PACKAGE.rglob("*.py")}
    assert rooms == set(FLOORS), f"modules outside the table's rooms: {sorted(rooms - set(FLOORS))}; " \
                                 f"rooms without modules: {sorted(set(FLOORS) - rooms)}"
