"""``skid-monitor demo``: the bundled sample drive through the node, live over DDS where rclpy imports.

Live: the node runs as a subprocess (the colcon-installed ``node`` when ament_index finds the
package, else ``python -m skid_monitor.ros.node``) with ``use_sim_time:=true`` and the sample drive's
parameters, on a private ROS_DOMAIN_ID with LOCALHOST discovery; this process plays the bag with
/clock and records the node's outputs. The same bag is also replayed offline through the same
pipeline (result table, timeline, output bag) and the two sets of events are compared.
Offline (``--offline``, or rclpy missing, or the node not reachable): the replay only.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, cast

DATA = Path(__file__).resolve().parents[1] / "data"
SAMPLE_BAG = DATA / "sample_drive.mcap"
SAMPLE_PARAMS = DATA / "sample_drive.yaml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", default="out/demo", help="where the files go (default: out/demo)")
    parser.add_argument("--offline", action="store_true", help="do not start the node: offline replay only")
    parser.add_argument("--rate", type=float, default=2.0, metavar="R",
                        help="live playback speed factor (default 2: the 28 s drive in about 14 s)")
    parser.add_argument("--domain", type=int, metavar="ID",
                        help="ROS_DOMAIN_ID of the live run (default: the first of 90-101 without other nodes)")
    parser.add_argument("--timeout", type=float, default=30.0, metavar="S",
                        help="how long to wait for the node to come up (default 30 s)")


class LiveFailedError(Exception):
    """The live run could not be done; the message says why."""


def node_command() -> tuple[list[str], str]:
    """The node's command line and how it was found."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        try:
            exe = Path(get_package_prefix("skid_monitor")) / "lib" / "skid_monitor" / "node"
            if exe.is_file() and os.access(exe, os.X_OK):
                return [str(exe)], f"installed node {exe}"
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    how = "python -m skid_monitor.ros.node (package not installed by colcon)"
    return [sys.executable, "-m", "skid_monitor.ros.node"], how


def _stop(proc: subprocess.Popen[bytes]) -> str:
    """SIGINT, then SIGKILL after 10 s; how it ended."""
    if proc.poll() is not None:
        return f"node had exited ({proc.returncode})"
    proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=10)
        return "node stopped cleanly" if code == 0 else f"node exited with status {code}"
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)
        return "node did not stop on SIGINT within 10 s and was killed"


