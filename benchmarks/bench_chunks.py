"""Whole runs cut into tasks: how many runs reach the lanes, and what that gives (run: python
benchmarks/bench_chunks.py [--quick]).

``bench_batch.py`` measures a task of ``LANES`` runs of one vehicle; this measures what the
drivers hand the workers. A road life (:func:`truckdyn.wear.life.run_wear`) and a study
(:func:`truckdyn.study.run.run_study`) run in this process, their tasks one after the other, cut
as for two workers (the automatic chunk size), the lanes' output block kept as a worker keeps
it, so that the CPU time is a worker's:

- **cut by count** (the automatic size, consecutive runs in the drivers' order: what they did
  before ``study.chunks.lane_chunks``);
- **along the groups** (the default now: each type at one payload, each study case, together).

CPU seconds of the whole run (least of two, the two ways in turn), the runs that went through
the lanes, their ratio, and the results compared: a road life's ESAL and rut (summed chunk by
chunk, so equal to rounding), a study's metrics (equal). (One run per task is no baseline: a
task's store writes cost 15-21 ms, BENCHMARKS.md.)
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench_batch import TRAFFIC as BATCH_TRAFFIC
from truckdyn.solve import lanes

# bench_batch's traffic, with a payload
TRAFFIC = BATCH_TRAFFIC.replace("share = 1.0\n", "share = 1.0\npayload = {payload}\n")
assert "{payload}" in TRAFFIC

PAYLOADS = {"fixed": "1.0",
            "normal": '{ distribution = "normal", mean = 0.8, std = 0.2, min = 0.0, max = 1.0 }'}

# the chapter's study (speed x class x laden) by distance: each speed its own duration
STUDY = """
[study]
name = "bench-chunks"
vehicle = "{vehicle}"
distance = "1 km"
dt = "4 ms"
seeds = {{ count = {seeds}, start = 1 }}
metrics = ["body.*", "ride.cg.aw_m_s2", "axles.*.dlc"]

[grid]
speed = ["40 km/h", "60 km/h", "80 km/h"]
road_class = ["B", "C", "D"]
{laden}
"""


class _Inline:
    """The study executor's interface, in this process, its tasks cut as for ``workers``."""

    kind = "inline"

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def start(self) -> None:
        pass

    def close(self, cancel: bool = False) -> None:
        pass

    def describe(self) -> str:
        return "inline"

    def map_unordered(self, settings: dict[str, Any], tasks: Any, fn: Any = None):
        from truckdyn.study.worker import run_chunk

        for t in tasks:
            yield t, (fn or run_chunk)(settings, t.scenarios)


def _counted(fn: Callable[[], Any]) -> tuple[float, int, Any]:
    """CPU seconds of ``fn()``, the runs it put through the lanes, and its result."""
    count = [0]
    real = lanes.integrate_lanes

    def spy(*a: Any) -> Any:
        count[0] += a[7].q.shape[0]  # the batch's recorded lanes: its runs
        return real(*a)

    lanes.integrate_lanes = spy
    try:
        c0 = time.process_time()
        out = fn()
        return time.process_time() - c0, count[0], out
    finally:
        lanes.integrate_lanes = real


def _two(run: Callable[[str, Path], Any], tmp: Path) -> list[Any]:
    """Cut by count, along the groups: ``(cpu, in lanes, result)`` each, least CPU of two
    rounds in turn."""
    best: list[Any] = [None] * 2
    for r in range(2):
        for k, way in enumerate(("count", "groups")):
            d = tmp / f"s{r}{k}"
            got = _counted(lambda way=way, d=d: run(way, d))
            shutil.rmtree(d, ignore_errors=True)
            if best[k] is None or got[0] < best[k][0]:
                best[k] = got
    return best


