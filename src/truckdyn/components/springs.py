"""Suspension springs: linear, polynomial, progressive (helper leaves), stops, Fancher leaf spring.

Every class here is a force element of :mod:`truckdyn.components.base`: a frozen dataclass of
parameters in SI units, a pure-Python reference (:meth:`force`, :meth:`state_rate`) and a compiled
kernel reached through :func:`truckdyn.components.kernels.element_eval`.

Frames and signs
----------------
The element API is the package's: ``x`` is the deflection from the **free** (unloaded) position,
extension positive, and the force ``F`` is tension positive. A suspension spring carrying its
static load therefore has ``x < 0`` and ``F < 0``; the vehicle engine passes the *total*
deflection from the free position, so the static preload comes out of ``F(x)``.

Spring parameters, like leaf-spring bench data, are stated in the **compression-positive test
frame** of Fancher et al. (1980) and of the chapter's stepwise load tests: deflection
``d = -x`` (compression from the free position, m) and load ``P = -F`` (N, pushing). For the odd
laws (linear, cubic) the two frames give the same numbers; for the one-sided and hysteretic laws
the conversion is ``F(x) = -P(d = -x)``. Helper-leaf gaps and the bump-stop clearance are
compression travels from the free position; a rebound-stop clearance is an extension travel.

Models
------
* :class:`LinearSpring`: ``P = k d``.
* :class:`PolynomialSpring`: ``P = k1 d + k3 d^3`` (hardening, ``k3 >= 0``; the series spring of
  the Besinger damper model has the same form: Besinger, Cebon & Cole, Vehicle System
  Dynamics 24, 1995).
* :class:`ProgressiveSpring`: main leaf pack of rate ``k`` plus helper leaves ``j`` of rate
  ``k_j`` that engage after a compression gap ``g_j``: ``P = k d + sum_j k_j max(0, d - g_j)``
  (the usual piecewise-linear model of a two-stage truck leaf spring, e.g. Gillespie,
  *Fundamentals of Vehicle Dynamics*, SAE 1992, ch. 6; Cebon, *Handbook of Vehicle-Road
  Interaction*, Swets & Zeitlinger 1999, ch. 7).
* :class:`StopSpring`: a stiff one-sided element with a clearance: a bump stop pushes when
  ``d > clearance`` (``P = k (d - clearance)``), a rebound stop pulls when ``x > clearance``
  (``F = k (x - clearance)``).
* :class:`FancherLeafSpring`: the five-parameter hysteresis model of Fancher, Ervin, MacAdam &
  Winkler, *Measurement and representation of the mechanical properties of truck leaf springs*,
  SAE 800905 (1980), used in the source chapter (Yang, Chen & Li, *Dynamics of Vehicle-Road
  Coupled System*, Springer 2015, sec. 2.1.2) and described in Cebon (1999): linear loading
  (upper) and unloading (lower) envelopes ``P_u = k_upper d + f_upper``,
  ``P_l = k_lower d + f_lower``; between them the load decays exponentially, with the decay
  length ``beta``, towards the envelope of the current direction of motion. See its docstring
  and ``docs/theory/springs.md``.

Defaults (:data:`DEFAULT_LEAF_SPRING`) are representative of one rear leaf spring of a 6x4
truck's tandem (per axle and side), not a measured record: see ``docs/theory/springs.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from truckdyn.components import kinds, registry
from truckdyn.components.base import (
    NPAR,
    V_MAX,
    ElementBase,
    Linearization,
    memoryless_linearization,
    pack,
)
from truckdyn.components.registry import Param, register
from truckdyn.errors import InputError

#: Most helper leaves a :class:`ProgressiveSpring` can have (packed row: ``2 + 2 n <= NPAR``).
MAX_HELPERS = (NPAR - 2) // 2

_EMPTY = np.zeros(0)


# --------------------------------------------------------------------------- compiled kernels
# One signature for every element kernel: (p, e, x, v, s, o, ds) -> F (components/base.py).
@njit(cache=True, inline="always")
def linear_spring_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                            ds: np.ndarray) -> float:
    """Force of :class:`LinearSpring`, packed row ``[k]``: ``F = k x``."""
    return p[e, 0] * x


@njit(cache=True, inline="always")
def polynomial_spring_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray,
                                o: int, ds: np.ndarray) -> float:
    """Force of :class:`PolynomialSpring`, packed row ``[k1, k3]``: ``F = k1 x + k3 x^3``."""
    return x * (p[e, 0] + p[e, 1] * x * x)


@njit(cache=True, inline="always")
def progressive_spring_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray,
                                 o: int, ds: np.ndarray) -> float:
    """Force of :class:`ProgressiveSpring`, row ``[k, n, k_1, g_1, ..., k_n, g_n]``."""
    d = -x
    load = p[e, 0] * d
    n = int(p[e, 1])
    for j in range(n):
        u = d - p[e, 3 + 2 * j]
        if u > 0.0:
            load += p[e, 2 + 2 * j] * u
    return -load


@njit(cache=True, inline="always")
def stop_spring_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                          ds: np.ndarray) -> float:
    """Force of :class:`StopSpring`, row ``[k, clearance, side]`` (side +1 rebound, -1 bump)."""
    u = p[e, 2] * x - p[e, 1]
    if u > 0.0:
        return p[e, 2] * p[e, 0] * u
    return 0.0


@njit(cache=True, inline="always")
def fancher_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                      ds: np.ndarray) -> float:
    """Force and state rate of :class:`FancherLeafSpring` (element frame).

    Packed row ``[k_upper, f_upper, k_lower, f_lower, 1/beta, beta]``; state ``s[o + 0]`` is the
    element force ``F`` (N, tension positive). In the element frame the envelopes are
    ``F_u(x) = k_upper x - f_upper`` (approached while compressing, ``v < 0``) and
    ``F_l(x) = k_lower x - f_lower`` (while extending, ``v > 0``), and
    ``dF/dt = k_env v + (F_env(x) - F) |v| / beta``. No allocation, no division.
    """
    f = s[o + 0]
    if v < 0.0:
        ds[o + 0] = p[e, 0] * v - (p[e, 0] * x - p[e, 1] - f) * v * p[e, 4]
    elif v > 0.0:
        ds[o + 0] = p[e, 2] * v + (p[e, 2] * x - p[e, 3] - f) * v * p[e, 4]
    else:
        ds[o + 0] = 0.0
    return f


@njit(cache=True, inline="always")
def fancher_kernel(p: np.ndarray, x: float, v: float, s: np.ndarray, ds: np.ndarray) -> float:
    """Row form of :func:`fancher_kernel_at` (one packed row ``p``)."""
    return fancher_kernel_at(p.reshape((1, p.shape[0])), 0, x, v, s, 0, ds)


@njit(cache=True)
def fancher_path(p: np.ndarray, x: np.ndarray, f0: float, out: np.ndarray) -> None:
    """Exact force history of a Fancher spring along a piecewise-linear path ``x`` (element frame).

    On each sample interval the path is monotone, so the closed form of the state equation holds
    exactly: the distance to the envelope of the direction of motion decays by
    ``exp(-|dx| / beta)`` (a hold, ``dx = 0``, changes nothing). ``out[i]`` is the force at
    ``x[i]``; ``f0`` the force at ``x[0]``.
    """
    f = f0
    out[0] = f
    for i in range(x.shape[0] - 1):
        dx = x[i + 1] - x[i]
        if dx < 0.0:
            r = math.exp(dx * p[4])
            f = p[0] * x[i + 1] - p[1] + (f - (p[0] * x[i] - p[1])) * r
        elif dx > 0.0:
            r = math.exp(-dx * p[4])
            f = p[2] * x[i + 1] - p[3] + (f - (p[2] * x[i] - p[3])) * r
        out[i + 1] = f


@njit(cache=True)
def fancher_path_jac(p: np.ndarray, x: np.ndarray, f0: float, out: np.ndarray,
                     jac: np.ndarray) -> None:
    """:func:`fancher_path` plus the exact sensitivities of the force.

    ``jac[i, :]`` holds dF_i / d(k_upper, f_upper, k_lower, f_lower, beta, f0), propagated
    through the same closed-form recursion (forward sensitivity; no finite differences).
    """
    beta = p[5]
    f = f0
    j0 = 0.0
    j1 = 0.0
    j2 = 0.0
    j3 = 0.0
    j4 = 0.0
    j5 = 1.0
    out[0] = f
    jac[0, 0] = 0.0
    jac[0, 1] = 0.0
    jac[0, 2] = 0.0
    jac[0, 3] = 0.0
    jac[0, 4] = 0.0
    jac[0, 5] = 1.0
    for i in range(x.shape[0] - 1):
        x0 = x[i]
        x1 = x[i + 1]
        dx = x1 - x0
        if dx != 0.0:
            adx = abs(dx)
            r = math.exp(-adx * p[4])
            if dx < 0.0:
                e = f - (p[0] * x0 - p[1])
                f = p[0] * x1 - p[1] + e * r
                j0 = x1 + (j0 - x0) * r
                j1 = -1.0 + (j1 + 1.0) * r
                j2 = j2 * r
                j3 = j3 * r
            else:
                e = f - (p[2] * x0 - p[3])
                f = p[2] * x1 - p[3] + e * r
                j0 = j0 * r
                j1 = j1 * r
                j2 = x1 + (j2 - x0) * r
                j3 = -1.0 + (j3 + 1.0) * r
            j4 = j4 * r + e * r * adx / (beta * beta)
            j5 = j5 * r
        out[i + 1] = f
        jac[i + 1, 0] = j0
        jac[i + 1, 1] = j1
        jac[i + 1, 2] = j2
        jac[i + 1, 3] = j3
        jac[i + 1, 4] = j4
        jac[i + 1, 5] = j5


# --------------------------------------------------------------------------- helpers
def _num(name: str, value: Any, cls: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}: must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return v


def _positive(name: str, value: float, cls: str) -> None:
    if not value > 0.0:
        raise InputError(f"{name}: must be positive, got {value:g}")


def _nonneg(name: str, value: float, cls: str) -> None:
    if value < 0.0:
        raise InputError(f"{name}: must not be negative, got {value:g}")


def _set(obj: object, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


class _Memoryless(ElementBase):
    """Shared methods of the springs without internal state."""

    n_states: ClassVar[int] = 0

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        return memoryless_linearization(self.tangent(float(x)), 0.0)

    def tangent(self, x: float) -> float:
        """dF/dx (N/m) at deflection ``x`` (one-sided at a kink: the side of larger ``x``)."""
        raise NotImplementedError

    def static_force(self, x: float) -> float:
        """Force (N, tension positive) at rest at deflection ``x`` (extension positive)."""
        return self.force(x, 0.0, _EMPTY)  # type: ignore[attr-defined]

    def load(self, d: float | np.ndarray) -> float | np.ndarray:
        """Load ``P = -F(-d)`` (N, compression positive) at compression ``d`` (m); arrays too."""
        if np.ndim(d):
            return -self.force(-np.asarray(d, dtype=float), 0.0, _EMPTY)  # type: ignore
        return float(-self.force(-float(d), 0.0, _EMPTY))  # type: ignore[attr-defined]



# --------------------------------------------------------------------------- memoryless springs
@dataclass(frozen=True)
class LinearSpring(_Memoryless):
    """Linear spring ``F = k x`` (``P = k d``); ``k`` in N/m, positive."""

    k: float

    kind: ClassVar[int] = kinds.LINEAR_SPRING
    model: ClassVar[str] = "linear"

    def __post_init__(self) -> None:
        _set(self, "k", _num("k", self.k, "LinearSpring"))
        _positive("k", self.k, "LinearSpring")

    def packed(self) -> np.ndarray:
        return pack([self.k])

    def force(self, x: float, v: float = 0.0, s: np.ndarray | None = None) -> float:
        return self.k * x

    def tangent(self, x: float) -> float:
        return self.k

    def is_linear(self) -> bool:
        return True

    def params(self) -> dict[str, float]:
        return {"k": self.k}


@dataclass(frozen=True)
class PolynomialSpring(_Memoryless):
    """Cubic hardening spring ``P = k1 d + k3 d^3`` (odd, so also ``F = k1 x + k3 x^3``).

    ``k1`` (N/m) positive, ``k3`` (N/m^3) not negative (a softening cubic would lose its
    stiffness at large deflection). Source: the nonlinear spring ``Fk = k1 x + k2 x^3`` of the
    chapter's eq. 2.3 (Yang, Chen & Li 2015), also common for rubber bump stops and air springs.
    """

    k1: float
    k3: float = 0.0

    kind: ClassVar[int] = kinds.POLYNOMIAL_SPRING
    model: ClassVar[str] = "polynomial"

    def __post_init__(self) -> None:
        _set(self, "k1", _num("k1", self.k1, "PolynomialSpring"))
        _set(self, "k3", _num("k3", self.k3, "PolynomialSpring"))
        _positive("k1", self.k1, "PolynomialSpring")
        _nonneg("k3", self.k3, "PolynomialSpring")

    def packed(self) -> np.ndarray:
        return pack([self.k1, self.k3])

    def force(self, x: float, v: float = 0.0, s: np.ndarray | None = None) -> float:
        return self.k1 * x + self.k3 * x**3

    def tangent(self, x: float) -> float:
        return self.k1 + 3.0 * self.k3 * x * x

    def params(self) -> dict[str, float]:
        return {"k1": self.k1, "k3": self.k3}


@dataclass(frozen=True)
class ProgressiveSpring(_Memoryless):
    """Piecewise-linear progressive leaf spring: main rate plus helper leaves with gaps.

    ``P = k d + sum_j helper_k[j] * max(0, d - helper_gap[j])`` with ``d`` the compression from
    the free position (m). ``k`` and every ``helper_k`` in N/m (positive), every ``helper_gap``
    in m (compression travel at which that helper leaf starts to carry load, not negative); at
    most :data:`MAX_HELPERS` helpers. In extension (``d < 0``) only the main rate acts.
    """

    k: float
    helper_k: tuple[float, ...] = ()
    helper_gap: tuple[float, ...] = ()

    kind: ClassVar[int] = kinds.PROGRESSIVE_SPRING
    model: ClassVar[str] = "progressive"

    def __post_init__(self) -> None:
        cls = "ProgressiveSpring"
        _set(self, "k", _num("k", self.k, cls))
        _positive("k", self.k, cls)
        hk = self.helper_k
        hg = self.helper_gap
        if isinstance(hk, int | float) or isinstance(hg, int | float):
            raise InputError("helper_k, helper_gap: must be lists")
        hk = tuple(_num(f"helper_k[{i}]", v, cls) for i, v in enumerate(hk))
        hg = tuple(_num(f"helper_gap[{i}]", v, cls) for i, v in enumerate(hg))
        if len(hk) != len(hg):
            raise InputError(f"helper_gap: helper_k has {len(hk)} entries but helper_gap has "
                             f"{len(hg)}")
        if len(hk) > MAX_HELPERS:
            raise InputError(f"helper_k: at most {MAX_HELPERS} helper leaves, got {len(hk)}")
        for i, (kj, gj) in enumerate(zip(hk, hg, strict=True)):
            _positive(f"helper_k[{i}]", kj, cls)
            _nonneg(f"helper_gap[{i}]", gj, cls)
        _set(self, "helper_k", hk)
        _set(self, "helper_gap", hg)

    def packed(self) -> np.ndarray:
        vals = [self.k, float(len(self.helper_k))]
        for kj, gj in zip(self.helper_k, self.helper_gap, strict=True):
            vals += [kj, gj]
        return pack(vals)

    def force(self, x: float, v: float = 0.0, s: np.ndarray | None = None) -> float:
        d = -x  # a float or an array
        load = self.k * d
        for kj, gj in zip(self.helper_k, self.helper_gap, strict=True):
            load = load + kj * np.maximum(0.0, d - gj)
        return -load

    def tangent(self, x: float) -> float:
        d = -x
        return self.k + sum(kj for kj, gj in zip(self.helper_k, self.helper_gap, strict=True)
                            if d > gj)

    def params(self) -> dict[str, float]:
        out = {"k": self.k}
        for i, (kj, gj) in enumerate(zip(self.helper_k, self.helper_gap, strict=True), start=1):
            out[f"helper_k_{i}"] = kj
            out[f"helper_gap_{i}"] = gj
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "k": self.k, "helper_k": list(self.helper_k),
                "helper_gap": list(self.helper_gap)}


@dataclass(frozen=True)
class StopSpring(_Memoryless):
    """Bump or rebound stop: a stiff one-sided spring that engages after a clearance.

    ``side="bump"``: pushes in compression beyond the clearance, ``P = k (d - clearance)`` for
    ``d > clearance`` (i.e. ``F = k (x + clearance)`` for ``x < -clearance``), else zero.
    ``side="rebound"``: pulls in extension beyond the clearance, ``F = k (x - clearance)`` for
    ``x > clearance``. ``k`` in N/m (positive), ``clearance`` in m (not negative) measured from
    the free position of the spring it works with; a gap known at ride height is that gap plus
    (bump) or minus (rebound) the static deflection.
    """

    k: float
    clearance: float
    side: str = "bump"

    kind: ClassVar[int] = kinds.STOP_SPRING
    model: ClassVar[str] = "stop"

    def __post_init__(self) -> None:
        cls = "StopSpring"
        _set(self, "k", _num("k", self.k, cls))
        _set(self, "clearance", _num("clearance", self.clearance, cls))
        _positive("k", self.k, cls)
        _nonneg("clearance", self.clearance, cls)
        if self.side not in ("bump", "rebound"):
            raise InputError(f"side: must be 'bump' or 'rebound', got {self.side!r}")

    @property
    def _sign(self) -> float:
        return 1.0 if self.side == "rebound" else -1.0

    def packed(self) -> np.ndarray:
        return pack([self.k, self.clearance, self._sign])

    def force(self, x: float, v: float = 0.0, s: np.ndarray | None = None) -> float:
        if self.side == "bump":
            f = np.where(x < -self.clearance, self.k * (x + self.clearance), 0.0)
        else:
            f = np.where(x > self.clearance, self.k * (x - self.clearance), 0.0)
        return f if np.ndim(f) else float(f)

    def tangent(self, x: float) -> float:
        if self.side == "bump":
            return self.k if x < -self.clearance else 0.0
        return self.k if x >= self.clearance else 0.0

    def params(self) -> dict[str, float]:
        return {"k": self.k, "clearance": self.clearance}

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "k": self.k, "clearance": self.clearance,
                "side": self.side}


# --------------------------------------------------------------------------- Fancher leaf spring
@dataclass(frozen=True)
class FancherLeafSpring(ElementBase):
    """Fancher's hysteretic leaf spring: two linear envelopes and an exponential transition.

    Source: Fancher, Ervin, MacAdam & Winkler, SAE 800905 (1980), UMTRI measurements of heavy
    truck leaf springs; the model of the chapter's sec. 2.1.2 (Yang, Chen & Li 2015) and of
    Cebon, *Handbook of Vehicle-Road Interaction* (1999).

    Parameters (SI, **compression-positive test frame**: ``d`` compression from the free
    position in m, ``P`` load on the spring in N):

    * ``k_upper`` (N/m), ``f_upper`` (N): loading envelope ``P_u(d) = k_upper d + f_upper``;
    * ``k_lower`` (N/m), ``f_lower`` (N): unloading envelope ``P_l(d) = k_lower d + f_lower``;
    * ``beta`` (m): decay length of the transition between the envelopes.

    While loading (``d' > 0``) the load approaches the upper envelope, while unloading the lower
    one: ``dP/dt = k_env d' + (P_env(d) - P) |d'| / beta``. On a monotone stretch from
    ``(d0, P0)`` this integrates to ``P = P_env(d) + (P0 - P_env(d0)) exp(-|d - d0| / beta)``.
    Just after a reversal on an envelope the tangent rate is ``k + (P_u - P_l) / beta``: the
    high "friction" stiffness of small strokes; long strokes follow the envelopes. As
    ``beta -> 0`` the load switches to the other envelope at once (a Coulomb-like friction band);
    equal envelopes give an elastic spring without loss.

    Element frame (the engine's): ``F = -P``, ``x = -d``; the single internal state is the force
    ``F`` itself. Initial state at rest: :meth:`initial_state`.
    """

    k_upper: float
    f_upper: float
    k_lower: float
    f_lower: float
    beta: float

    kind: ClassVar[int] = kinds.FANCHER_LEAF
    n_states: ClassVar[int] = 1
    model: ClassVar[str] = "fancher"

    def __post_init__(self) -> None:
        cls = "FancherLeafSpring"
        for name in ("k_upper", "f_upper", "k_lower", "f_lower", "beta"):
            _set(self, name, _num(name, getattr(self, name), cls))
        _positive("k_upper", self.k_upper, cls)
        _positive("k_lower", self.k_lower, cls)
        _positive("beta", self.beta, cls)

    # ---- kernel data
    def packed(self) -> np.ndarray:
        return fancher_row(self.k_upper, self.f_upper, self.k_lower, self.f_lower, self.beta)

    # ---- envelopes (compression frame)
    def upper(self, d: float | np.ndarray) -> float | np.ndarray:
        """Loading envelope ``P_u(d)`` (N) at compression ``d`` (m)."""
        return self.k_upper * d + self.f_upper

    def lower(self, d: float | np.ndarray) -> float | np.ndarray:
        """Unloading envelope ``P_l(d)`` (N) at compression ``d`` (m)."""
        return self.k_lower * d + self.f_lower

    def band(self, d: float | np.ndarray) -> float | np.ndarray:
        """Width ``P_u - P_l`` (N) of the friction band at compression ``d``."""
        return (self.k_upper - self.k_lower) * d + (self.f_upper - self.f_lower)

    def envelope_crossing(self) -> float:
        """Compression (m) at which the envelopes cross (``nan`` if they are parallel).

        The model describes a hysteresis only where ``P_u > P_l``; keep tests and vehicles on
        that side of the crossing.
        """
        dk = self.k_upper - self.k_lower
        if dk == 0.0:
            return math.nan
        return -(self.f_upper - self.f_lower) / dk

    # ---- element API
    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        """State (the force ``F``, N) of the spring at deflection ``x``.

        At rest (``v == 0``) the load is ``P* = (P_u + P_l)/2 + beta (k_upper - k_lower)/2``
        (clipped to the band): the centre of the steady loop of vanishing amplitude, which is
        where small road vibration leaves a spring after loading, and the one state at which the
        loading and the unloading tangent stiffness agree, so the linearisation at static
        equilibrium does not depend on the direction of the perturbation (both equal
        :meth:`small_amplitude_stiffness`). A spring said to move (``v != 0``) starts on the
        envelope of its direction: the upper one when compressing (``v < 0``).
        """
        d = -float(x)
        if v < 0.0:
            load = self.upper(d)
        elif v > 0.0:
            load = self.lower(d)
        else:
            load = self.rest_load(d)
        return np.array([-float(load)])

    def rest_load(self, d: float) -> float:
        """Load ``P*`` (N) at rest at compression ``d`` (see :meth:`initial_state`)."""
        pu = self.k_upper * d + self.f_upper
        pl = self.k_lower * d + self.f_lower
        load = 0.5 * (pu + pl) + 0.5 * self.beta * (self.k_upper - self.k_lower)
        if pu >= pl:
            load = min(max(load, pl), pu)
        return load

    def force(self, x: float, v: float, s: np.ndarray) -> float:
        return float(s[0])

    def state_rate(self, x: float, v: float, s: np.ndarray) -> np.ndarray:
        """``dF/dt`` written in the compression frame (independently of the kernel's form)."""
        d, dd, load = -x, -v, -float(s[0])
        if dd > 0.0:
            dload = self.k_upper * dd + (self.upper(d) - load) * abs(dd) / self.beta
        elif dd < 0.0:
            dload = self.k_lower * dd + (self.lower(d) - load) * abs(dd) / self.beta
        else:
            dload = 0.0
        return np.array([-dload])

    def static_force(self, x: float) -> float:
        """Force (N, tension positive) at rest at deflection ``x``: ``-P*(-x)``."""
        return -self.rest_load(-float(x))

    def advance(self, x0: float, f0: float, x1: float) -> float:
        """Exact force at ``x1`` after a monotone move from ``x0`` with force ``f0`` (element
        frame)."""
        dx = x1 - x0
        if dx == 0.0:
            return f0
        if dx < 0.0:  # compression: upper envelope
            env0, env1 = self.k_upper * x0 - self.f_upper, self.k_upper * x1 - self.f_upper
        else:
            env0, env1 = self.k_lower * x0 - self.f_lower, self.k_lower * x1 - self.f_lower
        return env1 + (f0 - env0) * math.exp(-abs(dx) / self.beta)

    def small_amplitude_stiffness(self, d: float) -> float:
        """Secant rate (N/m) of a vanishingly small loop around compression ``d`` at rest:
        ``(k_upper + k_lower)/2 + (P_u - P_l)/(2 beta)``."""
        return 0.5 * (self.k_upper + self.k_lower) + 0.5 * float(self.band(d)) / self.beta

    def steady_loop(self, amplitude: float, d_mean: float) -> tuple[float, float, float]:
        """Closed-form steady loop of the cycle ``d_mean +- amplitude`` (compression frame).

        Returns ``(P_top, P_bottom, energy)``: the loads at the turning points ``d_mean +
        amplitude`` and ``d_mean - amplitude`` once the cycles repeat, and the energy dissipated
        per cycle (J), ``int (P_u - P_l) dd + beta (1 - r) (e_b - e_t)`` with
        ``r = exp(-2 amplitude / beta)``, ``e_b = P_bottom - P_u(bottom)``,
        ``e_t = P_top - P_l(top)`` (derivation in ``docs/theory/springs.md``).
        """
        a = float(amplitude)
        if not a > 0.0:
            raise InputError(f"steady_loop: amplitude must be positive, got {amplitude}")
        top, bot = d_mean + a, d_mean - a
        r = math.exp(-2.0 * a / self.beta)
        u = float(self.upper(top)) - r * float(self.upper(bot))
        low = float(self.lower(bot)) - r * float(self.lower(top))
        p_top = (u + r * low) / (1.0 - r * r)
        p_bot = low + r * p_top
        e_b = p_bot - float(self.upper(bot))
        e_t = p_top - float(self.lower(top))
        band_int = 2.0 * a * ((self.k_upper - self.k_lower) * d_mean
                              + self.f_upper - self.f_lower)
        energy = band_int + self.beta * (1.0 - r) * (e_b - e_t)
        return p_top, p_bot, energy

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Relaxation time ``beta / v_max`` (s) of the state at the deflection rate ``v_max``."""
        return self.beta / abs(v_max) if v_max else math.inf

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        """State ``F``: ``F' = k_env v + (F_env(x) - F) |v| / beta`` on the branch of ``v``
        (extension for ``v >= 0``; at rest both branches give the same ``d(F')/dv`` only at the
        rest state of :meth:`initial_state`)."""
        f = float(self.initial_state(x, 0.0)[0] if s is None else s[0])
        ib = 1.0 / self.beta
        if v < 0.0:
            k, env = self.k_upper, self.k_upper * x - self.f_upper
            sx, sv, sf = -k * v * ib, k - (env - f) * ib, v * ib
        else:
            k, env = self.k_lower, self.k_lower * x - self.f_lower
            sx, sv, sf = k * v * ib, k + (env - f) * ib, -v * ib
        return Linearization(0.0, 0.0, np.ones(1), np.array([sx]), np.array([sv]),
                             np.array([[sf]]))

    def params(self) -> dict[str, float]:
        return {"k_upper": self.k_upper, "f_upper": self.f_upper, "k_lower": self.k_lower,
                "f_lower": self.f_lower, "beta": self.beta}


def fancher_row(k_upper: float, f_upper: float, k_lower: float, f_lower: float,
                beta: float) -> np.ndarray:
    """Packed kernel row of a Fancher spring (``1/beta`` precomputed), without validation."""
    return pack([k_upper, f_upper, k_lower, f_lower, 1.0 / beta, beta])


Spring = LinearSpring | PolynomialSpring | ProgressiveSpring | StopSpring | FancherLeafSpring



def _sample_memoryless(rng: np.random.Generator, sp: Any) -> tuple[float, float, np.ndarray]:
    return rng.uniform(-0.12, 0.05), rng.uniform(-0.5, 0.5), np.zeros(0)


def _sample_fancher(rng: np.random.Generator, sp: Any) -> tuple[float, float, np.ndarray]:
    d = rng.uniform(0.01, 0.08)  # compression, inside the band
    load = sp.lower(d) + rng.uniform(0.0, 1.0) * sp.band(d)
    return -d, rng.uniform(-0.3, 0.3), np.array([-float(load)])


register(registry.ModelSpec(
    "spring", "linear", LinearSpring, linear_spring_kernel_at,
    (Param("k", "N/m", "stiffness"),), ("k",), "linear spring F = k x",
    examples=lambda: [LinearSpring(3.0e5)], sample=_sample_memoryless))
register(registry.ModelSpec(
    "spring", "polynomial", PolynomialSpring, polynomial_spring_kernel_at,
    (Param("k1", "N/m", "linear stiffness"), Param("k3", "N/m**3", "cubic stiffness, >= 0")),
    ("k1", "k3"), "cubic hardening spring P = k1 d + k3 d^3",
    examples=lambda: [PolynomialSpring(2.0e5, 4.0e7)], sample=_sample_memoryless))
register(registry.ModelSpec(
    "spring", "progressive", ProgressiveSpring, progressive_spring_kernel_at,
    (Param("k", "N/m", "main leaf pack rate"),
     Param("helper_k", "N/m", "rates of the helper leaves", "list"),
     Param("helper_gap", "m", "compression at which each helper leaf engages", "list")),
    ("k", "n", "k_1", "g_1", "..."),
    "main leaf pack plus helper leaves that engage after gaps",
    examples=lambda: [ProgressiveSpring(6.0e5, (4.0e5, 9.0e5), (0.03, 0.07))],
    sample=_sample_memoryless))
register(registry.ModelSpec(
    "spring", "stop", StopSpring, stop_spring_kernel_at,
    (Param("k", "N/m", "stop stiffness"),
     Param("clearance", "m", "travel from the free position before the stop engages"),
     Param("side", "", "bump (compression) or rebound (extension) stop", "choice",
           ("bump", "rebound"))),
    ("k", "clearance", "side"), "one-sided stiff stop after a clearance",
    examples=lambda: [StopSpring(5.0e6, 0.08, "bump"), StopSpring(5.0e6, 0.03, "rebound")],
    sample=_sample_memoryless))
register(registry.ModelSpec(
    "spring", "fancher", FancherLeafSpring, fancher_kernel_at,
    (Param("k_upper", "N/m", "loading envelope rate"),
     Param("f_upper", "N", "loading envelope load at zero compression"),
     Param("k_lower", "N/m", "unloading envelope rate"),
     Param("f_lower", "N", "unloading envelope load at zero compression"),
     Param("beta", "m", "decay length of the transition between the envelopes")),
    ("k_upper", "f_upper", "k_lower", "f_lower", "1/beta", "beta"),
    "Fancher hysteretic leaf spring (Fancher et al., SAE 800905, 1980)",
    examples=lambda: [FancherLeafSpring(1.05e6, 6.0e3, 0.95e6, -5.0e3, 6.0e-3)],
    sample=_sample_fancher))

#: spring models by their name in files (a view of the component registry)
SPRING_MODELS: dict[str, type] = {s.name: s.cls for s in registry.registered("spring")}

#: Representative rear leaf spring of a 6x4 truck's tandem, one spring per axle and side
#: (compression frame; see docs/theory/springs.md for where the numbers come from).
DEFAULT_LEAF_SPRING = FancherLeafSpring(k_upper=1.05e6, f_upper=6.0e3, k_lower=0.95e6,
                                        f_lower=-5.0e3, beta=6.0e-3)
#: Static load (N) on that spring in the laden truck (about 9.2 t per tandem axle).
DEFAULT_STATIC_LOAD = 40.0e3


def spring_from_dict(d: Mapping[str, Any], where: str = "") -> Spring:
    """Build a spring from a config mapping: ``model`` plus its parameters.

    Parameters are SI numbers or quantity strings (``"3e5 N/m"``, ``"20 mm"``), converted with
    :func:`truckdyn.units.to_si`; a ``meta`` key (written by ``FitResult.to_toml``) is ignored.
    Errors name ``where`` (default ``"spring"``) and the field, e.g. ``"rear.toml.beta: ..."``.
    The one parser of every component (:func:`truckdyn.components.registry.parse_component`).
    """
    return registry.parse_component(d, where or "spring", "spring",  # type: ignore
                                    other_families=False)


def spring_from_toml(path: str | Path) -> Spring:
    """Read a spring file (``model = "fancher"`` plus parameters), e.g. one written by a fit."""
    return registry.component_from_toml(path, "spring")  # type: ignore[no-any-return]


__all__ = [
    "DEFAULT_LEAF_SPRING",
    "DEFAULT_STATIC_LOAD",
    "MAX_HELPERS",
    "SPRING_MODELS",
    "FancherLeafSpring",
    "LinearSpring",
    "PolynomialSpring",
    "ProgressiveSpring",
    "Spring",
    "StopSpring",
    "fancher_kernel",
    "fancher_kernel_at",
    "fancher_path",
    "fancher_path_jac",
    "fancher_row",
    "linear_spring_kernel_at",
    "polynomial_spring_kernel_at",
    "progressive_spring_kernel_at",
    "spring_from_dict",
    "spring_from_toml",
    "stop_spring_kernel_at",
]
