"""Several runs of one vehicle in one compiled call: the lanes of a batch.

A study integrates many scenarios of the same vehicle (own road, own speed); their equations
are the same but for the road under the tyres and the vehicle's travel. :func:`integrate_lanes`
integrates ``L`` of them side by side: every coordinate, element deflection, force and state
holds the ``L`` lanes next to each other (``(row, lane)``), and every step of the engine
(:mod:`truckdyn.solve.engine`: the kinematic rows ``g_e``, the element kernels, the rows of
``H = M^-1 G^T``, RK4's stages and update) is a loop over the lanes, so that the compiler runs
the lanes in vector registers. The element kernels run across the lanes through the generated
:func:`~truckdyn.components.dispatch.element_lanes` (each kernel lane by lane, with its
branches as masked blends; the Besinger damper's iterated inverse in its lane form,
:func:`~truckdyn.components.dampers.besinger_lanes_at`, which masks the lanes that have
converged).

Each lane does the arithmetic of its single run, operation for operation and in the same
order, with the same fast-math flags (:data:`~truckdyn.components.base.KERNEL_FASTMATH`): the
histories are the same bits as :func:`truckdyn.solve.engine.integrate` gives for that run
(tested). What a batch does not have: controllers (their commands are written into the shared
parameter table), structures (the lanes would load one bridge), the exponential scheme and
parameters that differ between the lanes (:func:`lanes_supported`); such runs go one per call.

Each lane runs its own number of steps and records at its own interval (road-life passes
at their own speeds over one section); the loop runs to the longest lane's end, a shorter
lane going on at rest where nothing reads it.

A lane whose run diverges is stopped at the recorded step where the engine would stop it
(its ``status`` row, ``[code, step, element]`` as :func:`~truckdyn.solve.engine.integrate`
writes it) and held at rest from there, so that it costs the others nothing.
"""

from __future__ import annotations

import sys
import threading
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from truckdyn import _jitcache
from truckdyn.components.base import LANE_SCRATCH, LANES, MAXSTATE
from truckdyn.components.dispatch import element_eval_at, element_lanes
from truckdyn.components.kernels import NO_NRT
from truckdyn.solve.engine import (
    _C,
    DIVERGED,
    FASTMATH,
    OK,
    EngineModel,
    RoadData,
    _road,
    rk4_first_order,
    rk4_stage,
    rk4_update,
)

_jitcache.refresh(__file__)

#: fewest runs worth a batch: every lane costs its arithmetic, a filled-up one too, and a
#: batch runs its lanes 1.6-2.9 times as fast as one per call (BENCHMARKS.md)
MIN_LANES = LANES // 2

#: most memory (bytes) the recorded histories of one batch may take: its lanes hold at once
#: what one-per-call runs hold one after the other
LANE_MEMORY = 512 * 2**20

#: Numba options of the lane loops: the numpy error model (a division by zero gives inf or NaN,
#: no exception branch), so that the loops over the lanes have no branch out; masked lanes may
#: divide by zero, and their results are discarded
_OPTIONS = {"error_model": "numpy", **NO_NRT}


class LaneOutputs(NamedTuple):
    """Recorded histories of the lanes: lane ``l``'s ``q`` is ``q[l]``, ``(nrec, n)``, as
    :class:`~truckdyn.solve.engine.Outputs` holds one run's (each lane's block contiguous)."""

    q: np.ndarray  # (LANES, nrec, n)
    qd: np.ndarray
    qdd: np.ndarray
    x: np.ndarray  # (LANES, nrec, ne)
    f: np.ndarray
    r: np.ndarray  # (LANES, nrec, nc)


def lane_record_bytes(nrec: int, n: int, ne: int, nc: int, dtype: str = "float64") -> int:
    """Bytes of one lane's recorded histories (:class:`LaneOutputs`)."""
    return nrec * (3 * n + 2 * ne + nc) * np.dtype(dtype).itemsize


#: a worker process's output block, by dtype, kept for its next batch (:func:`keep_blocks`)
_BLOCKS: dict[str, np.ndarray] = {}
_KEEP = [False]
_BLOCK_LOCK = threading.Lock()


def keep_blocks(on: bool = True) -> None:
    """Keep the last batch's output block in this process and reuse it for the next batch
    whose records fit and when no records of the last one are alive (the study and road-life
    workers turn it on: they run batch after batch). A fresh block is new memory, every page
    of which the system faults in at its first write; the lanes write hundreds of MB
    (BENCHMARKS.md). Off (the default), every batch gets a new zeroed block, and a notebook's
    process holds no memory between its calls."""
    with _BLOCK_LOCK:
        _KEEP[0] = bool(on)
        if not on:
            _BLOCKS.clear()


