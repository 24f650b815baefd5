"""Several scenarios of one vehicle in one engine call: the lanes (run: python
benchmarks/bench_batch.py [--quick]).

Issue 16's third part: a worker integrating several scenarios of the same vehicle per kernel
call must have at least twice the throughput of one scenario per call, with the same results.
Three measurements, side by side on the same machine, the two ways of each in turn, two rounds
of three calls of each (``bench_engine.interleaved``: both see the machine's drift, and each
call follows one like it, its memory warm):

1. **The engine.** For each vehicle, ``LANES`` study-like scenarios (each its own class C road by
   seed and its own speed, 55-65 km/h, 60 s at dt = 4 ms) are integrated one per call
   (:func:`truckdyn.solve.engine.integrate`, what a study worker did before) and as one batch
   (:func:`truckdyn.solve.lanes.integrate_lanes`); engine CPU per scenario, least of 6 calls,
   and every lane's histories checked bit for bit against its single run (``identical``).
2. **A study worker.** A chunk of ``LANES`` scenarios of a study (the same vehicle, a grid of
   speeds and road seeds) through :func:`truckdyn.study.worker.run_scenario` one by one and
   through :func:`truckdyn.study.worker.run_chunk` (which batches them): CPU per scenario from
   the road's generation to the metrics, least of 6, and the metrics compared. The lanes'
   output block is kept from call to call, as a worker keeps it
   (:func:`truckdyn.solve.lanes.keep_blocks`), here and in 3.
3. **Road-life passes.** A chunk of ``LANES`` traffic passes of one vehicle type at one payload
   (each its own speed, so its own number of steps and record interval) through
   :func:`truckdyn.wear.passes.run_chunk` with and without the lanes; CPU per pass and the
   chunk's damage sums compared bit for bit.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from truckdyn.components.base import LANES
from truckdyn.road.generate import generate_profile
from truckdyn.solve import engine, lanes
from truckdyn.solve.simulate import VehicleRun, _lane_road, _prepare
from truckdyn.vehicle import load_vehicle

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import interleaved

VEHICLES = ("quarter-truck", "two-axle-planar", "three-axle-balanced-planar",
            "three-axle-balanced-spatial", "truck-trailer-planar", "five-axle-artic-spatial")
DURATION = 60.0
DT = 4e-3


def prepared(name: str, count: int = LANES) -> tuple[Any, list[Any]]:
    """The model and ``count`` prepared single runs (own road by seed, own speed)."""
    m = load_vehicle(name)
    m.equilibrium()
    spatial = m.mode == "spatial"
    preps = []
    for i in range(count):
        road = generate_profile(road_class="C", length=1200.0, n_tracks=2 if spatial else 1,
                                track_width=2.0 if spatial else None, seed=1 + i)
        speed = (55.0 + 10.0 * i / max(1, count - 1)) / 3.6
        preps.append(_prepare([VehicleRun(m, speed)], road, DURATION, None, DT, None, False,
                              "float64", None, "rk4"))
    return m, preps


def single(pr: Any) -> engine.Outputs:
    out = engine.make_outputs(pr.nrec, pr.n, pr.ne, pr.nc)
    engine.integrate(pr.vm, pr.ctl, pr.rd, pr.sd, pr.ms, pr.xs, pr.nstate, pr.s_init, pr.dt,
                     pr.nsteps, pr.rec_every, np.zeros(pr.n), np.zeros(pr.n), out)
    return out


def batched(preps: list[Any], rd: engine.RoadData) -> lanes.LaneOutputs:
    p = preps[0]
    out = lanes.make_lane_outputs(p.nrec, p.n, p.ne, p.nc, "float64", len(preps))
    lanes.integrate_lanes(p.vm, rd, p.nstate, p.s_init, p.dt, p.nsteps, p.rec_every, out)
    return out


def engine_rows(names: tuple[str, ...]) -> None:
    print(f"{'vehicle':30s} {'one per call':>12s} {'lanes':>9s} {'ratio':>6s}  identical")
    for name in names:
        _, preps = prepared(name)
        rd = _lane_road(preps)
        ones = [single(p) for p in preps]
        lo = batched(preps, rd)
        same = all(np.array_equal(getattr(lo, k)[i], getattr(o, k))
                   for i, o in enumerate(ones) for k in ("q", "qd", "qdd", "x", "f", "r"))
        # every single run and the batch in turn, two rounds of three calls each: the least
        t = interleaved([lambda p=p: single(p) for p in preps]
                        + [lambda ps=preps, r=rd: batched(ps, r)], 6, 3)
        t1 = sum(t[:-1]) / len(preps)
        tb = t[-1] / len(preps)
        print(f"{name:30s} {t1 * 1e3:10.2f}ms {tb * 1e3:7.2f}ms {t1 / tb:6.2f}  {same}",
              flush=True)


STUDY = """
[study]
name = "bench-batch"
vehicle = "{vehicle}"
duration = "60 s"
dt = "4 ms"
seeds = {{ count = {seeds}, start = 1 }}

