"""Linearisation of the assembled model at static equilibrium and the time-step check.

The Jacobian of the full first-order system (coordinates, velocities and every element's
internal states) is taken by finite differences of the pure-Python right-hand side
(:meth:`VehicleModel.rhs_reference`) at the static state, with one-sided (positive) velocity
perturbations so that the kinks at zero velocity (bilinear dampers, the ``|v|`` of hysteresis
laws) are linearised on their loading branch. Its eigenvalues ``lambda`` give the modes.

The classical RK4 method is stable for ``|lambda dt|`` up to about 2.8 on the imaginary axis and
2.785 on the negative real axis; :func:`check_time_step` refuses a step with
``|lambda dt| > 2.5`` for any mode and names the mode by the coordinate (or element state)
that dominates its eigenvector.

The linearisation holds at the static state only. An element's internal state can relax much
faster elsewhere on its characteristic: the series spring of a Besinger damper relaxes with
``Fc'(v_d) / Fk'(y)``, and the slope ``Fc'`` of an asymmetric damper is far smaller in
compression than at rest. So :func:`check_time_step` also takes each element's own bound on its
fastest relaxation, ``time_constant(V_MAX)`` over deflection rates up to :data:`V_MAX`, and
refuses ``dt > 2.78 tau`` (the real-axis limit: the bound is already the worst case, so no
further margin is taken).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from truckdyn.components.base import V_MAX
from truckdyn.errors import InputError
from truckdyn.vehicle.model import VehicleModel

#: largest |lambda dt| accepted for RK4
RK4_LIMIT = 2.5

#: largest dt / tau accepted for an element's worst-case relaxation time tau (RK4 is stable on
#: the negative real axis up to |lambda dt| = 2.785)
RK4_REAL_LIMIT = 2.78


def state_names(model: VehicleModel) -> list[str]:
    names = list(model.dofs) + [f"{d}'" for d in model.dofs]
    for e in model.elements:
        names += [f"state {k} of {e.name}" for k in range(e.component.n_states)]
    return names


def jacobian(model: VehicleModel, eps: float = 1e-7) -> np.ndarray:
    """Finite-difference Jacobian of the first-order system at static equilibrium.

    Kept in truckdyn's cache folder under a hash of everything it depends on (the model's
    engine arrays and static state, ``eps``, and the sources of the element models, the
    vehicle model and this module), so that a command run again on the same vehicle does not
    evaluate the reference right-hand side (and import the root finders of its damper laws)
    again; a file that does not hold a finite square matrix of the right size is ignored."""
    if model.s_static is None:
        model.equilibrium()
    assert model.s_static is not None
    from truckdyn._jitcache import store_json, stored_json

    m = 2 * model.n_dof + int(np.asarray(model.s_static).size)
    key = f"jacobians/{_jacobian_key(model, eps)}.json"
    try:
        jac = np.array(stored_json(key), dtype=float)
    except (TypeError, ValueError):
        jac = None
    if jac is not None and jac.shape == (m, m) and np.all(np.isfinite(jac)):
        return jac
    jac = _jacobian(model, eps)
    store_json(key, jac.tolist(), keep=CACHE_KEEP)
    return jac


@lru_cache(maxsize=1)
def _code_tag() -> str:
    import hashlib
    from pathlib import Path

    from truckdyn._jitcache import digest

    h = hashlib.sha256(digest().encode())
    root = Path(__file__).resolve().parents[1]
    for f in ("vehicle/model.py", "solve/stability.py"):
        h.update((root / f).read_bytes())
    return h.hexdigest()


def _jacobian_key(model: VehicleModel, eps: float) -> str:
    import hashlib

    vm = model.engine_data()
    h = hashlib.sha256(_code_tag().encode())
    for a in (vm.kind, vm.par, vm.x0, vm.soff, vm.g_idx, vm.g_val, vm.hr_ptr, vm.hr_e,
              vm.hr_v, vm.a0,
              np.asarray(model.s_static, dtype=float), np.asarray(model.q_static, dtype=float)):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((float(eps), model.n_dof)).encode())
    return h.hexdigest()[:32]


def _jacobian(model: VehicleModel, eps: float) -> np.ndarray:
    assert model.s_static is not None
    n = model.n_dof
    s0 = np.array(model.s_static, dtype=float)
    ns = s0.size
    road = np.zeros(len(model.contacts))

    def f(y: np.ndarray) -> np.ndarray:
        q, qd, s = y[:n], y[n:2 * n], y[2 * n:]
        qdd, ds, _ = model.rhs_reference(q, qd, s, road, road)
        return np.concatenate([qd, qdd, ds])

    y0 = np.concatenate([np.zeros(2 * n), s0])
    f0 = f(y0)
    jac = np.zeros((2 * n + ns, 2 * n + ns))
    for k in range(y0.size):
        scale = max(abs(y0[k]), 1e-3) if k >= 2 * n else 1.0
        h = eps * scale
        y = y0.copy()
        y[k] += h
        jac[:, k] = (f(y) - f0) / h
    return jac


def modes(model: VehicleModel) -> list[dict[str, float | str]]:
    """Eigenvalues of the linearised system, sorted by magnitude, with the dominant state.

    Cached on the model (keyed on its static state), so repeated runs of one model pay once.
    """
    key = (None if model.x_static is None else model.x_static.tobytes(),
           tuple(id(e.component) for e in model.elements))
    cached = getattr(model, "_modes_cache", None)  # an attribute, not a field: never copied
    if cached is not None and cached[0] == key:
        return cached[1]
    out = _modes(model)
    model._modes_cache = (key, out)  # type: ignore[attr-defined]
    return out


def _modes(model: VehicleModel) -> list[dict[str, float | str]]:
    jac = jacobian(model)
    lam, vec = np.linalg.eig(jac)
    names = state_names(model)
    n = model.n_dof
    out = []
    assert model.s_static is not None
    # internal states compared with coordinates: a change of the state by its static magnitude
    # (or 1 mm for a state at zero) counts like 1 cm of motion
    sscale = 1e-2 / np.maximum(np.abs(np.asarray(model.s_static, dtype=float)), 1e-3)
    for i in np.argsort(-np.abs(lam)):
        v = np.abs(vec[:, i])
        part = np.concatenate([v[:n], v[2 * n:] * sscale])
        pidx = list(range(n)) + list(range(2 * n, v.size))
        j = pidx[int(np.argmax(part))] if part.size else 0
        out.append({"eigenvalue": complex(lam[i]), "abs": float(abs(lam[i])),
                    "frequency_hz": float(abs(lam[i].imag) / (2 * np.pi)),
                    "dominant": names[j]})
    return out


def element_time_constants(model: VehicleModel) -> list[tuple[float, str]]:
    """``(tau, element name)`` of every element with internal states, fastest first.

    ``tau`` (s) is the element's bound on the relaxation time of its states over deflection
    rates up to :data:`V_MAX` (its ``time_constant`` method).
    """
    out = []
    for e in model.elements:
        comp = e.component
        if comp.n_states:
            out.append((float(comp.time_constant(V_MAX)), e.name))
    return sorted(out)


def _explicit_time_constants(model: VehicleModel, scheme: str) -> list[tuple[float, str]]:
    """:func:`element_time_constants` of the elements whose states the scheme integrates
    explicitly: all for RK4; for the exponential scheme those that do not relax at rest (it
    takes the relaxing ones by their own exact linear part, :mod:`truckdyn.solve.stiff`)."""
    taus = element_time_constants(model)
    if scheme == "rk4":
        return taus
    from truckdyn.solve.stiff import relaxing_elements

    exact = relaxing_elements(model)
    return [(t, name) for t, name in taus if name not in exact]


#: most Jacobians kept in the cache folder (a few tens of kB each)
CACHE_KEEP = 256


def check_time_step(model: VehicleModel, dt: float, scheme: str = "rk4") -> None:
    """Refuse ``dt`` when RK4 would be unstable for the model's fastest mode, or for the fastest
    relaxation of an element's internal state anywhere on its characteristic (InputError).

    With ``scheme="exponential"`` the fast modes and the relaxing states are integrated
    exactly, so only the other elements' states are checked."""
    for tau, name in _explicit_time_constants(model, scheme):
        if dt > RK4_REAL_LIMIT * tau:
            raise InputError(
                f"dt = {dt:g} s is too large for element {name}: its internal state relaxes "
                f"with a time constant down to {tau:.3g} s (at deflection rates up to "
                f"{V_MAX:g} m/s); use dt <= {RK4_REAL_LIMIT * tau:.3g} s")
        break
    if scheme != "rk4":
        return
    for m in modes(model):
        if m["abs"] * dt > RK4_LIMIT:
            lam = m["eigenvalue"]
            kind = (f"{m['frequency_hz']:.1f} Hz oscillation" if abs(lam.imag) > 1e-9 * m["abs"]
                    else f"time constant {1 / m['abs']:.3g} s")
            raise InputError(
                f"dt = {dt:g} s is too large for the mode dominated by {m['dominant']} "
                f"({kind}, |lambda| = {m['abs']:.4g} 1/s); use dt <= "
                f"{RK4_LIMIT / m['abs']:.3g} s")
        break


