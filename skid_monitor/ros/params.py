"""The node's parameters on the ROS side: descriptors, overrides, start-up checks, ``NodeConfig``.

Imports ROS message types only (rcl_interfaces), no rclpy, so it is cheap to test. Validation is
``core.params.validate``: the same rules and reasons as the offline ``--params`` files.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from skid_monitor.core.params import NODE_NAME, PARAMS, SPECS, ParamSpec, Value
from skid_monitor.errors import ParameterError, UserError
from skid_monitor.io.param_files import foreign_warning, is_ros_own, params_sections, select
from skid_monitor.io.text_files import read_text

__all__ = [
    "MAX_DOMAIN_ID",
    "NodeConfig",
    "check_domain_id",
    "check_params_files",
    "coerce",
    "declare_all",
    "descriptor",
    "is_ros_own",
    "monitor_overrides",
    "node_argv",
    "node_overrides",
    "param_args",
    "params_files",
]

def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one parameter: description with unit, range, choices, read_only."""
    text = spec.description + (f" [{spec.unit}]" if spec.unit else "")
    d = ParameterDescriptor(name=spec.name, description=text, read_only=spec.read_only)
    constraints = []
    if spec.kind is float and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif spec.kind is int and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
    if spec.lo_open:
        constraints.append(f"must be > {spec.lo:g}")
    if spec.choices:
        constraints.append("one of: " + ", ".join(spec.choices))
    d.additional_constraints = "; ".join(constraints)
    return d


def coerce(name: str, value: Any) -> Any:
    """An integer given for a floating-point parameter becomes a float (``phi: 1`` in YAML)."""
    spec = SPECS.get(name)
    if spec is not None and spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def monitor_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Our parameters among the node's overrides (params file, -p), ints coerced for floats.

    ROS's own parameters are dropped; unknown names are kept so that ``core.params.validate`` refuses
    them with its reason (a typo must not silently keep a default).
    """
    return {name: coerce(name, v) for name, v in overrides.items() if not is_ros_own(name)}


def declare_all(node: Any, values: Mapping[str, Value]) -> None:
    """Declare every parameter of ``PARAMS`` on ``node`` with its descriptor and validated value."""
    for spec in PARAMS:
        node.declare_parameter(spec.name, values[spec.name], descriptor(spec), ignore_override=True)


@dataclass(frozen=True, slots=True)
class NodeConfig:
    """The parameters the node itself reads, typed, from validated values (the monitor reads the rest)."""

    rate_hz: float  # Hz, the cycle timer
    joints: tuple[str, str, str, str]  # JointState names of the fl, fr, rl, rr wheels
    use_acceleration: bool  # Imu.linear_acceleration becomes Acceleration samples
    qos_inputs: str  # "sensor_data" | "reliable"
    can_interface: str  # python-can interface; "" reads the input topics
    can_from_topic: bool = False  # can_msgs/msg/Frame from the topic from_can_bus instead of the input topics
    frame_id: str = "base_link"  # velocity_estimate's header.frame_id
    hardware_id: str = "skid_monitor"  # /diagnostics hardware_id
    rates: tuple[tuple[str, float], ...] = ()  # (input, expected Hz; 0: not checked)
    rate_tolerance: float = 0.1  # share of the expected rate
    rate_window: float = 5.0  # s

    @classmethod
    def from_params(cls, p: Mapping[str, Value]) -> NodeConfig:
        """From a mapping that ``core.params.validate`` returned; ParameterError for a contradiction."""
        joints = (str(p["joints.fl"]), str(p["joints.fr"]), str(p["joints.rl"]), str(p["joints.rr"]))
        if p["can.interface"] and p["can.from_topic"]:
            raise ParameterError("can.interface and can.from_topic: the CAN frames come from a python-can bus "
                                 "or from the topic from_can_bus, not both")
        rates = tuple((name[len("diagnostics.rate."):], float(cast(float, v))) for name, v in p.items()
                      if name.startswith("diagnostics.rate."))
        return cls(rate_hz=float(cast(float, p["rate_hz"])), joints=joints,
                   use_acceleration=bool(p["imu.use_acceleration"]), qos_inputs=str(p["qos.inputs"]),
                   can_interface=str(p["can.interface"]), can_from_topic=bool(p["can.from_topic"]),
                   frame_id=str(p["outputs.frame_id"]), hardware_id=str(p["diagnostics.hardware_id"]),
                   rates=rates, rate_tolerance=float(cast(float, p["diagnostics.rate_tolerance"])),
                   rate_window=float(cast(float, p["diagnostics.rate_window"])))


def _ros_args_values(argv: Sequence[str], flags: tuple[str, ...]) -> list[str]:
    """The values following any of ``flags`` inside ``--ros-args`` sections of ``argv``, in order."""
    out: list[str] = []
    in_ros = False
    args = list(argv)
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg in flags and i + 1 < len(args):
            out.append(args[i + 1])
    return out


def params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file FILE`` arguments inside ``--ros-args`` sections of ``argv``."""
    return _ros_args_values(argv, ("--params-file",))


