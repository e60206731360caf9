"""``skid-monitor replay BAG``: a rosbag2 (sqlite3, mcap) or ROS 1 bag through the node's pipeline.

With ``--profile NAME`` (or ``--dbc FILE --signals MAP``) the bag's raw CAN (``can_msgs/msg/Frame`` on
``--can-topic``, default ``/from_can_bus``) goes through the DBC path of ``canlog`` instead, and the
outputs are ``canlog``'s. Either way, a run in which a required input never arrived exits 1 and
says which (``core.monitor.status.never_arrived``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping

from skid_monitor.core.monitor.status import never_arrived
from skid_monitor.core.params import Value, defaults, validate
from skid_monitor.errors import InputFileError, UserError
from skid_monitor.io.param_files import load_params_file


def add_common(parser: argparse.ArgumentParser) -> None:
    """--params, --phi, --topic, --topic-map."""
    parser.add_argument("--params", metavar="FILE", help="ROS 2 parameter file (the YAML the node takes)")
    parser.add_argument("--phi", type=float, metavar="X", help="road grip coefficient φ (overrides --params)")
    parser.add_argument("--topic", action="append", metavar="NAME=/bag/topic", default=[],
                        help="read input NAME (wheel_speeds, imu, steering_angle, road_friction) from this "
                             "bag topic; by default '/NAME' or any '/<ns>/NAME'")
    parser.add_argument("--topic-map", metavar="MAP.yaml", help="YAML 'NAME: /bag/topic' for several inputs")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", metavar="BAG", help="rosbag2 directory, .mcap or .db3 file, or ROS 1 .bag")
    parser.add_argument("--out", metavar="DIR",
                        help="where result.csv, output_bag/ (mcap) and, with --plot, timeline.png go "
                             "(default: out/replay)")
    add_common(parser)
    add_can_source(parser)
    parser.add_argument("--no-bag", action="store_true", help="do not write the output bag")
    parser.add_argument("--plot", action="store_true", help="also draw timeline.png")
    parser.add_argument("--no-plot", action="store_true",
                        help="draw no timeline (the default; kept for scripts written before --plot)")
    parser.add_argument("--live", action="store_true",
                        help="instead: publish the input topics over DDS at bag timing with /clock, for a node "
                             "started with use_sim_time:=true (on a ROS 2 machine `ros2 bag play --clock` "
                             "does the same)")
    parser.add_argument("--rate", type=float, metavar="R", help="--live: playback speed factor (default 1)")
    parser.add_argument("--wait", type=float, metavar="S",
                        help="--live: wait up to S s for subscribers on every input topic and /clock (default 10)")
    parser.add_argument("--namespace", metavar="NS",
                        help="--live: publish under this namespace (default: '/': /wheel_speeds, ...)")


def add_can_source(parser: argparse.ArgumentParser) -> None:
    """--profile, --dbc, --signals, --can-topic: decode the bag's raw CAN (can_msgs/msg/Frame) instead."""
    can = parser.add_argument_group("raw CAN in the bag (can_msgs/msg/Frame), decoded as canlog does")
    can.add_argument("--profile", metavar="NAME", help="shipped signal map with its opendbc DBC (bmw_e9x, toyota)")
    can.add_argument("--dbc", metavar="FILE", help="DBC file (with --signals)")
    can.add_argument("--signals", metavar="MAP", help="YAML signal map (with --dbc)")
    can.add_argument("--can-topic", metavar="TOPIC",
                     help="the Frame topic (default: /from_can_bus, else the bag's one Frame topic)")


def params_from_args(args: argparse.Namespace, base: Mapping[str, Value] | None = None) -> dict[str, Value]:
    """Defaults (or ``base``), then --params, then --phi."""
    values = dict(base or defaults())
    if getattr(args, "params", None):
        values = load_params_file(args.params, base=values)
    if getattr(args, "phi", None) is not None:
        values = validate({"phi": args.phi}, values)
    return values


def topic_map_from_args(args: argparse.Namespace) -> dict[str, str]:
    from skid_monitor.bag.reader import parse_topic_args

    return parse_topic_args(getattr(args, "topic", None), getattr(args, "topic_map", None))


