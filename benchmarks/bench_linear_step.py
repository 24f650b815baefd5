"""The linearised balanced-tandem trucks: RK4 at its automatic step against the exponential
scheme at 8 ms (run: python benchmarks/bench_linear_step.py).

A linear equivalent's friction springs are stiff (describing-function stiffness of the stuck
leaf), so its fastest mode asks RK4 for about 0.7 ms (``dt = "auto"``). The exponential scheme
takes that mode exactly (``scheme="exponential"``, its automatic step is then 8 ms). Printed:
the step, the CPU time of 60 s on class C at 60 km/h (least of three), and the relative
difference of the body acceleration RMS and the middle axle's DLC against an RK4 run at
0.1 ms recorded every 8 ms.
"""

from __future__ import annotations

import sys
import time

from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.summary import run_metrics
from truckdyn.vehicle import load_vehicle

NAMES = ("three-axle-balanced-planar-linear", "three-axle-balanced-spatial-linear")


def main(names: list[str]) -> None:
    print(f"python {sys.version.split()[0]}; 60 s on class C at 60 km/h")
    for name in names or NAMES:
        m = load_vehicle(name)
        sp = m.mode == "spatial"
        road = generate_profile(road_class="C", length=1100.0, n_tracks=2 if sp else 1,
                                track_width=2.0 if sp else None, seed=1)
        ref = run_metrics(simulate(m, road, 60 / 3.6, duration=60, dt=1e-4, output_dt=8e-3))
        cpu = {}
        for scheme in ("rk4", "exponential"):
            simulate(m, road, 60 / 3.6, duration=1, dt="auto", scheme=scheme)
            best = float("inf")
            for _ in range(3):
                c0 = time.process_time()
                ds = simulate(m, road, 60 / 3.6, duration=60, dt="auto", scheme=scheme)
                best = min(best, time.process_time() - c0)
            cpu[scheme] = best
            met = run_metrics(ds)
            acc = abs(met["body"]["accel_rms_m_s2"] / ref["body"]["accel_rms_m_s2"] - 1)
            dlc = abs(met["axles"]["middle"]["dlc"] / ref["axles"]["middle"]["dlc"] - 1)
            print(f"{name:36s} {scheme:>11s} dt {ds.attrs['dt_s'] * 1e3:6.3f} ms  CPU "
                  f"{best * 1e3:6.1f} ms  body accel {acc:.4%}  middle DLC {dlc:.4%}")
        print(f"{name:36s} exponential / rk4 speed-up x{cpu['rk4'] / cpu['exponential']:.1f}")


if __name__ == "__main__":
    main(sys.argv[1:])