def road_life(vehicle: str, payload: str, n: int, tmp: Path) -> None:
    from truckdyn.wear import life
    from truckdyn.wear import passes as P
    from truckdyn.wear.traffic import load_traffic

    f = tmp / "t.toml"
    f.write_text(TRAFFIC.format(vehicle=vehicle, payload=PAYLOADS[payload], n=n))
    setup = life.prepare(load_traffic(f))

    class Two(life.InlineExecutor):
        workers = 2

    def by_count(todo: list[Any], size: int, lanes: bool = True) -> list[list[Any]]:
        return [todo[i:i + size] for i in range(0, len(todo), size)]

    def run(way: str, d: Path) -> dict[str, Any]:
        from truckdyn.wear.summarize import summarize

        real = P.pass_chunks
        if way == "count":
            P.pass_chunks = by_count
        try:
            life.run_wear(setup, d, executor=Two())
        finally:
            P.pass_chunks = real
        return summarize(d)

    run("groups", tmp / "warm")
    shutil.rmtree(tmp / "warm")
    (c_count, l_count, s_count), (c_grp, l_grp, s_grp) = _two(run, tmp)
    same = all(np.allclose(s_grp[k], s_count[k], rtol=1e-12, atol=0.0)
               for k in ("esal", "rut_depth_mm"))
    print(f"road life {vehicle:22s} {payload:6s} {n:4d} passes   by count {c_count:6.2f} s "
          f"({l_count:3d} in lanes)  along groups {c_grp:6.2f} s ({l_grp:3d})  ratio "
          f"{c_count / c_grp:5.2f}  {same}", flush=True)


def study(vehicle: str, seeds: int, tmp: Path) -> None:
    from truckdyn.study import run as R
    from truckdyn.study.executors import Task
    from truckdyn.study.spec import load_study
    from truckdyn.study.store import Store

    f = tmp / "s.toml"
    # laden and unladen where the vehicle file says so; else two payload masses
    laden = ('"payload.enabled" = [true, false]' if vehicle != "truck-trailer-planar" else
             '"payload.mass" = [4000.0, 8000.0]')
    f.write_text(STUDY.format(vehicle=vehicle, seeds=seeds, laden=laden))
    spec = load_study(f)

    def by_count(spec: Any, settings: Any, status: Any, retry: bool, size: int,
                 lane_size: int) -> Any:
        buf = list(spec.scenarios())
        return [Task(buf[i:i + size]) for i in range(0, len(buf), size)]

    def run(way: str, d: Path) -> Any:
        real = R._chunks
        if way == "count":
            R._chunks = by_count
        try:
            R.run_study(spec, d, executor=_Inline(2))
        finally:
            R._chunks = real
        df = Store(d).read()
        cols = [c for c in df.columns if c.startswith(("body.", "ride.", "axles."))]
        return df.sort_values("scenario_id")[cols].to_numpy()

    run("groups", tmp / "warm")
    shutil.rmtree(tmp / "warm")
    (c_count, l_count, m_count), (c_grp, l_grp, m_grp) = _two(run, tmp)
    same = np.array_equal(m_count, m_grp)
    print(f"study     {vehicle:22s} {spec.count():4d} scenarios by count {c_count:6.2f} s "
          f"({l_count:3d} in lanes)  along groups {c_grp:6.2f} s ({l_grp:3d})  ratio "
          f"{c_count / c_grp:5.2f}  {same}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one vehicle, fewer runs")
    args = ap.parse_args()
    vehicles = ["two-axle-planar"] if args.quick else ["two-axle-planar",
                                                       "truck-trailer-planar"]
    tmp = Path(tempfile.mkdtemp(prefix="bench-chunks-"))
    lanes.keep_blocks(True)  # as the workers do (study.worker.warm_up)
    try:
        for v in vehicles:
            for payload in ("fixed", "normal"):
                for n in ((200,) if args.quick else (200, 500)):
                    road_life(v, payload, n, tmp)
        for v in vehicles:
            study(v, 3, tmp)
    finally:
        lanes.keep_blocks(False)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
