"""Vehicle engine speed, side by side with its baselines (run: python benchmarks/bench_vehicle.py).

Prints, for the nonlinear spatial three-axle truck (Besinger dampers, Fancher leaf springs on
every axle; 11 DOF, 18 elements, 12 internal states) on an ISO class C road at 60 km/h:

* the compiled engine for 60 s of travel at several steps (after compilation), its speed-up
  over real time and its RMS results against a run at an eight times smaller step: the run
  metrics of ``simulate --json`` and, for the record, the worst of every recorded channel;
* the same model integrated by ``scipy.integrate.solve_ivp`` (Radau, Python right-hand side)
  over a shorter stretch, extrapolated per simulated second, and the ratio;
* the first compilation time in a fresh process, and the peak memory of a 600 s run.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from truckdyn.road.generate import generate_profile
from truckdyn.solve.reference import simulate_reference
from truckdyn.solve.simulate import simulate
from truckdyn.solve.summary import flatten, run_metrics
from truckdyn.vehicle import load_vehicle

NAME = "three-axle-balanced-spatial"

#: run in a fresh process: prints MB resident after the imports, after a warm-up run, the
#: traced peak of the 600 s run itself, and the process's peak RSS
MEMORY_RUN = """
import resource, tracemalloc
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * resource.getpagesize() / 2**20
from truckdyn.vehicle import load_vehicle
from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.summary import run_metrics
imports = rss()
m = load_vehicle("{name}")
r0 = generate_profile(road_class="C", length=200, n_tracks=2, track_width=2.0, seed=1)
simulate(m, r0, 16.7, duration=1.0, dt=4e-3, output_dtype="{dtype}")  # compiled for the dtype
base = rss()
r = generate_profile(road_class="C", length=10100, n_tracks=2, track_width=2.0, seed=1)
tracemalloc.start()
ds = simulate(m, r, 16.67, duration=600.0, dt=4e-3, output_dtype="{dtype}")
traced = tracemalloc.get_traced_memory()[1] / 2**20
tracemalloc.stop()
print(imports, base, traced, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def _flat(metrics: dict) -> dict[str, float]:
    """The RMS entries of the run metrics, by dotted name."""
    return {k: v for k, v in flatten(metrics).items() if "rms" in k.rsplit(".", 1)[-1]}


def run_rms(ds) -> dict[str, float]:
    """The RMS results of ``simulate --json`` (body accelerations, per axle tyre force and
    suspension deflection)."""
    return _flat(run_metrics(ds))


def channel_rms(ds) -> dict[str, float]:
    """The RMS of every recorded channel (each DOF's displacement, velocity, acceleration, each
    element's deflection and force, each tyre's load), dynamic part."""
    out = {}
    for var, dim in (("displacement", "dof"), ("velocity", "dof"), ("acceleration", "dof"),
                     ("deflection", "element"), ("force", "element"), ("tire_force", "tire")):
        for name, v in zip(ds[dim].values, ds[var].std("time").values, strict=True):
            out[f"{var}[{name}]"] = float(v)
    return out


def worst(a: dict[str, float], b: dict[str, float]) -> tuple[float, str]:
    devs = {k: abs(a[k] / b[k] - 1) for k in a if b[k] > 0}
    k = max(devs, key=devs.__getitem__)
    return devs[k], k


def main() -> None:
    truck = load_vehicle(NAME)
    u = 60 / 3.6
    road = generate_profile(road_class="C", length=u * 600 + 100, n_tracks=2, track_width=2.0,
                            seed=1)
    simulate(truck, road, u, duration=1.0, dt=4e-3)  # compile / load cache
    print(f"{NAME}: {truck.n_dof} DOF, {len(truck.elements)} elements")
    print("RMS deviation from a run at dt/8: of the run metrics (simulate --json), and the worst "
          "recorded channel")
    print(f"{'dt':>8} {'60 s run':>10} {'x real time':>12} {'run metrics':>12}  worst channel")
    for dt in (5e-3, 4e-3, 2e-3, 1e-3):
        odt = 5e-3 if dt == 5e-3 else 4e-3
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            ds = simulate(truck, road, u, duration=60.0, dt=dt, output_dt=odt, check_dt=False)
            best = min(best, time.perf_counter() - t0)
        fine = simulate(truck, road, u, duration=60.0, dt=dt / 8, output_dt=odt)
        dev, what = worst(run_rms(ds), run_rms(fine))
        ch, chf = channel_rms(ds), channel_rms(fine)
        cdev, cwhat = worst(ch, chf)
        fdev, fwhat = worst({k: v for k, v in ch.items() if k.startswith("force[")}, chf)
        print(f"{dt * 1e3:6.1f}ms {best * 1e3:8.1f}ms {60 / best:12.0f} {dev * 100:11.3f}%  "
              f"{cdev * 100:.2f}% {cwhat}; element forces {fdev * 100:.2f}% {fwhat}; run "
              f"metrics worst: {what}")
    # solve_ivp baseline on 1 s, Radau with a Python RHS
    t0 = time.perf_counter()
    simulate_reference(truck, road, u, duration=1.0, rtol=1e-6, atol=1e-8)
    t_ivp = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(truck, road, u, duration=60.0, dt=4e-3, output_dt=4e-3, check_dt=False)
    t_eng = (time.perf_counter() - t0) / 60
    print(f"solve_ivp (Radau, rtol 1e-6): {t_ivp:.2f} s per simulated second; engine "
          f"{t_eng * 1e3:.2f} ms per second at dt = 4 ms: ratio {t_ivp / t_eng:.0f}x")
    # first compilation in a fresh process (cache cleared by the caller for a cold figure)
    code = ("import time; t=time.perf_counter(); from truckdyn.vehicle import load_vehicle;"
            "from truckdyn.road.generate import generate_profile;"
            "from truckdyn.solve.simulate import simulate;"
            f"m=load_vehicle('{NAME}'); r=generate_profile(road_class='C', length=200,"
            "n_tracks=2, track_width=2.0, seed=1); simulate(m, r, 16.7, duration=1.0, dt=4e-3);"
            "print(time.perf_counter()-t)")
    warm = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout)
    print(f"fresh process, cached kernels: load + first run {warm:.2f} s")
    # 600 s with full outputs: the run's own peak memory (tracemalloc: numpy's allocations are
    # traced), the rise of the process's peak RSS over the imports and a warm-up run, and the
    # process's peak RSS in all (the libraries alone are most of it)
    for dtype in ("float64", "float32"):
        out = subprocess.run([sys.executable, "-c", MEMORY_RUN.format(name=NAME, dtype=dtype)],
                             capture_output=True, text=True, check=True).stdout.split()
        imports, base, traced, peak = (float(v) for v in out)
        print(f"600 s run, full outputs at 250 Hz ({dtype}): run's own peak {traced:.0f} MB "
              f"(tracemalloc); process peak RSS {peak:.0f} MB = {base:.0f} MB resident after "
              f"the imports ({imports:.0f} MB) and a warm-up run + {peak - base:.0f} MB")
    print(json.dumps({"run_peak_mb": traced, "process_peak_mb": peak,
                      "ivp_ratio": t_ivp / t_eng}))


if __name__ == "__main__":
    main()