LIVE_ONLY = ("rate", "wait", "namespace")  # options of --live alone, and of the offline replay alone
OFFLINE_ONLY = ("out", "params", "phi", "no_bag", "plot", "no_plot", "profile", "dbc", "signals", "can_topic")


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def run(args: argparse.Namespace) -> int:
    topic_map = topic_map_from_args(args)
    given = [d for d in (OFFLINE_ONLY if args.live else LIVE_ONLY)
             if getattr(args, d) is not None and getattr(args, d) is not False]  # 0 and "" were given
    if given:  # an option that would be ignored is a mistake worth one line
        names = ", ".join(_option(d) for d in given)
        raise UserError(f"{names}: only without --live (which plays the bag to a running node and writes "
                        "nothing)" if args.live else f"{names}: only with --live")
    if args.live:
        from skid_monitor.ros.playback import play_bag

        rate = 1.0 if args.rate is None else args.rate
        wait = 10.0 if args.wait is None else args.wait
        if not rate > 0:
            raise UserError(f"--rate must be > 0, got {rate:g}")
        for line in play_bag(args.bag, topic_map, rate=rate, namespace=args.namespace or "", wait=wait).lines():
            print(line)
        return 0
    from skid_monitor.bag.replay import replay_bag

    if args.plot and args.no_plot:
        raise UserError("--plot and --no-plot: give one of them")
    if args.profile or args.dbc or args.signals:
        return _replay_can(args, topic_map)
    if args.can_topic:
        raise UserError("--can-topic: only with --profile NAME or --dbc FILE --signals MAP (the raw CAN path)")
    params = params_from_args(args)
    report = replay_bag(args.bag, args.out or "out/replay", params, topic_map, write_bag=not args.no_bag,
                        plot=args.plot)
    for line in report.lines():
        print(line)
    if report.interrupted:
        return 130
    if report.cycles == 0:
        print(f"skid-monitor replay: error: no monitor cycles: none of the input messages in {args.bag} "
              "could be used (see inputs above)")
        return 1
    missing = never_arrived(report.monitor_counts)
    if missing:
        print(f"skid-monitor replay: error: {missing} (see inputs above)", file=sys.stderr)
        return 1
    return 0


def _replay_can(args: argparse.Namespace, topic_map: Mapping[str, str]) -> int:
    """The bag's can_msgs/msg/Frame topic through the DBC path (``canlog``'s code and outputs)."""
    from pathlib import Path

    from skid_monitor.can.config import resolve
    from skid_monitor.can.logs import is_bag
    from skid_monitor.can.offline import process_log, write_outputs

    if topic_map:
        raise UserError("--topic, --topic-map: not with --profile/--dbc (the raw CAN path reads the bag's "
                        "can_msgs/msg/Frame topic: name it with --can-topic)")
    bag = Path(args.bag)
    if not bag.exists():
        raise InputFileError(f"bag not found: {bag}")
    if not is_bag(bag):
        raise InputFileError(f"{bag}: not a bag (a rosbag2 directory, .mcap, .db3 or .bag); "
                             "for a CAN log file use skid-monitor canlog")
    setup = resolve(args.profile or "", args.dbc or "", args.signals or "", args.params,
                    {"phi": args.phi} if args.phi is not None else {})
    for w in setup.warnings:
        print(f"warning: {w}", file=sys.stderr)
    out = args.out or "out/replay"
    sinks = []
    if not args.no_bag:  # written as the cycles come; none when no cycle came (the files say why)
        from skid_monitor.bag.replay import OutputBagSink
        from skid_monitor.errors import make_output_dir

        make_output_dir(out)
        sinks.append(OutputBagSink(Path(out) / "output_bag", setup.params, lazy=True))
    run = process_log(bag, setup, can_topic=args.can_topic, sinks=sinks)
    files = [str(f) for f in write_outputs(run, out, bag.stem if bag.is_file() else bag.name, setup,
                                             plot=args.plot)]
    files.extend(str(f) for s in sinks for f in s.files.values())
    print("\n".join(run.summary_lines(setup)))
    print("  wrote: " + ", ".join(files))
    if not run.results:
        print(f"skid-monitor replay: error: no monitor cycles: no frame of {bag} gave a monitor sample "
              f"(frames and ids counted in {files[1]})", file=sys.stderr)
        return 1
    missing = never_arrived(run.monitor_counts)
    if missing:
        print(f"skid-monitor replay: error: {missing} (frames and ids counted in {files[1]})", file=sys.stderr)
        return 1
    return 0
