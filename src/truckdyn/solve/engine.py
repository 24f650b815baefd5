"""The compiled time integrator: one kernel for every vehicle and every structure.

The vehicle is data, passed as one structure (:class:`EngineModel`, built by
:meth:`truckdyn.vehicle.model.VehicleModel.engine_data`; several vehicles on one road are one
block-diagonal model): each element's kinematic row ``g_e`` as a fixed-width padded row (every
element touches the few coordinates of its two ends; its nonzeros first, the padding pointing
at a sink slot), ``H = M^-1 G^T`` by rows (each coordinate's acceleration sums the forces of
the elements acting on it), ``a0 = M^-1 W`` (gravity), and a table of force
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
are integrated with the classical fourth-order Runge-Kutta method at a fixed step ``dt``
(or, with an exponential scheme ``xs`` on, by ETDRK4 on RK4's stages, the relaxing element
states and the fast modes in its exact linear part: :mod:`truckdyn.solve.stiff`); the
road is sampled at the stage times exactly (the profile is linear between its points), so the
kinks of lift-off, bilinear dampers and hysteresis reversals cost accuracy only locally. Road
inputs are interpolated inside the kernel from the profile rows (:class:`RoadData`), so memory
does not grow with the run length beyond the recorded outputs.

Nothing here is vehicle- or structure-specific and every argument is an array: a new vehicle,
structure or parameter set never triggers a compilation, and the kernel is compiled once and
cached on disk.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from truckdyn import _jitcache
from truckdyn.components.base import KERNEL_FASTMATH, MAXSTATE
from truckdyn.components.kernels import NO_NRT, element_eval_at
from truckdyn.control.kernels import ControlData, continuous_commands, sampled_commands
from truckdyn.solve.etd import ModalStep, StiffStep, no_modal_step, phi123, stiff_step
from truckdyn.structure.data import StructureData, empty_structure_data
from truckdyn.structure.kernels import foundation_forces, shapes_at

_jitcache.refresh(__file__)

#: LLVM fast-math flags of the engine loops (the element kernels' own,
#: :data:`~truckdyn.components.base.KERNEL_FASTMATH`): contraction (FMA) and no signed zeros;
#: no reciprocals (a lane's divisions by hoisted numbers would differ from its single run's);
#: no reassociation, which let LLVM turn every short kinematic sum (2-6 terms) into
#: AVX-512 gathers with a horizontal add, slower than the scalar sums (measured: the trucks
#: 2-10 % faster without, BENCHMARKS.md); no 'nnan'/'ninf', so the divergence check stays exact
FASTMATH = KERNEL_FASTMATH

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
    a0: np.ndarray  # (n,) M^-1 W, m/s^2 (rad/s^2)
    hr_ptr: np.ndarray  # (n + 1,) int64: H by rows, row i in hr_ptr[i]:hr_ptr[i + 1]
    hr_e: np.ndarray  # (nnz,) int64 element of each entry (ascending within a row)
    hr_v: np.ndarray  # (nnz,) its coefficient
    g_n: np.ndarray  # (ne,) int64 nonzeros of row e of G (its first entries; the rest padding)


def h_rows(hm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``H = M^-1 G^T`` (dense, ``(n, ne)``) by rows: ``(ptr, e, v)``, row ``i`` (coordinate
    ``i``) in ``ptr[i]:ptr[i + 1]``, its nonzeros in ascending element order, so that summing a
    row subtracts the element forces in the order the element loop computes them."""
    i, e = np.nonzero(hm)  # row-major: by row, then by element
    ptr = np.zeros(hm.shape[0] + 1, dtype=np.int64)
    np.add.at(ptr, i + 1, 1)
    return (np.cumsum(ptr), np.ascontiguousarray(e, dtype=np.int64),
            np.ascontiguousarray(hm[i, e], dtype=float))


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
    """Zeroed output arrays of a run recording ``nrec`` rows (``na`` actuators).

    The histories are carved out of one zeroed block (each a C-contiguous array of its own
    shape): fresh memory costs a page fault per 4 KiB page at its first write, and numpy asks
    the kernel for huge pages for a block of 4 MiB or more, so that a long run's outputs come
    in a few dozen faults instead of thousands (measured: 10 MB of outputs 5.2 -> 1.0 ms)."""
    d = np.dtype(dtype)
    shapes = ((nrec, n), (nrec, n), (nrec, n), (nrec, ne), (nrec, ne), (nrec, nc),
              (nrec, nm), (nrec, nm), (nrec, na), (nrec, na))
    block = np.zeros(sum(a * b for a, b in shapes), d)
    parts = []
    o = 0
    for a, b in shapes:
        parts.append(block[o:o + a * b].reshape(a, b))
        o += a * b
    q, qd, qdd, x, f, r, eta, etad, cmd, pw = parts
    return Outputs(q, qd, qdd, x, f, r, np.zeros((1, 1), d), eta, etad,
                   np.zeros(3, dtype=np.int64), cmd, pw)


def still_road(nc: int, nsteps: int) -> RoadData:
    """A flat road under ``nc`` contacts of one vehicle standing still (for tests)."""
    k = 2 * nsteps + 1
    return RoadData(np.zeros((nc, 4)), -1e3, 1e3, np.zeros(nc), np.zeros((1, k)),
                    np.zeros((1, k)), np.zeros(nc, dtype=np.int64), np.zeros(nc))