def _block(size: int, dtype: np.dtype) -> np.ndarray:
    """A flat block of ``size`` values for :func:`make_lane_outputs` (call with the lock)."""
    if not _KEEP[0]:
        return np.zeros(size, dtype)
    b = _BLOCKS.get(dtype.str)
    # the references to a kept block: the dict's, ``b`` and getrefcount's argument; every
    # record of a batch is a view of it (its base), so more means a batch's records live on
    if b is not None and b.size >= size and sys.getrefcount(b) == 3:
        return b[:size]
    b = np.zeros(size, dtype)
    _BLOCKS[dtype.str] = b  # the one it replaces is freed when its records are
    return b


def make_lane_outputs(nrec: int, n: int, ne: int, nc: int, dtype: str = "float64",
                      lanes: int = LANES) -> LaneOutputs:
    """:class:`LaneOutputs` of the first ``lanes`` lanes (the others, filling up a batch, are not
    recorded), carved out of one block (as :func:`~truckdyn.solve.engine.make_outputs` does,
    for its page faults): zeroed, or with :func:`keep_blocks` on, the kept block when it fits
    and is free, holding the last batch's values (every record row that a lane's run reaches
    is written, and no other row is read)."""
    shapes = ((n,), (n,), (n,), (ne,), (ne,), (nc,))
    with _BLOCK_LOCK:  # the check and the views at once: another thread sees the block taken
        block = _block(lanes * nrec * sum(w for (w,) in shapes), np.dtype(dtype))
        parts = []
        o = 0
        for (w,) in shapes:
            size = lanes * nrec * w
            parts.append(block[o:o + size].reshape(lanes, nrec, w))
            o += size
        del block
        return LaneOutputs(*parts)


def lanes_supported(vm: EngineModel, n_actuators: int, n_modes: int, exponential: bool) -> bool:
    """Whether runs of the engine model ``vm`` can go in lanes (see the module docstring)."""
    return n_actuators == 0 and n_modes == 0 and not exponential and vm.kind.shape[0] > 0


@njit(cache=True, inline="always", fastmath=FASTMATH, **_OPTIONS)
def _rhs_lanes(qt: np.ndarray, vk: np.ndarray, stt: np.ndarray, vm: EngineModel,
               zr: np.ndarray, zrd: np.ndarray,
               ak: np.ndarray, dk: np.ndarray, xe: np.ndarray, ve: np.ndarray, fe: np.ndarray,
               sa: np.ndarray, sb: np.ndarray, w: np.ndarray) -> None:
    """The engine's right-hand side (:func:`truckdyn.solve.engine._rhs` on rigid road, no
    controllers) for every lane, with the road under the contacts ``zr``, ``zrd``
    (``(nc, LANES)``, :func:`_fill_road`): rates ``ak`` (accelerations) and ``dk`` (states)."""
    n = qt.shape[0] - 1
    ne = vm.kind.shape[0]
    for e in range(ne):
        x0 = vm.x0[e]
        for ln in range(LANES):
            xe[e, ln] = x0
            ve[e, ln] = 0.0
        for k in range(vm.g_n[e]):
            c = vm.g_val[e, k]
            j = np.uint64(vm.g_idx[e, k])
            for ln in range(LANES):
                xe[e, ln] += c * qt[j, ln]
                ve[e, ln] += c * vk[j, ln]
        r = vm.rin[e]
        if r >= 0:
            for ln in range(LANES):
                xe[e, ln] -= zr[r, ln]
                ve[e, ln] -= zrd[r, ln]
    for e in range(ne):
        element_lanes(vm.kind[e], vm.par, e, xe, ve, stt, vm.soff[e], dk, fe, w)
    for i in range(n):
        t0 = np.uint64(vm.hr_ptr[i])
        t1 = np.uint64(vm.hr_ptr[i + 1])
        a0 = vm.a0[i]
        for ln in range(LANES):
            sa[ln] = a0
            sb[ln] = 0.0
        t = t0
        while t + np.uint64(1) < t1:  # the engine's two chains, lane by lane
            h0 = vm.hr_v[t]
            e0 = np.uint64(vm.hr_e[t])
            h1 = vm.hr_v[t + np.uint64(1)]
            e1 = np.uint64(vm.hr_e[t + np.uint64(1)])
            for ln in range(LANES):
                sa[ln] -= h0 * fe[e0, ln]
                sb[ln] -= h1 * fe[e1, ln]
            t += np.uint64(2)
        if t < t1:
            h0 = vm.hr_v[t]
            e0 = np.uint64(vm.hr_e[t])
            for ln in range(LANES):
                sa[ln] -= h0 * fe[e0, ln]
        for ln in range(LANES):
            ak[i, ln] = sa[ln] + sb[ln]


