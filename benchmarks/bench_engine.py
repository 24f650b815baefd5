"""The generic engine against a kernel generated for one vehicle (run: python
benchmarks/bench_engine.py).

For every built-in vehicle (nonlinear, as shipped) on an ISO class C road at 60 km/h, 60 s at
the step its time-step check accepts up to 4 ms: the engine call of ``simulate``
(:func:`truckdyn.solve.engine.integrate`, one compiled kernel for every vehicle) against the
same problem integrated by a kernel written for that vehicle alone
(``benchmarks/specialised_kernel.py``: topology and constants unrolled, the element kernels
called directly, the same RK4), least CPU time of 7 calls each, called in turn in one
process (so that both see the machine's drift); the ratio, and the largest difference of
the recorded histories relative to their range (at least a millionth of the largest range of
the same kind; the same arithmetic up to the reassociation fast-math allows). The specialised
kernel's own compilation (seconds per vehicle) is not in its time. Also the fixed cost of
``simulate`` outside the engine (road rows, equilibrium cache, dataset), as the whole call
minus the engine call.
The last two rows are runs on structures: a truck over the shipped 25 m bridge (60 s, the
bridge's modes in the loop all the way), and the articulated spatial truck over a row of
eight 30 m bridges of 16 modes each, 10 m apart (a smooth road, until the last axle has
left the last bridge).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from truckdyn.road.generate import generate_profile
from truckdyn.solve import engine
from truckdyn.solve.simulate import simulate
from truckdyn.solve.stability import stable_step
from truckdyn.vehicle import load_vehicle
from truckdyn.vehicle.library import library_names

sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from specialised_kernel import capture_engine_call, fresh_outputs, specialise

SPEED = 60 / 3.6
DURATION = 60.0
#: the vehicle and the shipped structure of the run on a structure
ON_STRUCTURE = "three-axle-balanced-planar"
STRUCTURE = "bridge-25m"
#: the vehicle, number of bridges and modes per bridge of the run over a row of bridges
ON_ROW = "five-axle-artic-spatial"
ROW_BRIDGES = 8
ROW_MODES = 16


def best(fn, n: int = 7) -> float:
    """Least CPU time of ``n`` calls (s): the engine runs on one thread, and on a shared machine
    the process's CPU time is steadier than the wall clock."""
    return interleaved([fn], n)[0]


