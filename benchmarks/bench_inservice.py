"""Benchmark of the in-service identification (issue 17, part 3).

Targets: a vehicle identification from 120 s of measurements under 30 s; a 1 km road
reconstruction under 5 s. The data are twin-experiment data (the vehicle simulated on an ISO
class C road at 60 km/h, 4 ms sampling, 0.05 m/s^2 accelerometer noise); the simulation is not
timed. Baseline, side by side: the same model evaluated the plain way, one frequency line at a
time in a Python loop (``np.linalg.solve`` per line), timed for one evaluation of the fit's
model and for the road's transfer functions, and scaled by the evaluations the fit made.

Run: ``python benchmarks/bench_inservice.py``. Times are the best of 3 after a warm-up call.
"""

from __future__ import annotations

import math
import platform
import time

import numpy as np

from truckdyn.identify.inservice import (
    apply_parameters,
    expected_transmissibility,
    identify_vehicle,
    parameter_groups,
)
from truckdyn.identify.measurements import Measurements, from_run
from truckdyn.identify.road_profile import reconstruct_road
from truckdyn.road.for_run import road_for_model
from truckdyn.solve.simulate import simulate
from truckdyn.solve.statespace import frequency_model, linear_system, output_matrices
from truckdyn.vehicle.library import load_vehicle

SPEED = 60.0 / 3.6
CHANGES = {"k:front": 1.25, "c:front": 0.8, "k:rear": 0.85, "c:rear": 1.2}


def best(fn, repeat: int = 3):
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return first, min(times), out


def twin(name: str, duration: float | None = None, distance: float | None = None,
         outputs: list[str] | None = None):
    nominal = load_vehicle(name)
    tv = {g.name: g.nominal * CHANGES.get(g.name, 1.0) for g in parameter_groups(nominal)}
    truth = apply_parameters(nominal, tv)
    travel = distance if distance is not None else SPEED * duration
    prof = road_for_model(truth, "C", travel + 40.0, 5)
    ds = simulate(truth, prof, SPEED, duration=duration, distance=distance, dt=1e-3,
                  output_dt=4e-3, seed=5)
    m = from_run(ds, truth, outputs=outputs)
    rng = np.random.default_rng(5)
    sig = {k: v + rng.normal(0.0, 0.05, v.size) for k, v in m.signals.items()}
    return nominal, truth, Measurements(m.time, sig, m.speed, m.position, "twin")


def loop_response(s, f, outputs):
    """The contact responses line by line (the plain way)."""
    om = output_matrices(s, outputs)
    out = np.empty((f.size, len(outputs), s.n_contacts), dtype=complex)
    for i, fi in enumerate(f):
        w = 2 * math.pi * fi
        q = np.linalg.solve(s.K + 1j * w * s.C - w * w * s.M, s.Kr + 1j * w * s.Cr)
        out[i] = (om.Yq + 1j * w * om.Yv - w * w * om.Ya) @ q + om.Yr + 1j * w * om.Yrd
    return out


def main() -> None:
    print(f"machine: {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, NumPy {np.__version__}")
    print("\nvehicle identification from 120 s (target < 30 s)")
    print(f"{'vehicle':34s} {'params':>6s} {'lines':>6s} {'first':>7s} {'best':>7s} "
          f"{'nfev~':>6s} {'loop baseline':>14s}")
    for name, tires in (("two-axle-planar-linear", True), ("two-axle-spatial-linear", True),
                        ("five-axle-artic-spatial-linear", False)):
        nominal, _, meas = twin(name, duration=120.0)
        first, tbest, res = best(lambda nominal=nominal, meas=meas, tires=tires:
                                 identify_vehicle(nominal, meas, tires=tires), repeat=2)
        s = linear_system(frequency_model(nominal, linearize=True)[0])
        est = res.estimate
        t0 = time.perf_counter()
        expected_transmissibility(s, est, meas.speed)
        t_eval = time.perf_counter() - t0
        n_eval = max(1.0, tbest / t_eval)
        df = est.resolution
        fg = np.arange(est.f[0] - 4 * df, est.f[-1] + 4 * df, df / 8)
        t0 = time.perf_counter()
        loop_response(s, fg, est.references + est.responses)
        t_loop = time.perf_counter() - t0
        print(f"{name:34s} {len(res.parameters):6d} {est.f.size:6d} {first:6.2f}s "
              f"{tbest:6.2f}s {n_eval:6.0f} {n_eval * t_loop:13.1f}s")
    print("\nroad reconstruction of 1 km at 60 km/h (target < 5 s)")
    print(f"{'vehicle':34s} {'signals':>7s} {'samples':>8s} {'first':>7s} {'best':>7s} "
          f"{'loop baseline':>14s}")
    for name in ("two-axle-planar-linear", "two-axle-spatial-linear",
                 "five-axle-artic-spatial-linear"):
        _, truth, meas = twin(name, distance=1000.0)
        first, tbest, _ = best(lambda truth=truth, meas=meas: reconstruct_road(truth, meas))
        s = linear_system(frequency_model(truth, linearize=True)[0])
        nf = meas.time.size // 2 + 1
        f = np.linspace(1e-3, 0.5 / meas.dt, nf)
        t0 = time.perf_counter()
        loop_response(s, f, meas.names)
        t_loop = time.perf_counter() - t0
        print(f"{name:34s} {len(meas.names):7d} {meas.time.size:8d} {first:6.2f}s "
              f"{tbest:6.2f}s {t_loop:13.2f}s")


if __name__ == "__main__":
    main()
