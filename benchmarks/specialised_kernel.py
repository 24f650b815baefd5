"""A kernel generated for one vehicle: the baseline the generic engine is measured against.

:func:`specialise` writes Python source for one :class:`~truckdyn.vehicle.model.VehicleModel`
with its topology and constants unrolled into the code (every element's kinematic row as a sum
of its nonzero terms with the coefficients as literals, its kernel called directly instead of
through the dispatch, the inverse mass matrix's nonzeros as literals, the road rows one by one,
each half step's once as in the engine), the same element kernels (:mod:`truckdyn.components`)
and the same classical RK4 loop as :func:`truckdyn.solve.engine.integrate`, and compiles it
with numba. It is what a programmer would write for that one vehicle, and it must be compiled
anew for every vehicle and parameter set; the generic engine compiles once for all. Only the
benchmarks use it.
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from truckdyn.components.registry import spec_of
from truckdyn.vehicle.model import VehicleModel, block_inverse

_COUNT = [0]


def _lit(v: float) -> str:
    return repr(float(v))


def source(model: VehicleModel, structure: bool = False) -> str:
    """The generated module's source for ``model`` (see the module docstring); with
    ``structure`` for runs on flexible structures: the road under each contact plus the
    structure's deflection there (evaluated at every stage, as the engine does), the tyres'
    generalised forces on the modes, and the modes by the engine's ETDRK4 (or RK4 for a full
    damping block) in the same stages: the modes stay loops over data, as in the engine."""
    if model.x_static is None:
        model.equilibrium()
    assert model.x_static is not None
    n = model.n_dof
    ne = len(model.elements)
    nc = len(model.contacts)
    soff, _ = model.state_offsets()
    minv = block_inverse(model.mass)
    a0 = minv @ model.weight
    kernels: dict[tuple[str, str], str] = {}
    lines = ["import math", "import numpy as np", "from numba import njit",
             "from truckdyn.components.base import MAXSTATE",
             "from truckdyn.components.kernels import NO_NRT",
             "from truckdyn.solve.engine import FASTMATH, _road",
             "from truckdyn.structure.kernels import foundation_forces, shapes_at"]
    for e in model.elements:
        mod, fn = spec_of(e.component).kernel_path
        if (mod, fn) not in kernels:
            kernels[(mod, fn)] = f"_k{len(kernels)}"
            lines.append(f"from {mod} import {fn} as {kernels[(mod, fn)]}")
    sargs = ", sd, eta, etad, phi, dphi, on, gen, etadd" if structure else ""
    body = ["", "", "@njit(fastmath=FASTMATH, **NO_NRT)",
            f"def rhs(q, qd, st, hk, par, rd, zr, zrd, qdd, dst, xe, fe, fresh{sargs}):"]
    if structure:
        # the road and the structure under each contact at every stage (the deflection
        # depends on the stage's modes), as the engine does
        body.append("    nm = eta.shape[0]")
        for c in range(nc):
            body += [f"    z, zd = _road({c}, hk, rd)",
                     f"    s = shapes_at(sd, rd.pos[0, hk] + rd.offs[{c}], rd.lat[{c}], "
                     f"phi[{c}], dphi[{c}])",
                     f"    on[{c}] = s",
                     "    if s >= 0:",
                     "        w = 0.0", "        wd = 0.0", "        wx = 0.0",
                     "        for mm in range(sd.m0[s], sd.m1[s]):",
                     "            mu = np.uint64(mm)",
                     f"            w += phi[{c}, mu] * eta[mu]",
                     f"            wd += phi[{c}, mu] * etad[mu]",
                     f"            wx += dphi[{c}, mu] * eta[mu]",
                     "        z += w", "        zd += wd + rd.spd[0, hk] * wx",
                     f"    zr[{c}] = z", f"    zrd[{c}] = zd"]
        body += ["    for m in range(nm):", "        gen[m] = 0.0"]
    else:
        # the road rows only when the half step is new, as the engine does on rigid road
        # (stages 2 and 3 share theirs, stage 4 is the next step's stage 1)
        body.append("    if fresh:")
        for c in range(nc):
            body.append(f"        zr[{c}], zrd[{c}] = _road({c}, hk, rd)")
    for j in range(n):
        body.append(f"    g{j} = 0.0")
    for i, e in enumerate(model.elements):
        terms = [(j, c) for j, c in sorted(e.row.items()) if c != 0.0]
        x = " + ".join([_lit(model.x_static[i])] + [f"{_lit(c)} * q[{j}]" for j, c in terms])
        v = " + ".join(["0.0"] + [f"{_lit(c)} * qd[{j}]" for j, c in terms])
        body.append(f"    x = {x}")
        body.append(f"    v = {v}")
        if e.contact >= 0:
            body.append(f"    x -= zr[{e.contact}]")
            body.append(f"    v -= zrd[{e.contact}]")
        k = kernels[spec_of(e.component).kernel_path]
        body.append(f"    xe[{i}] = x")
        body.append(f"    f = {k}(par, {i}, x, v, st, {int(soff[i])}, dst)")
        body.append(f"    fe[{i}] = f")
        if structure and e.contact >= 0:
            body += [f"    so = on[{e.contact}]", "    if so >= 0:",
                     "        for mm in range(sd.m0[so], sd.m1[so]):",
                     "            mu = np.uint64(mm)",
                     f"            gen[mu] += phi[{e.contact}, mu] * f"]
        for j, c in terms:
            body.append(f"    g{j} -= {_lit(c)} * f")
    for i in range(n):
        terms = [f"{_lit(minv[i, j])} * g{j}" for j in range(n) if minv[i, j] != 0.0]
        body.append(f"    qdd[{i}] = {_lit(a0[i])} + " + (" + ".join(terms) or "0.0"))
    if structure:
        body += ["    for m in range(nm):", "        etadd[m] = gen[m]",
                 "    foundation_forces(sd, eta, etadd)",
                 "    for s in range(sd.x0.shape[0]):",
                 "        if sd.full_damping[s] != 0:",
                 "            for i in range(sd.m0[s], sd.m1[s]):",
                 "                a = etadd[i] - sd.omega[i] * sd.omega[i] * eta[i]",
                 "                for j in range(sd.m0[s], sd.m1[s]):",
                 "                    a -= sd.damping[i, j] * etad[j]",
                 "                etadd[i] = a"]
    integ = ["", "", "@njit(fastmath=FASTMATH)",
             "def integrate(par, rd, nstate, s_init, dt, nsteps, rec_every, q_init, qd_init,",
             "              out" + (", sd, ms):" if structure else "):"),
             f"    n = {n}",
             f"    ne = {ne}",
             f"    nin = {nc}",
             "    ns = nstate + MAXSTATE",
             "    q = q_init.copy()",
             "    qd = qd_init.copy()",
             "    st = np.zeros(ns)",
             "    st[:nstate] = s_init[:nstate]",
             "    qt = np.empty(n)", "    v2 = np.empty(n)", "    v3 = np.empty(n)",
             "    v4 = np.empty(n)", "    stt = np.zeros(ns)", "    a1 = np.empty(n)",
             "    a2 = np.empty(n)", "    a3 = np.empty(n)", "    a4 = np.empty(n)",
             "    d1 = np.zeros(ns)", "    d2 = np.zeros(ns)", "    d3 = np.zeros(ns)",
             "    d4 = np.zeros(ns)", "    zr = np.empty(nin)", "    zrd = np.empty(nin)",
             "    xe = np.empty(ne)", "    fe = np.empty(ne)", "    h = dt", "    rec = 0",
             "    status = out.status", "    status[0] = 0",
             *(_MODAL_WORK if structure else []),
             "    for step in range(nsteps + 1):",
             "        hk = 2 * step",
             "        rhs(q, qd, st, hk, par, rd, zr, zrd, a1, d1, xe, fe, step == 0)",
             "        if step % rec_every == 0:",
             "            for j in range(n):",
             "                out.q[rec, j] = q[j]",
             "                out.qd[rec, j] = qd[j]",
             "                out.qdd[rec, j] = a1[j]",
             "            for e in range(ne):",
             "                out.x[rec, e] = xe[e]",
             "                out.f[rec, e] = fe[e]",
             "            for i in range(nin):",
             "                out.r[rec, i] = zr[i]",
             "            rec += 1",
             "        if step == nsteps:",
             "            break",
             "        for j in range(n):",
             "            qt[j] = q[j] + 0.5 * h * qd[j]",
             "            v2[j] = qd[j] + 0.5 * h * a1[j]",
             "        for j in range(nstate):",
             "            stt[j] = st[j] + 0.5 * h * d1[j]",
             "        rhs(qt, v2, stt, hk + 1, par, rd, zr, zrd, a2, d2, xe, fe, True)",
             "        for j in range(n):",
             "            qt[j] = q[j] + 0.5 * h * v2[j]",
             "            v3[j] = qd[j] + 0.5 * h * a2[j]",
             "        for j in range(nstate):",
             "            stt[j] = st[j] + 0.5 * h * d2[j]",
             "        rhs(qt, v3, stt, hk + 1, par, rd, zr, zrd, a3, d3, xe, fe, False)",
             "        for j in range(n):",
             "            qt[j] = q[j] + h * v3[j]",
             "            v4[j] = qd[j] + h * a3[j]",
             "        for j in range(nstate):",
             "            stt[j] = st[j] + h * d3[j]",
             "        rhs(qt, v4, stt, hk + 2, par, rd, zr, zrd, a4, d4, xe, fe, True)",
             "        for j in range(n):",
             "            q[j] += h / 6.0 * (qd[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j])",
             "            qd[j] += h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])",
             "        for j in range(nstate):",
             "            st[j] += h / 6.0 * (d1[j] + 2.0 * d2[j] + 2.0 * d3[j] + d4[j])",
             ""]
    if structure:
        integ = _with_modes(integ)
    return "\n".join(lines + body + [ln for ln in integ if ln])


#: the work arrays of the structure's modes (the engine's ``Work`` rows of the same names)
_MODAL_WORK = ["    nm = sd.omega.shape[0]",
               *(f"    {v} = np.zeros(nm)" for v in ("eta", "etad", "et", "eta_a", "etad_a",
                                                    "gen")),
               "    ev = np.zeros((4, nm))", "    ea = np.zeros((4, nm))",
               "    phi = np.zeros((nin, nm))", "    dphi = np.zeros((nin, nm))",
               "    on = np.zeros(nin, dtype=np.int64)"]


def _modal_stage(k: int) -> list[str]:
    """The structure modes' stage ``k`` (1-3) of the engine's ETDRK4 (RK4 for a mode of a
    full damping block), before the right-hand side of that stage."""
    c = "0.5 * h" if k < 3 else "h"
    g, e0, e1 = ((f"ea[{k - 1}, m]", "eta[m]", "etad[m]") if k < 3
                 else ("2.0 * ea[2, m] - ea[0, m]", "eta_a[m]", "etad_a[m]"))
    out = ["        for m in range(nm):",
           "            if ms.etd[m] != 0:",
           f"                g = {g}", f"                e0 = {e0}", f"                e1 = {e1}",
           "                et[m] = ms.E2[0, 0, m] * e0 + ms.E2[0, 1, m] * e1 + ms.q[0, m] * g",
           f"                ev[{k}, m] = ms.E2[1, 0, m] * e0 + ms.E2[1, 1, m] * e1 + "
           "ms.q[1, m] * g",
           "            else:",
           f"                et[m] = eta[m] + {c} * ev[{k - 1}, m]",
           f"                ev[{k}, m] = etad[m] + {c} * ea[{k - 1}, m]"]
    if k == 1:
        out += ["            eta_a[m] = et[m]", "            etad_a[m] = ev[1, m]"]
    return out


_MODAL_UPDATE = [
    "        for m in range(nm):",
    "            if ms.etd[m] != 0:",
    "                gab = 2.0 * (ea[1, m] + ea[2, m])",
    "                e0 = eta[m]",
    "                e1 = etad[m]",
    "                eta[m] = (ms.E[0, 0, m] * e0 + ms.E[0, 1, m] * e1 + ms.f1[0, m] * ea[0, m]",
    "                          + ms.f2[0, m] * gab + ms.f3[0, m] * ea[3, m])",
    "                etad[m] = (ms.E[1, 0, m] * e0 + ms.E[1, 1, m] * e1 + ms.f1[1, m] * ea[0, m]",
    "                           + ms.f2[1, m] * gab + ms.f3[1, m] * ea[3, m])",
    "            else:",
    "                eta[m] += h / 6.0 * (etad[m] + 2.0 * ev[1, m] + 2.0 * ev[2, m] + ev[3, m])",
    "                etad[m] += h / 6.0 * (ea[0, m] + 2.0 * ea[1, m] + 2.0 * ea[2, m] + ea[3, m])"]


def _with_modes(integ: list[str]) -> list[str]:
    """The rigid-road step loop ``integ`` with the structure's modes added at every stage,
    in the recording and at the step's end, as in the engine."""
    out: list[str] = []
    k = 0
    for ln in integ:
        if ln.strip().startswith("rhs("):
            if k == 0:
                out += ["        for m in range(nm):", "            ev[0, m] = etad[m]"]
            else:
                out += _modal_stage(k)
            et, ev = ("eta", "etad") if k == 0 else ("et", f"ev[{k}]")
            ln = ln.rstrip(")") + f", sd, {et}, {ev}, phi, dphi, on, gen, ea[{k}])"
            k += 1
        out.append(ln)
        if ln.strip() == "out.r[rec, i] = zr[i]":
            out += ["            for m in range(nm):", "                out.eta[rec, m] = eta[m]",
                    "                out.etad[rec, m] = etad[m]"]
    # the modes' update after the coordinates' (the last lines of the loop)
    return out + _MODAL_UPDATE


