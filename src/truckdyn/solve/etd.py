"""Exponential integration of the structures' modes: ETDRK4 with each mode's exact propagator.

A structure's mode is a linear oscillator forced by the tyres (and by a nonlinear foundation),
``eta'' + 2 zeta w eta' + w^2 eta = g(t)``; in first-order form ``u' = L u + N``, ``u = (eta,
eta')``, ``L = [[0, 1], [-w^2, -2 zeta w]]``, ``N = (0, g)``. The fourth-order exponential time
differencing Runge-Kutta scheme of Cox & Matthews (*J. Comput. Phys.* 176, 2002, 430-455, their
ETDRK4; the phi-function form of Hochbruck & Ostermann, *Acta Numerica* 19, 2010, 209-286)
integrates the linear part exactly and the forcing to fourth order:

    a = E2 u + Q N(u),        b = E2 u + Q N(a),        c = E2 a + Q (2 N(b) - N(u)),
    u+ = E u + f1 N(u) + 2 f2 (N(a) + N(b)) + f3 N(c),

with ``E = exp(L h)``, ``E2 = exp(L h/2)``, ``Q = (h/2) phi1(L h/2)``, ``f1 = h (phi1 - 3 phi2 +
4 phi3)(L h)``, ``f2 = h (phi2 - 2 phi3)(L h)``, ``f3 = h (-phi2 + 4 phi3)(L h)`` and
``phi_k(z) = sum_j z^j / (j + k)!``. Its stages fall at ``t, t + h/2, t + h/2, t + h`` like the
classical Runge-Kutta method's, which it reduces to when ``L = 0``, so the vehicles (classical
RK4) and the structures (ETDRK4) share every stage. No mode limits the step: a mode at 500 Hz
is propagated exactly at 4 ms, and a mode much faster than its forcing follows it
quasi-statically (``eta -> g / w^2``), which an explicit method, or the integrating-factor
(Lawson) form, would not give at such a step.

Only ``N = (0, g)`` appears, so each matrix is stored by its second column. The matrix functions
of each 2 x 2 ``L h`` come from its two eigenvalues (Sylvester's formula), the scalar
phi-functions from their series near zero; a critically damped mode (a double eigenvalue) is
moved off it by 1e-7 of its damping ratio.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class ModalStep(NamedTuple):
    """ETDRK4 coefficients of every mode for one step ``h`` (arrays over the modes ``nm``).

    ``etd[m]`` is 1 when mode ``m`` is integrated this way (diagonal damping), 0 when it is left
    to the classical RK4 (a structure with a full modal damping block). ``E``, ``E2``: (2, 2, nm);
    ``q``, ``f1``, ``f2``, ``f3``: (2, nm), the second columns. The mode is the last index, so
    that the engine's loops over the modes read each coefficient with unit stride (with the
    mode first, the compiler gathered them, which cost a structure run 16 % on an AVX-512 CPU).
    """

    etd: np.ndarray
    E: np.ndarray
    E2: np.ndarray
    q: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    f3: np.ndarray


def phi(k: int, z: np.ndarray) -> np.ndarray:
    """``phi_k(z) = sum_j z^j / (j + k)!`` (complex arrays), by the series for ``|z| < 1`` and
    by the recurrence ``phi_k = (phi_(k-1) - 1/(k-1)!) / z`` from ``phi_0 = exp(z)`` beyond."""
    z = np.asarray(z, dtype=complex)
    out = np.empty_like(z)
    small = np.abs(z) < 1.0
    if np.any(small):
        zs = z[small]
        term = np.full(zs.shape, 1.0 / math.factorial(k), dtype=complex)
        acc = term.copy()
        for j in range(1, 30):
            term = term * zs / (j + k)
            acc = acc + term
        out[small] = acc
    if np.any(~small):
        zb = z[~small]
        p = np.exp(zb)
        for j in range(1, k + 1):
            p = (p - 1.0 / math.factorial(j - 1)) / zb
        out[~small] = p
    return out


def _matfun(lam1: np.ndarray, lam2: np.ndarray, f1: np.ndarray, f2: np.ndarray,
            a: np.ndarray) -> np.ndarray:
    """``f(A)`` of 2 x 2 matrices ``A`` (nm, 2, 2) with distinct eigenvalues ``lam1, lam2`` and
    ``f(lam1) = f1``, ``f(lam2) = f2`` (Sylvester): ``[f1 (A - lam2) - f2 (A - lam1)] / (lam1 -
    lam2)``."""
    eye = np.eye(2)[None, :, :]
    d = (lam1 - lam2)[:, None, None]
    m = (f1[:, None, None] * (a - lam2[:, None, None] * eye)
         - f2[:, None, None] * (a - lam1[:, None, None] * eye)) / d
    return m.real


def modal_step(omega: np.ndarray, zeta: np.ndarray, h: float,
               etd: np.ndarray | None = None) -> ModalStep:
    """The ETDRK4 coefficients of modes ``omega`` (rad/s) with damping ratios ``zeta`` for the
    step ``h`` (s); ``etd`` marks the modes integrated this way (default all)."""
    w = np.asarray(omega, dtype=float)
    z = np.asarray(zeta, dtype=float).copy()
    nm = w.size
    if etd is None:
        etd = np.ones(nm, dtype=np.int64)
    z[np.abs(z - 1.0) < 1e-7] = 1.0 - 1e-7  # a double eigenvalue: just off it
    a_full = np.zeros((nm, 2, 2))
    a_full[:, 0, 1] = 1.0
    a_full[:, 1, 0] = -w * w
    a_full[:, 1, 1] = -2.0 * z * w
    root = np.sqrt((z * z - 1.0).astype(complex))
    lam1 = (-z + root) * w
    lam2 = (-z - root) * w
    zero = w == 0.0  # a rigid-body mode: the eigenvalues are 0 and -2 zeta w (or double 0)
    if np.any(zero):
        lam1 = np.where(zero, 1e-9j, lam1)
        lam2 = np.where(zero, -1e-9j, lam2)

    def fun(scale: float, f: object) -> np.ndarray:
        a = a_full * scale
        return _matfun(lam1 * scale, lam2 * scale, f(lam1 * scale), f(lam2 * scale), a)

    e_full = fun(h, np.exp)
    e_half = fun(0.5 * h, np.exp)
    q = 0.5 * h * fun(0.5 * h, lambda x: phi(1, x))
    p1 = fun(h, lambda x: phi(1, x))
    p2 = fun(h, lambda x: phi(2, x))
    p3 = fun(h, lambda x: phi(3, x))
    f1 = h * (p1 - 3.0 * p2 + 4.0 * p3)
    f2 = h * (p2 - 2.0 * p3)
    f3 = h * (-p2 + 4.0 * p3)

    def col(m: np.ndarray) -> np.ndarray:  # (nm, 2, 2) -> its second column, mode last
        return np.ascontiguousarray(m[:, :, 1].T)

    def last(m: np.ndarray) -> np.ndarray:  # (nm, 2, 2) -> (2, 2, nm)
        return np.ascontiguousarray(np.moveaxis(m, 0, -1))

    return ModalStep(np.ascontiguousarray(etd, dtype=np.int64), last(e_full), last(e_half),
                     col(q), col(f1), col(f2), col(f3))


def no_modal_step() -> ModalStep:
    """No modes."""
    return modal_step(np.zeros(0), np.zeros(0), 1.0)


class StiffStep(NamedTuple):
    """Exponential (ETDRK4) treatment of a vehicle's fast modes and relaxing element states.

    ``on`` is 0 for the classical RK4 of every coordinate and state (the other fields are then
    empty). Otherwise the vector ``u = (q, q', s)`` goes by ETDRK4 with the linear part ``L = V
    Lam W`` restricted to ``r`` fast eigenmodes (``Lam`` = ``lam``, ``V`` right and ``W`` left
    eigenvectors, ``W V = I``): every matrix function is its value at 0 times the identity
    plus a rank-``r`` correction, ``phi(L h) = phi(0) + V (phi(Lam h) - phi(0)) W``, and the
    scheme is RK4 plus ``Re(V c)`` with ``c`` from the modes' coefficients (``dE = exp(Lam h)
    - 1``, ``dE2 = exp(Lam h/2) - 1``, ``dQ = h/2 (phi1(Lam h/2) - 1)``, ``dF1 = h (phi1 - 3
    phi2 + 4 phi3)(Lam h) - h/6``, ``dF2 = h (phi2 - 2 phi3) - h/6``, ``dF3 = h (4 phi3 -
    phi2) - h/6``). ``W`` is stored by its nonzero columns, each as a dense block of its ``r``
    modes' entries: column ``t`` is index ``wcj[t]`` of part 0 (``q``) for ``t`` in
    ``wco[0]:wco[1]``, of part 1 (``q'``) up to ``wco[2]``, of part 2 (``s``) up to
    ``wco[3]``, its entries' real and imaginary parts ``wcr[t]``, ``wci[t]``; ``V`` by its
    nonzero rows the same way (``vcj``, ``vco``, ``vcr``, ``vci``). So the engine keeps the
    modes' sums of a projection apart and adds a column's ``r`` products at once (measured: 7 %
    faster than entry by entry for the two-axle spatial truck at 8 ms). A conjugate pair of
    modes is kept once, its column of ``V`` doubled (the pair's correction is twice the real
    part of one's). The element
    states ``didx`` (of elements ``del_``) go instead by ETDRK4 with the diagonal of their
    Jacobian frozen over the step (``lam_j = d s_j' / d s_j`` by a finite difference at the
    step's start; RK4 where it is not
    negative); ``sflag`` is 1 when there are any. A diagonal state with ``dsub`` 1 (the only
    state of an element that is not a road contact) is integrated again over a step in which
    its Jacobian changes across a kink of its law (:func:`truckdyn.solve.engine._kink_substeps`).
    """

    on: int
    lam: np.ndarray  # (r,) complex, 1/s
    dE: np.ndarray  # (r,) complex
    dE2: np.ndarray
    dQ: np.ndarray
    dF1: np.ndarray
    dF2: np.ndarray
    dF3: np.ndarray
    wcj: np.ndarray  # (cw,) int64: W's nonzero columns (index in their part), sorted by part
    wco: np.ndarray  # (4,) int64: where the parts start and end in wcj
    wcr: np.ndarray  # (cw, r) real parts of those columns' entries
    wci: np.ndarray  # (cw, r) imaginary parts
    vcj: np.ndarray  # (cv,) int64: V's nonzero rows, the same way
    vco: np.ndarray
    vcr: np.ndarray  # (cv, r)
    vci: np.ndarray
    sflag: int
    didx: np.ndarray  # (nd,) int64
    del_: np.ndarray  # (nd,) int64
    dsub: np.ndarray  # (nd,) int64: 1 where the state is sub-stepped across a kink


def _columns(m: np.ndarray, n: int, rows_are_modes: bool,
             rtol: float = 1e-13) -> tuple[np.ndarray, ...]:
    """The columns of ``W`` (rows of ``V``: ``rows_are_modes`` False) with an entry above
    ``rtol`` of its mode's largest (smaller entries set to zero), sorted by part (``q``,
    ``q'``, ``s``), as (index in its part, where the parts start, real parts, imaginary
    parts), each column a dense block of its modes' entries."""
    a = m if rows_are_modes else m.T  # (r, size)
    keep = np.abs(a) > rtol * np.abs(a).max(axis=1, initial=0.0)[:, None]
    a = np.where(keep, a, 0.0)
    col = np.flatnonzero(keep.any(axis=0))
    part = np.where(col < n, 0, np.where(col < 2 * n, 1, 2))
    idx = col - np.where(part == 0, 0, np.where(part == 1, n, 2 * n))
    offs = np.searchsorted(part, [0, 1, 2, 3]).astype(np.int64)
    blk = a[:, col].T  # (columns, r)
    return (idx.astype(np.int64), offs, np.ascontiguousarray(blk.real),
            np.ascontiguousarray(blk.imag))


def stiff_step(n: int, h: float, lam: np.ndarray | None = None, v: np.ndarray | None = None,
               w: np.ndarray | None = None, diag_states: np.ndarray | None = None,
               diag_elements: np.ndarray | None = None,
               diag_substep: np.ndarray | None = None) -> StiffStep:
    """The :class:`StiffStep` of a model with ``n`` coordinates for the step ``h``: the fast
    modes ``lam`` (r,) with right eigenvectors ``v`` (2n + ns, r) and left ``w`` (r, 2n + ns),
    ``w v = I``, and the diagonal states (indices ``diag_states`` of elements
    ``diag_elements``, sub-stepped across kinks where ``diag_substep`` is true); off (the
    classical RK4) with neither."""
    lam = np.zeros(0, dtype=complex) if lam is None else np.asarray(lam, dtype=complex)
    r = lam.size
    didx = np.zeros(0, np.int64) if diag_states is None else np.asarray(diag_states, np.int64)
    delm = np.zeros(0, np.int64) if diag_elements is None else np.asarray(diag_elements,
                                                                            np.int64)
    dsub = (np.zeros(didx.size, np.int64) if diag_substep is None
            else np.asarray(diag_substep, np.int64))
    if r:
        wcj, wco, wcr, wci = _columns(np.asarray(w, dtype=complex), n, True)
        vcj, vco, vcr, vci = _columns(np.asarray(v, dtype=complex), n, False)
    else:
        wcj = vcj = np.zeros(0, np.int64)
        wco = vco = np.zeros(4, np.int64)
        wcr = wci = vcr = vci = np.zeros((0, 0))
    z = lam * h
    e1, p1, p2, p3 = (phi(k, z) for k in range(4))
    e_half, q1 = phi(0, 0.5 * z), phi(1, 0.5 * z)
    sixth = h / 6.0

    def c(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=complex)

    return StiffStep(int(r > 0 or didx.size > 0), c(lam), c(e1 - 1.0), c(e_half - 1.0),
                     c(0.5 * h * (q1 - 1.0)), c(h * (p1 - 3.0 * p2 + 4.0 * p3) - sixth),
                     c(h * (p2 - 2.0 * p3) - sixth), c(h * (-p2 + 4.0 * p3) - sixth),
                     wcj, wco, wcr, wci, vcj, vco, vcr, vci, int(didx.size > 0),
                     np.ascontiguousarray(didx), np.ascontiguousarray(delm),
                     np.ascontiguousarray(dsub))


#: ``1/(j + 3)!`` for ``j = 17 .. 0`` (Horner's order): phi3's series
_PHI3_SERIES = tuple(1.0 / math.factorial(j + 3) for j in range(17, -1, -1))


@njit(cache=True, inline="always")
def phi123(z: float) -> tuple[float, float, float, float]:
    """``(exp z, phi1, phi2, phi3)`` of a real ``z``: ``phi3`` by its series for ``|z| < 1``
    (Horner on ``1/(j + 3)!``, ``j <= 17``: the first term left out is below ``4e-19``; no
    division, which in a loop would be a chain of them) and the others by the upward
    recurrence ``phi_(k-1) = z phi_k + 1/(k-1)!``; beyond, the downward ``phi_k = (phi_(k-1)
    - 1/(k-1)!) / z`` from ``exp z`` (at most a few ulps lost)."""
    if abs(z) < 1.0:
        p3 = 0.0
        for c in _PHI3_SERIES:
            p3 = p3 * z + c
        p2 = z * p3 + 0.5
        p1 = z * p2 + 1.0
        return z * p1 + 1.0, p1, p2, p3
    ez = math.exp(z)
    iz = 1.0 / z
    p1 = (ez - 1.0) * iz
    p2 = (p1 - 1.0) * iz
    return ez, p1, p2, (p2 - 0.5) * iz
