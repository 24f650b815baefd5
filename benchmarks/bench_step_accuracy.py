"""Accuracy of the engine's step for the built-in trucks (run: python
benchmarks/bench_step_accuracy.py [VEHICLE ...]).

For every built-in nonlinear truck (no ``-linear`` / ``-unladen`` variants) on an ISO class C
road at 60 km/h, 60 s at dt = 2, 4, 8 and 16 ms against a run at dt/8 recorded at the same
interval (``max(dt, 4 ms)``): the worst relative difference of the RMS run metrics
(:func:`truckdyn.solve.summary.run_metrics`) and of the RMS (about the mean) of every element
force, and the CPU time of the run. A step the time-step check refuses (RK4 unstable on the
model's fastest mode or an element's fastest internal relaxation) is shown as refused, with the
check's reason; the target is every metric and element force within 0.5 % at
8 ms.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from truckdyn.errors import InputError
from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.stability import check_time_step
from truckdyn.solve.summary import run_metrics
from truckdyn.vehicle import load_vehicle
from truckdyn.vehicle.library import library_names

SPEED = 60 / 3.6
DURATION = 60.0
STEPS = (2e-3, 4e-3, 8e-3, 16e-3)
TARGET = 0.005


def _rms_metrics(d: dict, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_rms_metrics(v, f"{prefix}{k}."))
        elif isinstance(v, float) and "rms" in k:
            out[prefix + k] = v
    return out


def _force_rms(ds) -> np.ndarray:
    f = ds["force"].values
    f = f - f.mean(axis=0)
    return np.sqrt((f ** 2).mean(axis=0))


def worst(a: dict[str, float], b: dict[str, float]) -> tuple[float, str]:
    """Largest relative difference of ``a`` against the reference ``b`` and its key."""
    keys = [k for k in b if abs(b[k]) > 0]
    k = max(keys, key=lambda k: abs(a[k] - b[k]) / abs(b[k]))
    return abs(a[k] - b[k]) / abs(b[k]), k


def main(names: list[str]) -> None:
    names = names or [n for n in library_names()
                      if not n.endswith(("-linear", "-unladen"))
                      and n not in ("quarter-truck", "moving-sprung-mass")]
    roads = {}
    print(f"python {sys.version.split()[0]}; {DURATION:g} s on class C at 60 km/h; worst "
          f"relative difference against dt/8 (target <= {TARGET:.1%} at 8 ms)")
    print(f"{'vehicle':32s} {'dt':>5s} {'CPU':>8s} {'metrics':>8s} {'forces':>8s}  worst force")
    for name in names:
        m = load_vehicle(name)
        spatial = m.mode == "spatial"
        if spatial not in roads:
            roads[spatial] = generate_profile(road_class="C", length=1100.0,
                                              n_tracks=2 if spatial else 1,
                                              track_width=2.0 if spatial else None, seed=1)
        road = roads[spatial]
        for dt in STEPS:
            out_dt = max(dt, 4e-3)
            try:
                check_time_step(m, dt)
            except InputError as err:
                why = str(err).split(":", 1)[-1].split(";")[0].strip()
                print(f"{name:32s} {dt * 1e3:3.0f}ms  refused by the step check: {why}")
                continue
            simulate(m, road, SPEED, duration=1.0, dt=dt, output_dt=out_dt)  # warm
            c0 = time.process_time()
            ds = simulate(m, road, SPEED, duration=DURATION, dt=dt, output_dt=out_dt)
            cpu = time.process_time() - c0
            ref = simulate(m, road, SPEED, duration=DURATION, dt=dt / 8, output_dt=out_dt)
            e_met, _ = worst(_rms_metrics(run_metrics(ds)), _rms_metrics(run_metrics(ref)))
            fa, fb = _force_rms(ds), _force_rms(ref)
            rel = np.abs(fa - fb) / np.where(fb > 0, fb, 1.0)
            j = int(np.argmax(rel))
            print(f"{name:32s} {dt * 1e3:3.0f}ms {cpu * 1e3:6.1f}ms {e_met:8.3%} {rel[j]:8.3%}  "
                  f"{ds['element'].values[j]}")


if __name__ == "__main__":
    main(sys.argv[1:])
