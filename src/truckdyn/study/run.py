"""Running a study: skip what the store holds, stream the rest through an executor to the store.

:func:`run_study` checks everything before any work (the study, the store's owner, the lock,
the executor), then sends chunks of the scenarios that are not yet in the store to the executor
and writes each chunk's rows as its own Parquet part (and its time histories) as soon as it
finishes. Nothing but the chunks in flight is held in memory, so the client's memory does not
grow with the number of scenarios. Killed at any moment, the client loses only the chunks in
flight; running the same command again skips every scenario already stored.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from truckdyn.study.executors import (
    DaskExecutor,
    LocalExecutor,
    Task,
    auto_chunk_size,
    make_executor,
)
from truckdyn.study.scenarios import failed_result, make_row
from truckdyn.study.spec import StudySpec
from truckdyn.study.store import Store


@dataclass
class RunSummary:
    """What a run did."""

    study: str
    store: str
    total: int  # scenarios of the study
    skipped: int  # already in the store
    done: int  # run now and successful
    failed: int  # run now and failed
    executor: str = ""
    elapsed_s: float = 0.0
    other_rows: int = 0  # rows in the store that are not scenarios of this study
    interrupted: bool = False
    worker_restarts: int = 0  # local pool restarts after a worker process died
    errors: list[tuple[str, int]] = field(default_factory=list)  # (message, count), top 5

    @property
    def remaining(self) -> int:
        return self.total - self.skipped - self.done - self.failed

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["remaining"] = self.remaining
        d["errors"] = [{"error": e, "count": n} for e, n in self.errors]
        return d

    def text(self) -> str:
        rate = (self.done + self.failed) / self.elapsed_s if self.elapsed_s > 0 else 0.0
        lines = [f"study '{self.study}': {self.total} scenarios, store {self.store}",
                 f"  done     {self.done:8d}  (run now)",
                 f"  skipped  {self.skipped:8d}  (already in the store)",
                 f"  failed   {self.failed:8d}"]
        if self.remaining:
            lines.append(f"  left     {self.remaining:8d}  (run the same command again to "
                         f"resume)")
        lines.append(f"  elapsed  {self.elapsed_s:8.1f} s  ({rate:.2f} scenarios/s, "
                     f"{self.executor})")
        if self.worker_restarts:
            lines.append(f"  the local pool was restarted {self.worker_restarts} time(s): a "
                         f"worker process died and its scenarios were run again")
        if self.other_rows:
            lines.append(f"  the store also holds {self.other_rows} scenario(s) that are not "
                         f"in this study (an edited grid?)")
        for e, n in self.errors:
            lines.append(f"  failure x{n}: {e}")
        if self.interrupted:
            lines.append("  interrupted: run the same command again to resume")
        return "\n".join(lines)


class _Progress:
    """A rich progress bar on stderr (rate, ETA), or plain lines when stderr is not a terminal."""

    def __init__(self, total: int, label: str, enabled: bool | None) -> None:
        self.total = total
        self.n = 0
        self.t0 = time.perf_counter()
        self.last = self.t0
        tty = sys.stderr.isatty()
        self.mode = ("bar" if (enabled is None and tty) or (enabled and tty)
                     else "lines" if enabled else "off")
        self._bar: Any = None
        if self.mode == "bar" and total > 0:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(),
                TaskProgressColumn(), TextColumn("{task.fields[rate]}"),
                TextColumn("elapsed"), TimeElapsedColumn(), TextColumn("ETA"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[failed]}", markup=False, style="red"),
                console=Console(stderr=True), transient=False)
            self._task = self._bar.add_task(label, total=total, rate="", failed="")
            self._bar.start()

    def advance(self, n: int, failed: int) -> None:
        self.n += n
        now = time.perf_counter()
        rate = self.n / max(now - self.t0, 1e-9)
        if self._bar is not None:
            self._bar.update(self._task, advance=n, rate=f"{rate:.2f}/s",
                             failed=f"{failed} failed" if failed else "")
        elif self.mode == "lines" and (now - self.last > 5.0 or self.n == self.total):
            self.last = now
            eta = (self.total - self.n) / rate if rate > 0 else float("nan")
            print(f"  {self.n}/{self.total} ({100 * self.n / max(self.total, 1):.0f} %), "
                  f"{rate:.2f}/s, ETA {eta:.0f} s, {failed} failed", file=sys.stderr,
                  flush=True)

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def _chunks(spec: StudySpec, settings: dict[str, Any], status: dict[str, str],
            retry_failed: bool, size: int, lane_size: int) -> Iterator[Task]:
    """The tasks of the scenarios still to run, in the study's order, each group of one
    :func:`~truckdyn.study.worker.lane_key` kept together so that it can fill the engine's
    lanes (:func:`~truckdyn.study.chunks.lane_chunks`)."""
    from truckdyn.study.chunks import lane_chunks
    from truckdyn.study.worker import lane_key

    def todo() -> Iterator[dict[str, Any]]:
        for sc in spec.scenarios():
            st = status.get(sc["id"])
            if not (st == "ok" or (st == "failed" and not retry_failed)):
                yield sc

    for part in lane_chunks(todo(), lambda sc: lane_key(settings, sc), size, lane_size):
        yield Task(part)


def run_study(spec: StudySpec, store: str | Path | Store, *,
              executor: LocalExecutor | DaskExecutor | None = None,
              scheduler: str | None = None, cluster: str | None = None,
              workers: int | None = None, retry_failed: bool = False,
              chunk_size: int | None = None, progress: bool | None = False,
              compact: bool = True) -> RunSummary:
    """Run the scenarios of ``spec`` that are not yet in ``store`` (see the module docstring).

    ``executor`` (or the CLI-like ``scheduler`` / ``cluster`` / ``workers``) chooses where the
    scenarios run: by default a :class:`~truckdyn.study.executors.LocalExecutor` on all cores.
    ``retry_failed`` runs the scenarios that failed before again. ``progress``: True for a bar
    (or lines when stderr is not a terminal), None for a bar on terminals only, False for none.
    Raises :class:`~truckdyn.errors.InputError` before any work on a store of another study, a
    store in use, or an executor that cannot start (unreachable scheduler).
    """
    t_start = time.perf_counter()
    st = store if isinstance(store, Store) else Store(store)
    existed = st.root.exists()
    st.check_compatible(spec)
    st.lock()
    ex = None
    summary = RunSummary(study=spec.name, store=str(st.root), total=spec.count(), skipped=0,
                         done=0, failed=0)
    errors: Counter[str] = Counter()
    bar: _Progress | None = None
    try:
        st.check_compatible(spec)  # again, now that we hold the lock
        st.cleanup_tmp()
        st.quarantine_bad_parts()
        for msg in st.problems:
            print(f"warning: {msg}", file=sys.stderr)
        status = st.status_by_id()
        todo = 0
        in_study = 0
        for sc in spec.scenarios():
            s = status.get(sc["id"])
            if s is not None:
                in_study += 1
            if s == "ok" or (s == "failed" and not retry_failed):
                summary.skipped += 1
            else:
                todo += 1
        summary.other_rows = len(status) - in_study
        ex = executor or make_executor(scheduler, cluster, workers)
        summary.executor = ex.describe() if todo == 0 else ""
        if todo > 0:
            try:
                ex.start()
            except BaseException:
                ex.close(cancel=True)
                raise
            summary.executor = ex.describe()
        st.write_manifest(spec)
        if todo == 0:
            return summary
        size = chunk_size or spec.chunk_size or auto_chunk_size(todo, max(ex.workers, 1))
        from truckdyn.study.chunks import lane_task_size

        lane_size = lane_task_size(size, bool(chunk_size or spec.chunk_size))
        settings = spec.worker_settings()
        params, metrics = spec.parameters, spec.metrics
        bar = _Progress(todo, f"study {spec.name}", progress)
        tasks = _chunks(spec, settings, status, retry_failed, size, lane_size)
        del status
        for task, res in ex.map_unordered(settings, tasks):
            if isinstance(res, BaseException):
                msg = str(res) if type(res).__name__ == "WorkerLost" else \
                    f"{type(res).__name__}: {res}"
                results = [failed_result(sc, msg) for sc in task.scenarios]
            else:
                results = res
            rows = []
            for sc, r in zip(task.scenarios, results, strict=True):
                hist = r.pop("history", None)
                if hist is not None:
                    try:
                        r["history_path"] = st.write_history(sc["id"], hist)
                    except Exception as exc:  # a failed save fails the scenario, not the study
                        r.update(status="failed", error=f"saving the time histories: {exc}")
                rows.append(make_row(sc, r, params, metrics))
                if r.get("status") == "ok":
                    summary.done += 1
                else:
                    summary.failed += 1
                    errors[str(r.get("error"))[:300]] += 1
            st.write_rows(rows)
            bar.advance(len(rows), summary.failed)
    except KeyboardInterrupt:
        summary.interrupted = True
        if ex is not None:
            with contextlib.suppress(Exception):
                ex.close(cancel=True)
            ex = None
    finally:
        if bar is not None:
            bar.stop()
        if ex is not None:
            summary.worker_restarts = int(getattr(ex, "restarts", 0))
            ex.close()
        summary.errors = errors.most_common(5)
        summary.elapsed_s = time.perf_counter() - t_start
        try:
            if st.manifest() is not None:
                if compact and not summary.interrupted:
                    st.compact()
                st.write_manifest(spec, run={
                    "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    "executor": summary.executor, "done": summary.done,
                    "failed": summary.failed, "skipped": summary.skipped,
                    "elapsed_s": round(summary.elapsed_s, 3),
                    "interrupted": summary.interrupted})
            elif not existed:
                _remove_empty(st.root)
        finally:
            st.unlock()
    return summary


def _remove_empty(root: Path) -> None:
    """Remove a store directory this run created and never used (the executor failed)."""
    with contextlib.suppress(OSError):
        for p in root.iterdir():
            if p.name == ".lock":
                p.unlink()
        root.rmdir()


__all__ = ["RunSummary", "run_study"]