#: half steps of road the lanes hold at a time (:func:`_fill_road`)
ROAD_BLOCK = 128


@njit(cache=True, inline="always", fastmath=FASTMATH, **_OPTIONS)
def _fill_road(rd: RoadData, h0: int, h1: int, zb: np.ndarray) -> None:
    """The road under every contact of every lane at the half steps ``h0 .. h1`` into
    ``zb[0 | 1, hk - h0, contact, lane]`` (elevation, m; its rate, m/s: the engine's
    :func:`~truckdyn.solve.engine._road`). Row by row along the half steps: each lane's rows
    lie apart in memory, and read one after the other they stream through the cache, where
    the lanes' rows read side by side at every stage missed it (BENCHMARKS.md)."""
    nc = zb.shape[2]
    for ln in range(LANES):
        for c in range(nc):
            i = ln * nc + c
            for hk in range(h0, h1 + 1):
                z, zd = _road(i, hk, rd)
                zb[0, hk - h0, c, ln] = z
                zb[1, hk - h0, c, ln] = zd


@njit(cache=True, inline="always", fastmath=FASTMATH, **_OPTIONS)
def _rest(ln: int, n: int, nstate: int, nsp: int, s_init: np.ndarray, q: np.ndarray,
          qd: np.ndarray, st: np.ndarray, stt: np.ndarray, vs: np.ndarray, acc: np.ndarray,
          dst: np.ndarray) -> None:
    """Lane ``ln`` back at rest in static equilibrium, with the rates of the step's first stage
    (a stopped lane's non-finite numbers would cost the others the inverse laws' longest
    iterations)."""
    for j in range(n + 1):
        q[j, ln] = 0.0
        qd[j, ln] = 0.0
        vs[0, j, ln] = 0.0
        acc[0, j, ln] = 0.0
    for j in range(nsp):
        s0 = s_init[j] if j < nstate else 0.0
        st[ln, j] = s0
        stt[ln, j] = s0
        dst[0, ln, j] = 0.0


