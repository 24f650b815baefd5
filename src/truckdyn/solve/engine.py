"""The compiled time integrator: one kernel for every vehicle and every structure.

The vehicle is data, passed as one structure (:class:`EngineModel`, built by
:meth:`truckdyn.vehicle.model.VehicleModel.engine_data`; several vehicles on one road are one
block-diagonal model): each element's kinematic row ``g_e`` and each element's column of
``H = M^-1 G^T`` as fixed-width padded rows (every element touches the few coordinates of its
two ends; the padding points at a sink slot), ``a0 = M^-1 W`` (gravity), and a table of force
elements, each with its kernel code and packed parameter row, its static deflection, the offset
of its internal states, and (for tyres) the index of the road contact it rolls on. A road may
carry flexible structures (bridges, pavements; :class:`truckdyn.structure.data.StructureData`):
their modal coordinates ``eta`` are integrated in the same loop. The equations of motion are

    q'' = a0 - sum_e H_e F_e(x_e, x_e', s_e),     x_e = x_e^0 + g_e . q - (r_c + w_c)(t),
    s_e'  = sigma_e(x_e, x_e', s_e),           u_a = kappa_a(F_d,a, v_r,a),
    F_d,a = g_q,a . q + g_v,a . q' + g_a,a . q'',
    eta'' = sum_c phi(X_c, Y_c) F_c + f_nl(eta) - D eta' - Omega^2 eta,
    w_c = phi(X_c, Y_c) . eta,     w_c' = phi . eta' + u_c (d phi/dx) . eta,

with ``q`` measured from static equilibrium (where ``W = sum_e g_e F_e(x_e^0)``), ``F_e`` the
element force (tension positive), ``r_c`` the road profile and ``w_c`` the structure's deflection
(upward positive) under contact ``c`` at road position ``X_c = X_v(t) + offset_c`` of its
vehicle ``v`` and lateral position ``Y_c``, ``F_c`` the force of the tyre on that contact
(negative when it presses down, so it loads the structure downward), ``s_e`` the element's
internal states, ``phi`` the structure's mass-normalised mode shapes (zero on rigid road), and
``u_a`` the command a controller writes into its controlled element's row (a damping
coefficient or a force, from the desired force ``F_d,a`` and the damper's relative velocity
``v_r,a``; :mod:`truckdyn.control.kernels`). They
are integrated with the classical fourth-order Runge-Kutta method at a fixed step ``dt``; the
road is sampled at the stage times exactly (the profile is linear between its points), so the
kinks of lift-off, bilinear dampers and hysteresis reversals cost accuracy only locally. Road
inputs are interpolated inside the kernel from the profile rows (:class:`RoadData`), so memory
does not grow with the run length beyond the recorded outputs.

Nothing here is vehicle- or structure-specific and every argument is an array: a new vehicle,
structure or parameter set never triggers a compilation, and the kernel is compiled once and
cached on disk.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from truckdyn import _jitcache
from truckdyn.components.base import MAXSTATE
from truckdyn.components.kernels import NO_NRT, element_eval_at
from truckdyn.control.kernels import ControlData, continuous_commands, sampled_commands
from truckdyn.solve.etd import ModalStep, no_modal_step
from truckdyn.structure.data import StructureData, empty_structure_data
from truckdyn.structure.kernels import foundation_forces, shapes_at

_jitcache.refresh(__file__)

#: LLVM fast-math flags of the engine loops: reassociation and contraction let the kinematic
#: products vectorise (about 6 % faster); no 'nnan'/'ninf', so the divergence check stays exact
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}

#: The right-hand side is compiled without numba's reference-counting runtime (NRT,
#: :data:`~truckdyn.components.kernels.NO_NRT`): it allocates nothing, and with the runtime on,
#: every array handed to an inlined element kernel got an atomic incref/decref pair per element
#: and stage that numba's pruning pass could not remove across the kernel switch (measured with
#: ``perf``: 55 ms -> 27 ms for 60 s of the nonlinear spatial three-axle truck at dt = 5 ms).
RHS_OPTIONS = NO_NRT

#: status codes written by :func:`integrate`
OK = 0
DIVERGED = 1


class EngineModel(NamedTuple):
    """The vehicle(s) as the engine sees them (arrays only; see the module docstring)."""

    kind: np.ndarray  # (ne,) int64 kernel codes
    par: np.ndarray  # (ne, NPAR) packed parameter rows
    x0: np.ndarray  # (ne,) static deflections, m
    soff: np.ndarray  # (ne,) int64 offsets of the elements' states
    rin: np.ndarray  # (ne,) int64 road contact of a tyre, -1 for other elements
    g_idx: np.ndarray  # (ne, w) int64 coordinates of row e (padding: n, the sink slot)
    g_val: np.ndarray  # (ne, w) coefficients of row e (padding: 0)
    h_idx: np.ndarray  # (ne, wh) int64 coordinates of column e of M^-1 G^T (padding: n)
    h_val: np.ndarray  # (ne, wh) its coefficients (padding: 0)
    a0: np.ndarray  # (n,) M^-1 W, m/s^2 (rad/s^2)


class RoadData(NamedTuple):
    """Road rows under the contacts and the vehicles' positions and speeds at half steps."""

    prof: np.ndarray  # (n_contacts, n_points) elevation, m, on the grid px0 + k pdx
    px0: float  # m
    pdx: float  # m
    offs: np.ndarray  # (n_contacts,) contact offsets ahead of their vehicle's reference, m
    pos: np.ndarray  # (n_vehicles, 2 nsteps + 1) reference position at t = k dt / 2, m
    spd: np.ndarray  # (n_vehicles, 2 nsteps + 1) speed, m/s
    veh: np.ndarray  # (n_contacts,) int64 vehicle of each contact
    lat: np.ndarray  # (n_contacts,) lateral position of each contact, m (left positive)


