"""Soak: an accelerated hour of 100 Hz driving through the Monitor, and a real node over DDS.

``soak_monitor``: the simulator's drives (steady bend + power oversteer) repeated with continuing
timestamps, through ``run_offline`` as fast as the machine goes; measured: RSS (/proc/self/statm)
after warm-up and at the end, the live-object count of the garbage collector before/after,
tracemalloc's peak and retained memory over a final window, the Monitor's counts (every sample used
or rejected, none left buffered) and the cycle time. Target: RSS growth ≤ 5 MB, no object growth.

``soak_node``: ``python -m skid_monitor.ros.node`` in its own process on a private ROS domain (loopback
only); this process publishes wheel speeds, IMU and steering at 100 Hz for ``duration`` s and
reads the node's VmRSS from /proc/<pid>/status; measured: RSS growth, output rate, diagnostics.

Run alone: ``python -m benchmarks.soak [--quick] [--node-seconds N]`` (or tools/soak.py).
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
import tracemalloc
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Any

from benchmarks import BenchRow

AREA = "soak"
RSS_TARGET_MB = 5.0
NODE_DOMAIN = int(os.environ.get("SKID_SOAK_DOMAIN", "88"))  # from the soak's own range 70–89
_PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes(pid: int | None = None) -> int:
    """Resident set size of this process (statm) or of ``pid`` (VmRSS in /proc/<pid>/status)."""
    if pid is None:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * _PAGE
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise OSError(f"no VmRSS for pid {pid}")


# ---------------------------------------------------------------------------------------------- drive


def drive_loop() -> tuple[list[Any], float, dict[str, Any]]:
    """One lap of simulated driving (samples from t = 0), its period (s) and its vehicle parameters."""
    from skid_monitor.sim.simulator import simulate, standard_power_oversteer, standard_steady_bend

    samples: list[Any] = []
    offset = 0.0
    params: dict[str, Any] = {}
    for scenario in (standard_steady_bend(), standard_power_oversteer()):
        run = simulate(scenario)
        params = run.params()
        first = run.samples[0].t
        samples.extend(replace(s, t=round(s.t - first + offset, 6)) for s in run.samples)
        offset = samples[-1].t + 0.01
    return samples, offset, params


def laps(lap: list[Any], period: float, t_end: float, t_start: float = 0.0) -> Iterator[Any]:
    """The lap repeated with continuing timestamps, samples with t_start ≤ t < t_end."""
    k = int(t_start // period)
    while True:
        off = k * period
        if off >= t_end:
            return
        for s in lap:
            t = round(s.t + off, 6)
            if t >= t_end:
                return
            if t >= t_start:
                yield replace(s, t=t)
        k += 1


@dataclass
class SoakResult:
    """Figures of one Monitor soak run."""

    drive_s: float
    wall_s: float
    cycles: int
    samples: int
    rss_after_warmup: int
    rss_end: int
    rss_max: int
    objects_before: int
    objects_after: int
    tracemalloc_window_s: float
    tracemalloc_peak: int
    tracemalloc_retained: int
    unaccounted: int  # pushed samples neither used, rejected nor buffered (must be 0)
    buffered_end: int  # samples still waiting after the run (must be 0)
    statuses: Counter = field(default_factory=Counter)
    flagged_cycles: int = 0
    counts: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def rss_growth_mb(self) -> float:
        return (self.rss_end - self.rss_after_warmup) / 2**20

    @property
    def us_per_cycle(self) -> float:
        return self.wall_s / self.cycles * 1e6 if self.cycles else math.nan


def _unaccounted(counts: dict[str, dict[str, int]]) -> int:
    bad = 0
    for c in counts.values():
        done = c.get("used", 0) + c.get("buffered", 0) + c.get("standby", 0) + sum(
            v for k, v in c.items() if k.startswith("rejected"))
        bad += abs(c.get("received", 0) - done)
    return bad


def soak_monitor(drive_s: float = 3600.0, warmup_s: float = 60.0, tracemalloc_s: float = 120.0,
                 progress: bool = False) -> SoakResult:
    """Run ``warmup_s`` + ``drive_s`` (measured) + ``tracemalloc_s`` s of 100 Hz driving through one Monitor."""
    from skid_monitor.core.monitor import Monitor, run_offline

    lap, period, params = drive_loop()
    monitor = Monitor(params)
    statuses: Counter = Counter()
    flagged = n_samples = 0
    t_drive_end = warmup_s + drive_s
    t_total = t_drive_end + tracemalloc_s

    def counted() -> Iterator[Any]:
        nonlocal n_samples
        for s in laps(lap, period, t_total):
            n_samples += 1
            yield s

    phase = 0  # 0 warm-up, 1 measured drive, 2 tracemalloc window
    rss0 = rss1 = rss_max = objs0 = objs1 = 0
    wall0 = wall = 0.0
    cyc0 = main_cycles = 0
    next_rss = warmup_s + 60.0
    base_now = 0
    for cycles, r in enumerate(run_offline(counted(), monitor=monitor), 1):
        statuses[r.status] += 1
        flagged += r.skid_risk
        t = r.t
        if phase == 0 and t >= warmup_s:
            gc.collect()
            rss0 = rss_max = rss_bytes()
            objs0 = len(gc.get_objects())
            wall0, cyc0, phase = time.perf_counter(), cycles, 1
        elif phase == 1 and t >= next_rss:
            next_rss += 60.0
            rss_max = max(rss_max, rss_bytes())
            if progress:
                mb = rss_bytes() / 2**20
                print(f"\r  soak: {t - warmup_s:7.0f} / {drive_s:.0f} s drive, RSS {mb:7.1f} MB", end="",
                      file=sys.stderr, flush=True)
        if phase == 1 and t >= t_drive_end:
            wall, main_cycles = time.perf_counter() - wall0, cycles - cyc0
            gc.collect()
            rss1 = rss_bytes()
            rss_max = max(rss_max, rss1)
            objs1 = len(gc.get_objects())
            phase = 2
            if progress:
                print(file=sys.stderr)
            tracemalloc.start()
            base_now, _ = tracemalloc.get_traced_memory()
    gc.collect()
    now, peak = tracemalloc.get_traced_memory() if tracemalloc.is_tracing() else (0, 0)
    tracemalloc.stop()
    counts = monitor.counts()
    return SoakResult(
        drive_s=drive_s, wall_s=wall, cycles=main_cycles, samples=n_samples,
        rss_after_warmup=rss0, rss_end=rss1, rss_max=rss_max, objects_before=objs0, objects_after=objs1,
        tracemalloc_window_s=tracemalloc_s, tracemalloc_peak=peak - base_now,
        tracemalloc_retained=now - base_now, unaccounted=_unaccounted(counts),
        buffered_end=sum(c.get("buffered", 0) for c in counts.values()) + len(getattr(monitor, "_buf", ())),
        statuses=statuses, flagged_cycles=flagged, counts=counts,
    )


# ---------------------------------------------------------------------------------------------- node


@dataclass
class NodeSoakResult:
    """Figures of one node soak run over DDS."""

    duration_s: float
    rss_start: int  # after the warm-up
    rss_end: int
    rss_max: int
    published: int  # input messages published by this process
    skid_risk_msgs: int  # skid_risk messages received in the measured window
    diagnostics_levels: Counter
    last_status: str
    exit_code: int | None
    rss_trace: list[tuple[float, int]] = field(default_factory=list)

    @property
    def rss_growth_mb(self) -> float:
        return (self.rss_end - self.rss_start) / 2**20

    @property
    def output_hz(self) -> float:
        return self.skid_risk_msgs / self.duration_s if self.duration_s else math.nan


def soak_node(duration_s: float = 60.0, warmup_s: float = 10.0, rate_hz: float = 100.0,
              domain_id: int = NODE_DOMAIN, progress: bool = False) -> NodeSoakResult:
    """Start the node, feed it ``rate_hz`` inputs for warm-up + ``duration_s`` s, watch its RSS."""
    import signal
    import subprocess
    import tempfile
    import threading

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Bool, Float64

    from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate

    lap, period, params = drive_loop()
    ticks: dict[int, list[Any]] = {}
    for s in lap:
        ticks.setdefault(round(s.t * rate_hz), []).append(s)
    n_ticks = round(period * rate_hz)

    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    logdir = tempfile.mkdtemp(prefix="skid_soak_")
    env["ROS_LOG_DIR"] = logdir
    ros_args = ["--ros-args"]
    for name, value in params.items():
        ros_args += ["-p", f"{name}:={value}"]
    err = open(os.path.join(logdir, "node.stderr"), "wb")  # noqa: SIM115 - closed in finally
    proc = subprocess.Popen([sys.executable, "-m", "skid_monitor.ros.node", *ros_args], env=env,
                            stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("skid_soak_driver", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    risk: list[float] = []
    levels: Counter = Counter()
    last_status = [""]
    measuring = [False]

    def on_risk(_msg: Any) -> None:
        if measuring[0]:
            risk.append(time.monotonic())

    def on_diag(msg: Any) -> None:
        for st in msg.status:
            if st.hardware_id == "skid_monitor" or st.name.startswith("skid_monitor"):
                if measuring[0]:
                    levels[int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else int(st.level)] += 1
                last_status[0] = st.message
    node.create_subscription(Bool, "skid_risk", on_risk, 50)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    pub_w = node.create_publisher(JointState, "wheel_speeds", qos_profile_sensor_data)
    pub_i = node.create_publisher(Imu, "imu", qos_profile_sensor_data)
    pub_s = node.create_publisher(Float64, "steering_angle", qos_profile_sensor_data)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set() and ctx.ok():
            ex.spin_once(timeout_sec=0.05)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()

    js = JointState()
    js.name = ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"]
    imu = Imu()
    imu.linear_acceleration_covariance[0] = 0.0
    steer = Float64()
    published = 0
    trace: list[tuple[float, int]] = []
    exit_code = None
    try:
        deadline = time.monotonic() + 30.0  # the node must come up and subscribe
        while pub_w.get_subscription_count() == 0 or pub_s.get_subscription_count() == 0:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"node did not subscribe (exit {proc.poll()}), see {logdir}/node.stderr")
            time.sleep(0.05)
        t_begin = time.monotonic()
        total = warmup_s + duration_s
        k = 0
        rss0 = rss_max = rss_bytes(proc.pid)
        next_trace = 0.0
        while True:
            t_now = time.monotonic() - t_begin
            if t_now >= total:
                break
            if not measuring[0] and t_now >= warmup_s:
                rss0 = rss_max = rss_bytes(proc.pid)
                measuring[0] = True
            stamp = time.time()
            sec, nsec = int(stamp), int((stamp % 1.0) * 1e9)
            have_yaw = False
            for s in ticks.get(k % n_ticks, ()):
                if isinstance(s, WheelSpeeds):
                    js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
                    js.velocity = [s.fl, s.fr, s.rl, s.rr]
                    pub_w.publish(js)
                    published += 1
                elif isinstance(s, YawRate):
                    imu.angular_velocity.z = float(s.r)
                    have_yaw = True
                elif isinstance(s, Acceleration):
                    imu.linear_acceleration.x, imu.linear_acceleration.y = float(s.ax), float(s.ay)
                elif isinstance(s, Steering):
                    steer.data = float(s.angle)
                    pub_s.publish(steer)
                    published += 1
            if have_yaw:
                imu.header.stamp.sec, imu.header.stamp.nanosec = sec, nsec
                pub_i.publish(imu)
                published += 1
            if t_now >= next_trace:
                r = rss_bytes(proc.pid)
                trace.append((t_now, r))
                if measuring[0]:
                    rss_max = max(rss_max, r)
                next_trace += 5.0
                if progress:
                    print(f"\r  node soak: {t_now:5.0f} / {total:.0f} s, node RSS {r / 2**20:6.1f} MB", end="",
                          file=sys.stderr, flush=True)
            if proc.poll() is not None:
                raise RuntimeError(f"node exited ({proc.returncode}) during the soak, see {logdir}/node.stderr")
            k += 1
            sleep = t_begin + k / rate_hz - time.monotonic()
            if sleep > 0:
                time.sleep(sleep)
        measuring[0] = False
        rss1 = rss_bytes(proc.pid)
        rss_max = max(rss_max, rss1)
        if progress:
            print(file=sys.stderr)
    finally:
        stop.set()
        spinner.join(timeout=5)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                exit_code = proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                exit_code = proc.wait(timeout=10)
        else:
            exit_code = proc.returncode
        err.close()
        ctx.try_shutdown()
        node.destroy_node()
    return NodeSoakResult(duration_s=duration_s, rss_start=rss0, rss_end=rss1, rss_max=rss_max,
                          published=published, skid_risk_msgs=len(risk), diagnostics_levels=levels,
                          last_status=last_status[0], exit_code=exit_code, rss_trace=trace)


# ---------------------------------------------------------------------------------------------- bench


def monitor_rows(r: SoakResult) -> list[BenchRow]:
    """Bench rows of a Monitor soak."""
    h = f"{r.drive_s / 3600:.3g} h"
    return [
        BenchRow(AREA, f"Monitor RSS growth over {h} of 100 Hz driving", r.rss_growth_mb, "MB",
                 target=f"≤ {RSS_TARGET_MB:g} MB"),
        BenchRow(AREA, "Monitor RSS at the end", r.rss_end / 2**20, "MB"),
        BenchRow(AREA, f"live objects (gc) growth over {h}", float(r.objects_after - r.objects_before), "objects",
                 target="≈ 0"),
        BenchRow(AREA, f"tracemalloc retained over {r.tracemalloc_window_s:g} s", r.tracemalloc_retained / 1024,
                 "KiB", target="≈ 0"),
        BenchRow(AREA, f"tracemalloc peak over {r.tracemalloc_window_s:g} s", r.tracemalloc_peak / 1024, "KiB"),
        BenchRow(AREA, "soak cycle time (incl. sample generation)", r.us_per_cycle, "µs/cycle",
                 target="< 10000 (100 Hz)"),
        BenchRow(AREA, "soak speed vs real time", r.drive_s / r.wall_s if r.wall_s else math.nan, "×",
                 target="> 1"),
        BenchRow(AREA, "samples not counted as used/rejected/buffered", float(r.unaccounted), "samples",
                 target="0"),
        BenchRow(AREA, "samples left buffered at the end", float(r.buffered_end), "samples", target="0"),
    ]


def node_rows(r: NodeSoakResult, rate_hz: float = 100.0) -> list[BenchRow]:
    """Bench rows of a node soak."""
    return [
        BenchRow(AREA, f"node RSS growth over {r.duration_s:g} s of 100 Hz input (DDS)", r.rss_growth_mb, "MB",
                 target=f"≤ {RSS_TARGET_MB:g} MB"),
        BenchRow(AREA, "node RSS at the end", r.rss_end / 2**20, "MB"),
        BenchRow(AREA, "node skid_risk output rate", r.output_hz, "Hz", baseline="rate_hz",
                 baseline_value=rate_hz, target="= rate_hz"),
    ]


def run(quick: bool = False) -> list[BenchRow]:
    """Monitor soak (1 h of driving; --quick: 10 min) and node soak over DDS (60 s; --quick: 15 s)."""
    rows = monitor_rows(soak_monitor(600.0 if quick else 3600.0, warmup_s=30.0 if quick else 60.0,
                                     tracemalloc_s=20.0 if quick else 120.0))
    if os.environ.get("SKID_SOAK_NODE", "1") != "0":
        try:
            rows += node_rows(soak_node(15.0 if quick else 60.0, warmup_s=5.0 if quick else 10.0))
        except ImportError as exc:
            print(f"soak: node soak skipped ({exc})", file=sys.stderr)
    return rows


def main(argv: list[str] | None = None) -> int:
    import argparse

    from benchmarks import machine, print_rows

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="10 min of driving, 15 s node soak")
    ap.add_argument("--drive-seconds", type=float, default=None, help="drive time through the Monitor (s)")
    ap.add_argument("--node-seconds", type=float, default=None, help="node soak duration (s); 0: skip")
    args = ap.parse_args(argv)
    print(machine())
    drive = args.drive_seconds or (600.0 if args.quick else 3600.0)
    res = soak_monitor(drive, warmup_s=min(60.0, drive / 10), tracemalloc_s=20.0 if args.quick else 120.0,
                       progress=sys.stderr.isatty())
    rows = monitor_rows(res)
    print(f"statuses: {dict(res.statuses)}; flagged cycles: {res.flagged_cycles}; samples: {res.samples}")
    node_s = args.node_seconds if args.node_seconds is not None else (15.0 if args.quick else 60.0)
    if node_s > 0:
        nres = soak_node(node_s, warmup_s=min(10.0, node_s / 3), progress=sys.stderr.isatty())
        rows += node_rows(nres)
        print(f"node: published {nres.published} input messages, diagnostics levels {dict(nres.diagnostics_levels)},"
              f" last message {nres.last_status!r}, exit code {nres.exit_code}")
    print_rows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
