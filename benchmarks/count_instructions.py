"""Instructions a call: the engine against the kernel written for one vehicle, by valgrind.

Usage: ``python benchmarks/count_instructions.py [VEHICLE ...] [--calls N]`` (default: the
one-body models and the planar seat truck). Needs ``valgrind`` on the PATH; slow (valgrind runs
the code some 50 times slower, and compiles each specialised kernel under it: minutes a
vehicle).

Times on a shared virtual machine scatter by tens of per cent between processes; the number of
instructions executed does not. ``valgrind --tool=cachegrind`` counts them in the code numba
compiled (valgrind's ``???`` entry: code without a file). A call's count is the difference
between a process that makes ``N`` extra calls of :func:`truckdyn.solve.engine.integrate`
(``5 N`` of the specialised kernel, ``benchmarks/specialised_kernel.py``) and one that makes
none, divided by their number: the start, the compilation and the set-up cancel (to a few
million instructions). Both run 60 s of class C
at 60 km/h at 4 ms, as ``bench_engine.py`` does.

valgrind runs no AVX-512, so numba compiles for ``haswell`` with a fixed feature list, into a
cache of its own that is filled natively first and loaded under valgrind (the same code). The
counts are of that code, not of the host's: a guide to what a change removes, not a time.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
FEATURES = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+f16c,+fma,+fxsr,+lzcnt,+mmx,+movbe,"
            "+popcnt,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")
DEFAULT = ("moving-sprung-mass", "quarter-truck", "two-axle-planar-seat")
DURATION = 60.0
SPEED = 60 / 3.6


def child(name: str, which: str, calls: int) -> None:
    """Set up one run of ``name``, then call the engine (or the specialised kernel) once to
    warm it and ``calls`` times more."""
    sys.path.insert(0, str(HERE))
    from specialised_kernel import capture_engine_call, fresh_outputs, specialise
    from truckdyn.road.generate import generate_profile
    from truckdyn.solve import engine
    from truckdyn.solve.simulate import simulate
    from truckdyn.solve.stability import stable_step
    from truckdyn.vehicle import load_vehicle

    m = load_vehicle(name)
    spatial = m.mode == "spatial"
    road = generate_profile(road_class="C", length=1100.0, n_tracks=2 if spatial else 1,
                            track_width=2.0 if spatial else None, seed=1)
    dt = min(4e-3, stable_step(m, 4e-3, 4e-3))

    def run():
        return simulate(m, road, SPEED, duration=DURATION, dt=dt, output_dt=4e-3)

    run()
    args, _kw = capture_engine_call(m, run)
    outs = [fresh_outputs(args[-1]) for _ in range(calls + 1)]
    if which == "engine":
        for out in outs:
            engine.integrate(*args[:-1], out)
    else:
        vm, _ctl, rd, _sd, _ms, _xs, nstate, s_init, dt_, nsteps, rec, q0, qd0, _out = args
        mod = specialise(m)
        for out in outs:
            mod.integrate(vm.par, rd, nstate, s_init, dt_, nsteps, rec, q0, qd0, out)


def _jit_instructions(name: str, which: str, calls: int, env: dict[str, str]) -> int:
    """Instructions executed in compiled code without a file (numba's) by one child."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=no",
                        f"--cachegrind-out-file={out}", sys.executable, __file__, "--child",
                        name, which, str(calls)], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        text = subprocess.run(["cg_annotate", str(out)], capture_output=True, text=True,
                              check=True).stdout
    for line in text.splitlines():
        if line.rstrip().endswith("???:???"):
            return int(re.match(r"\s*([\d,]+)", line).group(1).replace(",", ""))
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("vehicles", nargs="*", default=list(DEFAULT))
    ap.add_argument("--calls", type=int, default=4)
    ap.add_argument("--child", nargs=3, metavar=("VEHICLE", "WHICH", "CALLS"))
    a = ap.parse_args()
    if a.child:
        child(a.child[0], a.child[1], int(a.child[2]))
        return
    if shutil.which("valgrind") is None or shutil.which("cg_annotate") is None:
        sys.exit("count_instructions: valgrind (with cg_annotate) is not on the PATH")
    cache = tempfile.mkdtemp(prefix="truckdyn-count-")
    env = {**os.environ, "NUMBA_CPU_NAME": "haswell", "NUMBA_CPU_FEATURES": FEATURES,
           "NUMBA_CACHE_DIR": cache, "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    try:
        print(f"python {sys.version.split()[0]}; {DURATION:g} s on class C at 60 km/h, 4 ms; "
              f"instructions a call from 0 and {a.calls} extra calls under valgrind")
        print(f"{'vehicle':28s} {'engine':>12s} {'a step':>8s} {'specialised':>12s} "
              f"{'a step':>8s} {'ratio':>6s}", flush=True)
        steps = round(DURATION / 4e-3) + 1
        for name in a.vehicles:
            # fill the cache natively first: under valgrind the engine loads, not compiles
            subprocess.run([sys.executable, __file__, "--child", name, "engine", "0"], env=env,
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            per = {}
            # the specialised kernel's calls are cheaper: five times as many, so that the
            # few million instructions by which two processes' set-ups differ weigh as little
            for which, calls in (("engine", a.calls), ("specialised", 5 * a.calls)):
                n0 = _jit_instructions(name, which, 0, env)
                n1 = _jit_instructions(name, which, calls, env)
                per[which] = (n1 - n0) / calls
            e, s = per["engine"], per["specialised"]
            print(f"{name:28s} {e / 1e6:10.2f} M {e / steps:8.0f} {s / 1e6:10.2f} M "
                  f"{s / steps:8.0f} {e / s:6.2f}", flush=True)
    finally:
        shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
