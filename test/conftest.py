"""The test suite's layers and markers, and the fixtures of tests that run real DDS (loopback only).

Layers (a test's folder gives its marker, see ``pytest_collection_modifyitems``):

- ``unit``: test/unit, pure and fast: no process started (checked: a unit test that starts python,
  colcon, ros2 or a shell, or forks, fails), no DDS and no colcon fixture (checked), no long drive.
- ``integration``: test/integration, the commands end to end, subprocesses, simulator drives.
- ``dds``: test/dds, and every test elsewhere that takes a DDS fixture (``ros_domain``,
  ``ros_domains``, ``start_node``, ``dds_peer``): real DDS participants on their own domains.
- ``fuzz``: test/fuzz (hypothesis).
- ``slow``: set by hand on a test over ~10 s on an idle 2-core machine (catalogue sweeps, soaks).

Fixtures:

- ``colcon_install`` (session; one per xdist worker, in its own temp dir): ``colcon build`` of this
  repository; yields an ``Install`` with the prefix and the environment ``source install/setup.sh`` gives.
- ``install.executable("node")``: found the way ``ros2 run`` finds it:
  ``get_package_prefix('skid_monitor')`` under that environment + ``lib/skid_monitor/<name>``.
- ``ros_domain``, ``ros_domains(n)``: ROS_DOMAIN_IDs of this test alone, from the one allocator in
  test/dds_domains.py (file locks shared by every process on the machine; honours ROS_DOMAIN_ID).
- ``start_node``: factory that starts an executable with a domain, LOCALHOST discovery and
  ``--ros-args``; every process it started is stopped (SIGINT, then SIGKILL) at teardown.
- ``dds_peer``: factory of ``DdsPeer`` — an rclpy context in the test process on a given domain,
  with publishers, recording subscriptions and service calls, spun in a background thread; an
  exception in that thread fails the test (at the next wait, call or close, else at teardown).

The terminal summary ends with ``skipped: N`` and each reason with its count.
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
import traceback
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dds_domains
import pytest

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
PACKAGE = "skid_monitor"

# Every DDS participant of the test process stays on this machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


# ---------------------------------------------------------------------------------------------
# Layers and markers

LAYERS = ("unit", "integration", "dds", "fuzz")
DDS_FIXTURES = frozenset({"ros_domain", "ros_domains", "domain_leases", "start_node", "dds_peer"})
NOT_IN_UNIT = DDS_FIXTURES | {"colcon_install"}
# Processes a unit test may not start (a library's own helpers, e.g. fc-list or ldconfig, may run).
PROCESS_NAMES = ("python", "colcon", "ros2", "bash", "sh", "node", "skid-monitor")


def layer_of(path: Path) -> str | None:
    """The test folder (``LAYERS``) ``path`` is in, else None."""
    with contextlib.suppress(ValueError):
        parts = path.resolve().relative_to(TESTS).parts
        if len(parts) > 1 and parts[0] in LAYERS:
            return parts[0]
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The folder's marker on each test, and ``dds`` on every test that takes a DDS fixture."""
    for item in items:
        layer = layer_of(Path(str(item.path)))
        if layer is not None:
            item.add_marker(layer)
        if layer != "dds" and DDS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker("dds")


_unit_test: tuple[str, int] | None = None  # (node id, thread id) of the unit test running now


def _process_audit(event: str, args: tuple[Any, ...]) -> None:
    if _unit_test is None or event not in ("subprocess.Popen", "os.fork", "os.posix_spawn", "os.system"):
        return
    if threading.get_ident() != _unit_test[1]:
        return  # a thread an earlier test left behind
    if event == "subprocess.Popen":
        argv = args[1] if isinstance(args[1], (list, tuple)) else [args[1]]
        name = os.path.basename(str(args[0] or argv[0]))
        if not name.startswith(PROCESS_NAMES) and str(args[0] or argv[0]) != sys.executable:
            return
        what = " ".join(map(str, argv))[:120]
    else:
        what = event
    raise RuntimeError(f"{_unit_test[0]}: a unit test starts no process ({what}); move it to test/integration")


sys.addaudithook(_process_audit)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item: pytest.Item) -> Iterator[None]:
    global _unit_test
    if item.get_closest_marker("unit") is not None:
        bad = sorted(NOT_IN_UNIT & set(getattr(item, "fixturenames", ())))
        if bad:
            pytest.fail(f"a unit test takes {', '.join(bad)}: DDS and colcon tests live in test/dds or "
                        "test/integration", pytrace=False)
        _unit_test = (item.nodeid, threading.get_ident())
    try:
        yield
    finally:
        _unit_test = None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Iterator[None]:
    global _unit_test
    _unit_test = (item.nodeid, threading.get_ident()) if item.get_closest_marker("unit") is not None else None
    try:
        yield
    finally:
        _unit_test = None


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    """``skipped: N`` and each reason with its count (besides -ra's list of the tests)."""
    reports = terminalreporter.stats.get("skipped", [])
    reasons: Counter[str] = Counter()
    for rep in reports:
        longrepr = rep.longrepr
        reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
        reasons[str(reason).removeprefix("Skipped: ")] += 1
    terminalreporter.write_sep("-", f"skipped: {len(reports)}")
    for reason, n in sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0])):
        terminalreporter.write_line(f"{n:5d} × {reason}")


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
# Domains (test/ros_domains.py: one allocator, exclusive across processes)