@njit(cache=True, fastmath=FASTMATH, **_OPTIONS)
def _lane_steps(vm: EngineModel, rd: RoadData, nstate: int, nsp: int, s_init: np.ndarray,
                dt: float, nst: np.ndarray, rev: np.ndarray, q: np.ndarray, qd: np.ndarray,
                st: np.ndarray, qt: np.ndarray, vs: np.ndarray, acc: np.ndarray,
                stt: np.ndarray, dst: np.ndarray, xe: np.ndarray, ve: np.ndarray,
                fe: np.ndarray, zb: np.ndarray,
                sa: np.ndarray, sb: np.ndarray, w: np.ndarray, alive: np.ndarray,
                rec: np.ndarray, to_rec: np.ndarray, out: LaneOutputs,
                status: np.ndarray, flat: tuple) -> None:
    """The step loop of :func:`integrate_lanes` (the engine's, RK4, for every lane; lane
    ``l`` runs ``nst[l]`` steps and records every ``rev[l]``). ``flat``: ``q, qd, qt, vs,
    acc, st, stt, dst`` as flat rows (per stage), for the stages' and the update's sums in one
    loop each (over every coordinate or state slot of every lane; a state's padding slots
    stay zero)."""
    qf, qdf, qtf, vsf, accf, stf, sttf, dstf = flat
    nq = (q.shape[0] - 1) * LANES  # the coordinates of every lane, the sink row left out
    nsl = stf.shape[0]
    n = q.shape[0] - 1
    ne = vm.kind.shape[0]
    nc = zb.shape[2]
    nrl = out.q.shape[0]  # the lanes recorded
    nsteps = 0
    for ln in range(LANES):
        nsteps = max(nsteps, nst[ln])
    hmax = 2 * nsteps
    h0 = 0
    _fill_road(rd, 0, min(ROAD_BLOCK, hmax), zb)
    h = dt
    for ln in range(LANES):  # each lane's next record and the steps to it (counted down)
        rec[ln] = 0
        to_rec[ln] = 0
    for ln in range(LANES):
        status[ln, 0] = OK
        status[ln, 1] = -1
        status[ln, 2] = -1
    for step in range(nsteps + 1):
        if 2 * step + 2 > h0 + ROAD_BLOCK and 2 * step < hmax:  # the next block of road
            h0 = 2 * step
            _fill_road(rd, h0, min(h0 + ROAD_BLOCK, hmax), zb)
        for k in range(4):
            hk = 2 * step + (k + 1) // 2 - h0
            if k == 0:
                for i in range(qf.shape[0]):
                    qtf[i] = qf[i]
                    vsf[0, i] = qdf[i]
                for i in range(nsl):
                    sttf[i] = stf[i]
            else:
                c = _C[k] * h
                rk4_stage(c, k, nq, qf, qdf, vsf, accf, qtf)
                rk4_first_order(c, k, nsl, stf, dstf, sttf)
            _rhs_lanes(qt, vs[k], stt, vm, zb[0, hk], zb[1, hk], acc[k], dst[k], xe, ve,
                       fe, sa, sb, w)
            for ln in range(LANES if k == 0 else 0):
                if to_rec[ln] != 0 or step > nst[ln]:
                    continue
                if alive[ln] != 0:
                    bad = -1
                    for e in range(ne):
                        if not np.isfinite(fe[e, ln]):
                            bad = e
                            break
                    for j in range(n):
                        if not (abs(q[j, ln]) < 10.0 and abs(qd[j, ln]) < 1e3):
                            if bad < 0:
                                bad = ne + j
                            break
                    if bad >= 0:  # stopped where the engine stops
                        status[ln, 0] = DIVERGED
                        status[ln, 1] = step
                        status[ln, 2] = bad
                        alive[ln] = 0
                if alive[ln] == 0:  # a stopped lane: at rest again at every record
                    _rest(ln, n, nstate, nsp, s_init, q, qd, st, stt, vs, acc, dst)
                if ln < nrl:
                    r = rec[ln]
                    for j in range(n):
                        out.q[ln, r, j] = q[j, ln]
                        out.qd[ln, r, j] = qd[j, ln]
                        out.qdd[ln, r, j] = acc[0, j, ln]
                    for e in range(ne):
                        out.x[ln, r, e] = xe[e, ln]
                        out.f[ln, r, e] = fe[e, ln]
                    for i in range(nc):
                        out.r[ln, r, i] = zb[0, hk, i, ln]
                rec[ln] += 1
                to_rec[ln] = rev[ln]
            if step == nsteps:
                return
        for ln in range(LANES):
            to_rec[ln] -= 1
        rk4_update(h, nq, qf, vsf)
        rk4_update(h, nq, qdf, accf)
        rk4_update(h, nsl, stf, dstf)


@njit(cache=True, fastmath=FASTMATH)
def _integrate_lanes(vm: EngineModel, rd: RoadData, nstate: int, s_init: np.ndarray,
                     dt: float, nsteps: np.ndarray, rec_every: np.ndarray, out: LaneOutputs,
                     status: np.ndarray) -> None:
    n = vm.a0.shape[0]
    ne = vm.kind.shape[0]
    nc = rd.offs.shape[0] // LANES
    nsp = nstate + MAXSTATE  # each lane's states and the padding every element may see
    q = np.zeros((n + 1, LANES))
    qd = np.zeros((n + 1, LANES))
    st = np.zeros((LANES, nsp))
    for ln in range(LANES):
        for j in range(nstate):
            st[ln, j] = s_init[j]
    qt = np.zeros((n + 1, LANES))
    vs = np.zeros((4, n + 1, LANES))
    acc = np.zeros((4, n + 1, LANES))
    stt = np.zeros((LANES, nsp))
    dst = np.zeros((4, LANES, nsp))
    flat = (q.reshape(-1), qd.reshape(-1), qt.reshape(-1), vs.reshape((4, -1)),
            acc.reshape((4, -1)), st.reshape(-1), stt.reshape(-1), dst.reshape((4, -1)))
    _lane_steps(vm, rd, nstate, nsp, s_init, dt, nsteps, rec_every, q, qd, st,
                qt, vs, acc, stt, dst, np.zeros((ne, LANES)), np.zeros((ne, LANES)),
                np.zeros((ne, LANES)), np.zeros((2, ROAD_BLOCK + 1, nc, LANES)),
                np.zeros(LANES), np.zeros(LANES),
                np.zeros(LANE_SCRATCH), np.ones(LANES, np.int64), np.zeros(LANES, np.int64),
                np.zeros(LANES, np.int64), out, status, flat)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _lanes_and_singles(kind: int, p: np.ndarray, x: np.ndarray, v: np.ndarray, s: np.ndarray,
                       f: np.ndarray, ds: np.ndarray, f1: np.ndarray, ds1: np.ndarray) -> None:
    xe = np.empty((1, LANES))
    ve = np.empty((1, LANES))
    fe = np.empty((1, LANES))
    st = np.zeros((LANES, MAXSTATE))
    for ln in range(LANES):
        xe[0, ln] = x[ln]
        ve[0, ln] = v[ln]
        for j in range(MAXSTATE):
            st[ln, j] = s[ln, j]
    element_lanes(kind, p, 0, xe, ve, st, 0, ds, fe, np.zeros(LANE_SCRATCH))
    kinds = np.full(LANES, kind)
    for ln in range(LANES):
        f[ln] = fe[0, ln]
        # the kernel code read at every point, as the engine reads it at every element: the
        # compiler then cannot specialise this loop to one kernel and run its points in
        # vector registers, which the engine does not do either
        f1[ln] = element_eval_at(kinds[ln], p, 0, x[ln], v[ln], st[ln], 0, ds1[ln])


