"""Multi-unit vehicles in the engine (run: python benchmarks/bench_multi_unit.py).

Prints, side by side on one machine:

* the nonlinear spatial five-axle tractor-semitrailer (``five-axle-artic-spatial``: Fancher leaf
  springs and Besinger dampers on the steer axle, levelled air springs on trailing arms and
  bilinear dampers on the drive axle and the semitrailer's tridem) on a class C road at
  80 km/h: 60 s through ``simulate`` at 4 ms and at the largest step its time-step check
  accepts (8 ms), the speed over real time, the RMS run metrics and the RMS of every element
  force against a run at dt/8 (worst relative difference) and whether a new vehicle compiled
  anything;
* the cost per RK4 step against the number of axles: two-axle, three-axle, five-axle spatial
  built-ins and an eight-axle B-double road train written here (6x4 tractor, tandem lead
  semitrailer with a fifth wheel at its rear, tridem rear semitrailer), per step and per
  element, so that linear growth shows as a flat cost per element.
"""

from __future__ import annotations

import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.stability import check_time_step
from truckdyn.solve.summary import flatten, run_metrics
from truckdyn.vehicle import load_vehicle
from truckdyn.vehicle.library import _library_files

ARTIC = "five-axle-artic-spatial"
SPEED = 80 / 3.6


def _flat(metrics: dict) -> dict[str, float]:
    """The RMS entries of the run metrics, by dotted name."""
    return {k: v for k, v in flatten(metrics).items() if "rms" in k.rsplit(".", 1)[-1]}


def best_of(fn, n: int = 3) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def road_train_toml() -> str:
    """An eight-axle B-double from the five-axle artic's components (per side, spatial)."""
    with _library_files()[ARTIC].open("rb") as fh:
        raw = tomllib.load(fh)
    steer, drive, t1, t2, t3 = raw["axles"]

    def axle(a: dict, name: str, unit: str, x: float) -> str:
        s = a["suspension"]
        lines = ["[[axles]]", f'name = "{name}"', f'unit = "{unit}"', f"x = {x}",
                 f"mass = {a['mass']}", f"roll_inertia = {a['roll_inertia']}",
                 f"track = {a['track']}", f"tire = {_inline(a['tire'])}"]
        for key in ("type", "track", "roll_stiffness"):
            if key in s:
                val = f'"{s[key]}"' if isinstance(s[key], str) else s[key]
                lines.append(f"suspension.{key} = {val}")
        for key in ("spring", "damper", "arm"):
            if key in s:
                lines.append(f"suspension.{key} = {_inline(s[key])}")
        return "\n".join(lines) + "\n"

    text = """name = "b-double-spatial"
mode = "spatial"
[body]
mass = 7500.0
pitch_inertia = 20000.0
roll_inertia = 4000.0
[[units]]
name = "lead"
mass = 5000.0
pitch_inertia = 40000.0
roll_inertia = 6000.0
coupling = { type = "fifth_wheel", to = "body", hitch_x = -2.4, kingpin_x = 4.0 }
payload = { mass = 16000.0, x = -0.5, pitch_inertia = 120000.0, roll_inertia = 10000.0 }
[[units]]
name = "rear"
mass = 5500.0
pitch_inertia = 60000.0
roll_inertia = 7000.0
coupling = { type = "fifth_wheel", to = "lead", hitch_x = -4.5, kingpin_x = 5.0 }
payload = { mass = 20000.0, x = -1.0, pitch_inertia = 200000.0, roll_inertia = 12000.0 }
"""
    text += axle(steer, "steer", "body", 2.0)
    text += axle(drive, "drive1", "body", -1.6)
    text += axle(drive, "drive2", "body", -2.97)
    text += axle(t1, "lead1", "lead", -3.2)
    text += axle(t1, "lead2", "lead", -4.51)
    for i, (a, x) in enumerate(((t1, -3.3), (t2, -4.61), (t3, -5.92)), start=1):
        text += axle(a, f"rear{i}", "rear", x)
    return text


def _inline(d: dict) -> str:
    parts = []
    for k, v in d.items():
        parts.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v}")
    return "{ " + ", ".join(parts) + " }"