def param_args(argv: Sequence[str], node_name: str = NODE_NAME) -> set[str]:
    """The names that ``-p NAME:=VALUE`` / ``--param`` inside ``--ros-args`` set for ``node_name``
    (``-p node:NAME:=VALUE`` for that node, or without a node name for every node of the process)."""
    out: set[str] = set()
    for value in _ros_args_values(argv, ("-p", "--param")):
        name = value.split(":=", 1)[0]
        node, sep, rest = name.rpartition(":")
        if not sep or node == node_name:
            out.add(rest)
    return out


def node_argv(argv: Sequence[str] | None, node_kwargs: Mapping[str, Any]) -> list[str]:
    """The arguments rcl reads the node's parameters from: the process's (``argv``, default
    ``sys.argv``, as ``rclpy.init``), unless ``use_global_arguments=False``, then its ``cli_args``."""
    out = list(sys.argv if argv is None else argv) if node_kwargs.get("use_global_arguments", True) else []
    cli = list(node_kwargs.get("cli_args") or [])
    return [*out, "--", *cli] if cli else out  # "--": the process's --ros-args end before the node's


def node_overrides(overrides: Mapping[str, Any], fqn: str, argv: Sequence[str]) -> tuple[dict[str, Any], str]:
    """The node's overrides for the monitor (as :func:`monitor_overrides`) without other nodes' keys,
    and the one warning line that names those ("" when there are none).

    A name the monitor does not have is another node's when only sections for every node set it
    (``/**:``, ``/*:``, ``/car1/*:`` of a ``--params-file`` in ``argv``, as a fleet's vehicle_info
    file beside the node's own section): it is dropped. Set by the node's own section
    (``skid_monitor:``, ``/**/skid_monitor:``, ``/car1/skid_monitor:``) or by ``-p``, it is kept,
    for ``core.params.validate`` to refuse (a typo must not silently keep a default).
    """
    node_name = fqn.rstrip("/").rsplit("/", 1)[-1]
    named = param_args(argv, node_name)
    foreign: dict[str, list[tuple[str, tuple[str, ...]]]] = {}  # name → [(file, its sections for every node)]
    for path in params_files(argv):
        found = select(params_sections(read_text(path, "parameter file"), path), lambda s: s.matches(fqn), node_name,
                       known=lambda n: n in SPECS or is_ros_own(n))
        named |= found.named
        for name in found.foreign:
            foreign.setdefault(name, []).append((path, found.foreign_in))
    dropped = sorted(n for n in foreign if n not in named and n in overrides)
    kept = monitor_overrides({n: v for n, v in overrides.items() if n not in dropped})
    if not dropped:
        return kept, ""
    files = sorted({f for n in dropped for f, _ in foreign[n]})
    where = sorted({p for n in dropped for _, patterns in foreign[n] for p in patterns})
    return kept, foreign_warning(dropped, where, ", ".join(files))


MAX_DOMAIN_ID = 232  # the largest ROS_DOMAIN_ID the DDS port mapping allows (ROS 2 docs)


def check_domain_id(environ: Mapping[str, str] | None = None) -> None:
    """UserError when ROS_DOMAIN_ID is set to an integer outside 0–232. The DDS layer would print
    its own error for it and end the process with status 1. A non-integer is rcl's to refuse,
    in one line."""
    text = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "").strip()
    try:
        domain = int(text)
    except ValueError:
        return
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise UserError(f"ROS_DOMAIN_ID={text}: must be from 0 to {MAX_DOMAIN_ID}")


def check_params_files(argv: Sequence[str] | None = None) -> None:
    """Raise UserError naming the file when a ``--params-file`` is missing or not YAML.

    rcl would fail on these too, but with a multi-line message that does not name the cause.
    """
    for name in params_files(sys.argv if argv is None else argv):
        problem = _file_problem(Path(name))
        if problem:
            raise UserError(f"cannot load parameters: {name}: {problem}")


def _file_problem(path: Path) -> str:
    """Why rcl would not load the parameter file ``path``; "" when it would."""
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return "no such file"
    except (OSError, UnicodeDecodeError) as exc:
        return str(exc)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        return "not valid YAML" + (f" at line {mark.line + 1}" if mark is not None else "")
    return "" if doc is None else _structure_problem(doc)


def _structure_problem(doc: Any, where: str = "") -> str:
    """What rcl's parameter-file parser would refuse in the layout (``node: ros__parameters: ...``)."""
    if not isinstance(doc, Mapping):
        return f"expected a mapping of node names to ros__parameters{where}"
    for key, body in doc.items():
        if key == "ros__parameters":
            continue
        if not isinstance(body, Mapping):
            return f"entry {key!r} must contain ros__parameters"
        if "ros__parameters" not in body:
            inner = _structure_problem(body, f" under {key!r}")
            if inner:
                return inner
    return ""