NO_STRUCTURE = empty_structure_data()
NO_MODAL_STEP = no_modal_step()
#: the classical RK4 for every coordinate and element state
RK4_STEP = stiff_step(0, 1.0)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _road(i: int, hk: int, rd: RoadData) -> tuple[float, float]:
    v = np.uint64(rd.veh[i])  # unsigned: no wrap-around code
    s = rd.pos[v, hk] + rd.offs[i]
    u = (s - rd.px0) / rd.pdx
    j = int(u)
    nmax = rd.prof.shape[1] - 2
    if j < 0:
        j = 0
    elif j > nmax:
        j = nmax
    fr = u - j
    ju = np.uint64(j)  # clamped to [0, nmax]: unsigned, so no wrap-around code
    z0 = rd.prof[i, ju]
    z1 = rd.prof[i, ju + np.uint64(1)]
    return z0 + fr * (z1 - z0), (z1 - z0) / rd.pdx * rd.spd[v, hk]


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _rhs(q: np.ndarray, qd: np.ndarray, st: np.ndarray, eta: np.ndarray, etad: np.ndarray,
         hk: int, vm: EngineModel, ctl: ControlData, rd: RoadData,
         sd: StructureData,
         zr: np.ndarray, zrd: np.ndarray, phi: np.ndarray, dphi: np.ndarray, on: np.ndarray,
         gen: np.ndarray, qdd: np.ndarray, dst: np.ndarray, etadd: np.ndarray, xe: np.ndarray,
         fe: np.ndarray, ve: np.ndarray, zk: np.ndarray) -> None:
    n = q.shape[0] - 1  # the last slot is the padding sink (always zero in q, qd)
    ne = vm.kind.shape[0]
    # ``sd`` None: no structure (``ctl`` None: no controller); numba prunes their code at
    # compile time (``nm`` the constant 0), so a run without them compiles and runs none of it
    nm = 0
    if sd is not None:
        nm = eta.shape[0]
    # on rigid road the road under the contacts depends on the time only: RK4's stages 2 and
    # 3 share their half step, and stage 4 is the next step's stage 1, so that two of every
    # four stages find the rows they need already in zr, zrd (zk: the half step they hold)
    fresh = nm > 0 or zk[0] != hk
    zk[0] = hk
    for i in range(zr.shape[0] if fresh else 0):
        z, zd = _road(i, hk, rd)
        if sd is not None:
            v = rd.veh[i]
            s = shapes_at(sd, rd.pos[v, hk] + rd.offs[i], rd.lat[i], phi[i], dphi[i])
            on[i] = s
            if s >= 0:
                w = 0.0
                wd = 0.0
                wx = 0.0
                # the modes of the structure under the contact only (the others' shapes are
                # zero there): the cost is the nonzeros, not contacts x all modes
                for mm in range(sd.m0[s], sd.m1[s]):
                    m = np.uint64(mm)  # unsigned: no negative-index wrap-around code
                    w += phi[i, m] * eta[m]
                    wd += phi[i, m] * etad[m]
                    wx += dphi[i, m] * eta[m]
                z += w
                zd += wd + rd.spd[v, hk] * wx
        zr[i] = z
        zrd[i] = zd
    for m in range(nm):
        gen[m] = 0.0
    if ctl is not None:
        if ctl.cont.shape[0] > 0:  # continuous-time controllers: commands from this stage's state
            continuous_commands(ctl, q, qd, zr, vm.par)
    for e in range(ne):
        x = vm.x0[e]
        v = 0.0
        for k in range(vm.g_n[e]):  # the row's nonzeros only
            c = vm.g_val[e, k]
            j = np.uint64(vm.g_idx[e, k])  # unsigned: no negative-index wrap-around code
            x += c * q[j]
            v += c * qd[j]
        r = vm.rin[e]
        if r >= 0:
            x -= zr[r]
            v -= zrd[r]
        xe[e] = x
        ve[e] = v
    # the forces in a loop of their own: the dispatch's many branches do not crowd the
    # kinematic loop's registers (measured: fewer spills, faster)
    for e in range(ne):
        f = element_eval_at(vm.kind[e], vm.par, e, xe[e], ve[e], st, vm.soff[e], dst)
        fe[e] = f
        if sd is not None:
            r = vm.rin[e]
            if r >= 0 and on[r] >= 0:
                so = on[r]
                for mm in range(sd.m0[so], sd.m1[so]):
                    m = np.uint64(mm)
                    gen[m] += phi[r, m] * f
    # the accelerations row by row, each summed in a register: a scatter into qdd from every
    # element chained a store and a load of the same coordinate through memory per term
    for i in range(n):
        t0 = np.uint64(vm.hr_ptr[i])
        t1 = np.uint64(vm.hr_ptr[i + 1])
        a = vm.a0[i]
        b = 0.0
        t = t0
        while t + np.uint64(1) < t1:  # two chains of fused multiply-adds: half the latency
            a -= vm.hr_v[t] * fe[np.uint64(vm.hr_e[t])]
            b -= vm.hr_v[t + np.uint64(1)] * fe[np.uint64(vm.hr_e[t + np.uint64(1)])]
            t += np.uint64(2)
        if t < t1:
            a -= vm.hr_v[t] * fe[np.uint64(vm.hr_e[t])]
        qdd[i] = a + b
    if sd is not None:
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


