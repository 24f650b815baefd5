"""Accuracy of the engine's step for the built-in trucks (run: python
benchmarks/bench_step_accuracy.py [VEHICLE ...]).

For every built-in nonlinear truck (no ``-linear`` / ``-unladen`` variants) on an ISO class C
road at 60 km/h, 60 s at dt = 2, 4, 8 and 16 ms with each scheme (``rk4`` and
``exponential``) against an RK4 run at dt/8 recorded at the same interval (``max(dt, 4 ms)``):
the worst relative difference of the RMS run metrics
(:func:`truckdyn.solve.summary.run_metrics`) and of the RMS (about the mean) of every element
force, and the CPU time of the run (least of three). A step the time-step check refuses for
the scheme (RK4 unstable on the model's fastest mode or an element's fastest internal
relaxation) is shown as refused, with the check's reason; the target is every metric and
element force within 0.5 % at 8 ms. The last lines compare the CPU time of the exponential
scheme at 8 ms with RK4's at 4 ms.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from truckdyn.errors import InputError
from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.stability import check_time_step
from truckdyn.solve.summary import flatten, run_metrics
from truckdyn.vehicle import load_vehicle
from truckdyn.vehicle.library import library_names

SPEED = 60 / 3.6
DURATION = 60.0
STEPS = (2e-3, 4e-3, 8e-3, 16e-3)
TARGET = 0.005


def _rms_metrics(metrics: dict) -> dict[str, float]:
    """The RMS entries of the run metrics, by dotted name."""
    return {k: v for k, v in flatten(metrics).items() if "rms" in k.rsplit(".", 1)[-1]}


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
    cpu_of: dict[tuple[str, str, float], float] = {}
    print(f"python {sys.version.split()[0]}; {DURATION:g} s on class C at 60 km/h; worst "
          f"relative difference against RK4 at dt/8 (target <= {TARGET:.1%} at 8 ms)")
    print(f"{'vehicle':32s} {'dt':>5s} {'scheme':>11s} {'CPU':>8s} {'metrics':>8s} "
          f"{'forces':>8s}  worst force")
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
            ref = None
            for scheme in ("rk4", "exponential"):
                try:
                    check_time_step(m, dt, scheme)
                except InputError as err:
                    why = str(err).split(":", 1)[-1].split(";")[0].strip()
                    print(f"{name:32s} {dt * 1e3:3.0f}ms {scheme:>11s}  refused by the step "
                          f"check: {why}")
                    continue
                if ref is None:
                    ref = simulate(m, road, SPEED, duration=DURATION, dt=dt / 8,
                                   output_dt=out_dt, check_dt=False)
                kw = {"dt": dt, "output_dt": out_dt, "scheme": scheme}
                simulate(m, road, SPEED, duration=1.0, **kw)  # warm
                cpu = float("inf")
                for _ in range(3):
                    c0 = time.process_time()
                    ds = simulate(m, road, SPEED, duration=DURATION, **kw)
                    cpu = min(cpu, time.process_time() - c0)
                cpu_of[name, scheme, dt] = cpu
                e_met, _ = worst(_rms_metrics(run_metrics(ds)), _rms_metrics(run_metrics(ref)))
                fa, fb = _force_rms(ds), _force_rms(ref)
                rel = np.abs(fa - fb) / np.where(fb > 0, fb, 1.0)
                j = int(np.argmax(rel))
                print(f"{name:32s} {dt * 1e3:3.0f}ms {scheme:>11s} {cpu * 1e3:6.1f}ms "
                      f"{e_met:8.3%} {rel[j]:8.3%}  {ds['element'].values[j]}", flush=True)
    print("\nCPU of the exponential scheme at 8 ms against RK4 at 4 ms (ratio > 1: faster)")
    for name in names:
        a = cpu_of.get((name, "rk4", 4e-3))
        b = cpu_of.get((name, "exponential", 8e-3))
        if a and b:
            print(f"{name:32s} rk4 4 ms {a * 1e3:6.1f} ms  exponential 8 ms {b * 1e3:6.1f} ms  "
                  f"x{a / b:4.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