class Outputs(NamedTuple):
    """Recorded histories (filled row by row) and the status ``[code, step, element]``."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    x: np.ndarray
    f: np.ndarray
    r: np.ndarray
    s: np.ndarray
    eta: np.ndarray  # (nrec, n_modes) modal coordinates of the structures (or (nrec, 0))
    etad: np.ndarray  # (nrec, n_modes) their rates
    status: np.ndarray
    cmd: np.ndarray  # (nrec, n_actuators) commands of the controlled elements (N or N s/m)
    pw: np.ndarray  # (nrec, n_actuators) power they absorb, F v (W; negative: supplied)


def make_outputs(nrec: int, n: int, ne: int, nc: int, nm: int = 0,
                 dtype: str = "float64", na: int = 0) -> Outputs:
    """Zeroed output arrays of a run recording ``nrec`` rows (``na`` actuators)."""
    d = np.dtype(dtype)
    return Outputs(np.zeros((nrec, n), d), np.zeros((nrec, n), d), np.zeros((nrec, n), d),
                   np.zeros((nrec, ne), d), np.zeros((nrec, ne), d), np.zeros((nrec, nc), d),
                   np.zeros((1, 1), d), np.zeros((nrec, nm), d), np.zeros((nrec, nm), d),
                   np.zeros(3, dtype=np.int64), np.zeros((nrec, na), d), np.zeros((nrec, na), d))


def still_road(nc: int, nsteps: int) -> RoadData:
    """A flat road under ``nc`` contacts of one vehicle standing still (for tests)."""
    k = 2 * nsteps + 1
    return RoadData(np.zeros((nc, 4)), -1e3, 1e3, np.zeros(nc), np.zeros((1, k)),
                    np.zeros((1, k)), np.zeros(nc, dtype=np.int64), np.zeros(nc))


NO_STRUCTURE = empty_structure_data()
NO_MODAL_STEP = no_modal_step()


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _road(i: int, hk: int, rd: RoadData) -> tuple[float, float]:
    v = rd.veh[i]
    s = rd.pos[v, hk] + rd.offs[i]
    u = (s - rd.px0) / rd.pdx
    j = int(u)
    nmax = rd.prof.shape[1] - 2
    if j < 0:
        j = 0
    elif j > nmax:
        j = nmax
    fr = u - j
    z0 = rd.prof[i, j]
    z1 = rd.prof[i, j + 1]
    return z0 + fr * (z1 - z0), (z1 - z0) / rd.pdx * rd.spd[v, hk]


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _rhs(q: np.ndarray, qd: np.ndarray, st: np.ndarray, eta: np.ndarray, etad: np.ndarray,
         hk: int, vm: EngineModel, cc: np.ndarray, cv: np.ndarray, rd: RoadData,
         sd: StructureData,
         zr: np.ndarray, zrd: np.ndarray, phi: np.ndarray, dphi: np.ndarray, on: np.ndarray,
         gen: np.ndarray, qdd: np.ndarray, dst: np.ndarray, etadd: np.ndarray, xe: np.ndarray,
         fe: np.ndarray, ve: np.ndarray) -> None:
    n = q.shape[0] - 1  # the last slot is the padding sink (always zero in q, qd)
    ne = vm.kind.shape[0]
    nm = eta.shape[0]
    wg = vm.g_idx.shape[1]
    wh = vm.h_idx.shape[1]
    for i in range(zr.shape[0]):
        z, zd = _road(i, hk, rd)
        if nm > 0:
            v = rd.veh[i]
            s = shapes_at(sd, rd.pos[v, hk] + rd.offs[i], rd.lat[i], phi[i], dphi[i])
            on[i] = s
            if s >= 0:
                w = 0.0
                wd = 0.0
                wx = 0.0
                for m in range(nm):
                    w += phi[i, m] * eta[m]
                    wd += phi[i, m] * etad[m]
                    wx += dphi[i, m] * eta[m]
                z += w
                zd += wd + rd.spd[v, hk] * wx
        zr[i] = z
        zrd[i] = zd
    for i in range(n):
        qdd[i] = vm.a0[i]
    for m in range(nm):
        gen[m] = 0.0
    if cc.shape[0] > 0:  # continuous-time controllers: commands from this stage's state
        continuous_commands(cc, cv, q, qd, zr, vm.par)
    for e in range(ne):
        x = vm.x0[e]
        v = 0.0
        for k in range(wg):
            c = vm.g_val[e, k]
            j = vm.g_idx[e, k]
            x += c * q[j]
            v += c * qd[j]
        r = vm.rin[e]
        if r >= 0:
            x -= zr[r]
            v -= zrd[r]
        xe[e] = x
        ve[e] = v
        f = element_eval_at(vm.kind[e], vm.par, e, x, v, st, vm.soff[e], dst)
        fe[e] = f
        for k in range(wh):
            qdd[vm.h_idx[e, k]] -= vm.h_val[e, k] * f
        if nm > 0 and r >= 0 and on[r] >= 0:
            for m in range(nm):
                gen[m] += phi[r, m] * f
    if nm > 0:
        # modes by ETDRK4: their forcing only (tyres, nonlinear foundation); modes of a
        # structure with a full damping block (classical RK4): their whole acceleration
        for m in range(nm):
            etadd[m] = gen[m]
        foundation_forces(sd, eta, etadd)
        for s in range(sd.x0.shape[0]):
            if sd.full_damping[s] != 0:
                for i in range(sd.m0[s], sd.m1[s]):
                    a = etadd[i] - sd.omega[i] * sd.omega[i] * eta[i]
                    for j in range(sd.m0[s], sd.m1[s]):
                        a -= sd.damping[i, j] * etad[j]
                    etadd[i] = a


@njit(cache=True, fastmath=FASTMATH)
def integrate(vm: EngineModel, ctl: ControlData, rd: RoadData, sd: StructureData,
              ms: ModalStep, nstate: int, s_init: np.ndarray, dt: float, nsteps: int,
              rec_every: int, q_init: np.ndarray, qd_init: np.ndarray, out: Outputs) -> None:
    """Integrate ``nsteps`` steps; record every ``rec_every`` steps (see module docstring).

    The vehicles' coordinates and element states by the classical RK4; the structures' modes
    by ETDRK4 with their exact propagators (``ms``, :func:`truckdyn.solve.etd.modal_step` for
    ``dt``; the same stages), so no mode limits the step, or by RK4 for a structure with a full
    damping block (``ms.etd == 0``). The controllers ``ctl`` (:mod:`truckdyn.control.kernels`)
    write their elements' commands into ``vm.par``: continuous ones at every stage, sampled ones
    at the start of the steps they are due (their acceleration sensor reads the end stage of
    the previous step), held over the step. ``rd.pos``/``rd.spd`` are the vehicles' reference
    positions (m) and ground speeds (m/s) at the half-step times ``k dt / 2``,
    ``k = 0 .. 2 nsteps``. The structures start at rest.
    Outputs are filled row by row; ``out.status`` receives ``[code, step, element]`` (code 1: a
    force became non-finite, or a coordinate left +-10 m (rad) or its rate +-1000 m/s, at that
    step; element ``ne + j`` names coordinate ``j``).

    This function allocates the work arrays; the steps run in :func:`_steps`, compiled without
    numba's reference-counting runtime.
    """
    n = q_init.shape[0]
    ne = vm.kind.shape[0]
    nin = rd.prof.shape[0]
    nm = sd.omega.shape[0]
    ns = nstate + MAXSTATE  # padding so that every element sees MAXSTATE slots
    q = np.zeros(n + 1)  # slot n: the sink of the padded rows
    qd = np.zeros(n + 1)
    q[:n] = q_init
    qd[:n] = qd_init
    st = np.zeros(ns)
    st[:nstate] = s_init[:nstate]
    wk = Work(np.zeros(n + 1), np.zeros((4, n + 1)), np.zeros((4, n + 1)), np.zeros(ns),
              np.zeros((4, ns)), np.zeros(nm), np.zeros(nm), np.zeros(nm), np.zeros((4, nm)),
              np.zeros((4, nm)), np.zeros(nm), np.zeros((nin, nm)), np.zeros((nin, nm)),
              np.zeros(nin, dtype=np.int64), np.zeros(nin), np.zeros(nin), np.empty(ne),
              np.empty(ne), np.empty(ne))
    _steps(vm, ctl, rd, sd, ms, nstate, dt, nsteps, rec_every, q, qd, st,
           np.zeros(nm), np.zeros(nm), wk, out)


class Work(NamedTuple):
    """Work arrays of :func:`_steps` (rows ``k`` of the 2-D ones: RK4 stage ``k``)."""

    qt: np.ndarray  # (n + 1,) coordinates at the stage
    vs: np.ndarray  # (4, n + 1) their rates at the stages (row 0: q' at the step's start)
    acc: np.ndarray  # (4, n + 1) accelerations at the stages
    stt: np.ndarray  # (ns,) element states at the stage
    dst: np.ndarray  # (4, ns) their rates at the stages
    eta_a: np.ndarray  # (nm,) ETDRK4's stage a (its stage c starts from it)
    etad_a: np.ndarray
    et: np.ndarray  # (nm,) modal coordinates at the stage
    ev: np.ndarray  # (4, nm) their rates at the stages
    ea: np.ndarray  # (4, nm) modal forcing (or accelerations) at the stages
    gen: np.ndarray  # (nm,) generalised forces of the tyres
    phi: np.ndarray  # (n_contacts, nm) mode shapes under the contacts
    dphi: np.ndarray
    on: np.ndarray  # (n_contacts,) int64 structure under each contact (-1: none)
    zr: np.ndarray  # (n_contacts,) road (and structure) under the contacts
    zrd: np.ndarray
    xe: np.ndarray  # (ne,) element deflections, forces, rates at the stage
    fe: np.ndarray
    ve: np.ndarray


#: RK4's stage offsets c_k (stage k starts from y + c_k h k_{k-1}) and half-step index offsets
_C = (0.0, 0.5, 0.5, 1.0)


@njit(cache=True, fastmath=FASTMATH, **RHS_OPTIONS)
def _steps(vm: EngineModel, ctl: ControlData, rd: RoadData, sd: StructureData,
           ms: ModalStep, nstate: int, dt: float, nsteps: int, rec_every: int, q: np.ndarray,
           qd: np.ndarray, st: np.ndarray, eta: np.ndarray, etad: np.ndarray, wk: Work,
           out: Outputs) -> None:
    """The step loop of :func:`integrate`: the four RK4 stages in one loop around one inlined
    right-hand side (one copy of the element dispatch; every array stays in registers or
    cache, no call per stage), allocating nothing."""
    n = q.shape[0] - 1
    ne = vm.kind.shape[0]
    nin = rd.prof.shape[0]
    nm = eta.shape[0]
    ns = st.shape[0]
    na = ctl.el.shape[0]
    cc = ctl.cc
    cv = ctl.cv
    qt = wk.qt
    vs = wk.vs
    acc = wk.acc
    stt = wk.stt
    dst = wk.dst
    et = wk.et
    ev = wk.ev
    ea = wk.ea
    xe = wk.xe
    fe = wk.fe
    ve = wk.ve
    zr = wk.zr
    h = dt
    rec = 0
    status = out.status
    status[0] = OK
    status[1] = -1
    status[2] = -1
    for step in range(nsteps + 1):
        if na > 0:
            sampled_commands(ctl, step, q, qd, acc[3], zr, vm.par)
        for k in range(4):
            hk = 2 * step + (k + 1) // 2
            if k == 0:
                for j in range(n + 1):
                    qt[j] = q[j]
                    vs[0, j] = qd[j]
                for j in range(ns):
                    stt[j] = st[j]
                for m in range(nm):
                    et[m] = eta[m]
                    ev[0, m] = etad[m]
            else:
                c = _C[k] * h
                for j in range(n):
                    qt[j] = q[j] + c * vs[k - 1, j]
                    vs[k, j] = qd[j] + c * acc[k - 1, j]
                for j in range(nstate):
                    stt[j] = st[j] + c * dst[k - 1, j]
                for m in range(nm):
                    if ms.etd[m] != 0:
                        if k < 3:  # a = E2 u + q N(u);  b = E2 u + q N(a)
                            g = ea[k - 1, m]
                            e0 = eta[m]
                            e1 = etad[m]
                        else:  # c = E2 a + q (2 N(b) - N(u))
                            g = 2.0 * ea[2, m] - ea[0, m]
                            e0 = wk.eta_a[m]
                            e1 = wk.etad_a[m]
                        et[m] = ms.E2[m, 0, 0] * e0 + ms.E2[m, 0, 1] * e1 + ms.q[m, 0] * g
                        ev[k, m] = ms.E2[m, 1, 0] * e0 + ms.E2[m, 1, 1] * e1 + ms.q[m, 1] * g
                    else:
                        et[m] = eta[m] + c * ev[k - 1, m]
                        ev[k, m] = etad[m] + c * ea[k - 1, m]
                    if k == 1:
                        wk.eta_a[m] = et[m]
                        wk.etad_a[m] = ev[1, m]
            _rhs(qt, vs[k], stt, et, ev[k], hk, vm, cc, cv, rd, sd, zr, wk.zrd, wk.phi,
                 wk.dphi, wk.on, wk.gen, acc[k], dst[k], ea[k], xe, fe, ve)
            if k == 0 and step % rec_every == 0:
                bad = -1
                for e in range(ne):
                    if not np.isfinite(fe[e]):
                        bad = e
                        break
                for j in range(n):
                    if not (abs(q[j]) < 10.0 and abs(qd[j]) < 1e3):  # m (rad), m/s: nonsense
                        if bad < 0:
                            bad = ne + j
                        break
                for m in range(nm):
                    if not np.isfinite(eta[m]):
                        if bad < 0:
                            bad = ne + n + m
                        break
                if bad >= 0:
                    status[0] = DIVERGED
                    status[1] = step
                    status[2] = bad
                    return
                for j in range(n):
                    out.q[rec, j] = q[j]
                    out.qd[rec, j] = qd[j]
                    out.qdd[rec, j] = acc[0, j]
                for e in range(ne):
                    out.x[rec, e] = xe[e]
                    out.f[rec, e] = fe[e]
                for i in range(nin):
                    out.r[rec, i] = zr[i]
                for a in range(na):
                    e = ctl.el[a]
                    out.cmd[rec, a] = vm.par[e, 0]
                    out.pw[rec, a] = fe[e] * ve[e]
                for m in range(nm):
                    out.eta[rec, m] = eta[m]
                    out.etad[rec, m] = etad[m]
                if out.s.shape[0] > rec and out.s.shape[1] >= nstate:
                    for j in range(nstate):
                        out.s[rec, j] = st[j]
                rec += 1
            if step == nsteps:
                return
        for j in range(n):
            q[j] += h / 6.0 * (vs[0, j] + 2.0 * vs[1, j] + 2.0 * vs[2, j] + vs[3, j])
            qd[j] += h / 6.0 * (acc[0, j] + 2.0 * acc[1, j] + 2.0 * acc[2, j] + acc[3, j])
        for j in range(nstate):
            st[j] += h / 6.0 * (dst[0, j] + 2.0 * dst[1, j] + 2.0 * dst[2, j] + dst[3, j])
        for m in range(nm):
            if ms.etd[m] != 0:  # u+ = E u + f1 N(u) + 2 f2 (N(a) + N(b)) + f3 N(c)
                gab = 2.0 * (ea[1, m] + ea[2, m])
                e0 = eta[m]
                e1 = etad[m]
                eta[m] = (ms.E[m, 0, 0] * e0 + ms.E[m, 0, 1] * e1 + ms.f1[m, 0] * ea[0, m]
                          + ms.f2[m, 0] * gab + ms.f3[m, 0] * ea[3, m])
                etad[m] = (ms.E[m, 1, 0] * e0 + ms.E[m, 1, 1] * e1 + ms.f1[m, 1] * ea[0, m]
                           + ms.f2[m, 1] * gab + ms.f3[m, 1] * ea[3, m])
            else:
                eta[m] += h / 6.0 * (etad[m] + 2.0 * ev[1, m] + 2.0 * ev[2, m] + ev[3, m])
                etad[m] += h / 6.0 * (ea[0, m] + 2.0 * ea[1, m] + 2.0 * ea[2, m] + ea[3, m])
