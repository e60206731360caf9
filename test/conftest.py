"""Shared fixtures for tests that run real DDS between real processes (loopback only).

- ``colcon_install`` (session): ``colcon build`` of this repository into a temp dir; yields an
  ``Install`` with the prefix and the environment that ``source install/setup.sh`` gives.
- ``install.executable("node")``: found the way ``ros2 run`` finds it:
  ``get_package_prefix('skid_monitor')`` under that environment + ``lib/skid_monitor/<name>``.
- ``ros_domain``: a ROS_DOMAIN_ID from the test module's ``ROS_DOMAIN_RANGE = (lo, hi)``
  (default 10–29); each engineer's module uses its own range so parallel runs do not meet.
- ``start_node``: factory that starts an executable with a domain, LOCALHOST discovery and
  ``--ros-args``; every process it started is stopped (SIGINT, then SIGKILL) at teardown.
- ``dds_peer``: factory of ``DdsPeer`` — an rclpy context in the test process on a given domain,
  with publishers, recording subscriptions and service calls, spun in a background thread.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "skid_monitor"
DEFAULT_DOMAIN_RANGE = (10, 29)

# Every DDS participant of the test process stays on this machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


# ---------------------------------------------------------------------------------------------
# colcon build and the installed environment


@dataclass
class Install:
    """A colcon install prefix of this repository and the environment its setup.sh sets."""

    prefix: Path
    env: dict[str, str]

    def package_prefix(self, package: str = PACKAGE) -> Path:
        """``ament_index_python.get_package_prefix`` evaluated under this environment."""
        code = f"from ament_index_python.packages import get_package_prefix; print(get_package_prefix({package!r}))"
        out = subprocess.run([sys.executable, "-c", code], env=self.env, capture_output=True, text=True,
                             timeout=60, check=True)
        return Path(out.stdout.strip())

    def executable(self, name: str = "node", package: str = PACKAGE) -> Path:
        """lib/<package>/<name> under the package prefix, as ``ros2 run package name`` finds it."""
        path = self.package_prefix(package) / "lib" / package / name
        assert path.is_file() and os.access(path, os.X_OK), f"{path} is not an installed executable"
        return path

    def share(self, package: str = PACKAGE) -> Path:
        return self.package_prefix(package) / "share" / package


def _sourced_env(setup_sh: Path, base: dict[str, str]) -> dict[str, str]:
    out = subprocess.run(["bash", "-c", f'. "{setup_sh}" >/dev/null && env -0'], env=base,
                         capture_output=True, timeout=60, check=True)
    env = {}
    for item in out.stdout.split(b"\0"):
        if b"=" in item:
            k, v = item.split(b"=", 1)
            env[k.decode()] = v.decode()
    return env


def build_install(base_dir: Path, repo: Path = REPO) -> Install:
    """``colcon build --merge-install`` of ``repo`` into ``base_dir``; raises with colcon's output on failure."""
    cmd = [
        sys.executable, "-m", "colcon", "--log-base", str(base_dir / "log"), "build",
        "--base-paths", str(repo), "--build-base", str(base_dir / "build"),
        "--install-base", str(base_dir / "install"), "--merge-install",
        "--event-handlers", "console_direct-",
    ]
    base_env = dict(os.environ)
    base_env.pop("PYTHONPATH", None)  # the node must run from the install, not from the source tree
    venv_bin = str(Path(sys.executable).parent)
    base_env["PATH"] = venv_bin + os.pathsep + base_env.get("PATH", "")
    done = subprocess.run(cmd, cwd=base_dir, env=base_env, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        raise RuntimeError(f"colcon build failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    prefix = base_dir / "install"
    return Install(prefix, _sourced_env(prefix / "setup.sh", base_env))


@pytest.fixture(scope="session")
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> Install:
    """This repository built and installed by colcon once per test session."""
    return build_install(tmp_path_factory.mktemp("colcon"))


# ---------------------------------------------------------------------------------------------
# Domains


_pools: dict[tuple[int, int], Iterator[int]] = {}
_pools_lock = threading.Lock()


def next_domain(lo: int, hi: int) -> int:
    """The next ROS_DOMAIN_ID of the range lo..hi (inclusive), cycling."""
    with _pools_lock:
        pool = _pools.setdefault((lo, hi), itertools.cycle(range(lo, hi + 1)))
        return next(pool)


@pytest.fixture
def ros_domain(request: pytest.FixtureRequest) -> int:
    """A ROS_DOMAIN_ID from the module's ``ROS_DOMAIN_RANGE`` (default 10–29)."""
    lo, hi = getattr(request.module, "ROS_DOMAIN_RANGE", DEFAULT_DOMAIN_RANGE)
    return next_domain(lo, hi)


def ros_env(base: dict[str, str], domain_id: int, log_dir: Path | None = None) -> dict[str, str]:
    """``base`` with the domain, LOCALHOST discovery, unbuffered output and a private log dir."""
    env = dict(base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    if log_dir is not None:
        env["ROS_LOG_DIR"] = str(log_dir)
    return env


# ---------------------------------------------------------------------------------------------
# Processes


@dataclass
class NodeProcess:
    """A started executable; stdout/stderr go to files so a full pipe never blocks it."""

    proc: subprocess.Popen
    stdout_path: Path
    stderr_path: Path
    cmd: list[str] = field(default_factory=list)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def wait(self, timeout: float = 20.0) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig``, wait; SIGKILL if it does not end in ``timeout``. Returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                return self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
                raise
        return self.proc.returncode


def die_with_parent() -> None:
    """preexec_fn: the child gets SIGTERM when the test process dies (no orphans even if pytest is killed)."""
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


@pytest.fixture
def start_node(colcon_install: Install, tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Factory: ``start_node(domain_id, ros_args=[...], executable='node', args=[], env={})``."""
    started: list[NodeProcess] = []
    counter = itertools.count()

    def start(domain_id: int, ros_args: Sequence[str] = (), executable: str = "node",
              args: Sequence[str] = (), env: dict[str, str] | None = None) -> NodeProcess:
        exe = colcon_install.executable(executable)
        cmd = [str(exe), *args]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        n = next(counter)
        out, err = tmp_path / f"{executable}{n}.stdout", tmp_path / f"{executable}{n}.stderr"
        full_env = ros_env(colcon_install.env, domain_id, tmp_path / "ros_log")
        full_env.update(env or {})
        with open(out, "wb") as fo, open(err, "wb") as fe:
            proc = subprocess.Popen(cmd, env=full_env, stdout=fo, stderr=fe, cwd=tmp_path,
                                    start_new_session=True, preexec_fn=die_with_parent)
        np_ = NodeProcess(proc, out, err, cmd)
        started.append(np_)
        return np_

    yield start
    for p in started:
        if p.alive():
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.stop(signal.SIGINT, timeout=5)
        with contextlib.suppress(ProcessLookupError, PermissionError):  # leftovers of its session
            os.killpg(p.pid, signal.SIGKILL)


# ---------------------------------------------------------------------------------------------
# A DDS peer in the test process


class Recorder:
    """Messages of one subscription with their receive times (time.monotonic), thread-safe waits."""

    def __init__(self) -> None:
        self.msgs: list[Any] = []
        self.times: list[float] = []
        self.subscription: Any = None
        self._cond = threading.Condition()

    def __call__(self, msg: Any) -> None:
        with self._cond:
            self.msgs.append(msg)
            self.times.append(time.monotonic())
            self._cond.notify_all()

    def __len__(self) -> int:
        return len(self.msgs)

    def get_publisher_count(self) -> int:
        return self.subscription.get_publisher_count()

    def wait_count(self, n: int, timeout: float = 10.0) -> bool:
        """True once at least ``n`` messages were received; False after ``timeout`` s."""
        return self.wait_for(lambda msgs: len(msgs) >= n, timeout)

    def wait_for(self, pred: Callable[[list[Any]], bool], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not pred(self.msgs):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True


class DdsPeer:
    """An rclpy context + node on ``domain_id`` in the test process, spun in a background thread."""

    def __init__(self, domain_id: int, name: str = "test_peer") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=_no_signals())
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):
            pass

    def publisher(self, msg_type: Any, topic: str, qos: Any = 10) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def subscribe(self, msg_type: Any, topic: str, qos: Any = 10) -> Recorder:
        rec = Recorder()
        rec.subscription = self.node.create_subscription(msg_type, topic, rec, qos)
        return rec

    def wait_matched(self, endpoints: Sequence[Any], timeout: float = 15.0) -> bool:
        """True once every publisher has a subscriber and every subscription a publisher."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all((e.get_subscription_count() if hasattr(e, "get_subscription_count")
                    else e.get_publisher_count()) > 0 for e in endpoints):
                return True
            time.sleep(0.02)
        return False

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0, resend: float = 2.0) -> Any:
        """Call a service and return the first response (raises TimeoutError); the request (the
        tests' are idempotent: get/set/describe parameters) is sent again every ``resend`` s.

        ``wait_for_service`` can return before the server has matched this client's response
        reader (or on the graph entry of a server that just exited, when a node is restarted on
        the same domain): DDS then drops that one request or response, and a real client retries.
        """
        client: Any = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"service {name} not available")
            futures = [client.call_async(request)]
            start = time.monotonic()
            while True:
                for future in futures:
                    if future.done():
                        return future.result()
                waited = time.monotonic() - start
                if waited > timeout:
                    raise TimeoutError(f"service {name} did not answer ({len(futures)} requests in {timeout:g} s)")
                if waited > resend * len(futures):
                    futures.append(client.call_async(request))
                time.sleep(0.005)
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.context.try_shutdown()
        self._thread.join(timeout=5)
        with contextlib.suppress(Exception):
            self.node.destroy_node()


def _no_signals() -> Any:
    from rclpy.signals import SignalHandlerOptions

    return SignalHandlerOptions.NO


@pytest.fixture
def dds_peer() -> Iterator[Callable[[int], DdsPeer]]:
    """Factory: ``dds_peer(domain_id)``; every peer is shut down at teardown."""
    peers: list[DdsPeer] = []

    def make(domain_id: int, name: str = "test_peer") -> DdsPeer:
        peer = DdsPeer(domain_id, name)
        peers.append(peer)
        return peer

    yield make
    for p in peers:
        p.close()