[grid]
speed = ["55 km/h", "60 km/h", "65 km/h", "70 km/h"]
road_class = ["C"]
"""


def worker_rows(names: tuple[str, ...], tmp: Path) -> None:
    from truckdyn.study.spec import load_study
    from truckdyn.study.worker import run_chunk, run_scenario

    print(f"{'vehicle':30s} {'one by one':>12s} {'run_chunk':>10s} {'ratio':>6s}  same metrics")
    for name in names:
        f = tmp / f"{name}.toml"
        f.write_text(STUDY.format(vehicle=name, seeds=LANES // 4))
        spec = load_study(f)
        settings = spec.worker_settings()
        chunk = list(spec.scenarios())[:LANES]
        one = [run_scenario(settings, sc) for sc in chunk]
        got = run_chunk(settings, chunk)
        same = all(a["metrics"] == b["metrics"] for a, b in zip(one, got, strict=True))
        t1, tb = (t / len(chunk) for t in interleaved(
            [lambda c=chunk, s=settings: [run_scenario(s, sc) for sc in c],
             lambda c=chunk, s=settings: run_chunk(s, c)], 6, 3))
        print(f"{name:30s} {t1 * 1e3:10.2f}ms {tb * 1e3:8.2f}ms {t1 / tb:6.2f}  {same}",
              flush=True)


TRAFFIC = """
name = "bench-batch"
seed = 3
[volume]
vehicles_per_day = 800
[[vehicles]]
name = "truck"
vehicle = "{vehicle}"
share = 1.0
speed = {{ distribution = "normal", mean = "72 km/h", std = "4 km/h" }}
wander = "0.2 m"
[section]
start = "50 m"
length = "200 m"
grid = "0.25 m"
[life]
years = 1
updates = 1
passes_per_update = {n}
[road]
profile = "C"
seed = 4
"""


def traffic_rows(names: tuple[str, ...], tmp: Path) -> None:
    from truckdyn.wear import life
    from truckdyn.wear import passes as P
    from truckdyn.wear.traffic import load_traffic

    print(f"{'vehicle':30s} {'one by one':>12s} {'run_chunk':>10s} {'ratio':>6s}  same sums")
    for name in names:
        f = tmp / f"{name}-traffic.toml"
        f.write_text(TRAFFIC.format(vehicle=name, n=LANES))
        setup = life.prepare(load_traffic(f))
        prof = setup.profile
        settings = {**setup.base, "profile": {"x0": prof.x0, "dx": prof.dx,
                                              "z": np.asarray(prof.z),
                                              "track_width": prof.track_width},
                    "profile_key": f"{setup.fingerprint}:0", "weight": 1.0}
        plan = life.plan_epoch(setup, 0)
        real = P.lane_runs

        def one_by_one(s=settings, p=plan, real=real):
            P.lane_runs = lambda *a: {}
            try:
                return P.run_chunk(s, p)
            finally:
                P.lane_runs = real

        _, lanes_sums = P.run_chunk(settings, plan)
        _, one_sums = one_by_one()
        t1, tb = (t / len(plan) for t in interleaved(
            [one_by_one, lambda s=settings, p=plan: P.run_chunk(s, p)], 6, 3))
        same = all(np.array_equal(lanes_sums[k], one_sums[k]) for k in one_sums)
        print(f"{name:30s} {t1 * 1e3:10.2f}ms {tb * 1e3:8.2f}ms {t1 / tb:6.2f}  {same}",
              flush=True)


def main() -> None:
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two vehicles only")
    args = ap.parse_args()
    names = VEHICLES[1:4:2] if args.quick else VEHICLES
    print(f"python {sys.version.split()[0]}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
          f"; {LANES} lanes; {DURATION:g} s at dt = {DT * 1e3:g} ms, class C roads")
    print("1. the engine: CPU per scenario, least of 6 calls")
    engine_rows(names)
    print("2. a study worker, a chunk of scenarios: CPU per scenario (road, run, metrics), "
          "least of 6")
    # a worker keeps its lanes' output block from batch to batch (study.worker.warm_up)
    lanes.keep_blocks(True)
    with tempfile.TemporaryDirectory() as tmp:
        worker_rows(names, Path(tmp))
        print(f"3. road life: a chunk of {LANES} passes of one type and payload over a 200 m "
              "section (own speeds): CPU per pass (run, wheel loads, damage sums), least of 6")
        traffic_rows(tuple(n for n in names if n != "quarter-truck"), Path(tmp))
    lanes.keep_blocks(False)
    print("target (issue 16, part 3): throughput ratio >= 2, results identical")


if __name__ == "__main__":
    main()
