"""Where the scenarios run: a local pool of processes (the default) or a Dask cluster.

Both executors take chunks of scenarios lazily and yield each chunk's results as it finishes,
with a bounded number of chunks in flight (so the client's memory does not grow with the size of
the study), and both run :func:`truckdyn.study.worker.run_chunk` in long-lived worker processes
that load the compiled engine once.

* :class:`LocalExecutor`: :class:`concurrent.futures.ProcessPoolExecutor` on all cores (or
  ``workers``), its processes forked from a fork server that has already imported truckdyn and
  loaded the engine. A worker that dies (killed, out of memory, a crash) breaks the pool: the
  pool is restarted and the chunks that were in flight are run again one scenario at a time; a
  scenario that was in flight during two breaks is then run alone, and if its worker dies again
  it is reported failed ("worker died") instead of stopping the study.
* :class:`DaskExecutor`: ``distributed.Client`` on an existing scheduler (``tcp://host:port``)
  or on a ``LocalCluster`` started on 127.0.0.1. Dask itself re-runs the tasks of a lost worker
  (up to its ``allowed-failures``); a task that still fails is reported failed.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from truckdyn.errors import InputError, TruckdynError

#: chunks in flight per worker
IN_FLIGHT_PER_WORKER = 2


@dataclass
class Task:
    """A chunk of scenarios and how many times its scenarios' workers died."""

    scenarios: list[dict[str, Any]]
    attempts: int = 0


class WorkerLost(RuntimeError):
    """The process running a task died (killed, crashed) and the task was given up."""


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: most local worker processes per core: more only share the cores (and each holds its own
#: compiled engine, about 200 MB), and a typo such as --workers 100000 would fork that many
MAX_WORKERS_PER_CORE = 4


def check_workers(workers: int | None) -> int | None:
    """``--workers``: at least 1 and at most :data:`MAX_WORKERS_PER_CORE` per core."""
    if workers is None:
        return None
    most = MAX_WORKERS_PER_CORE * default_workers()
    if not 1 <= workers <= most:
        raise InputError(f"--workers: must be between 1 and {most} ({MAX_WORKERS_PER_CORE} per "
                         f"core of this machine), got {workers}")
    return workers


class LocalExecutor:
    """A pool of worker processes on this machine (see the module docstring)."""

    kind = "local"

    def __init__(self, workers: int | None = None, max_breaks: int = 2) -> None:
        self.workers = check_workers(workers) or default_workers()
        self.max_breaks = max_breaks
        self._pool: ProcessPoolExecutor | None = None
        self.restarts = 0

    def describe(self) -> str:
        return f"local pool, {self.workers} worker process(es)"

    def _context(self) -> Any:
        methods = multiprocessing.get_all_start_methods()
        if "forkserver" in methods:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["truckdyn.study._preload"])
            return ctx
        return multiprocessing.get_context("spawn")

    def prepare(self) -> None:
        """Start the fork server now, so that it imports truckdyn and loads the engine while
        the client still checks the study (optional; :meth:`start` does it otherwise)."""
        ctx = self._context()
        if ctx.get_start_method() == "forkserver":
            from multiprocessing import forkserver

            forkserver.ensure_running()

    def start(self) -> None:
        """Start the pool and its workers (nothing if it runs already)."""
        from truckdyn.study.worker import init_local_worker, warm_up

        if self._pool is not None:
            return
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=self._context(),
                                         initializer=init_local_worker,
                                         initargs=(os.getpid(),))
        # fork every worker now (one quick task each) so that the run starts on a warm pool
        futs = [self._pool.submit(warm_up) for _ in range(self.workers)]
        try:
            wait(futs)
            for f in futs:
                f.result()
        except BrokenProcessPool:
            pass  # reported by map_unordered, which restarts the pool

    def _restart(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self.restarts += 1
        self.start()

    def map_unordered(self, settings: dict[str, Any], tasks: Iterable[Task],
                      fn: Callable[..., Any] | None = None
                      ) -> Iterator[tuple[Task, list[dict[str, Any]] | BaseException]]:
        """Run ``fn(settings, scenarios)`` (default :func:`~truckdyn.study.worker.run_chunk`)
        for each task; yield ``(task, results or exception)`` as they finish."""
        from truckdyn.study.worker import run_chunk

        fn = fn or run_chunk
        assert self._pool is not None, "start() first"
        it = iter(tasks)
        exhausted = False
        retry: deque[Task] = deque()
        alone: deque[Task] = deque()
        pending: dict[Future[Any], Task] = {}
        solo = False
        fruitless = 0  # pool breaks since the last finished task
        limit = IN_FLIGHT_PER_WORKER * self.workers
        while True:
            broken = False
            while not solo and len(pending) < limit:
                if retry:
                    task = retry.popleft()
                elif not exhausted:
                    try:
                        task = next(it)
                    except StopIteration:
                        exhausted = True
                        continue
                elif alone and not pending:
                    task, solo = alone.popleft(), True
                else:
                    break
                try:
                    pending[self._pool.submit(fn, settings, task.scenarios)] = task
                except BrokenProcessPool:  # a worker died since the last wait: not this task's
                    (alone if solo else retry).appendleft(task)
                    solo = False
                    broken = True
                    break
            if not pending and not broken:
                return
            if not broken:
                done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for fut in done:
                    task = pending.pop(fut)
                    try:
                        res = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        pending[fut] = task  # handled with the others below
                        continue
                    except Exception as exc:
                        yield task, exc
                        continue
                    yield task, res
                if not broken:
                    if solo and not pending:
                        solo = False
                    if done:
                        fruitless = 0
                    continue
            fruitless += 1
            if fruitless > self.max_breaks + 1:
                self.close(cancel=True)
                raise TruckdynError(
                    "the local worker processes keep dying before finishing any task "
                    f"({fruitless} pool restarts in a row); if run_study is called from a "
                    "script, guard the call with: if __name__ == '__main__':")
            # a worker died: every chunk still in flight is lost with the pool (but keep the
            # results of those that finished in the meantime)
            lost = []
            for fut, task in pending.items():
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    yield task, fut.result()
                else:
                    lost.append(task)
            pending.clear()
            solo = False
            self._restart()
            for task in lost:
                for sc in task.scenarios:
                    t = Task([sc], task.attempts + 1)
                    if t.attempts > self.max_breaks:
                        yield t, WorkerLost(
                            f"worker process died (killed or crashed) while running this "
                            f"scenario, {t.attempts} times")
                    elif t.attempts == self.max_breaks:
                        alone.append(t)
                    else:
                        retry.append(t)

    def close(self, cancel: bool = False) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=not cancel, cancel_futures=cancel)
            self._pool = None