def specialise(model: VehicleModel, structure: bool = False) -> Any:
    """Compile the generated kernel of ``model`` (``structure``: for runs on structures, its
    ``integrate`` then takes the engine's ``sd`` and ``ms`` after ``out``); returns the
    module (``integrate``)."""
    src = source(model, structure)
    _COUNT[0] += 1
    d = Path(tempfile.mkdtemp(prefix="truckdyn-specialised-"))
    path = d / f"specialised_{_COUNT[0]}.py"
    path.write_text(src)
    name = f"_truckdyn_specialised_{_COUNT[0]}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def capture_engine_call(model: VehicleModel, run: Any) -> tuple[tuple, dict]:
    """Run ``run()`` (a call of ``simulate`` on ``model``) and return the arguments it handed to
    the generic engine, so the specialised kernel can integrate the very same problem."""
    from truckdyn.solve import engine

    seen: dict[str, Any] = {}
    real = engine.integrate

    def spy(*args: Any, **kw: Any) -> None:
        seen["args"] = args
        seen["kw"] = kw
        real(*args, **kw)

    engine.integrate = spy
    try:
        run()
    finally:
        engine.integrate = real
    return seen["args"], seen["kw"]


def fresh_outputs(out: Any) -> Any:
    """Zeroed output arrays shaped like ``out`` (an :class:`engine.Outputs`)."""
    return type(out)(*(np.zeros_like(a) for a in out))
