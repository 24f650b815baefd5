"""The exponential scheme's data: the fast modes and relaxing states integrated exactly.

``scheme="exponential"`` (:func:`truckdyn.solve.simulate.simulate`) integrates the vehicle by
ETDRK4 (Cox & Matthews, *J. Comput. Phys.* 176, 2002; :mod:`truckdyn.solve.etd`) with a
linear part of two kinds, see :class:`~truckdyn.solve.etd.StiffStep`:

* **relaxing element states** (those whose rate falls with the state at static equilibrium,
  ``d s_j'/d s_j < 0``: a Besinger damper's series spring, an air spring's reservoir flow, a
  controller's filter): each by its own diagonal Jacobian, evaluated at every step's start,
  so its relaxation is exact however fast, in whatever branch of its law the step starts;
* **fast modes** of the rest (coordinates, rates, and the states that do not relax at rest,
  such as a leaf spring's friction force): the eigenmodes of its static linearisation with
  ``|lambda| dt >`` :data:`FAST_MODE_LIMIT`, e.g. the 73 Hz pitch of a light balance beam
  carried by its leaf springs' stuck friction, and at 8 ms the axle-hop modes.

A relaxing state whose Jacobian changes within a step across a kink (or a sharp bend) of its
element's law is integrated again in sub-steps along the step
(:func:`truckdyn.solve.engine._kink_substeps`).

Everything else (the slow modes, every nonlinearity and the couplings) stays in the explicit
remainder, integrated to fourth order with RK4's stages.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from truckdyn.solve.etd import StiffStep, stiff_step

#: the two integration schemes of the engine
SCHEMES = ("rk4", "exponential")

#: smallest |cos| of the angle between a mode's left and right eigenvectors for the mode to go
#: into the linear part (near 0: a defective eigenvalue, whose projection is ill-defined)
COSINE_MIN = 1e-8

#: a relaxing state is sub-stepped across the kinks of its law only where it relaxes faster
#: than the step at rest, ``|d s'/d s| dt`` above this: slower, the frozen slope is accurate
#: (measured without sub-steps: the built-in dampers' forces within 0.25 % at 8 ms where this
#: is 1.0, the articulated trucks and the truck-trailer, and within 0.13 % at 4 ms, where it
#: is 0.5-1.33; BENCHMARKS.md)
KINK_STEP_MIN = 1.2

#: modes with ``|lambda| dt`` above this go into the exponential scheme's linear part (RK4 is
#: stable up to 2.8 on the imaginary axis and 2.78 on the real one: the rest is well inside).
#: 0.5 takes in the axle-hop modes at 8 ms (``|lambda| dt`` 0.54-0.65 for the built-in trucks),
#: whose amplitude RK4 damps there by a few tenths of a percent in the damper forces (with 1.0
#: the forces were up to 0.52 % off at 8 ms; BENCHMARKS.md); it costs 2-5 more modes
FAST_MODE_LIMIT = 0.5


def check_scheme(scheme: Any, where: str = "scheme") -> str:
    """``scheme`` as one of :data:`SCHEMES` (InputError naming ``where`` otherwise)."""
    from truckdyn.errors import InputError

    s = scheme.strip().lower() if isinstance(scheme, str) else None
    if s not in SCHEMES:
        raise InputError(f"{where}: 'rk4' or 'exponential', got {scheme!r}"[:200])
    return s


def _key(model: Any) -> bytes:
    vm = model.engine_data()
    return b"".join(np.ascontiguousarray(a).tobytes()
                    for a in (vm.kind, vm.par, vm.x0, vm.g_val, vm.hr_e, vm.hr_v, vm.a0))


def fast_block(model: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The linear part of the exponential scheme for ``model`` at static equilibrium.

    Returns ``(diag, lam, v, w)``: which element states relax at rest (``diag``, one flag per
    state, taken by their own diagonal), and the eigenvalues, right and left eigenvectors
    (``w v = I``) of the Jacobian of the rest, over the model's vector ``(q, q', s)`` with
    zeros at the relaxing states. Cached on the model for its current parameters.
    """
    return _linearisation(model)[:4]


def static_state_slopes(model: Any) -> np.ndarray:
    """``d s_j' / d s_j`` of every element state of ``model`` at static equilibrium, 1/s (the
    Jacobian's diagonal that :func:`fast_block` classifies the states by; cached with it)."""
    return _linearisation(model)[4]