def integrate(vm: EngineModel, ctl: ControlData, rd: RoadData, sd: StructureData,
              ms: ModalStep, xs: StiffStep, nstate: int, s_init: np.ndarray, dt: float, nsteps: int,
              rec_every: int, q_init: np.ndarray, qd_init: np.ndarray, out: Outputs) -> None:
    """Integrate ``nsteps`` steps; record every ``rec_every`` steps (see module docstring).

    The vehicles' coordinates and element states by the classical RK4 (``xs`` off:
    :data:`RK4_STEP`), or with ``xs`` on by ETDRK4 with the relaxing states and the fast modes
    of :class:`~truckdyn.solve.etd.StiffStep` exact; the structures' modes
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

    The exponential scheme's code is compiled only when it is used: with ``xs`` off,
    :func:`_integrate` gets ``None`` in its place, and numba prunes every branch on it before
    inlining, so that a run by RK4 compiles, loads and runs none of it (the two variants are
    separate compiled signatures of one function). :func:`_integrate` allocates the work
    arrays; the steps run in :func:`_steps`, compiled without numba's reference-counting
    runtime.

    In the same way a run without structures gets ``None`` for ``sd`` and ``ms``, and a
    passive vehicle ``None`` for ``ctl``: numba prunes their code, and a run with none of them
    (most runs) compiles and runs a loop without it (7-12 % fewer instructions a step, counted
    by valgrind; BENCHMARKS.md). The variants are set by these types, never by the vehicle:
    at most eight signatures (the scheme, structures and controllers each present or not).
    """
    controlled = ctl.el.shape[0] + ctl.cont.shape[0] + ctl.samp.shape[0] > 0
    structure = sd.omega.shape[0] > 0
    _integrate(vm, ctl if controlled else None, rd, sd if structure else None,
               ms if structure else None, xs if xs.on != 0 else None, nstate, s_init, dt,
               nsteps, rec_every, q_init, qd_init, out)