def scatter_settings(client: Any, settings: dict[str, Any]) -> Any:
    """``settings`` on every worker of ``client`` as one future, keyed by its content.

    ``client.scatter(a_dict)`` would scatter each value under its dict key ("vehicles", "dt",
    ...), so that the settings of a later run on the same client reuse the keys of an earlier
    one: its tasks then read the earlier run's values, or wait for ever on a key being released
    (seen: a wear run's second epoch on the first one's road, and a hang). One object in a list
    gets a key from its content (``hash=True``).
    """
    [shared] = client.scatter([settings], broadcast=True, hash=True)
    return shared


class DaskExecutor:
    """A Dask distributed cluster: an existing scheduler or a LocalCluster on loopback."""

    kind = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 connect_timeout: float = 3.0) -> None:
        if scheduler is not None:
            s = scheduler.strip()
            if "://" not in s:
                s = "tcp://" + s
            proto, _, rest = s.partition("://")
            host, _, port = rest.rpartition(":")
            if proto not in ("tcp", "tls", "ucx", "inproc") or not host or not port.isdigit():
                raise InputError(f"--scheduler {scheduler!r}: expected tcp://HOST:PORT")
            scheduler = s
        self.scheduler = scheduler
        self.local_workers = check_workers(workers)
        self.connect_timeout = connect_timeout
        self.client: Any = None
        self.cluster: Any = None
        self.workers = 0

    def describe(self) -> str:
        where = self.scheduler or "LocalCluster on 127.0.0.1"
        return f"dask ({where}), {self.workers} worker thread(s)"

    def start(self) -> None:
        """Connect (or start the LocalCluster) and warm the workers up; nothing if done."""
        if self.client is not None:
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("Dask is not installed: pip install 'truckdyn[dask]'") from None
        from truckdyn.study.worker import warm_up

        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=f"{self.connect_timeout}s",
                                     set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--scheduler {self.scheduler}: cannot connect within "
                                 f"{self.connect_timeout:g} s ({exc})") from None
        else:
            n = self.local_workers or default_workers()
            # no dashboard; the scheduler's HTTP server (which it starts regardless) on a free
            # loopback port: on its default 8787 a second cluster warned that it was taken
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", scheduler_port=0,
                                        dashboard_address=None, silence_logs=logging.ERROR,
                                        scheduler_kwargs={"dashboard": False,
                                                          "dashboard_address": "127.0.0.1:0"})
            self.client = Client(self.cluster, set_as_default=False)
        self.workers = sum(self.client.nthreads().values())
        if self.workers == 0:
            try:
                self.client.wait_for_workers(1, timeout=self.connect_timeout)
            except (OSError, TimeoutError):
                self.close()
                raise InputError(f"--scheduler {self.scheduler}: the cluster has no workers"
                                 ) from None
            self.workers = sum(self.client.nthreads().values())
        try:
            self.client.run(warm_up)
        except Exception as exc:
            where = self.scheduler or "the LocalCluster"
            self.close()
            raise InputError(f"--scheduler {where}: the Dask workers cannot run truckdyn "
                             f"({type(exc).__name__}: {exc}); install it on the workers"
                             ) from None

    def map_unordered(self, settings: dict[str, Any], tasks: Iterable[Task]
                      ) -> Iterator[tuple[Task, list[dict[str, Any]] | BaseException]]:
        from distributed import as_completed

        from truckdyn.study.worker import run_chunk

        assert self.client is not None, "start() first"
        shared = scatter_settings(self.client, settings)
        ac = as_completed(loop=self.client.loop)
        pending: dict[Any, Task] = {}
        it = iter(tasks)
        limit = max(2, IN_FLIGHT_PER_WORKER * max(self.workers, 1))

        def fill() -> None:
            while len(pending) < limit:
                try:
                    task = next(it)
                except StopIteration:
                    return
                fut = self.client.submit(run_chunk, shared, task.scenarios, pure=False)
                pending[fut] = task
                ac.add(fut)

        fill()
        while pending:
            fut = next(ac)
            task = pending.pop(fut)
            try:
                res = fut.result()
            except Exception as exc:
                name = type(exc).__name__
                if name == "KilledWorker":
                    exc = WorkerLost(f"dask worker died while running this scenario ({exc})")
                yield task, exc
            else:
                yield task, res
            fut.release()
            fill()

    def close(self, cancel: bool = False) -> None:
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close()
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close()
        self.client = self.cluster = None