def _linearisation(model: Any) -> tuple[np.ndarray, ...]:
    """:func:`fast_block`'s four arrays and the states' diagonal slopes, computed once per
    parameter set of ``model`` (kept on the model)."""
    if model.x_static is None:
        model.equilibrium()
    key = _key(model)
    cache = model.__dict__.setdefault("_fast_block_cache", {})
    if key not in cache:
        import scipy.linalg

        from truckdyn.solve.stability import jacobian

        n = model.n_dof
        jac = jacobian(model)
        m = jac.shape[0]
        diag = np.array([jac[j, j] < 0 for j in range(2 * n, m)], dtype=bool)
        idx = np.flatnonzero(np.concatenate([np.ones(2 * n, bool), ~diag]))
        lam, vl, vr = scipy.linalg.eig(jac[np.ix_(idx, idx)], left=True, right=True)
        wl = vl.conj().T
        norm = np.einsum("ij,ji->i", wl, vr)
        # a defective (non-diagonalisable) eigenvalue has left and right vectors orthogonal:
        # such a mode cannot go into the linear part (stiff_data refuses it if it is fast)
        cosine = np.abs(norm) / np.maximum(np.linalg.norm(wl, axis=1)
                                           * np.linalg.norm(vr, axis=0), 1e-300)
        norm = np.where(cosine > COSINE_MIN, norm, np.inf)
        v = np.zeros((m, lam.size), complex)
        w = np.zeros((lam.size, m), complex)
        v[idx] = vr
        w[:, idx] = wl / norm[:, None]
        cache.clear()
        cache[key] = (diag, lam, v, w, np.diag(jac)[2 * n:].copy())
    return cache[key]


def relaxing_elements(model: Any) -> set[str]:
    """Names of the elements whose states the exponential scheme takes by their diagonal."""
    diag = fast_block(model)[0]
    soff, _ = model.state_offsets()
    return {e.name for i, e in enumerate(model.elements)
            if e.component.n_states and diag[soff[i]:soff[i] + e.component.n_states].any()}


def stiff_data(models: Sequence[Any], dt: float, scheme: str) -> StiffStep:
    """The :class:`~truckdyn.solve.etd.StiffStep` of the stacked ``models`` for the step
    ``dt``: off for ``"rk4"``; for ``"exponential"`` each model's fast modes and relaxing
    states (:func:`fast_block`)."""
    if scheme == "rk4":  # the one "off" step (no modes, no states: the same for any n, dt)
        from truckdyn.solve.engine import RK4_STEP

        return RK4_STEP
    n = sum(m.n_dof for m in models)
    nss = [int(m.state_offsets()[1]) for m in models]
    size = 2 * n + sum(nss)
    lams, vs, ws, didx, delm, dsub = [], [], [], [], [], []
    oq = os_ = oe = 0
    for m, nsm in zip(models, nss, strict=True):
        diag, lam, vr, wl = fast_block(m)
        slopes = static_state_slopes(m)
        soff, _ = m.state_offsets()
        for e, el in enumerate(m.elements):
            for i in range(el.component.n_states):
                if diag[soff[e] + i]:
                    didx.append(os_ + soff[e] + i)
                    delm.append(oe + e)
                    # a kink of its law is resolved by sub-steps of this state alone: it must
                    # be its element's only state, the element must not roll on the road, and
                    # the state must relax faster than the step
                    dsub.append(int(el.component.n_states == 1 and el.contact < 0
                                    and abs(slopes[soff[e] + i]) * dt > KINK_STEP_MIN))
        nm = m.n_dof
        rows = np.concatenate([oq + np.arange(nm), n + oq + np.arange(nm),
                               2 * n + os_ + np.arange(nsm)])
        # a conjugate pair once, its column of V doubled (its correction: twice one's real part)
        for i in np.flatnonzero((np.abs(lam) * dt > FAST_MODE_LIMIT) & (lam.imag >= 0)):
            if not np.all(np.isfinite(wl[i])):
                from truckdyn.errors import InputError

                raise InputError(
                    f"scheme 'exponential': vehicle '{m.name}' has a fast mode "
                    f"(|lambda| = {abs(lam[i]):.4g} 1/s) whose static linearisation is not "
                    f"diagonalisable, so it cannot be integrated exactly; use scheme 'rk4' or "
                    f"dt <= {FAST_MODE_LIMIT / abs(lam[i]):.3g} s")
            v = np.zeros(size, complex)
            w = np.zeros(size, complex)
            v[rows] = vr[:, i] * (2.0 if lam[i].imag > 0 else 1.0)
            w[rows] = wl[i]
            lams.append(lam[i])
            vs.append(v)
            ws.append(w)
        oq += nm
        os_ += nsm
        oe += len(m.elements)
    r = len(lams)
    return stiff_step(n, dt, np.array(lams, dtype=complex),
                      np.array(vs, dtype=complex).T.reshape(size, r),
                      np.array(ws, dtype=complex).reshape(r, size), np.array(didx, np.int64),
                      np.array(delm, np.int64), np.array(dsub, np.int64))
