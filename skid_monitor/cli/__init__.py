"""The ``skid-monitor`` command line: one module per subcommand, loaded on demand.

Each module ``skid_monitor.cli.<name>`` provides ``add_arguments(parser)`` and ``run(args) -> int``.
User mistakes (``UserError``) are printed as one line and exit with status 2; so is an OS error on a
named file (an output file that cannot be written, a full disk). Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import sys

from skid_monitor.errors import UserError

__all__ = ["COMMANDS", "build_parser", "main"]

COMMANDS: dict[str, str] = {
    "demo": "replay the bundled sample drive through the node and print the skid-risk events",
    "replay": "run a rosbag2 (sqlite3, mcap) or ROS 1 bag through the monitor pipeline",
    "canlog": "run CAN logs (.asc .blf .log .trc .csv .mf4) through the monitor pipeline",
    "fig2": "draw the paper's Fig. 2 (a-f) and the V_Xstab curves from the model as PNG",
    "scenarios": "run the simulated scenario benchmark and print its table",
    "bench": "print the performance figures of the README",
}


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand; a command whose module is missing from this build has none."""
    parser = argparse.ArgumentParser(
        prog="skid-monitor",
        description="Skid monitor for rear-drive vehicles (Klets, eq. 23): V > V_Xstab means skid risk.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            p.set_defaults(_module=None)
            continue
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``skid-monitor`` with ``argv`` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args._module is None:
        print(f"skid-monitor: error: command {args.command!r} is not available in this build", file=sys.stderr)
        return 2
    try:
        return int(args._module.run(args) or 0)
    except UserError as exc:
        print(f"skid-monitor {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"skid-monitor {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:
        if exc.filename is not None:
            where = f"{exc.filename}: "
        elif exc.errno in (errno.ENOSPC, errno.EDQUOT):  # a buffered write does not name its file
            where = "writing the outputs: "
        else:  # not about a file: a bug, shown with its traceback
            raise
        print(f"skid-monitor {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