class DomainLeases:
    """The ROS domains one test holds; released after the processes and peers on them are gone."""

    def __init__(self) -> None:
        self.leases: list[dds_domains.Lease] = []

    def take(self, n: int = 1) -> list[int]:
        """``n`` domains, distinct from each other and from every other test process's."""
        new: list[dds_domains.Lease] = []
        problem = ""
        try:
            while len(new) < n:
                new.append(dds_domains.lease())
        except dds_domains.DomainError as exc:
            problem = str(exc)
        self.leases += new  # released at teardown even when a later one failed
        if problem:
            pytest.fail(problem, pytrace=False)
        return [lease.domain for lease in new]

    def release(self) -> None:
        for lease in self.leases:
            lease.release()
        self.leases.clear()


@pytest.fixture
def domain_leases() -> Iterator[DomainLeases]:
    """Holds the test's domains; ``start_node`` and ``dds_peer`` depend on it, so their teardown
    (the nodes stopped, the peers shut down) comes before the domains are released."""
    leases = DomainLeases()
    yield leases
    leases.release()


@pytest.fixture
def ros_domain(domain_leases: DomainLeases) -> int:
    """A ROS_DOMAIN_ID of this test alone (no other test, worker or test run on the machine has it)."""
    return domain_leases.take()[0]


@pytest.fixture
def ros_domains(domain_leases: DomainLeases) -> Callable[[int], list[int]]:
    """Factory: ``ros_domains(n)`` → ``n`` more domains of this test alone (for tests that need several)."""
    return domain_leases.take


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
def start_node(colcon_install: Install, tmp_path: Path,
               domain_leases: DomainLeases) -> Iterator[Callable[..., NodeProcess]]:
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


class PeerError(RuntimeError):
    """An exception in a ``DdsPeer``'s spin thread (a callback of the test's, or the executor)."""


class Recorder:
    """Messages of one subscription with their receive times (time.monotonic), thread-safe waits;
    a wait raises ``PeerError`` as soon as its peer's spin thread has failed."""

    def __init__(self, peer: DdsPeer | None = None) -> None:
        self.msgs: list[Any] = []
        self.times: list[float] = []
        self.subscription: Any = None
        self.peer = peer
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
                if self.peer is not None:
                    self.peer.check()
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.1))
            return True


class DdsPeer:
    """An rclpy context + node on ``domain_id`` in the test process, spun in a background thread.

    The first exception the spin thread meets (other than the shutdown that ``close`` starts) ends
    the spinning and is kept in ``error``; ``check`` raises it as ``PeerError``, and every wait,
    ``call`` and ``close`` checks, so a failing callback fails the test where it happened instead of
    showing as a timeout later. The ``dds_peer`` fixture raises one that no wait saw at teardown.
    """

    def __init__(self, domain_id: int, name: str = "test_peer") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.name = name
        self.error: BaseException | None = None
        self.error_text = ""
        self.reported = False
        self._closing = False
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=_no_signals())
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True, name=f"dds_peer:{name}")
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass
        except Exception as exc:
            if not self._closing:  # an invalid handle or context once close() has begun is the shutdown
                self.error_text = traceback.format_exc()
                self.error = exc

    def check(self) -> None:
        """Raise ``PeerError`` when the spin thread has failed (chained to its exception)."""
        if self.error is not None:
            self.reported = True
            raise PeerError(f"DDS peer {self.name!r}: the spin thread raised {type(self.error).__name__}: "
                            f"{self.error}\n{self.error_text}") from self.error

    def publisher(self, msg_type: Any, topic: str, qos: Any = 10) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def subscribe(self, msg_type: Any, topic: str, qos: Any = 10) -> Recorder:
        rec = Recorder(self)
        rec.subscription = self.node.create_subscription(msg_type, topic, rec, qos)
        return rec

    def wait_matched(self, endpoints: Sequence[Any], timeout: float = 15.0) -> bool:
        """True once every publisher has a subscriber and every subscription a publisher."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.check()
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
        self.check()
        client: Any = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                self.check()
                raise TimeoutError(f"service {name} not available")
            futures = [client.call_async(request)]
            start = time.monotonic()
            while True:
                self.check()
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
        """Shut the context down and join the spin thread; raises ``PeerError`` if it had failed."""
        self._closing = True
        self.context.try_shutdown()
        self._thread.join(timeout=5)
        with contextlib.suppress(Exception):
            self.node.destroy_node()
        self.check()


def _no_signals() -> Any:
    from rclpy.signals import SignalHandlerOptions

    return SignalHandlerOptions.NO


@pytest.fixture
def dds_peer(domain_leases: DomainLeases) -> Iterator[Callable[..., DdsPeer]]:
    """Factory: ``dds_peer(domain_id)``; every peer is shut down at teardown, and an exception of a
    peer's spin thread that no wait raised fails the test there."""
    peers: list[DdsPeer] = []

    def make(domain_id: int, name: str = "test_peer") -> DdsPeer:
        peer = DdsPeer(domain_id, name)
        peers.append(peer)
        return peer

    yield make
    unreported = []
    for p in peers:
        already = p.reported
        try:
            p.close()
        except PeerError as exc:
            if not already:
                unreported.append(str(exc))
    if unreported:
        pytest.fail("\n".join(unreported), pytrace=False)
