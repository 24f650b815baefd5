"""Besinger fit time whatever produced the data (issue 17): target < 3 s.

Data: the default 16-test sine matrix (1-2.5 Hz x 5-20 mm, 1 % noise) plus a 20 s random test,
made by a Besinger damper (the demo's front damper), by a table damper (an ordinary digressive
dyno curve, no series stiffness or hysteresis) and by the valve-level hydraulic damper of
:mod:`truckdyn.rig.truth`. Printed: the fit time, the fitted ``k1`` and whether it is
identifiable. Baseline, side by side: the same data fitted by another version of truckdyn (the
fit before issue 17: ``k1`` searched as a logarithm, finite-difference Jacobian), given as the
folder that holds its ``truckdyn`` package::

    git archive main src | tar -x -C /tmp/base
    python benchmarks/bench_fit.py --baseline-src /tmp/base/src

The baseline runs in a subprocess (``--only``, its own numba cache folder) on the records made
by this version, written as damper CSV files to a temporary folder, so both fit the same data.

MR dampers (issue 14 part 4): the 16-test matrix at 5 coil currents (0-2 A, 80 tests, 1 %
noise) made by an ``mr-bingham`` and by an ``mr-bouc-wen`` damper, each fitted by both MR models,
printed side by side (``--mr`` runs only these; main has no MR fit, so there is no baseline)::

    python benchmarks/bench_fit.py --mr
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = ("besinger", "table", "hydraulic")


def make_data() -> dict[str, object]:
    from truckdyn.components.dampers import TableDamper
    from truckdyn.demo import FRONT_DAMPER
    from truckdyn.rig import DamperTestData, random_test, sine_matrix_test
    from truckdyn.rig.truth import HydraulicDamper

    table = TableDamper(velocities=(-0.6, -0.3, -0.1, -0.03, 0.03, 0.1, 0.3, 0.6),
                        forces=(-2700.0, -1900.0, -1000.0, -450.0, 1200.0, 3000.0, 6000.0,
                                8000.0))
    out = {}
    for name, dmp in zip(CASES, (FRONT_DAMPER, table, HydraulicDamper()), strict=True):
        out[name] = DamperTestData([*sine_matrix_test(dmp, noise=0.01, seed=3),
                                    *random_test(dmp, noise=0.01, seed=4)])
    return out


def fit_times(data: dict[str, object]) -> dict[str, dict[str, object]]:
    from truckdyn.identify import fit_damper
    from truckdyn.rig import sine_matrix_test

    fit_damper(sine_matrix_test(_demo(), [1.0], [0.01], cycles=1), "besinger")  # compile
    rows = {}
    for name, d in data.items():
        t0, c0 = time.perf_counter(), time.process_time()
        res = fit_damper(d, "besinger")
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        ident = getattr(res, "identifiability", None)
        flag = ident.flags.get("k1") if ident is not None else None
        rows[name] = {"time": dt, "cpu": cpu, "k1": float(res.params["k1"]),
                      "nrmse": float(res.nrmse), "samples": int(sum(t.n for t in d)),
                      "k1_identifiable": None if flag is None else
                      ("yes" if flag.identifiable else "no: " + str(flag.reason))}
    return rows


MR_CASES = ("mr-bingham", "mr-bouc-wen")


def mr_data() -> dict[str, object]:
    from truckdyn.components.controlled import MRBingham, MRBoucWen
    from truckdyn.rig import current_matrix_test

    truths = {"mr-bingham": MRBingham(c0=2e3, fy=300.0, c0_i=4e3, fy_i=2500.0, i_max=2.0,
                                      lag=0.01),
              "mr-bouc-wen": MRBoucWen(alpha_a=4.2e5, alpha_b=2.1e6, c0_a=2.1e3, c0_b=350.0,
                                       c1_a=2.8e4, c1_b=3e3, k0=4.7e3, k1=500.0,
                                       gamma=1.08e6, beta=1.08e6, A=1.0, n=2.0, u_max=2.0,
                                       lag=0.005)}
    return {k: current_matrix_test(t, (0.0, 0.5, 1.0, 1.5, 2.0), noise=0.01, seed=7)
            for k, t in truths.items()}


def mr_fit_times(data: dict[str, object]) -> None:
    from truckdyn.identify import fit_damper

    small = {k: [next(t for t in d if t.current == i) for i in (0.0, 2.0)]
             for k, d in data.items()}
    for m in MR_CASES:  # compile
        fit_damper(small["mr-bouc-wen"], m)
    print("MR dampers: 16-test matrix x 5 currents (0-2 A), 1 % noise; wall / CPU s, NRMSE, "
          "result")
    print(f"{'data made by':<13} {'samples':>8}  " + "  ".join(f"{m + ' fit':<44}"
                                                          for m in MR_CASES))
    for name, d in data.items():
        cells = []
        for m in MR_CASES:
            t0, c0 = time.perf_counter(), time.process_time()
            res = fit_damper(d, m)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            lim = "; ".join(res.extra.get("limits", [])) or "no limit"
            cells.append(f"{dt:5.1f} /{cpu:5.1f}  {res.nrmse:6.2%}  {res.model_name}, "
                         f"{lim[:40]}")
        print(f"{name:<13} {sum(t.n for t in d):>8}  " + "  ".join(f"{c:<44}" for c in cells))


def _demo() -> object:
    from truckdyn.demo import FRONT_DAMPER

    return FRONT_DAMPER


def main() -> None:
    args = sys.argv[1:]
    if args and args[0] == "--only":  # the baseline's side: fit the CSV files, print JSON
        from truckdyn.rig import read_damper_csv

        folder = Path(args[1])
        print(json.dumps(fit_times({c: read_damper_csv(folder / f"{c}.csv") for c in CASES})))
        return
    if args and args[0] == "--mr":
        mr_fit_times(mr_data())
        return
    data = make_data()
    if args and args[0] == "--baseline-src":  # fit what the CSV round trip gives, as the base
        import tempfile as _t

        from truckdyn.rig import read_damper_csv, write_damper_csv

        with _t.TemporaryDirectory() as tmp:
            for c, d in data.items():
                data[c] = read_damper_csv(write_damper_csv(d, Path(tmp) / f"{c}.csv"))
    ours = fit_times(data)
    base: dict[str, dict[str, object]] = {}
    if args and args[0] == "--baseline-src":
        src = Path(args[1]).resolve()
        from truckdyn.rig import write_damper_csv

        with tempfile.TemporaryDirectory() as tmp:
            for c, d in data.items():
                write_damper_csv(d, Path(tmp) / f"{c}.csv")
            env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(Path(tmp) / "nb"))
            r = subprocess.run([sys.executable, __file__, "--only", tmp], env=env,
                               capture_output=True, text=True, check=True)
            base = json.loads(r.stdout.strip().splitlines()[-1])
    print("times: wall / CPU of this process, s (on a shared machine the CPU time is the fairer)")
    print(f"{'data':<10} {'samples':>8} {'fit':>12} {'k1 (N/m)':>10} {'NRMSE':>7} "
          f"{'baseline':>14} {'base k1':>10}  k1 identifiable")
    for name, row in ours.items():
        b = base.get(name, {})
        bt = f"{b['time']:>6.2f} /{b['cpu']:>6.2f}" if b else f"{'-':>14}"
        bk = f"{b['k1']:>10.3g}" if b else f"{'-':>10}"
        print(f"{name:<10} {row['samples']:>8} {row['time']:>5.2f} /{row['cpu']:>5.2f} "
              f"{row['k1']:>10.3g} {row['nrmse']:>7.2%} {bt} {bk}  {row['k1_identifiable']}")
    mr_fit_times(mr_data())


if __name__ == "__main__":
    main()
