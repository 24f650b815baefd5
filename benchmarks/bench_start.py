"""Start-up benchmark: fresh ``truckdyn`` processes with a warm numba cache (issue 16).

Run: ``python benchmarks/bench_start.py [--repeat 7] [--python OTHER_PYTHON]``. Each command runs
once to warm the caches (numba's compiled kernels, the generated element dispatch, pint's parsed
definitions), then ``--repeat`` times in fresh processes; printed are the median and best wall
time and the median CPU time (user + system of the child, ``resource.getrusage``) beside the
targets:

* ``truckdyn --help``: under 0.3 s;
* ``truckdyn simulate three-axle-balanced-spatial --duration 60s --json``: under 1.0 s.

``--python`` runs the same commands with another interpreter too (for instance a checkout of
``main`` in its own virtual environment: ``--python /path/to/main/.venv/bin/python``) and prints
its figures in a second column, measured in the same run (the two take turns), so that the
comparison sees the same machine load. The load average (``os.getloadavg``) is printed before
and after: on a shared machine the figures scatter with it.

Python's bytecode cache is part of a warm start: with ``PYTHONDONTWRITEBYTECODE`` set (as on
some CI machines and sandboxes), no ``.pyc`` is ever written for an editable install, and every
process compiles truckdyn's sources again. The script says whether it is set, and
``--bytecode`` runs the children without it (so that the warm-up run writes the ``.pyc``
files, as on a user's machine).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "--help": (["--help"], 0.3),
    "simulate --json": (["simulate", "three-axle-balanced-spatial", "--duration", "60s",
                         "--json"], 1.0),
}


ENV = dict(os.environ)


def run_once(python: str, args: list[str]) -> tuple[float, float]:
    """Wall and CPU time (s) of one fresh ``python -m truckdyn args`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([python, "-m", "truckdyn", *args], check=True, stdout=subprocess.DEVNULL,
                   env=ENV)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def measure(pythons: list[str], args: list[str], repeat: int
            ) -> list[tuple[float, float, float]]:
    """(median wall, best wall, median CPU) of each interpreter over ``repeat`` runs after one
    warm-up run each; the interpreters take turns, so that they see the same machine load."""
    for py in pythons:
        run_once(py, args)
    walls: list[list[float]] = [[] for _ in pythons]
    cpus: list[list[float]] = [[] for _ in pythons]
    for _ in range(repeat):
        for i, py in enumerate(pythons):
            w, c = run_once(py, args)
            walls[i].append(w)
            cpus[i].append(c)
    return [(statistics.median(w), min(w), statistics.median(c))
            for w, c in zip(walls, cpus, strict=True)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--python", default=None,
                    help="another interpreter to measure beside this one (e.g. main's venv)")
    ap.add_argument("--bytecode", action="store_true",
                    help="run the children without PYTHONDONTWRITEBYTECODE (see above)")
    a = ap.parse_args()
    if a.bytecode:
        ENV.pop("PYTHONDONTWRITEBYTECODE", None)
    print("bytecode cache: " + ("off (PYTHONDONTWRITEBYTECODE is set)"
                                if ENV.get("PYTHONDONTWRITEBYTECODE") else "on"))
    pythons = [("this", sys.executable)] + ([("other", a.python)] if a.python else [])
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    head = f"{'command':18s} {'target':>7s}"
    for label, _ in pythons:
        head += f" | {label + ' median':>12s} {'best':>6s} {'CPU':>6s}"
    print(head)
    for name, (args, target) in COMMANDS.items():
        row = f"{name:18s} {target:6.2f}s"
        for med, best, cpu in measure([py for _, py in pythons], args, a.repeat):
            row += f" | {med:11.3f}s {best:5.3f}s {cpu:5.3f}s"
        print(row, flush=True)
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
