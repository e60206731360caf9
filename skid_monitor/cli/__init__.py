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

__all__ = ["COMMANDS", "OPTIONAL_MODULES", "build_parser", "main"]

# Imports of optional features → the setup.py extra that installs them (pip only: rosdep has no key
# for them, so package.xml does not name them). A command that needs a missing one says so in one
# line (exit 2) instead of a traceback.
OPTIONAL_MODULES: dict[str, str] = {
    "opendbc": "opendbc", "vehiclemodels": "sim", "asammdf": "mf4",
    "dask": "fleet", "distributed": "fleet", "pyarrow": "fleet", "duckdb": "fleet", "fsspec": "fleet",
    "bokeh": "fleet",
}

COMMANDS: dict[str, str] = {
    "demo": "replay the bundled sample drive through the node and print the skid-risk events",
    "replay": "run a rosbag2 (sqlite3, mcap) or ROS 1 bag through the monitor pipeline",
    "canlog": "run CAN logs (.asc .blf .log .trc .csv .mf4) through the monitor pipeline",
    "fig2": "draw the paper's Fig. 2 (a-f) and the V_Xstab curves from the model as PNG",
    "scenarios": "run the simulated scenario benchmark and print its table",
    "fleet": "run many CAN logs and bags on Dask into a Parquet dataset (cycles, events, drives)",
    "bench": "print the performance figures of the README",
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand; a command whose module is missing from this build has none.

    ``command``: only that subcommand's module is imported and its options added (the others are
    listed, without options): what ``main`` does when the command line names one, so that a command
    does not pay for importing every other one."""
    parser = argparse.ArgumentParser(
        prog="skid-monitor",
        description="Skid monitor for rear-drive vehicles (Klets, eq. 23): V > V_Xstab means skid risk.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if command is not None and name != command:
            continue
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
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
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
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        if top not in OPTIONAL_MODULES:
            raise
        extra = OPTIONAL_MODULES[top]
        print(f"skid-monitor {args.command}: error: needs {top}, which is not installed: pip install "
              f"'.[{extra}]' in the checkout (setup.py's extra {extra!r})", file=sys.stderr)
        return 2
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
