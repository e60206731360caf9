"""ROS 2 parameter files (``--params FILE``, ``--set NAME=VALUE``) read as rcl reads them, and
checked against the parameter table of :mod:`skid_monitor.core.params`."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from skid_monitor.core.params import NODE_NAME, Value, validate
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


def parse_params_yaml(text: str, source: str = "parameter file", node_name: str = NODE_NAME) -> dict[str, Any]:
    """Parameters for ``node_name`` from a ROS 2 parameter file (``node:`` or ``/**:`` → ``ros__parameters``).

    Nested keys become dotted names. Entries for other nodes are ignored. Values are not checked here.
    """
    try:
        doc = yaml.load(text, Loader=_RosYamlLoader)  # a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise InputFileError(f"{source}: not valid YAML{where}") from None
    except YAML_ERRORS as exc:  # PyYAML's constructors
        raise InputFileError(f"{source}: not valid YAML ({type(exc).__name__}: {exc})") from None
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise UserError(f"{source}: expected a mapping of node names to ros__parameters")
    found: dict[str, Any] = {}
    matched = False
    for key, body in doc.items():
        key_s = str(key)
        if key_s not in ("/**", node_name, f"/{node_name}") and not key_s.endswith(f"/{node_name}"):
            continue
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise UserError(f"{source}: entry {key_s!r} has no ros__parameters")
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise UserError(f"{source}: ros__parameters of {key_s!r} must be a mapping")
        try:
            found.update(_flatten(params))
        except RecursionError:  # an alias that contains itself (&a {x: *a})
            raise UserError(f"{source}: ros__parameters of {key_s!r} contain themselves (recursive alias)") from None
        matched = True
    if not matched:
        raise UserError(f"{source}: no entry for node {node_name!r} or '/**'")
    return found


def read_params_file(path: str | Path) -> dict[str, Any]:
    """The unchecked overrides of a ROS 2 parameter file; a missing or unreadable file is InputFileError."""
    overrides = parse_params_yaml(read_text(path, "parameter file"), source=str(path))
    overrides.pop("use_sim_time", None)  # a ROS parameter, not ours
    return overrides


def load_params_file(path: str | Path, base: Mapping[str, Value] | None = None) -> dict[str, Value]:
    """Read and validate a ROS 2 parameter file; every problem is one UserError line."""
    overrides = read_params_file(path)
    try:
        return validate(overrides, base)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
