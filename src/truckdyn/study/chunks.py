"""The tasks of a study or a road-life epoch: runs that can share the engine's lanes kept together.

A worker integrates the runs of a task that share a vehicle (a study's scenarios of one
:func:`~truckdyn.study.worker.lane_key`, a road life's passes of one type and payload) in the
engine's lanes, several per compiled call, when there are at least
:data:`~truckdyn.solve.lanes.MIN_LANES` of them in the task (:mod:`truckdyn.solve.lanes`; a
full batch runs them 1.7-4 times as fast as one per call, BENCHMARKS.md). Cut into tasks by
count, a group of runs is split across tasks, and its parts fall below that threshold: on two
workers the chapter's study (2 cases of 27 scenarios, tasks of 7) ran none of its scenarios in
lanes, nor did the default road life (200 passes, chunks of 13) any pass. :func:`lane_chunks`
cuts along the groups instead; :func:`lane_task_size` is how large a group's task may be.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def _pieces(run: list[T], lane_size: int, least: int) -> tuple[list[list[T]], list[T]]:
    """A finished group of fewer than ``2 lane_size`` runs as tasks of ``least`` runs or more
    and at most ``lane_size``, and the runs left over (fewer than ``least``)."""
    r = len(run)
    if r < least:
        return [], run
    if r <= lane_size:
        return [run], []
    half = (r + 1) // 2  # two tasks of about equal size, if both can fill a batch
    if r - half >= least:
        return [run[:half], run[half:]], []
    rest = run[lane_size:]
    if len(rest) >= least:
        return [run[:lane_size], rest], []
    return [run[:lane_size]], rest


def lane_task_size(size: int, chosen: bool) -> int:
    """The most runs of one group in a task: ``size`` when the user chose it (it bounds every
    task), else at least a full batch (:data:`~truckdyn.components.base.LANES`), so that a
    group fills the lanes even where the automatic size, set for the workers' balance, is
    smaller."""
    from truckdyn.components.base import LANES

    return size if chosen else max(size, LANES)


def lane_chunks(items: Iterable[T], key: Callable[[T], Hashable | None], size: int,
                lane_size: int | None = None, least: int | None = None) -> Iterator[list[T]]:
    """Cut ``items`` into tasks, lazily: each group of consecutive items with the same ``key``
    (not None) of ``least`` items or more (default :data:`~truckdyn.solve.lanes.MIN_LANES`)
    in tasks of its own, of at most ``lane_size`` items (default ``size``) and at least
    ``least`` where the group allows it (a group of ``2 lane_size - 1`` items or fewer is
    cut in two about equal halves); every other item (key None, small groups, the rest of a
    group) in tasks of ``size`` items, in their order. Every item is in exactly one task.

    A group is held until it ends or reaches ``2 lane_size`` items, so that the memory held
    does not grow with the count. With ``lane_size`` below ``least`` no task could fill a
    batch, and the items are cut by count only, in their order."""
    if size < 1:
        raise ValueError(f"lane_chunks: size must be at least 1, got {size}")
    if least is None:
        from truckdyn.solve.lanes import MIN_LANES

        least = MIN_LANES
    lane_size = size if lane_size is None else max(size, lane_size)
    mixed: list[T] = []
    if lane_size < least:
        for it in items:
            mixed.append(it)
            if len(mixed) >= size:
                yield mixed
                mixed = []
        if mixed:
            yield mixed
        return
    run: list[T] = []
    run_key: Hashable | None = None
    for it in items:
        k = key(it)
        if run and (k is None or k != run_key):
            tasks, rest = _pieces(run, lane_size, least)
            yield from tasks
            mixed += rest
            run = []
        while len(mixed) >= size:
            yield mixed[:size]
            mixed = mixed[size:]
        if k is None:
            mixed.append(it)
            continue
        run_key = k
        run.append(it)
        if len(run) >= 2 * lane_size:
            yield run[:lane_size]
            run = run[lane_size:]
    tasks, rest = _pieces(run, lane_size, least)
    yield from tasks
    mixed += rest
    while mixed:
        yield mixed[:size]
        mixed = mixed[size:]


__all__ = ["lane_chunks", "lane_task_size"]
