"""Spring-fit benchmark: the leaf-spring and air-spring fits on their limit cases and on data of
other physics, timed against a baseline tree side by side.

Run: ``python benchmarks/bench_spring_fits.py [--baseline-src PATH]``. Without the option it
times the importable truckdyn; with it, it also runs itself with ``PYTHONPATH=PATH`` (e.g. the
``src`` folder of a checkout of ``main``) and prints both columns. Each case reports the CPU time
(``time.process_time``) and the wall time of one fit after a warm-up fit (compilation excluded),
the fit's outcome (limit taken, NRMSE) and the load average. Cases:

* leaf spring (Fancher fit of a stepwise and a sine test, 2 % force noise): Fancher data; a linear
  spring (the frictionless limit); a Coulomb band (the beta -> 0 limit, simulated independently
  here); a multi-leaf Dahl friction spring (other physics,
  :class:`truckdyn.rig.truth.MultiLeafFriction`);
* air spring (the rig's sine matrix, 1 % noise): the closed spring fitted without and with an
  orifice reservoir (the no-reservoir limit), a constant-area spring (``area_gradient = 0``), and
  a spring with an orifice reservoir.

Figures go to ``BENCHMARKS.md`` with the machine, date and load.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

#: a case that runs longer than this (wall, s) is stopped and reported as such
CAP = 900


def _coulomb(spring, d: np.ndarray, p0: float) -> np.ndarray:
    p = np.empty_like(d)
    p[0] = p0
    for i in range(1, d.size):
        if d[i] > d[i - 1]:
            p[i] = spring.k_upper * d[i] + spring.f_upper
        elif d[i] < d[i - 1]:
            p[i] = spring.k_lower * d[i] + spring.f_lower
        else:
            p[i] = p[i - 1]
    return p


def _leaf_cases() -> dict:
    from truckdyn.components.springs import DEFAULT_LEAF_SPRING as S
    from truckdyn.components.springs import LinearSpring
    from truckdyn.rig.leaf_spring import LeafSpringTest, sine_cycles_test, stepwise_test
    from truckdyn.rig.truth import MultiLeafFriction

    rng = np.random.default_rng(7)

    def noisy(tests, loads, noise):
        out = []
        for t, p in zip(tests, loads, strict=True):
            p = p + noise * np.sqrt(np.mean(p**2)) * rng.standard_normal(p.size)
            out.append(LeafSpringTest(t.time, t.deflection, p, name=t.name))
        return out

    lin = LinearSpring(7.5e5)
    step, sine = stepwise_test(S, cycles=2), sine_cycles_test(S)
    truth = MultiLeafFriction()
    return {
        "leaf: Fancher data": [stepwise_test(S, cycles=2, noise=0.02, seed=1),
                               sine_cycles_test(S, noise=0.02, seed=2)],
        "leaf: linear spring": [stepwise_test(lin, cycles=2, noise=0.02, seed=3),
                                sine_cycles_test(lin, mean=0.04, noise=0.02, seed=4)],
        "leaf: Coulomb band": noisy([step, sine], [_coulomb(S, t.deflection, float(t.force[0]))
                                                   for t in (step, sine)], 0.02),
        "leaf: multi-leaf Dahl": noisy([step, sine], [truth.load_history(t.deflection)
                                                      for t in (step, sine)], 0.02),
    }


def _air_cases() -> dict:
    from truckdyn.components import registry
    from truckdyn.components.air_spring import DEFAULT_AIR_SPRING as D
    from truckdyn.rig.air_spring import air_spring_tests

    closed = air_spring_tests(D, (0.5, 2.0, 5.0), (0.01, 0.03), cycles=3, stroke=0.06,
                              noise=0.01, seed=1)
    const = air_spring_tests(replace(D, area_gradient=0.0), (0.5, 2.0, 5.0), (0.01, 0.03),
                             cycles=3, stroke=0.06, noise=0.01, seed=1)
    sp = registry.get("spring", "air").examples()[1]
    with_res = air_spring_tests(sp, (0.3, 1.0, 3.0, 10.0, 30.0), (0.01, 0.025), cycles=3,
                                noise=0.01, seed=2)
    return {
        "air: closed, fit none": (closed, {}),
        "air: closed, fit orifice": (closed, {"reservoir": "orifice"}),
        "air: constant area, fit none": (const, {}),
        "air: orifice data, fit orifice": (with_res, {"reservoir": "orifice"}),
    }


class _Timeout(Exception):
    pass


def _timed(fn) -> dict:
    def alarm(*_):
        raise _Timeout

    signal.signal(signal.SIGALRM, alarm)
    signal.alarm(CAP)
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        res = fn()
        out = {"limit": res.extra.get("limit"), "nrmse": float(res.nrmse),
               "success": bool(res.success)}
    except _Timeout:
        out = {"error": f"stopped after {CAP} s"}
    except Exception as exc:  # a baseline may fail: report it
        out = {"error": f"{type(exc).__name__}: {exc}"[:80]}
    finally:
        signal.alarm(0)
    out["cpu"] = time.process_time() - c0
    out["wall"] = time.perf_counter() - w0
    return out


def measure() -> dict:
    from truckdyn.identify.air_spring import fit_air_spring
    from truckdyn.identify.leaf_spring import fit_leaf_spring

    leaf, air = _leaf_cases(), _air_cases()
    fit_leaf_spring(next(iter(leaf.values())))  # warm-up (compilation)
    data0, _ = next(iter(air.values()))
    fit_air_spring(data0)
    out = {}
    for name, tests in leaf.items():
        out[name] = _timed(lambda t=tests: fit_leaf_spring(t))
    for name, (data, kw) in air.items():
        out[name] = _timed(lambda d=data, k=kw: fit_air_spring(d, **k))
    out["load"] = os.getloadavg()
    return out


def _cell(r: dict) -> str:
    what = r.get("error") or (f"limit: {r['limit'][:28]}" if r.get("limit") else
                              f"NRMSE {r['nrmse']:.2%}")
    return f"{r['cpu']:7.2f} / {r['wall']:7.2f} s  {what}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline-src", type=Path, default=None)
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.json:
        print(json.dumps(measure()))
        return
    base = None
    if args.baseline_src is not None:
        env = dict(os.environ, PYTHONPATH=str(args.baseline_src.resolve()))
        run = subprocess.run([sys.executable, __file__, "--json"], env=env, text=True,
                             capture_output=True, check=True)
        base = json.loads(run.stdout.strip().splitlines()[-1])
    new = measure()
    print(f"load average (1, 5, 15 min): baseline {base['load'] if base else '-'}, "
          f"this tree {new['load']}")
    print(f"{'case':32s} {'baseline: CPU / wall, outcome':50s} this tree: CPU / wall, outcome")
    for name, r in new.items():
        if name == "load":
            continue
        left = _cell(base[name]) if base else "-"
        print(f"{name:32s} {left:50s} {_cell(r)}")


if __name__ == "__main__":
    main()