@njit(cache=True, fastmath=FASTMATH)
def _integrate(vm: EngineModel, ctl: ControlData | None, rd: RoadData,
               sd: StructureData | None, ms: ModalStep | None, xs: StiffStep | None,
               nstate: int, s_init: np.ndarray, dt: float, nsteps: int, rec_every: int,
               q_init: np.ndarray, qd_init: np.ndarray, out: Outputs) -> None:
    """The work arrays and the step loop of :func:`integrate` (``xs`` None: RK4; ``sd``,
    ``ms`` None: no structure; ``ctl`` None: no controller)."""
    n = q_init.shape[0]
    ne = vm.kind.shape[0]
    nin = rd.prof.shape[0]
    nm = 0
    if sd is not None:
        nm = sd.omega.shape[0]
    na = 0
    if ctl is not None:
        na = ctl.el.shape[0]
    ns = nstate + MAXSTATE  # padding so that every element sees MAXSTATE slots
    q = np.zeros(n + 1)  # slot n: the sink of the padded rows
    qd = np.zeros(n + 1)
    q[:n] = q_init
    qd[:n] = qd_init
    st = np.zeros(ns)
    st[:nstate] = s_init[:nstate]
    nr = 0
    nd = 0
    if xs is not None:
        nr = xs.lam.shape[0]
        nd = xs.didx.shape[0]
    wk = make_work(n, ns, ne, nin, nm, nr, nd, na)
    _steps(vm, ctl, rd, sd, ms, xs, nstate, dt, nsteps, rec_every, q, qd, st,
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
    lam: np.ndarray  # (ns,) the states' frozen diagonal Jacobian over the step (0: by RK4)
    sco: np.ndarray  # (6, ns) their ETDRK4 coefficients E, E2, Q, f1, f2, f3
    sa: np.ndarray  # (ns,) their stage a
    sn: np.ndarray  # (4, ns) their remainders N = s' - lam s at the stages
    dsx: np.ndarray  # (ns,) rates of a perturbed state (the finite difference)
    pu: np.ndarray  # (4, r) complex: the fast modes' coefficients of the stage states
    pf: np.ndarray  # (4, r) complex: ... of their rates
    cr: np.ndarray  # (r,) complex: a stage's correction
    c1: np.ndarray  # (r,) complex: stage 1's correction
    zk: np.ndarray  # (1,) int64 the half step whose road rows zr, zrd hold (-1: none yet)
    sv: np.ndarray  # (3, nd) deflection, rate of each diagonal state's element, the state: stage 1
    lc: np.ndarray  # (2, nd) its slope at the last step's end, and 1 where the next step takes it
    sr: np.ndarray  # (r,) a projection's real and imaginary sums by mode
    si: np.ndarray
    rx: np.ndarray  # (ne,) stage 0's deflections and forces of a step to record
    rf: np.ndarray
    rz: np.ndarray  # (nin,) its road
    rc: np.ndarray  # (na,) its commands and powers
    rp: np.ndarray


@njit(cache=True, inline="always")
def make_work(n: int, ns: int, ne: int, nin: int, nm: int, nr: int, nd: int = 0,
              na: int = 0) -> Work:
    """Zeroed work arrays of :func:`_steps` (``n`` coordinates, ``ns`` state slots, ``ne``
    elements, ``nin`` road contacts, ``nm`` structure modes, ``nr`` fast modes, ``nd``
    diagonal states, ``na`` controlled elements)."""
    return Work(np.zeros(n + 1), np.zeros((4, n + 1)), np.zeros((4, n + 1)), np.zeros(ns),
                np.zeros((4, ns)), np.zeros(nm), np.zeros(nm), np.zeros(nm), np.zeros((4, nm)),
                np.zeros((4, nm)), np.zeros(nm), np.zeros((nin, nm)), np.zeros((nin, nm)),
                np.zeros(nin, dtype=np.int64), np.zeros(nin), np.zeros(nin), np.empty(ne),
                np.empty(ne), np.empty(ne), np.zeros(ns), np.zeros((6, ns)), np.zeros(ns),
                np.zeros((4, ns)), np.zeros(ns), np.zeros((4, nr), np.complex128),
                np.zeros((4, nr), np.complex128), np.zeros(nr, np.complex128),
                np.zeros(nr, np.complex128), np.full(1, -1, np.int64), np.zeros((3, nd)),
                np.zeros((2, nd)), np.zeros(nr), np.zeros(nr), np.zeros(ne), np.zeros(ne),
                np.zeros(nin), np.zeros(na), np.zeros(na))


#: RK4's stage offsets c_k (stage k starts from y + c_k h k_{k-1}) and half-step index offsets
_C = (0.0, 0.5, 0.5, 1.0)


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def rk4_stage(c: float, k: int, m: int, y: np.ndarray, yd: np.ndarray, vs: np.ndarray,
              acc: np.ndarray, yt: np.ndarray) -> None:
    """RK4's stage ``k > 0`` of a second-order system (the first ``m`` entries): coordinates
    ``yt = y + c vs[k - 1]`` and rates ``vs[k] = yd + c acc[k - 1]`` (``c = c_k h``). The one
    definition of the stages for this engine and the lanes' (:mod:`truckdyn.solve.lanes`,
    whose lanes lie in one flat row): the same sums give the same bits."""
    for i in range(m):
        yt[i] = y[i] + c * vs[k - 1, i]
        vs[k, i] = yd[i] + c * acc[k - 1, i]


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def rk4_first_order(c: float, k: int, m: int, s: np.ndarray, ds: np.ndarray,
                    st: np.ndarray) -> None:
    """RK4's stage ``k > 0`` of first-order states (the first ``m``): ``st = s + c ds[k - 1]``."""
    for i in range(m):
        st[i] = s[i] + c * ds[k - 1, i]


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def rk4_update(h: float, m: int, y: np.ndarray, r: np.ndarray) -> None:
    """RK4's update of the first ``m`` entries of ``y`` from its four stage rates ``r``."""
    for i in range(m):
        y[i] += h / 6.0 * (r[0, i] + 2.0 * r[1, i] + 2.0 * r[2, i] + r[3, i])


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _project(xs: StiffStep, a: np.ndarray, b: np.ndarray, c: np.ndarray,
             out: np.ndarray, wk: Work) -> None:
    """``out = W (a, b, c)``: the fast modes' coefficients of a vector whose coordinate, rate
    and state parts are ``a``, ``b``, ``c`` (``W`` by its nonzero columns, sorted by part;
    the modes' real and imaginary sums kept apart in ``wk.sr``, ``wk.si``)."""
    r = out.shape[0]
    sr = wk.sr
    si = wk.si
    for i in range(r):
        sr[i] = 0.0
        si[i] = 0.0
    o = xs.wco
    for p in range(3):
        x = a if p == 0 else (b if p == 1 else c)
        for t in range(o[p], o[p + 1]):
            y = x[xs.wcj[t]]
            for i in range(r):
                sr[i] += xs.wcr[t, i] * y
                si[i] += xs.wci[t, i] * y
    for i in range(r):
        out[i] = complex(sr[i], si[i])


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _correct(xs: StiffStep, cr: np.ndarray, a: np.ndarray, b: np.ndarray,
             c: np.ndarray) -> None:
    """``(a, b, c) += Re(V cr)`` (``V`` by its nonzero rows, sorted by part, each row's ``r``
    products summed before it is added; a conjugate pair of modes is stored once, its column
    doubled)."""
    r = cr.shape[0]
    o = xs.vco
    for p in range(3):
        x = a if p == 0 else (b if p == 1 else c)
        for t in range(o[p], o[p + 1]):
            s = 0.0
            for i in range(r):
                s += xs.vcr[t, i] * cr[i].real - xs.vci[t, i] * cr[i].imag
            x[xs.vcj[t]] += s


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _exp_stage(k: int, h: float, xs: StiffStep, st: np.ndarray, qt: np.ndarray,
               vs: np.ndarray, stt: np.ndarray, wk: Work) -> None:
    """Stage ``k`` (1-3) of ETDRK4 (``a = E2 u + Q N(u)``, ``b = E2 u + Q N(a)``, ``c = E2 a +
    Q (2 N(b) - N(u))``) on top of RK4's stage, already formed: with ``L = V Lam W``, ``E2 = I
    + V dE2 W``, ``Q = h/2 + V dQ W`` and ``N = f - L u``, the block's stage is RK4's plus
    ``Re(V c_k)``, ``c_1 = dE2 u0 - h/2 Lam u0 + dQ N0``, ``c_2 = dE2 u0 - h/2 Lam u1 + dQ N1``,
    ``c_3 = c_1 + dE2 u1 - h/2 Lam (2 u2 - u0) + dQ (2 N2 - N0)`` (hats: the modes'
    coefficients, ``Nk = fk - Lam uk``); the diagonal states take their scalar ETDRK4 value."""
    r = xs.lam.shape[0]
    if r > 0:
        pu = wk.pu
        pf = wk.pf
        cr = wk.cr
        hh = 0.5 * h
        for i in range(r):
            lm = xs.lam[i]
            n0 = pf[0, i] - lm * pu[0, i]
            if k == 1:
                c = xs.dE2[i] * pu[0, i] - hh * lm * pu[0, i] + xs.dQ[i] * n0
                wk.c1[i] = c
            elif k == 2:
                n1 = pf[1, i] - lm * pu[1, i]
                c = xs.dE2[i] * pu[0, i] - hh * lm * pu[1, i] + xs.dQ[i] * n1
            else:
                n2 = pf[2, i] - lm * pu[2, i]
                c = (wk.c1[i] + xs.dE2[i] * pu[1, i] - hh * lm * (2.0 * pu[2, i] - pu[0, i])
                     + xs.dQ[i] * (2.0 * n2 - n0))
            cr[i] = c
        _correct(xs, cr, qt, vs[k], stt)
        ck = _C[k] * h  # the stage's coefficients: W (u0 + c_k h f_(k-1)) + c
        for i in range(r):
            pu[k, i] = pu[0, i] + ck * pf[k - 1, i] + cr[i]
    sco = wk.sco
    sn = wk.sn
    for t in range(xs.didx.shape[0]):
        j = xs.didx[t]
        if wk.lam[j] != 0.0:
            if k < 3:
                stt[j] = sco[1, j] * st[j] + sco[2, j] * sn[k - 1, j]
            else:
                stt[j] = sco[1, j] * wk.sa[j] + sco[2, j] * (2.0 * sn[2, j] - sn[0, j])
            if k == 1:
                wk.sa[j] = stt[j]


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _exp_after_rhs(k: int, xs: StiffStep, qt: np.ndarray, v: np.ndarray, a: np.ndarray,
                   stt: np.ndarray, ds: np.ndarray, xe: np.ndarray, ve: np.ndarray,
                   wk: Work) -> None:
    """After the right-hand side of stage ``k``: the modes' coefficients of the rate (and at
    stage 0 of the state; those of the later stages follow from them, :func:`_exp_stage`),
    and the diagonal states' remainders ``s' - lam s``; at stage 0 also the deflection and
    rate of each diagonal state's element (the start of :func:`_kink_substeps`)."""
    if xs.lam.shape[0] > 0:
        if k == 0:
            _project(xs, qt, v, stt, wk.pu[0], wk)
        _project(xs, v, a, ds, wk.pf[k], wk)
    if k == 0:
        for t in range(xs.didx.shape[0]):
            e = xs.del_[t]
            wk.sv[0, t] = xe[e]
            wk.sv[1, t] = ve[e]
            wk.sv[2, t] = stt[xs.didx[t]]
    for t in range(xs.didx.shape[0]):
        j = xs.didx[t]
        wk.sn[k, j] = ds[j] - wk.lam[j] * stt[j]


@njit(cache=True, fastmath=FASTMATH, **RHS_OPTIONS)
def _state_jacobian(vm: EngineModel, xs: StiffStep, h: float, st: np.ndarray, ds: np.ndarray,
                    xe: np.ndarray, ve: np.ndarray, wk: Work) -> None:
    """The diagonal ``lam_j = d s_j' / d s_j`` of every diagonal state at the step's start (one
    forward difference, at the element's deflection and rate of stage 1) and its ETDRK4
    coefficients for ``z = lam_j h``. Where it is not negative (a Besinger damper's state on
    the plateau of its law, where the damper speed stays at the knee whatever the force) the
    slope at the explicit Euler end state ``s + h s'`` is taken instead, so that a step that
    leaves the plateau into the stiff blow-off branch is not integrated by RK4; where that is
    not negative either, ``lam_j = 0`` (RK4)."""
    sco = wk.sco
    dsx = wk.dsx
    for t in range(xs.didx.shape[0]):
        j = xs.didx[t]
        e = xs.del_[t]
        o = vm.soff[e]
        s0 = st[j]
        d = 1e-7 * (abs(s0) + h * abs(ds[j])) + 1e-14
        sp = s0 + h * ds[j]
        b = ds[j]
        lam = 0.0
        # the slope at the last step's end, where _kink_substeps took it (the same point, the
        # same difference: the same bits), saves the first evaluation
        carried = wk.lc[1, t] != 0.0
        wk.lc[1, t] = 0.0
        # one inlined copy of the element dispatch for the (up to) three evaluations: at
        # s0 + d; if that slope is not negative, at Euler's end sp and at sp + dp
        for it in range(0 if carried else 3):
            if it == 0:
                st[j] = s0 + d
            elif it == 1:
                st[j] = sp
            else:
                d = 1e-7 * (abs(sp) + h * abs(b)) + 1e-14
                st[j] = sp + d
            element_eval_at(vm.kind[e], vm.par, e, xe[e], ve[e], st, o, dsx)
            if it == 1:
                b = dsx[j]
                continue
            lam = (dsx[j] - b) / d
            if lam < 0.0:
                break
        st[j] = s0
        if carried:
            lam = wk.lc[0, t]
        if not lam < 0.0:
            wk.lam[j] = 0.0
            continue
        wk.lam[j] = lam
        z = lam * h
        ez, p1, p2, p3 = phi123(z)
        ez2, q1, _, _ = phi123(0.5 * z)
        sco[0, j] = ez
        sco[1, j] = ez2
        sco[2, j] = 0.5 * h * q1
        sco[3, j] = h * (p1 - 3.0 * p2 + 4.0 * p3)
        sco[4, j] = h * (p2 - 2.0 * p3)
        sco[5, j] = h * (-p2 + 4.0 * p3)


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _exp_update(h: float, xs: StiffStep, q: np.ndarray, qd: np.ndarray, st: np.ndarray,
                wk: Work) -> None:
    """The step's end on top of RK4's: ETDRK4's ``u+ = E u + f1 N0 + 2 f2 (N1 + N2) + f3 N3``
    is RK4's update plus ``Re(V c)``, ``c = dE u0 - h/6 Lam (u0 + 2 u1 + 2 u2 + u3) + dF1 N0 +
    2 dF2 (N1 + N2) + dF3 N3``; the diagonal states take their scalar ETDRK4 value."""
    r = xs.lam.shape[0]
    if r > 0:
        pu = wk.pu
        pf = wk.pf
        cr = wk.cr
        h6 = h / 6.0
        for i in range(r):
            lm = xs.lam[i]
            n0 = pf[0, i] - lm * pu[0, i]
            n1 = pf[1, i] - lm * pu[1, i]
            n2 = pf[2, i] - lm * pu[2, i]
            n3 = pf[3, i] - lm * pu[3, i]
            cr[i] = (xs.dE[i] * pu[0, i]
                     - h6 * lm * (pu[0, i] + 2.0 * pu[1, i] + 2.0 * pu[2, i] + pu[3, i])
                     + xs.dF1[i] * n0 + 2.0 * xs.dF2[i] * (n1 + n2) + xs.dF3[i] * n3)
        _correct(xs, cr, q, qd, st)
    for t in range(xs.didx.shape[0]):
        j = xs.didx[t]
        if wk.lam[j] != 0.0:
            st[j] = wk.sa[j]


@njit(cache=True, inline="always", fastmath=FASTMATH, **RHS_OPTIONS)
def _exp_diagonal_end(xs: StiffStep, st: np.ndarray, wk: Work) -> None:
    """The diagonal states' ETDRK4 value at the step's end, into ``wk.sa`` (their stage a is
    no longer needed; :func:`_exp_update` copies it after RK4's update)."""
    sco = wk.sco
    sn = wk.sn
    for t in range(xs.didx.shape[0]):
        j = xs.didx[t]
        if wk.lam[j] != 0.0:
            wk.sa[j] = (sco[0, j] * st[j] + sco[3, j] * sn[0, j]
                        + sco[4, j] * 2.0 * (sn[1, j] + sn[2, j]) + sco[5, j] * sn[3, j])


#: a diagonal state's step is integrated again in sub-steps when its Jacobian at the step's end
#: differs from the one the step froze by more than this fraction of the larger
KINK_CHANGE = 0.5
#: ... and the larger is at least this stiff, ``|lam| dt`` (below, the frozen one is exact enough)
KINK_STIFF = 0.1
#: the sub-steps' ``|lam| dt_sub``, and at most this many sub-steps (RK4 is stable to 2.78)
KINK_SUB_Z = 1.5
KINK_SUB_MAX = 64


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _hermite(s: float) -> tuple[float, float, float, float]:
    """The cubic Hermite basis ``(h00, h10, h01, h11)`` at ``s`` in [0, 1]."""
    s2 = s * s
    s3 = s2 * s
    return 2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2


@njit(cache=True, fastmath=FASTMATH, **RHS_OPTIONS)
def _kink_substeps(vm: EngineModel, xs: StiffStep, h: float, q: np.ndarray, qd: np.ndarray,
                   st: np.ndarray, wk: Work, carry: bool) -> None:
    """Diagonal states whose law has a kink inside the step, integrated again in sub-steps.

    ETDRK4 freezes a state's Jacobian ``lam = d s'/d s`` over the step. A Besinger damper's
    ``lam = -k / Fc'(v_d)`` changes within a step where its law bends: through the knee
    ``Ce vlim`` into the blow-off branch (zero on the plateau, ``-k1 / Cb`` above), and, most
    often, where the damper speed passes through the bend of the smooth law near zero
    (``Fc'`` between ``c2`` and ``c1 + c2`` over ``|v| ~ alpha``), twice per oscillation. The
    frozen value then misses the state's end: by up to a quarter of the force at a knee, and
    by enough at the bends to make the damper forces' RMS 0.5-0.8 % off at 8 ms
    (BENCHMARKS.md).
    Where the slope at the step's end (a forward difference at the new state, deflection and
    rate) differs from the frozen one by more than :data:`KINK_CHANGE` of the larger (and that
    one is stiff, ``|lam| h >`` :data:`KINK_STIFF`), the state alone is integrated again from
    the step's start by ``m`` classical RK4 sub-steps (``|lam| h / m <=`` :data:`KINK_SUB_Z`),
    with its element's deflection and rate along the step as cubic Hermite interpolants of
    their values and rates at its two ends: the start (stage 1) and the end (the updated
    coordinates), with the accelerations of stages 1 and 4 as the rate's slopes. Only a state
    that is its element's only one, of an element not on the road (``xs.dsub``), so that the
    element's law needs nothing else along the step. The step's other unknowns keep their
    values: the state's error at the kink is what the step's end and the next step see.

    Where the slope at the end is not sub-stepped, it is the next step's frozen slope (the
    same point and difference :func:`_state_jacobian` would take), kept in ``wk.lc`` when
    ``carry`` (no controllers: their commands may change an element's law between the steps)."""
    dsx = wk.dsx
    acc = wk.acc
    for t in range(xs.didx.shape[0]):
        if xs.dsub[t] == 0:
            continue
        j = xs.didx[t]
        e = xs.del_[t]
        o = vm.soff[e]
        kind = vm.kind[e]
        x0 = wk.sv[0, t]
        v0 = wk.sv[1, t]
        x1 = vm.x0[e]
        v1 = 0.0
        a0 = 0.0
        a1 = 0.0
        for k in range(vm.g_n[e]):
            c = vm.g_val[e, k]
            i = np.uint64(vm.g_idx[e, k])
            x1 += c * q[i]
            v1 += c * qd[i]
            a0 += c * acc[0, i]
            a1 += c * acc[3, i]
        y1 = st[j]
        lam0 = wk.lam[j]
        # the slope at the end
        element_eval_at(kind, vm.par, e, x1, v1, st, o, dsx)
        b = dsx[j]
        d = 1e-7 * (abs(y1) + h * abs(b)) + 1e-14
        st[j] = y1 + d
        element_eval_at(kind, vm.par, e, x1, v1, st, o, dsx)
        lam1 = (dsx[j] - b) / d
        st[j] = y1
        big = max(abs(lam0), abs(lam1))
        if not (big * h > KINK_STIFF and abs(lam1 - lam0) > KINK_CHANGE * big):
            if carry and lam1 < 0.0:  # the next step's frozen slope
                wk.lc[0, t] = lam1
                wk.lc[1, t] = 1.0
            continue
        m = min(KINK_SUB_MAX, max(2, math.ceil(big * h / KINK_SUB_Z)))
        hs = h / m
        y = wk.sv[2, t]
        for i in range(m):
            # RK4 on y' = s'(x(tau), v(tau), y), tau = i hs .. (i + 1) hs
            ka = 0.0
            yk = y
            ksum = 0.0
            for stage in range(4):
                if stage == 0:
                    sf = i / m
                    yk = y
                elif stage < 3:
                    sf = (i + 0.5) / m
                    yk = y + 0.5 * hs * ka
                else:
                    sf = (i + 1.0) / m
                    yk = y + hs * ka
                p00, p10, p01, p11 = _hermite(sf)
                xk = p00 * x0 + p10 * h * v0 + p01 * x1 + p11 * h * v1
                vk = p00 * v0 + p10 * h * a0 + p01 * v1 + p11 * h * a1
                st[j] = yk
                element_eval_at(kind, vm.par, e, xk, vk, st, o, dsx)
                ka = dsx[j]
                ksum += (1.0 if stage == 0 or stage == 3 else 2.0) * ka
            y = y + hs / 6.0 * ksum
        st[j] = y


@njit(cache=True, fastmath=FASTMATH, **RHS_OPTIONS)
def _steps(vm: EngineModel, ctl: ControlData | None, rd: RoadData, sd: StructureData | None,
           ms: ModalStep | None, xs: StiffStep | None, nstate: int, dt: float, nsteps: int,
           rec_every: int,
           q: np.ndarray, qd: np.ndarray, st: np.ndarray, eta: np.ndarray, etad: np.ndarray,
           wk: Work, out: Outputs) -> None:
    """The step loop of :func:`integrate`: the four RK4 stages in one loop around one inlined
    right-hand side (one copy of the element dispatch; every array stays in registers or
    cache, no call per stage), allocating nothing. The exponential scheme ``xs`` adds its
    corrections to the stages; with ``xs`` None (RK4) numba prunes that code before inlining."""
    n = q.shape[0] - 1
    ne = vm.kind.shape[0]
    nin = rd.prof.shape[0]
    nm = 0  # ``sd``/``ms``, ``ctl`` None: their code pruned at compile time (see _rhs)
    if sd is not None:
        nm = eta.shape[0]
    ns = st.shape[0]
    na = 0
    if ctl is not None:
        na = ctl.el.shape[0]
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
    to_rec = 0  # steps to the next recorded one (counted down: no integer division per step)
    status = out.status
    status[0] = OK
    status[1] = -1
    status[2] = -1
    for step in range(nsteps + 1):
        if ctl is not None:
            if ctl.samp.shape[0] > 0:
                sampled_commands(ctl, q, qd, acc[3], zr, vm.par)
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
                rk4_stage(c, k, n, q, qd, vs, acc, qt)
                rk4_first_order(c, k, nstate, st, dst, stt)
                if xs is not None:
                    _exp_stage(k, h, xs, st, qt, vs, stt, wk)
                if ms is not None:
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
                            et[m] = ms.E2[0, 0, m] * e0 + ms.E2[0, 1, m] * e1 + ms.q[0, m] * g
                            ev[k, m] = ms.E2[1, 0, m] * e0 + ms.E2[1, 1, m] * e1 + ms.q[1, m] * g
                        else:
                            et[m] = eta[m] + c * ev[k - 1, m]
                            ev[k, m] = etad[m] + c * ea[k - 1, m]
                        if k == 1:
                            wk.eta_a[m] = et[m]
                            wk.etad_a[m] = ev[1, m]
            _rhs(qt, vs[k], stt, et, ev[k], hk, vm, ctl, rd, sd, zr, wk.zrd, wk.phi,
                 wk.dphi, wk.on, wk.gen, acc[k], dst[k], ea[k], xe, fe, ve, wk.zk)
            if xs is not None:
                if k == 0 and xs.sflag != 0:
                    _state_jacobian(vm, xs, h, stt, dst[0], xe, ve, wk)
                _exp_after_rhs(k, xs, qt, vs[k], acc[k], stt, dst[k], xe, ve, wk)
            if k == 0:
                # a recorded step keeps stage 0's element values (the later stages overwrite
                # them); the divergence check and the record come after the four stages.
                # Written inside this loop, that code (stores through the outputs and an
                # early return) made every step slower, recorded or not: 60 s of the
                # two-axle truck 11.8-13.7 -> 9.4-11.0 ms, the one-tyre model 2.6-3.3 ->
                # 1.4-2.1 ms (BENCHMARKS.md). A diverged step's later stages run on its
                # state before the check: bounded loops only, their results unused
                if to_rec == 0:
                    for e in range(ne):
                        wk.rx[e] = xe[e]
                        wk.rf[e] = fe[e]
                    for i in range(nin):
                        wk.rz[i] = zr[i]
                    if ctl is not None:
                        for a in range(na):
                            e = ctl.el[a]
                            wk.rc[a] = vm.par[e, 0]
                            wk.rp[a] = fe[e] * ve[e]
                if step == nsteps:
                    break
        if to_rec == 0:
            bad = -1
            for e in range(ne):
                if not np.isfinite(wk.rf[e]):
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
                out.x[rec, e] = wk.rx[e]
                out.f[rec, e] = wk.rf[e]
            for i in range(nin):
                out.r[rec, i] = wk.rz[i]
            for a in range(na):
                out.cmd[rec, a] = wk.rc[a]
                out.pw[rec, a] = wk.rp[a]
            for m in range(nm):
                out.eta[rec, m] = eta[m]
                out.etad[rec, m] = etad[m]
            if out.s.shape[0] > rec and out.s.shape[1] >= nstate:
                for j in range(nstate):
                    out.s[rec, j] = st[j]
            rec += 1
            to_rec = rec_every
        if step == nsteps:
            return
        to_rec -= 1
        if xs is not None:
            _exp_diagonal_end(xs, st, wk)
        rk4_update(h, n, q, vs)
        rk4_update(h, n, qd, acc)
        rk4_update(h, nstate, st, dst)
        if xs is not None:
            _exp_update(h, xs, q, qd, st, wk)
            if xs.sflag != 0:
                _kink_substeps(vm, xs, h, q, qd, st, wk, na == 0)
        if ms is not None:
            for m in range(nm):
                if ms.etd[m] != 0:  # u+ = E u + f1 N(u) + 2 f2 (N(a) + N(b)) + f3 N(c)
                    gab = 2.0 * (ea[1, m] + ea[2, m])
                    e0 = eta[m]
                    e1 = etad[m]
                    eta[m] = (ms.E[0, 0, m] * e0 + ms.E[0, 1, m] * e1 + ms.f1[0, m] * ea[0, m]
                              + ms.f2[0, m] * gab + ms.f3[0, m] * ea[3, m])
                    etad[m] = (ms.E[1, 0, m] * e0 + ms.E[1, 1, m] * e1 + ms.f1[1, m] * ea[0, m]
                               + ms.f2[1, m] * gab + ms.f3[1, m] * ea[3, m])
                else:
                    eta[m] += h / 6.0 * (etad[m] + 2.0 * ev[1, m] + 2.0 * ev[2, m] + ev[3, m])
                    etad[m] += h / 6.0 * (ea[0, m] + 2.0 * ea[1, m] + 2.0 * ea[2, m] + ea[3, m])