def make_executor(scheduler: str | None = None, cluster: str | None = None,
                  workers: int | None = None) -> LocalExecutor | DaskExecutor:
    """The executor the CLI options ask for (InputError on a bad combination)."""
    if scheduler is not None and cluster is not None:
        raise InputError("give --scheduler or --cluster, not both")
    if cluster is not None:
        if cluster != "local":
            raise InputError(f"--cluster {cluster!r}: only 'local' (a Dask LocalCluster)")
        return DaskExecutor(None, workers)
    if scheduler is not None:
        if workers is not None:
            raise InputError("--workers is for the local pool or --cluster local; the "
                             "scheduler's cluster has its own workers")
        return DaskExecutor(scheduler)
    return LocalExecutor(workers)


def auto_chunk_size(n_todo: int, workers: int, cap: int | None = None) -> int:
    """Scenarios per task: about 4 tasks per worker, at most ``cap`` scenarios each (default
    :data:`~truckdyn.components.base.LANES`: a full batch of the engine's lanes, which a
    worker runs 1.4-2.2 times as fast as one by one, BENCHMARKS.md)."""
    from truckdyn.components.base import LANES

    cap = LANES if cap is None else cap
    return max(1, min(cap, math.ceil(n_todo / max(1, 4 * workers))))


__all__ = ["DaskExecutor", "LocalExecutor", "Task", "WorkerLost", "auto_chunk_size",
           "default_workers", "make_executor"]
