#!/usr/bin/env python3
"""Write config/skid_monitor.yaml (every parameter, its default, unit and meaning) from ``PARAMS``.

    python tools/param_yaml.py --write     # regenerate config/skid_monitor.yaml after a change to PARAMS
    python tools/param_yaml.py --check     # exit 1 if the committed file differs
    python tools/param_yaml.py             # the file, on stdout

``skid_monitor.core.params.PARAMS`` is the one home of every parameter; this file is generated from
it and ``test/unit/test_param_yaml.py`` holds the two equal. Parameters are grouped by their dotted
prefix (``vehicle.mass`` under ``vehicle:``), each group where its first member is in ``PARAMS``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run from a checkout without an install
    sys.path.insert(0, str(ROOT))

import yaml  # noqa: E402

from skid_monitor.core.params import NODE_NAME, PARAMS, ParamSpec  # noqa: E402

OUT = ROOT / "config" / "skid_monitor.yaml"
SECTION = f"/**/{NODE_NAME}"  # the node in any namespace; unknown keys refused (rcl's wildcard)
WIDTH = 110

HEADER = f"""\
# Every parameter of the {NODE_NAME} node at its default, with its unit, range and meaning.
# GENERATED from skid_monitor/core/params.py (PARAMS) by tools/param_yaml.py: do not edit here;
# change PARAMS and run  python tools/param_yaml.py --write
# The values are the paper's vehicle (Klets; docs/MODEL.md). A file of your own needs only the
# parameters it changes: the others keep these defaults.
# Use:      ros2 run {NODE_NAME} node --ros-args --params-file config/{NODE_NAME}.yaml
# Offline:  skid-monitor replay BAG --params config/{NODE_NAME}.yaml
# The key {SECTION} applies to the node in any namespace (launch namespace:=car1), and a
# key the node does not have is refused (a typo must not keep the default). Under /** (a section
# every node reads) other nodes' keys are ignored with a warning that names them.
"""

FOOTER = """\
    # QoS of a topic, over qos.inputs and the defaults (rclpy's QoSOverridingOptions), e.g.:
    # qos_overrides:
    #   /wheel_speeds:
    #     subscription:
    #       reliability: reliable
"""


def _num(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return str(int(x)) if x == int(x) and abs(x) < 1e12 else f"{x:g}"


def scalar(value: Any) -> str:
    """A default as YAML that rcl reads with the parameter's type (a double keeps its dot)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        plain = value and yaml.safe_load(value) == value and value.strip() == value and ":" not in value
        return value if plain else json.dumps(value)
    return json.dumps(value)


def constraint(p: ParamSpec) -> str:
    """The unit, the range or the choices, and read-only, as a comment's tail."""
    parts = [("dimensionless" if p.unit == "1" else p.unit)] if p.unit else []
    if p.choices:
        parts.append(" | ".join(p.choices))
    elif p.lo is not None and p.hi is not None:
        parts.append(("(" if p.lo_open else "[") + f"{_num(p.lo)}, {_num(p.hi)}]")
    elif p.lo is not None:
        parts.append((">" if p.lo_open else "≥") + f" {_num(p.lo)}")
    elif p.hi is not None:
        parts.append(f"≤ {_num(p.hi)}")
    if p.read_only:
        parts.append("read-only (set at start-up)")
    return ", ".join(parts)


def _comment(p: ParamSpec, indent: str) -> list[str]:
    tail = constraint(p)
    text = p.description + (f" — {tail}" if tail else "")
    return textwrap.wrap(text, WIDTH, initial_indent=indent + "# ", subsequent_indent=indent + "#   ",
                         break_on_hyphens=False, break_long_words=False)


def _tree(params: list[tuple[list[str], ParamSpec]]) -> list[tuple[str, Any]]:
    """(key, spec or subtree) in the order of each key's first parameter."""
    groups: dict[str, list[tuple[list[str], ParamSpec]]] = {}
    leaves: dict[str, ParamSpec] = {}
    order: list[str] = []
    for path, p in params:
        head = path[0]
        if head not in order:
            order.append(head)
        if len(path) == 1:
            leaves[head] = p
        else:
            groups.setdefault(head, []).append((path[1:], p))
    clash = set(leaves) & set(groups)
    assert not clash, f"a parameter is also a prefix of others: {sorted(clash)}"
    return [(k, leaves[k] if k in leaves else _tree(groups[k])) for k in order]


def _emit(tree: list[tuple[str, Any]], depth: int, out: list[str]) -> None:
    indent = "  " * depth
    for key, node in tree:
        if isinstance(node, ParamSpec):
            out += _comment(node, indent)
            out.append(f"{indent}{key}: {scalar(node.default)}")
        else:
            out.append(f"{indent}{key}:")
            _emit(node, depth + 1, out)


def render() -> str:
    """The text of config/skid_monitor.yaml."""
    lines = [f"{SECTION}:", "  ros__parameters:"]
    _emit(_tree([(p.name.split("."), p) for p in PARAMS]), 2, lines)
    return HEADER + "\n".join(lines) + "\n" + FOOTER


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help="write config/skid_monitor.yaml")
    group.add_argument("--check", action="store_true", help="exit 1 if config/skid_monitor.yaml differs")
    args = parser.parse_args(argv)
    text = render()
    if args.write:
        OUT.write_text(text, encoding="utf-8")
    elif args.check:
        if OUT.read_text(encoding="utf-8") != text:
            print(f"{OUT}: out of date with PARAMS; run python tools/param_yaml.py --write", file=sys.stderr)
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
