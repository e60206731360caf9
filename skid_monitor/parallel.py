"""The one way the package runs work in parallel: tasks on Dask ``distributed``.

:func:`run_parallel` runs a function over items (``canlog --jobs``, ``scenarios --jobs``, the fleet)
on an embedded ``LocalCluster`` (one single-threaded worker process per job) or on an existing
cluster (``scheduler``, e.g. ``tcp://host:8786``), and returns the results in the items' order.
With one job and no scheduler it runs in this process and imports no Dask (fast start-up).
On the ground floor of the package (docs/ARCHITECTURE.md, "The rooms"): it imports nothing of the
package but ``errors``, and Dask only inside the functions that run on it, so every room may use it.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

from skid_monitor.errors import UserError

__all__ = ["INSTALL_HINT", "Star", "dask_client", "default_workers", "has_dashboard", "run_parallel"]

T = TypeVar("T")
R = TypeVar("R")

INSTALL_HINT = "pip install 'skid_monitor[fleet]' (dask, distributed)"


class Star:
    """``fn`` taking one tuple of arguments: ``Star(f)((a, b))`` is ``f(a, b)`` (picklable when ``f`` is)."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        self.__name__ = getattr(fn, "__name__", "task")

    def __call__(self, args: Sequence[Any]) -> Any:
        return self.fn(*args)


def has_dashboard(address: str | None) -> bool:
    """An embedded cluster serves Dask's dashboard at ``address``: one is asked for and bokeh is installed."""
    return bool(address) and importlib.util.find_spec("bokeh") is not None


def default_workers() -> int:
    """Worker processes of an embedded cluster: the CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None,
                dashboard: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: of the cluster at ``scheduler``, else of an embedded LocalCluster of
    ``workers`` single-threaded processes (default: the cores). ``dashboard``: the embedded
    scheduler's dashboard address (e.g. ``:8787``; None: none). Closed (and the cluster stopped) on exit."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UserError(f"running in parallel needs Dask: {INSTALL_HINT}") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UserError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask  # after distributed: its defaults are loaded, so the set() below restores them on exit

    n = workers or default_workers()
    want = has_dashboard(dashboard)
    # Dask's statistical profiler interrupts each worker every 10 ms, which slows a pure-Python drive
    # by a few per cent: the embedded cluster runs without it (the dashboard's profile page stays
    # empty). A user's own setting (DASK_DISTRIBUTED__WORKER__PROFILE__*, a Dask config file) is kept.
    profile = {} if _user_set_profile() else {"distributed.worker.profile.enabled": False}
    # "Port 8787 is already in use": it takes another, which is printed
    with warnings.catch_warnings(), dask.config.set(profile):
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        # without a dashboard the scheduler's HTTP server (health, metrics) still runs: on a free port.
        # Dask's own logs are silenced below CRITICAL: a heartbeat racing the cluster's close logs a
        # traceback now and then; a drive's failure is in its record and a lost worker's drive reruns.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=dashboard if want else ":0", scheduler_kwargs={"dashboard": want},
                               silence_logs=logging.CRITICAL)  # see below
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def _user_set_profile() -> bool:
    """Whether the user configured Dask's worker profiler (environment or a config file)."""
    import dask

    if any(k.upper().startswith("DASK_DISTRIBUTED__WORKER__PROFILE") for k in os.environ):
        return True
    defaults = {"enabled": True, "interval": "10ms", "cycle": "1000ms", "low-level": False}
    return dask.config.get("distributed.worker.profile", default=defaults) != defaults


def run_parallel(fn: Callable[[T], R], items: Sequence[T], jobs: int = 1, *, scheduler: str | None = None,
                 client: Any = None, progress: Callable[[Any], None] | None = None,
                 catch: tuple[type[BaseException], ...] = ()) -> list[R | BaseException]:
    """``[fn(x) for x in items]`` on ``jobs`` worker processes (or the cluster at ``scheduler``, or
    the ``distributed.Client`` given, which stays open).

    ``fn`` and the items must pickle (cloudpickle: a module-level function, plain data). A task
    whose worker dies is run again on another (Dask's rescheduling), so ``fn`` must be safe to
    repeat. An exception of a type in ``catch`` is returned in the item's place; any other is
    raised. ``progress(result)`` is called as each item finishes (in the order they finish).
    """
    out: list[R | BaseException] = []
    if client is None and scheduler is None and (jobs <= 1 or len(items) <= 1):
        for x in items:
            try:
                res: R | BaseException = fn(x)
            except catch as exc:
                res = exc
            out.append(res)
            if progress is not None:
                progress(res)
        return out
    if client is not None:
        return _on_client(client, fn, items, progress, catch)
    with dask_client(min(jobs, len(items)) if scheduler is None else None, scheduler) as c:
        return _on_client(c, fn, items, progress, catch)


def _on_client(client: Any, fn: Callable[[T], R], items: Sequence[T],
               progress: Callable[[Any], None] | None,
               catch: tuple[type[BaseException], ...]) -> list[R | BaseException]:
    from distributed import as_completed

    if not items:
        return []
    name = getattr(fn, "__name__", "task")
    keys = [f"{name}-{i}-{uuid.uuid4().hex}" for i in range(len(items))]
    futures = client.map(fn, items, key=keys, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    done: dict[int, R | BaseException] = {}
    try:
        for fut in as_completed(futures):
            try:
                res: R | BaseException = fut.result()
            except catch as exc:
                res = exc
            done[index[fut.key]] = res
            fut.release()  # its result is here now: a worker lost later does not run it again
            if progress is not None:
                progress(res)
    finally:
        client.cancel([f for f in futures if not f.done()])
    return [done[i] for i in range(len(items))]