def lanes_and_singles(kind: int, row: np.ndarray, x: np.ndarray, v: np.ndarray, s: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """An element model's lane form against its kernel: ``(f, ds, f1, ds1)``, the forces and
    state rates of the packed ``row`` at the :data:`~truckdyn.components.base.LANES` points
    ``x[l], v[l], s[l, :MAXSTATE]`` from :func:`~truckdyn.components.dispatch.element_lanes`
    and, point by point, from :func:`~truckdyn.components.dispatch.element_eval_at`, both
    compiled as the engines compile them (a model's lane form must give its kernel's bits)."""
    f = np.zeros(LANES)
    f1 = np.zeros(LANES)
    ds = np.zeros((LANES, MAXSTATE))
    ds1 = np.zeros((LANES, MAXSTATE))
    _lanes_and_singles(int(kind), np.ascontiguousarray(row, dtype=float).reshape(1, -1),
                       np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(v, dtype=float),
                       np.ascontiguousarray(s, dtype=float), f, ds, f1, ds1)
    return f, ds, f1, ds1


def integrate_lanes(vm: EngineModel, rd: RoadData, nstate: int, s_init: np.ndarray, dt: float,
                    nsteps: Any, rec_every: Any, out: LaneOutputs) -> np.ndarray:
    """Integrate :data:`~truckdyn.components.base.LANES` runs of the vehicle ``vm`` (one
    vehicle, at rest in static equilibrium at the start: ``q = 0``, states ``s_init``) by RK4
    at the step ``dt``, lane ``l`` for ``nsteps[l]`` steps recorded every ``rec_every[l]``
    (one number: the same for every lane; a lane past its end goes on where no one reads
    it, and ``rd.pos`` must hold the longest lane's half steps); ``rd`` holds the lanes as
    the vehicles of a run: its rows
    ``l nc .. (l + 1) nc`` are the road under lane ``l``'s ``nc`` contacts, ``rd.veh`` their
    lane, ``rd.pos``, ``rd.spd`` the lanes' travel. ``out`` (:func:`make_lane_outputs`) is
    filled lane by lane as :func:`~truckdyn.solve.engine.integrate` fills a run's outputs.
    Returns each lane's status ``[code, step, element]`` (``(LANES, 3)``)."""
    if rd.offs.shape[0] % LANES or rd.pos.shape[0] != LANES:
        raise ValueError("integrate_lanes: the road rows are not lanes x contacts")
    nst = np.broadcast_to(np.asarray(nsteps, dtype=np.int64), (LANES,)).copy()
    rev = np.broadcast_to(np.asarray(rec_every, dtype=np.int64), (LANES,)).copy()
    if rd.pos.shape[1] < 2 * int(nst.max()) + 1 or np.any(rev < 1) or np.any(nst < 0):
        raise ValueError("integrate_lanes: the lanes' steps do not fit their travel")
    status = np.zeros((LANES, 3), dtype=np.int64)
    _integrate_lanes(vm, rd, nstate, s_init, float(dt), nst, rev, out, status)
    return status


__all__ = ["LANE_MEMORY", "MIN_LANES", "LaneOutputs", "integrate_lanes", "keep_blocks",
           "lane_record_bytes", "lanes_and_singles", "lanes_supported", "make_lane_outputs"]