def _private_context(domain: int | None) -> tuple[Any, int]:
    """An rclpy context on ``domain``, or on the first of 90–101 (from a pid-based start) where no
    other ROS node is seen within 0.5 s."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    candidates = [domain] if domain is not None else [90 + (os.getpid() + k) % 12 for k in range(12)]
    for i, d in enumerate(candidates):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=d, signal_handler_options=SignalHandlerOptions.NO)
        if domain is not None or i == len(candidates) - 1:
            return context, d
        probe = rclpy.create_node("skid_monitor_demo_probe", context=context)
        time.sleep(0.5)
        others = [n for n in probe.get_node_names() if n != "skid_monitor_demo_probe"]
        probe.destroy_node()
        if not others:
            return context, d
        context.try_shutdown()
    raise AssertionError("unreachable")


def run_live(out: Path, rate: float, domain: int | None, timeout: float) -> dict[str, Any]:
    """Start the node, play the sample bag at ``rate``, record the outputs; raise LiveFailedError."""
    import rclpy
    from rclpy.exceptions import InvalidHandle
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    from skid_monitor.bag.reader import BagInput
    from skid_monitor.io.param_files import load_params_file
    from skid_monitor.ros.playback import Collector, Player, live_events

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    cmd, how = node_command()
    cmd += ["--ros-args", "-p", "use_sim_time:=true", "--params-file", str(SAMPLE_PARAMS)]
    env = dict(os.environ, PYTHONUNBUFFERED="1", ROS_LOG_DIR=str(out / "ros_log"))
    if cmd[0] == sys.executable:
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    log_path = out / "node.log"
    params = load_params_file(SAMPLE_PARAMS)
    context, domain = _private_context(domain)
    env["ROS_DOMAIN_ID"] = str(domain)
    print(f"demo: live over DDS: starting the node (ROS_DOMAIN_ID={domain}, LOCALHOST discovery), "
          f"playing {SAMPLE_BAG.name} with /clock at {rate:g}× ...", flush=True)
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + timeout  # from the node's start: this process's own set-up counts too
    stopped = ""
    try:
        node = rclpy.create_node("skid_monitor_demo", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def spin() -> None:
            try:
                while context.ok():
                    executor.spin_once(timeout_sec=0.05)
            except (ExternalShutdownException, _rclpy.RCLError, InvalidHandle):  # the context is shut down
                pass

        thread = threading.Thread(target=spin, daemon=True)
        thread.start()
        with BagInput(SAMPLE_BAG, params) as source:
            player = Player(node, source)
            collector = Collector(node, lambda: player.now_ns)
            while True:
                late = time.monotonic() > deadline  # read first: a match seen after this came too late
                if not late and collector.matched() and player.wait_for_subscribers(0.05):
                    break
                if proc.poll() is not None:
                    tail = log_path.read_text(errors="replace").strip().splitlines()[-1:] or ["(no output)"]
                    raise LiveFailedError(f"the node exited with status {proc.returncode}: {tail[0]}")
                if late:
                    raise LiveFailedError(f"the node did not connect within {timeout:g} s (see {log_path})")
                time.sleep(0.05)
            report = player.play(rate)
            if report.interrupted:
                raise KeyboardInterrupt
            n, quiet_since = -1, time.monotonic()
            while time.monotonic() - quiet_since < 0.5:  # until the outputs stop arriving
                if len(collector.records) != n:
                    n, quiet_since = len(collector.records), time.monotonic()
                time.sleep(0.05)
        stopped = _stop(proc)
        risk = collector.series("/skid_risk")
        eps = collector.series("/epsilon_z")
        n_bag = collector.write_bag(out / "live_outputs")
    finally:
        if not stopped:
            stopped = _stop(proc)
        context.try_shutdown()
    if not risk:
        raise LiveFailedError(f"no /skid_risk received from the node (see {log_path})")
    return {"how": how, "play": report, "events": live_events(risk, eps), "cycles": len(risk),
            "stopped": stopped, "bag": out / "live_outputs", "bag_messages": n_bag, "log": log_path}


def _compare(live: list[Any], offline: list[Any], dt: float) -> str:
    """How the live events agree with the offline ones: edge differences in ms and in cycles of ``dt`` s."""
    if len(live) != len(offline):
        return f"live and offline differ: {len(live)} live event(s), {len(offline)} offline"
    if not live:
        return "live and offline agree: no events"
    worst = max(max(abs(a.start - b.start), abs(a.end - b.end)) for a, b in zip(live, offline, strict=True))
    return (f"live and offline agree: {len(live)} event(s), edges within {worst * 1e3:.0f} ms "
            f"({worst / dt:.1f} cycles)")


def run(args: argparse.Namespace) -> int:
    from skid_monitor.bag.replay import replay_bag
    from skid_monitor.errors import UserError, make_output_dir
    from skid_monitor.io.param_files import load_params_file

    if not SAMPLE_BAG.is_file():
        raise UserError(f"the bundled sample drive is missing: {SAMPLE_BAG} (tools/make_sample_drive.py makes it)")
    if not args.rate > 0:
        raise UserError(f"--rate must be > 0, got {args.rate:g}")
    if not args.timeout > 0:
        raise UserError(f"--timeout must be > 0, got {args.timeout:g}")
    if args.domain is not None:
        from skid_monitor.ros.params import check_domain_id

        check_domain_id({"ROS_DOMAIN_ID": str(args.domain)})
    out = make_output_dir(args.out)
    params = load_params_file(SAMPLE_PARAMS)
    live: dict[str, Any] | None = None
    why = "--offline"
    if not args.offline:
        try:
            import rclpy  # noqa: F401
            import rosgraph_msgs.msg  # noqa: F401
        except ImportError as exc:
            why = f"rclpy is not available ({exc})"
        else:
            try:
                live = run_live(out, args.rate, args.domain, args.timeout)
            except LiveFailedError as exc:
                why = f"the live run failed: {exc}"
            except (RuntimeError, OSError) as exc:  # rclpy's errors (RCLError...), the node's process
                first = (str(exc).strip().splitlines() or [""])[0]
                why = f"the live run failed: {type(exc).__name__}: {first}"
    rep = replay_bag(SAMPLE_BAG, out, params, progress=False)
    t0 = rep.t0
    if live is not None:
        play = live["play"]
        print(f"demo: live: {live['how']}, use_sim_time, {SAMPLE_PARAMS.name}; {play.bag_seconds:.1f} s of bag "
              f"time played in {play.wall_seconds:.1f} s; {live['cycles']} cycles received; {live['stopped']}")
        print(f"live skid-risk events from the node's /skid_risk (times from the bag start, t0 = {t0:.3f} s):")
        if not live["events"]:
            print("  no skid-risk events")
        for i, e in enumerate(live["events"], 1):
            print(f"  {i}: t = {e.start - t0:.2f} … {e.end - t0:.2f} s ({e.end - e.start:.2f} s), "
                  f"peak ε_z = {e.peak_epsilon_z:.3f} rad/s²")
        print("offline replay of the same bag through the same pipeline:")
    else:
        print(f"demo: offline (the node is not started: {why})")
    for line in rep.lines():
        print(line)
    if live is not None:
        print(_compare(live["events"], rep.events, 1.0 / float(cast(float, params["rate_hz"]))))
        print(f"wrote live outputs of the node: {live['bag']} ({live['bag_messages']} messages), node log: "
              f"{live['log']}")
    return 130 if rep.interrupted else 0
