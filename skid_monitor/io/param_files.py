"""ROS 2 parameter files (``--params FILE``, ``--set NAME=VALUE``) read as rcl reads them, and
checked against the parameter table of :mod:`skid_monitor.core.params`."""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from skid_monitor.core.params import NODE_NAME, SPECS, Value, validate
from skid_monitor.errors import InputFileError, ParameterError, UserError
from skid_monitor.io.text_files import YAML_ERRORS, read_text


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


class _RosYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but ``1e3``, ``1.2e3`` and ``-2E-4`` are floats, as rcl reads them.

    PyYAML follows YAML 1.1, whose floats need a dot and a signed exponent, so it reads these as
    strings. The node (through rcl) would take such a file and the offline commands would refuse it.
    """


_RosYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def yaml_value(text: str, source: str) -> Any:
    """One value written as in a parameter file (``--set NAME=VALUE``); UserError if unparsable."""
    try:
        return yaml.load(text, Loader=_RosYamlLoader)  # a SafeLoader
    except YAML_ERRORS:
        raise UserError(f"{source}: cannot parse value {text!r}") from None


# Parameters that rclpy itself owns: never refused as unknown, never passed to the monitor.
ROS_OWN_PARAMS = frozenset({"use_sim_time", "start_type_description_service"})
ROS_OWN_PREFIXES = ("qos_overrides.",)


def is_ros_own(name: str) -> bool:
    """True for parameters rclpy declares or reads itself (use_sim_time, qos_overrides.*)."""
    return name in ROS_OWN_PARAMS or name.startswith(ROS_OWN_PREFIXES)


@dataclass(frozen=True, slots=True)
class Section:
    """One node entry of a parameter file: its name pattern (``/**``, ``skid_monitor``,
    ``/car1/skid_monitor``, nested namespaces joined by ``/``) and its flattened parameters."""

    pattern: str
    params: dict[str, Any]

    def tokens(self) -> list[str]:
        """The pattern's tokens as rcl reads it: a name without a leading ``/`` is absolute (``/skid_monitor``)."""
        return [t for t in self.pattern.strip().split("/") if t]

    def matches(self, fqn: str) -> bool:
        """True when rcl applies this section to the node ``fqn`` (``/car1/skid_monitor``): ``*`` is
        one token, ``**`` any number of tokens (none included)."""
        return _match(self.tokens(), [t for t in fqn.split("/") if t])

    def applies_somewhere(self, node_name: str) -> bool:
        """True when this section applies to ``node_name`` in some namespace (the offline tools,
        which have none): the last token is the name, ``*`` or ``**``."""
        tokens = self.tokens()
        return bool(tokens) and tokens[-1] in (node_name, "*", "**")

    def names_node(self, node_name: str) -> bool:
        """True when the section names the node (``skid_monitor``, ``/**/skid_monitor``,
        ``/car1/skid_monitor``): an unknown key there is a typo. False for ``/**``, ``/*``, ``/car1/*``:
        sections every node of a launch reads, with other nodes' keys beside ours."""
        tokens = self.tokens()
        return bool(tokens) and tokens[-1] == node_name


def _match(pattern: list[str], name: list[str]) -> bool:
    if not pattern:
        return not name
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_match(rest, name[i:]) for i in range(len(name) + 1))
    return bool(name) and (head in ("*", name[0])) and _match(rest, name[1:])


def _load_doc(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_RosYamlLoader)  # a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise InputFileError(f"{source}: not valid YAML{where}") from None
    except YAML_ERRORS as exc:  # PyYAML's constructors
        raise InputFileError(f"{source}: not valid YAML ({type(exc).__name__}: {exc})") from None


def _sections(tree: Mapping[Any, Any], source: str, prefix: str = "") -> list[Section]:
    """Every node entry of a parameter file in file order; a namespace key (``car1:`` over
    ``skid_monitor:``) is joined to the names below it, as rcl joins it."""
    out: list[Section] = []
    for key, body in tree.items():
        name = f"{prefix}/{key}" if prefix else str(key)
        if not isinstance(body, Mapping):
            raise UserError(f"{source}: entry {name!r} has no ros__parameters")
        if "ros__parameters" not in body:
            out += _sections(body, source, name)
            continue
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise UserError(f"{source}: ros__parameters of {name!r} must be a mapping")
        try:
            out.append(Section(name, _flatten(params)))
        except RecursionError:  # an alias that contains itself (&a {x: *a})
            raise UserError(f"{source}: ros__parameters of {name!r} contain themselves (recursive alias)") from None
    return out


def params_sections(text: str, source: str = "parameter file") -> list[Section]:
    """The node entries of a ROS 2 parameter file, in file order; every problem is one UserError."""
    doc = _load_doc(text, source)
    if doc is None:
        return []
    if not isinstance(doc, Mapping):
        raise UserError(f"{source}: expected a mapping of node names to ros__parameters")
    try:
        return _sections(doc, source)
    except RecursionError:  # namespaces nested without end (an alias of a mapping inside itself)
        raise UserError(f"{source}: entries contain themselves (recursive alias)") from None


@dataclass(frozen=True, slots=True)
class ParamsFile:
    """What a parameter file sets for the node: ``values`` (later sections win, as in rcl),
    ``named`` (the names set by a section that names the node) and ``foreign`` (names only a
    section for any node sets, which the node does not have: other nodes' keys, ignored)."""

    values: dict[str, Any]
    named: frozenset[str]
    foreign: tuple[str, ...]
    foreign_in: tuple[str, ...]  # the patterns of the sections the foreign names come from


def select(sections: Sequence[Section], applies: Callable[[Section], bool], node_name: str = NODE_NAME,
           known: Callable[[str], bool] | None = None) -> ParamsFile:
    """The sections for which ``applies`` is true merged; the names ``known`` refuses (default: not
    a parameter of PARAMS, nor use_sim_time) that only sections for any node set become ``foreign``."""
    is_known = known or (lambda n: n in SPECS or is_ros_own(n))
    values: dict[str, Any] = {}
    named: set[str] = set()
    loose: dict[str, list[str]] = {}
    for s in sections:
        if not applies(s):
            continue
        values.update(s.params)
        if s.names_node(node_name):
            named |= set(s.params)
        else:
            for n in s.params:
                loose.setdefault(n, []).append(s.pattern)
    foreign = sorted(n for n in loose if n not in named and not is_known(n))
    where = sorted({p for n in foreign for p in loose[n]})
    return ParamsFile({n: v for n, v in values.items() if n not in foreign}, frozenset(named), tuple(foreign),
                      tuple(where))


def foreign_warning(foreign: Sequence[str], where: Sequence[str], source: str) -> str:
    """The one warning line for names of other nodes that a parameter file sets for any node."""
    return (f"{source}: ignored {', '.join(foreign)} under {', '.join(repr(p) for p in where)}: not parameters "
            f"of {NODE_NAME} (other nodes' keys in a section for every node)")


def parse_params_yaml(text: str, source: str = "parameter file", node_name: str = NODE_NAME) -> dict[str, Any]:
    """Parameters for ``node_name`` from a ROS 2 parameter file (``/**:``, ``/**/skid_monitor:``,
    ``skid_monitor:`` or ``/car1/skid_monitor:`` → ``ros__parameters``), in any namespace.

    Nested keys become dotted names. Entries for other nodes are ignored. Values are not checked here.
    """
    return read_params_text(text, source, node_name).values


def read_params_text(text: str, source: str = "parameter file", node_name: str = NODE_NAME) -> ParamsFile:
    """:func:`parse_params_yaml` with the names it ignores: the offline tools take the sections that
    apply to ``node_name`` in some namespace (they have none); UserError when none does."""
    sections = params_sections(text, source)
    if not sections:
        return ParamsFile({}, frozenset(), (), ())
    if not any(s.applies_somewhere(node_name) for s in sections):
        raise UserError(f"{source}: no entry for node {node_name!r} or '/**'")
    found = select(sections, lambda s: s.applies_somewhere(node_name), node_name)
    return found


_WARNED: set[tuple[str, tuple[str, ...]]] = set()  # (file, names): one warning per file and process


def read_params_file(path: str | Path, warn: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The unchecked overrides of a ROS 2 parameter file; a missing or unreadable file is InputFileError.

    Keys a section for every node (``/**:``) sets that are no parameters of the monitor (another
    node's, as a vehicle_info file has) are dropped with one warning (``warn``, default: a
    ``warning:`` line on stderr, once per file); the same key in the node's own section is kept, for
    ``validate`` to refuse.
    """
    found = read_params_text(read_text(path, "parameter file"), source=str(path))
    if found.foreign and (str(path), found.foreign) not in _WARNED:
        _WARNED.add((str(path), found.foreign))
        line = foreign_warning(found.foreign, found.foreign_in, str(path))
        if warn is None:
            print(f"warning: {line}", file=sys.stderr)
        else:
            warn(line)
    return {n: v for n, v in found.values.items() if not is_ros_own(n)}  # use_sim_time, qos_overrides.*: ROS's


def load_params_file(path: str | Path, base: Mapping[str, Value] | None = None) -> dict[str, Value]:
    """Read and validate a ROS 2 parameter file; every problem is one UserError line."""
    overrides = read_params_file(path)
    try:
        return validate(overrides, base)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