def interleaved(fns, n: int = 7, block: int = 1) -> list[float]:
    """Least CPU time (s) of ``n`` calls of each of ``fns``, called in turn, ``block`` calls of
    one before the next (``f, g, f, g, ...`` for ``block`` 1): on a shared virtual machine the
    speed drifts, by up to 2x over minutes, and compared in alternation both see the same
    phases (a ratio of two blocks of calls taken one after the other is off by the drift
    between them). ``block`` > 1 for calls that write hundreds of megabytes: on this VM,
    memory freed for more than about 2 s comes back cold (its first touch cost up to 3 ms
    per megabyte, measured), so a call is timed right after one like it, as a worker's
    next batch runs right after its last (BENCHMARKS.md)."""
    b = [float("inf")] * len(fns)
    for _ in range(-(-n // block)):
        for i, fn in enumerate(fns):
            for _ in range(block):
                t0 = time.process_time()
                fn()
                b[i] = min(b[i], time.process_time() - t0)
    return b


def main() -> None:
    names = [n for n in library_names() if not n.endswith(("-linear", "-unladen"))]
    roads = {}
    print(f"python {sys.version.split()[0]}; {DURATION:g} s on class C at 60 km/h, least CPU "
          "time of 7 calls each, in turn")
    print(f"{'vehicle':32s} {'dt':>6s} {'engine':>9s} {'special':>9s} {'ratio':>6s} "
          f"{'simulate':>9s} {'outside':>8s}  max diff")
    ratios = []
    for name in names:
        m = load_vehicle(name)
        spatial = m.mode == "spatial"
        key = 2 if spatial else 1
        if key not in roads:
            roads[key] = generate_profile(road_class="C", length=1100.0, n_tracks=key,
                                          track_width=2.0 if spatial else None, seed=1)
        road = roads[key]
        dt = min(4e-3, stable_step(m, 4e-3, 4e-3))

        def run(m=m, road=road, dt=dt):
            return simulate(m, road, SPEED, duration=DURATION, dt=dt, output_dt=4e-3)

        ratios.append(measure(name, m, run, dt))
    # a vehicle on a structure: a smooth road through the 25 m bridge (the vehicle starts
    # before it, as simulate places it), the bridge's modes in the loop all the way
    m = load_vehicle(ON_STRUCTURE)
    dt = min(4e-3, stable_step(m, 4e-3, 4e-3))

    def run_on(m=m, dt=dt):
        return simulate(m, "flat", SPEED, duration=DURATION, dt=dt, output_dt=4e-3,
                        structure=STRUCTURE)

    ratios.append(measure(f"{ON_STRUCTURE} on {STRUCTURE}", m, run_on, dt, structure=True))
    # several structures: an articulated truck over a row of bridges (each contact sums the
    # modes of the structure under it only)
    from truckdyn.solve.simulate import crossing
    from truckdyn.structure import load_structure

    row = [load_structure({"structure": {
        "type": "beam", "start": f"{40 * i} m", "length": "30 m", "E": "3.5e10 Pa",
        "I": "1.39 m^4", "mass_per_length": "18000 kg/m", "supports": ["0 m", "30 m"],
        "elements": 60, "modes": ROW_MODES}}) for i in range(ROW_BRIDGES)]
    m = load_vehicle(ON_ROW)
    start, dist = crossing(m, row)
    dt = min(4e-3, stable_step(m, 4e-3, 4e-3))

    def run_row(m=m, dt=dt):
        return simulate(m, "flat", SPEED, distance=dist, start=start, dt=dt, output_dt=4e-3,
                        structure=row)

    ratios.append(measure(f"{ON_ROW} on {ROW_BRIDGES}x{ROW_MODES}-mode bridges", m, run_row, dt,
                          structure=True))
    print(f"generic / specialised: {min(ratios):.2f} .. {max(ratios):.2f} "
          f"(target <= 1.25)")


def measure(name: str, m, run, dt: float, structure: bool = False) -> float:
    """Print one row (engine, specialised, ratio, ``simulate``, outside, max diff); returns
    the ratio."""
    run()
    args, _kw = capture_engine_call(m, run)
    vm, _ctl, rd, sd, ms, _xs, nstate, s_init, dt_, nsteps, rec, q0, qd0, out = args
    mod = specialise(m, structure)
    tail = (sd, ms) if structure else ()
    sargs = (vm.par, rd, nstate, s_init, dt_, nsteps, rec, q0, qd0)
    out_s = fresh_outputs(out)
    mod.integrate(*sargs, out_s, *tail)
    t_gen, t_spec, t_sim = interleaved(
        [lambda: engine.integrate(*args[:-1], fresh_outputs(args[-1])),
         lambda: mod.integrate(*sargs, fresh_outputs(out), *tail), run])
    out_g = fresh_outputs(out)
    engine.integrate(*args[:-1], out_g)
    diff = 0.0
    pairs = [(out_g.q, out_s.q), (out_g.f, out_s.f)]
    if structure:
        pairs.append((out_g.eta, out_s.eta))
    for a, b in pairs:
        # each channel relative to its range, at least a millionth of the largest range of its
        # kind: a channel the run hardly moves (the roll of a truck on a smooth road, 1e-14 rad)
        # would show its rounding as a large relative difference
        rng = np.ptp(b, axis=0)
        rng = np.maximum(rng, 1e-6 * rng.max()) if rng.size and rng.max() > 0 else rng
        rng[rng == 0] = 1.0
        diff = max(diff, float(np.max(np.abs(a - b) / rng)))
    print(f"{name:32s} {dt * 1e3:5.2g}ms {t_gen * 1e3:7.1f}ms {t_spec * 1e3:7.1f}ms "
          f"{t_gen / t_spec:6.2f} {t_sim * 1e3:7.1f}ms {(t_sim - t_gen) * 1e3:6.1f}ms  "
          f"{diff:.1e}", flush=True)
    return t_gen / t_spec


if __name__ == "__main__":
    main()