def stable_step(model: VehicleModel, dt: float = 4e-3, output_dt: float = 4e-3,
                scheme: str = "rk4") -> float:
    """The largest step ``<= dt`` that divides ``output_dt`` and that RK4 integrates stably.

    The fastest mode ``lambda`` of the model (:func:`modes`) needs ``|lambda| dt <= 2.5`` (with
    a 5 % margin here), and so does every element's fastest relaxation ``dt <= 2.78 tau``; a
    linearised friction spring on a light balance beam, for example, has a real mode of a few
    thousand 1/s and needs a step under a millisecond. ``dt = 4 ms`` keeps the run metrics of
    the built-in nonlinear trucks within 0.1 % in RMS of a step eight times smaller and their
    element forces within 0.5 % (BENCHMARKS.md). With ``scheme="exponential"`` only the
    elements it integrates explicitly limit the step (:func:`check_time_step`).
    """
    import math

    if scheme == "rk4":
        lam = float(modes(model)[0]["abs"])
        limit = 0.95 * RK4_LIMIT / lam if lam > 0 else dt
    else:  # the fast modes go into the exponential scheme's exact linear part
        limit = dt
    taus = _explicit_time_constants(model, scheme)
    if taus:
        limit = min(limit, 0.95 * RK4_REAL_LIMIT * taus[0][0])
    k = max(1, math.ceil(output_dt / min(dt, limit) - 1e-9))
    return output_dt / k