def main() -> None:
    road = generate_profile(road_class="C", length=1700.0, n_tracks=2, track_width=2.0, seed=1)
    print(f"python {sys.version.split()[0]}; 60 s runs on an ISO class C road at 80 km/h")

    # ---- the artic: speed and accuracy
    m = load_vehicle(ARTIC)
    simulate(m, road, SPEED, duration=2.0, dt=4e-3)  # compiled (cached) engine, warm
    print(f"\n{ARTIC} ({m.n_dof} DOF, {len(m.elements)} elements, "
          f"{int(m.state_offsets()[1])} internal states)")
    for dt in (4e-3, 8e-3):
        out_dt = max(dt, 4e-3)
        check_time_step(m, dt)  # the step is one the check accepts
        t_run = best_of(lambda dt=dt, out_dt=out_dt: simulate(m, road, SPEED, duration=60.0,
                                                              dt=dt, output_dt=out_dt))
        ds = simulate(m, road, SPEED, duration=60.0, dt=dt, output_dt=out_dt)
        ref = simulate(m, road, SPEED, duration=60.0, dt=dt / 8, output_dt=out_dt)
        a, b = _flat(run_metrics(ds)), _flat(run_metrics(ref))
        worst = max(abs(a[k] - b[k]) / abs(b[k]) for k in b if abs(b[k]) > 0)
        wk = max((k for k in b if abs(b[k]) > 0), key=lambda k: abs(a[k] - b[k]) / abs(b[k]))
        fa, fb = ds["force"].values, ref["force"].values
        fa, fb = fa - fa.mean(axis=0), fb - fb.mean(axis=0)
        rms_a, rms_b = np.sqrt((fa**2).mean(axis=0)), np.sqrt((fb**2).mean(axis=0))
        rel = np.abs(rms_a - rms_b) / rms_b
        j = int(np.argmax(rel))
        print(f"  60 s at dt = {dt * 1e3:.0f} ms: {t_run * 1e3:7.1f} ms   {60.0 / t_run:7.0f} x "
              f"real time (target >= 1000 x)")
        print(f"    RMS run metrics vs dt/8: worst {worst * 100:.3f} % ({wk}); element force "
              f"RMS: worst {rel[j] * 100:.3f} % ({ds['element'].values[j]}) (target <= 0.5 %)")

    # ---- a new vehicle compiles nothing: first call of a vehicle never run before
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "train.toml"
        p.write_text(road_train_toml())
        train = load_vehicle(p)
        t0 = time.perf_counter()
        simulate(train, road, SPEED, duration=1.0, dt=4e-3)
        t_first = time.perf_counter() - t0
        t_again = best_of(lambda: simulate(train, road, SPEED, duration=1.0, dt=4e-3))
    print(f"  a new vehicle (8-axle B-double), first 1 s run {t_first * 1e3:.1f} ms, again "
          f"{t_again * 1e3:.1f} ms: no compilation" if t_first < 10 * t_again + 0.05 else
          f"  first run {t_first:.2f} s vs {t_again:.3f} s: something compiled")

    # ---- cost per step against the number of axles
    print("\n  axles  vehicle                          DOF  elements  us/step  ns/element-step")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "train.toml"
        p.write_text(road_train_toml())
        cases = [("two-axle-spatial", 2), ("three-axle-balanced-spatial", 3), (ARTIC, 5),
                 (str(p), 8)]
        for name, n_axles in cases:
            veh = load_vehicle(name)
            simulate(veh, road, SPEED, duration=1.0, dt=4e-3)
            t = best_of(lambda veh=veh: simulate(veh, road, SPEED, duration=60.0, dt=4e-3,
                                                 check_dt=False))
            steps = 60.0 / 4e-3
            per_step = t / steps * 1e6
            ne = len(veh.elements)
            rows.append((n_axles, per_step, ne))
            label = "b-double-spatial (this script)" if name == str(p) else name
            print(f"  {n_axles:5d}  {label:32s} {veh.n_dof:4d}  {ne:8d}  {per_step:7.2f}  "
                  f"{per_step / ne * 1e3:15.1f}")
    x = np.array([r[0] for r in rows], dtype=float)
    y = np.array([r[1] for r in rows])
    slope, icpt = np.polyfit(x, y, 1)
    print(f"  linear fit: {icpt:.2f} us + {slope:.2f} us per axle; largest deviation "
          f"{np.max(np.abs(y - (icpt + slope * x)) / y) * 100:.1f} %")


if __name__ == "__main__":
    main()
