"""Shock-absorber (damper) models: linear, bilinear, table, Besinger and Bouc-Wen.

Every model is a frozen dataclass implementing the force-element contract of
:mod:`truckdyn.components.base` (``kind``, ``n_states``, ``model``, :meth:`packed`,
:meth:`initial_state`, :meth:`force`, :meth:`state_rate`, :meth:`params`), plus
:meth:`to_dict` (the config form) and :meth:`time_constant` (the smallest internal time constant
in s, ``inf`` for memoryless models) so that integrators can choose their steps.

Conventions: deflection ``x`` in m and rate ``v`` in m/s are **extension positive** (rebound);
the force is in N, **tension positive**, so a dissipative damper has ``F v >= 0``. Dampers carry
no static force: apart from Bouc-Wen's optional elastic term they use ``v`` only.

Each model has a pure-Python reference (``force``/``state_rate``, written independently of the
kernels, e.g. with :func:`scipy.optimize.brentq` where a root is needed) and a compiled numba
kernel (``*_kernel(p, x, v, s, ds) -> F``) reading the packed parameter row. The kernels are
dispatched by :func:`truckdyn.components.kernels.element_eval` and must not allocate.

Sources: the Besinger model after F. H. Besinger, D. Cebon, D. J. Cole, "Damper models for heavy
vehicle ride dynamics", *Vehicle System Dynamics* 24 (1995) 35-64, in the form of Yang, Chen & Li,
*Dynamics of Vehicle-Road Coupled System* (Springer 2015), ch. 2, eqs. 2.3-2.5; Bouc-Wen after
R. Bouc (1967) and Y.-K. Wen, *J. Eng. Mech. Div. ASCE* 102 (1976) 249-263. The equations and
the series condition solved are derived in ``docs/theory/dampers.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from truckdyn.components import kinds as K
from truckdyn.components import registry
from truckdyn.components.base import (
    KERNEL_FASTMATH,
    LANES,
    NPAR,
    V_MAX,
    ElementBase,
    Linearization,
    memoryless_linearization,
    pack,
)
from truckdyn.components.lane_math import fma, sqrt_ieee
from truckdyn.components.registry import Param, register
from truckdyn.errors import InputError

#: Largest slope factor of the smooth asymmetric law: max |q (2 + q^2) / (1 + q^2)^(3/2)|,
#: reached at |q| = sqrt(2). Fc(v) = C(v) v is increasing iff c2 > G_MAX |c1|.
G_MAX = math.sqrt(32.0 / 27.0)
#: Largest ratio max(Ce, Cc) / min(Ce, Cc) for which the Besinger law is monotone.
MAX_DAMPING_RATIO = (G_MAX + 1.0) / (G_MAX - 1.0)
#: Largest number of points of a :class:`TableDamper` (packed row width 16 = 1 + 2 * 7 + 1).
TABLE_MAX_POINTS = (NPAR - 1) // 2


def _positive(name: str, value: float, allow_zero: bool = False) -> None:
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (math.isfinite(value) and ok):
        need = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name}: must be finite and {need}, got {value!r}")


def _as_floats(obj: Any, names: tuple[str, ...]) -> None:
    """Coerce dataclass fields to float (frozen: via object.__setattr__), InputError if not."""
    for name in names:
        val = getattr(obj, name)
        if val is None:
            continue
        if isinstance(val, bool) or not isinstance(val, int | float | np.floating | np.integer):
            raise InputError(f"{name}: expected a number, got {val!r}")
        object.__setattr__(obj, name, float(val))


class _DamperBase(ElementBase):
    """Shared helpers: ``params``, ``to_dict``, ``from_dict`` (through the registry)."""

    model: ClassVar[str]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "") -> Any:
        """Build from a config mapping (numbers in SI or strings with units)."""
        return registry.build_from_params(registry.get("damper", cls.model), d, where)


# --------------------------------------------------------------------------------------------
# Linear
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def linear_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                     ds: np.ndarray) -> float:
    """Compiled linear damper: ``F = c v`` (``p = [c]``)."""
    return p[e, 0] * v


@njit(cache=True, fastmath=False)
def linear_kernel(p: np.ndarray, x: float, v: float, s: np.ndarray, ds: np.ndarray) -> float:
    """Row form of :func:`linear_kernel_at` (one packed row ``p``)."""
    return linear_kernel_at(p.reshape((1, p.shape[0])), 0, x, v, s, 0, ds)


@dataclass(frozen=True)
class LinearDamper(_DamperBase):
    """Linear viscous damper ``F = c v`` (N, tension positive; ``c`` in N*s/m).

    The textbook baseline (e.g. Gillespie, *Fundamentals of Vehicle Dynamics*, 1992, ch. 5) and
    what the chapter calls the linearised suspension (Yang, Chen & Li 2015, sect. 2.1).
    """

    c: float

    kind: ClassVar[int] = K.LINEAR_DAMPER
    n_states: ClassVar[int] = 0
    model: ClassVar[str] = "linear"

    def __post_init__(self) -> None:
        _as_floats(self, ("c",))
        _positive("c", self.c)

    def packed(self) -> np.ndarray:
        return pack([self.c])

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        return np.zeros(0)

    def force(self, x: float, v: float, s: np.ndarray | None = None) -> float:
        return self.c * v

    def state_rate(self, x: float, v: float, s: np.ndarray | None = None) -> np.ndarray:
        return np.zeros(0)

    def static_force(self, v: np.ndarray | float) -> np.ndarray:
        """Force-velocity characteristic (vectorised)."""
        return self.c * np.asarray(v, dtype=float)

    def is_linear(self) -> bool:
        return True

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        return memoryless_linearization(0.0, self.c)

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Memoryless: ``inf``."""
        return math.inf


# --------------------------------------------------------------------------------------------
# Bilinear (asymmetric, optional blow-off)
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def bilinear_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                       ds: np.ndarray) -> float:
    """Compiled bilinear damper; ``p = [Cc, Ce, vbc, Cbc, vbe, Cbe, Cc*vbc, Ce*vbe]``."""
    if v >= 0.0:
        if v > p[e, 4]:
            return p[e, 7] + p[e, 5] * (v - p[e, 4])
        return p[e, 1] * v
    if -v > p[e, 2]:
        return -(p[e, 6] + p[e, 3] * (-v - p[e, 2]))
    return p[e, 0] * v


@njit(cache=True, fastmath=False)
def bilinear_kernel(p: np.ndarray, x: float, v: float, s: np.ndarray, ds: np.ndarray) -> float:
    """Row form of :func:`bilinear_kernel_at` (one packed row ``p``)."""
    return bilinear_kernel_at(p.reshape((1, p.shape[0])), 0, x, v, s, 0, ds)


@dataclass(frozen=True)
class BilinearDamper(_DamperBase):
    """Asymmetric piecewise-linear damper with optional blow-off in each direction.

    ``F = Ce v`` in rebound (``v > 0``) and ``F = Cc v`` in compression, both in N*s/m; above the
    blow-off speed ``vbe`` (rebound) the slope becomes ``Cbe``, beyond ``vbc`` (compression,
    a speed magnitude) ``Cbc`` - the valve-opening knee of a real damper (Dixon, *The Shock
    Absorber Handbook*, 2nd ed., Wiley 2007, ch. 5). Blow-off speeds default to ``inf`` (none),
    post-blow-off slopes default to the low-speed ones. It is the ``alpha -> 0`` limit of the
    Besinger law with ``vbe = vlim``, ``Cbe = Cb``.
    """

    Cc: float
    Ce: float
    vbc: float = math.inf
    Cbc: float | None = None
    vbe: float = math.inf
    Cbe: float | None = None

    kind: ClassVar[int] = K.BILINEAR_DAMPER
    n_states: ClassVar[int] = 0
    model: ClassVar[str] = "bilinear"

    def __post_init__(self) -> None:
        _as_floats(self, ("Cc", "Ce", "vbc", "Cbc", "vbe", "Cbe"))
        _positive("Cc", self.Cc)
        _positive("Ce", self.Ce)
        if self.Cbc is None:
            object.__setattr__(self, "Cbc", float(self.Cc))
        if self.Cbe is None:
            object.__setattr__(self, "Cbe", float(self.Ce))
        for name in ("vbc", "vbe"):
            val = getattr(self, name)
            if not (val > 0.0):
                raise InputError(f"{name}: must be > 0 (use inf for no blow-off), got {val!r}")
        _positive("Cbc", float(self.Cbc), allow_zero=True)  # type: ignore[arg-type]
        _positive("Cbe", float(self.Cbe), allow_zero=True)  # type: ignore[arg-type]

    def packed(self) -> np.ndarray:
        fbc = self.Cc * self.vbc if math.isfinite(self.vbc) else math.inf
        fbe = self.Ce * self.vbe if math.isfinite(self.vbe) else math.inf
        return pack([self.Cc, self.Ce, self.vbc, self.Cbc, self.vbe, self.Cbe, fbc, fbe])

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        return np.zeros(0)

    def force(self, x: float, v: float, s: np.ndarray | None = None) -> float:
        if v >= 0.0:
            if v > self.vbe:
                return self.Ce * self.vbe + self.Cbe * (v - self.vbe)  # type: ignore[operator]
            return self.Ce * v
        if -v > self.vbc:
            return -(self.Cc * self.vbc + self.Cbc * (-v - self.vbc))  # type: ignore[operator]
        return self.Cc * v

    def state_rate(self, x: float, v: float, s: np.ndarray | None = None) -> np.ndarray:
        return np.zeros(0)

    def static_force(self, v: np.ndarray | float) -> np.ndarray:
        """Force-velocity characteristic (vectorised)."""
        v = np.asarray(v, dtype=float)
        reb = np.where(v > self.vbe, self.Ce * np.minimum(self.vbe, np.abs(v))
                       + self.Cbe * (v - np.minimum(self.vbe, v)), self.Ce * v)
        av = -v
        com = np.where(av > self.vbc, -(self.Cc * np.minimum(self.vbc, np.abs(v))
                                        + self.Cbc * (av - np.minimum(self.vbc, av))), self.Cc * v)
        return np.where(v >= 0.0, reb, com)

    def slope(self, v: float) -> float:
        """dF/dv (N s/m) at ``v`` (the rebound side at ``v = 0``, the low-speed side at a knee)."""
        if v >= 0.0:
            return float(self.Cbe if v > self.vbe else self.Ce)  # type: ignore[arg-type]
        return float(self.Cbc if -v > self.vbc else self.Cc)  # type: ignore[arg-type]

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        return memoryless_linearization(0.0, self.slope(v))

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Memoryless: ``inf``."""
        return math.inf


# --------------------------------------------------------------------------------------------
# Table (monotone cubic interpolation)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _pchip_slope_at(p: np.ndarray, e: int, n: int, k: int) -> float:
    """Fritsch-Butland / Fritsch-Carlson slope at point ``k`` (as scipy's PchipInterpolator)."""
    ov = 1
    of = 1 + n
    if n == 2:
        return (p[e, of + 1] - p[e, of]) / (p[e, ov + 1] - p[e, ov])
    if k == 0 or k == n - 1:
        if k == 0:
            h0 = p[e, ov + 1] - p[e, ov]
            h1 = p[e, ov + 2] - p[e, ov + 1]
            m0 = (p[e, of + 1] - p[e, of]) / h0
            m1 = (p[e, of + 2] - p[e, of + 1]) / h1
        else:
            h0 = p[e, ov + n - 1] - p[e, ov + n - 2]
            h1 = p[e, ov + n - 2] - p[e, ov + n - 3]
            m0 = (p[e, of + n - 1] - p[e, of + n - 2]) / h0
            m1 = (p[e, of + n - 2] - p[e, of + n - 3]) / h1
        d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        if d * m0 <= 0.0:
            return 0.0
        if m0 * m1 <= 0.0 and abs(d) > 3.0 * abs(m0):
            return 3.0 * m0
        return d
    hm = p[e, ov + k] - p[e, ov + k - 1]
    hp = p[e, ov + k + 1] - p[e, ov + k]
    mm = (p[e, of + k] - p[e, of + k - 1]) / hm
    mp = (p[e, of + k + 1] - p[e, of + k]) / hp
    if mm * mp <= 0.0:
        return 0.0
    w1 = 2.0 * hp + hm
    w2 = hp + 2.0 * hm
    return (w1 + w2) / (w1 / mm + w2 / mp)


@njit(cache=True, fastmath=False)
def _pchip_slope(p: np.ndarray, n: int, k: int) -> float:
    """Row form of :func:`_pchip_slope_at` (one packed row ``p``)."""
    return _pchip_slope_at(p.reshape((1, p.shape[0])), 0, n, k)


@njit(cache=True)
def table_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                    ds: np.ndarray) -> float:
    """Compiled table damper; ``p = [n, v_0..v_(n-1), F_0..F_(n-1)]``.

    Monotone piecewise-cubic Hermite interpolation inside the table (slopes computed locally from
    the neighbouring points), linear extrapolation with the end slopes outside.
    """
    n = int(p[e, 0])
    ov = 1
    of = 1 + n
    if v <= p[e, ov]:
        return p[e, of] + _pchip_slope_at(p, e, n, 0) * (v - p[e, ov])
    if v >= p[e, ov + n - 1]:
        return p[e, of + n - 1] + _pchip_slope_at(p, e, n, n - 1) * (v - p[e, ov + n - 1])
    i = 0
    while v > p[e, ov + i + 1]:
        i += 1
    h = p[e, ov + i + 1] - p[e, ov + i]
    t = (v - p[e, ov + i]) / h
    d0 = _pchip_slope_at(p, e, n, i)
    d1 = _pchip_slope_at(p, e, n, i + 1)
    t2 = t * t
    t3 = t2 * t
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * p[e, of + i] + (t3 - 2.0 * t2 + t) * h * d0
            + (-2.0 * t3 + 3.0 * t2) * p[e, of + i + 1] + (t3 - t2) * h * d1)


@njit(cache=True, fastmath=False)
def table_kernel(p: np.ndarray, x: float, v: float, s: np.ndarray, ds: np.ndarray) -> float:
    """Row form of :func:`table_kernel_at` (one packed row ``p``)."""
    return table_kernel_at(p.reshape((1, p.shape[0])), 0, x, v, s, 0, ds)


@dataclass(frozen=True)
class TableDamper(_DamperBase):
    """Damper given by its force-velocity points, monotone cubic interpolation between them.

    ``velocities`` (m/s, strictly increasing) and ``forces`` (N, non-decreasing, ``F v >= 0``) are
    what a dyno's peak-force/peak-velocity test gives (QC/T 545-1999 velocity characteristic).
    Between points: the shape-preserving piecewise-cubic Hermite interpolant of Fritsch & Carlson,
    *SIAM J. Numer. Anal.* 17 (1980) 238-246, with the slopes of Fritsch & Butland (as scipy's
    ``PchipInterpolator``), so no overshoot and a monotone force; outside the table: linear
    extrapolation with the end slopes. The point ``(0, 0)`` is added when the table lacks
    ``v = 0`` (a damper has no force at rest). At most :data:`TABLE_MAX_POINTS` points (15, set by
    the packed-row width), including the added origin.
    """

    velocities: tuple[float, ...]
    forces: tuple[float, ...]

    kind: ClassVar[int] = K.TABLE_DAMPER
    n_states: ClassVar[int] = 0
    model: ClassVar[str] = "table"

    def __post_init__(self) -> None:
        try:
            v = [float(a) for a in self.velocities]
            f = [float(a) for a in self.forces]
        except (TypeError, ValueError):
            raise InputError("velocities, forces: expected lists of numbers") from None
        if len(v) != len(f):
            raise InputError(f"velocities, forces: lists of different lengths ({len(v)}, {len(f)})")
        if not all(math.isfinite(a) for a in v + f):
            raise InputError("velocities, forces: values must be finite")
        if 0.0 not in v:
            k = int(np.searchsorted(np.asarray(v), 0.0))
            v.insert(k, 0.0)
            f.insert(k, 0.0)
        if len(v) < 2:
            raise InputError("velocities: need at least one point besides v = 0")
        if len(v) > TABLE_MAX_POINTS:
            raise InputError(f"velocities: at most {TABLE_MAX_POINTS} points (including v = 0), "
                             f"got {len(v)}")
        for i in range(1, len(v)):
            if not v[i] > v[i - 1]:
                raise InputError(f"velocities[{i}]: velocities must be strictly increasing")
            if f[i] < f[i - 1]:
                raise InputError(f"forces[{i}]: forces must not decrease with velocity")
        for i, (a, b) in enumerate(zip(v, f, strict=True)):
            if a * b < 0.0 or (a == 0.0 and b != 0.0):
                raise InputError(f"forces[{i}]: force {b} at velocity {a} is not dissipative "
                                 "(need F v >= 0 and F = 0 at v = 0)")
        object.__setattr__(self, "velocities", tuple(v))
        object.__setattr__(self, "forces", tuple(f))

    def params(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for i, (a, b) in enumerate(zip(self.velocities, self.forces, strict=True)):
            out[f"v{i}"] = a
            out[f"F{i}"] = b
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "velocities": list(self.velocities),
                "forces": list(self.forces)}

    def packed(self) -> np.ndarray:
        n = len(self.velocities)
        return pack([float(n), *self.velocities, *self.forces])

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        return np.zeros(0)

    def static_force(self, v: np.ndarray | float) -> np.ndarray:
        """Force-velocity characteristic (vectorised), by scipy's PchipInterpolator."""
        from scipy.interpolate import PchipInterpolator

        vv = np.asarray(self.velocities)
        ff = np.asarray(self.forces)
        ip = PchipInterpolator(vv, ff, extrapolate=False)
        d = ip.derivative()
        d0, d1 = float(d(vv[0])), float(d(vv[-1]))
        v = np.asarray(v, dtype=float)
        out = ip(np.clip(v, vv[0], vv[-1]))
        out = np.where(v < vv[0], ff[0] + d0 * (v - vv[0]), out)
        return np.where(v > vv[-1], ff[-1] + d1 * (v - vv[-1]), out)

    def force(self, x: float, v: float, s: np.ndarray | None = None) -> float:
        return float(self.static_force(v))

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        """dF/dv of the interpolant (scipy's PchipInterpolator derivative), end slopes outside."""
        from scipy.interpolate import PchipInterpolator

        vv = np.asarray(self.velocities)
        ip = PchipInterpolator(vv, np.asarray(self.forces)).derivative()
        return memoryless_linearization(0.0, float(ip(min(max(v, vv[0]), vv[-1]))))

    def state_rate(self, x: float, v: float, s: np.ndarray | None = None) -> np.ndarray:
        return np.zeros(0)

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Memoryless: ``inf``."""
        return math.inf


# --------------------------------------------------------------------------------------------
# Besinger
# --------------------------------------------------------------------------------------------

# Packed row of the Besinger damper.
_B_CC, _B_CE, _B_CB, _B_VLIM, _B_ALPHA, _B_IALPHA, _B_C1, _B_C2 = range(8)
_B_K1, _B_K2, _B_FHI, _B_FLO, _B_ICB, _B_CMIN, _B_CMAX = range(8, 15)
#: most iterations of the inverse damper law (it mostly ends after one or two)
BESINGER_MAXIT = 60


@njit(cache=True, inline="always")
def besinger_fc_at(p: np.ndarray, e: int, v: float) -> float:
    """Static damper law Fc(v) (eq. 2.4) from the packed row."""
    if v >= p[e, _B_VLIM]:
        return p[e, _B_FHI] + p[e, _B_CB] * (v - p[e, _B_VLIM])
    q = v * p[e, _B_IALPHA]
    r = 1.0 / math.sqrt(1.0 + q * q)
    return v * (p[e, _B_C1] * q * r + p[e, _B_C2])


@njit(cache=True, fastmath=False)
def besinger_fc(p: np.ndarray, v: float) -> float:
    """Row form of :func:`besinger_fc_at` (one packed row ``p``)."""
    return besinger_fc_at(p.reshape((1, p.shape[0])), 0, v)


@njit(cache=True, inline="always")
def besinger_fc_slope_at(p: np.ndarray, e: int, v: float) -> float:
    """dFc/dv (the left slope at ``vlim``)."""
    if v >= p[e, _B_VLIM]:
        return p[e, _B_CB]
    q = v * p[e, _B_IALPHA]
    r = 1.0 / math.sqrt(1.0 + q * q)
    return p[e, _B_C2] + p[e, _B_C1] * q * (2.0 + q * q) * r * r * r


@njit(cache=True, fastmath=False)
def besinger_fc_slope(p: np.ndarray, v: float) -> float:
    """Row form of :func:`besinger_fc_slope_at` (one packed row ``p``)."""
    return besinger_fc_slope_at(p.reshape((1, p.shape[0])), 0, v)


@njit(cache=True, inline="always")
def _besinger_start_at(p: np.ndarray, e: int, f: float) -> tuple[float, float, float, float]:
    """The start ``(v, lo, hi, tol)`` of :func:`besinger_vd_at`'s iteration below the knee
    force: the closed-form guess inside the bracket, the bracket and the step tolerance."""
    alpha = p[e, _B_ALPHA]
    c1 = p[e, _B_C1]
    c2 = p[e, _B_C2]
    phi = f * p[e, _B_IALPHA]
    if f >= 0.0:
        sg = 1.0
        cs = p[e, _B_CE]
        lo = f / p[e, _B_CMAX]
        hi = min(f / p[e, _B_CMIN], p[e, _B_VLIM])
    else:
        sg = -1.0
        cs = p[e, _B_CC]
        lo = f / p[e, _B_CMIN]
        hi = f / p[e, _B_CMAX]
    d = fma(4.0 * c1, phi, c2 * c2)
    q = 2.0 * phi / (c2 + sqrt_ieee(d)) if d > 0.0 else phi / c2
    if abs(q) > 1.0:
        d2 = fma(phi, phi, 2.0 * sg * c1 * cs)
        if d2 > 0.0:
            q = sg * (abs(phi) + sqrt_ieee(d2)) / (2.0 * cs)
    v = q * alpha
    if not (lo <= v <= hi):
        v = 0.5 * (lo + hi)
    return v, lo, hi, 3e-6 * (abs(v) + alpha)


@njit(cache=True, inline="always")
def _besinger_halley_at(p: np.ndarray, e: int, f: float, v: float, lo: float, hi: float
                        ) -> tuple[float, float, float, bool]:
    """One safeguarded Halley step of :func:`besinger_vd_at` from ``v``: ``(vn, lo, hi,
    exact)``, the bracket narrowed by the residual's sign; ``exact`` when ``Fc(v) = f``
    holds exactly (``v`` is then the answer)."""
    ia = p[e, _B_IALPHA]
    c1 = p[e, _B_C1]
    c2 = p[e, _B_C2]
    q = v * ia
    r = 1.0 / sqrt_ieee(fma(q, q, 1.0))
    t = q * r
    res = fma(v, fma(c1, t, c2), -f)
    if res > 0.0:
        hi = min(hi, v)
    else:
        lo = max(lo, v)
    r2 = r * r
    g1 = fma(c1 * t, 1.0 + r2, c2)
    g2 = c1 * r2 * r * fma(r2, fma(-2.0 * q, q, 1.0), 1.0) * ia
    den = fma(2.0 * g1, g1, -(res * g2))
    if den > 0.0:
        vn = v - 2.0 * res * g1 / den
    else:
        vn = v - res / g1
    if not (lo <= vn <= hi):
        vn = 0.5 * (lo + hi)
    return vn, lo, hi, res == 0.0


@njit(cache=True, fastmath=KERNEL_FASTMATH)
def besinger_vd_at(p: np.ndarray, e: int, f: float) -> float:
    """Damper-element speed ``v_d`` with ``Fc(v_d) = f``: the inverse of the damper law.

    Above the knee force ``Ce vlim`` the inverse is closed-form; between the two one-sided limits
    of ``Fc`` at ``vlim`` it is ``vlim``; below, an iteration on ``Fc(v) = f`` from a
    closed-form guess (the quadratic small-``|v|/alpha`` expansion, or the hyperbolic
    large-``|v|/alpha`` asymptote when the first lies beyond ``|v| = alpha``), safeguarded by the
    bracket ``f/Cmax <= v <= f/Cmin`` (bisection if a step leaves it).

    The iteration is Halley's (third order): with ``g(v) = Fc(v) - f``, the step is
    ``-2 g g' / (2 g'^2 - g g'')``, which costs what a Newton step costs here (one square root
    and two divisions; ``g'`` and ``g''`` reuse them) and needs one iteration less: from the
    closed-form guess it mostly ends after one or two. With ``q = v / alpha`` and
    ``r = (1 + q^2)^-1/2``: ``g' = c2 + c1 t (1 + r^2)``, ``t = q r``, and
    ``g'' = c1 r^3 (1 + r^2 (1 - 2 q^2)) / alpha``. If the Halley denominator is not positive
    the Newton step is taken. The iteration stops when a step is below
    ``3e-6 (|v| + alpha)``, after which (cubic convergence) the error is below about ``1e-15``
    relative. No allocation. The start and the step are the functions
    :func:`besinger_lanes_at` runs across lanes, so both give the same bits.
    """
    if f >= p[e, _B_FHI]:
        return fma(f - p[e, _B_FHI], p[e, _B_ICB], p[e, _B_VLIM])
    if f >= p[e, _B_FLO]:
        return p[e, _B_VLIM]
    v, lo, hi, tol = _besinger_start_at(p, e, f)
    for _ in range(BESINGER_MAXIT):
        vn, lo, hi, exact = _besinger_halley_at(p, e, f, v, lo, hi)
        if exact:
            return v
        if abs(vn - v) <= tol:
            return vn
        v = vn
    return v


@njit(cache=True, fastmath=False)
def besinger_vd(p: np.ndarray, f: float) -> float:
    """Row form of :func:`besinger_vd_at` (one packed row ``p``)."""
    return besinger_vd_at(p.reshape((1, p.shape[0])), 0, f)


@njit(cache=True, inline="always")
def besinger_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                       ds: np.ndarray) -> float:
    """Compiled Besinger damper: state ``s[o + 0] = y`` (series-spring extension, m).

    ``F = k1 y + k2 y^3``; ``dy/dt = v - v_d`` with ``Fc(v_d) = F`` (:func:`besinger_vd`).
    """
    y = s[o + 0]
    f = y * fma(p[e, _B_K2] * y, y, p[e, _B_K1])
    ds[o + 0] = v - besinger_vd_at(p, e, f)
    return f


@njit(cache=True, inline="always")
def besinger_lanes_at(p: np.ndarray, e: int, X: np.ndarray, V: np.ndarray, S: np.ndarray,
                      o: int, DS: np.ndarray, F: np.ndarray, W: np.ndarray) -> None:
    """:func:`besinger_kernel_at` for the :data:`~truckdyn.components.base.LANES` lanes of a
    batch (:mod:`truckdyn.solve.lanes`): element ``e``'s deflection and rate of lane ``l`` in
    ``X[e, l]``, ``V[e, l]``, its state in ``S[l, o]``, its rate into ``DS[l, o]``, its force
    into ``F[e, l]``; ``W`` is a scratch row of :data:`~truckdyn.components.base.LANE_SCRATCH`
    (a flat row: the compiler then sees that its parts are apart). The states come into it and
    the forces out of it in loops of their own: inside the engine the compiler did not take
    the vector path of a loop that reads the strided rows of ``S`` or writes ``F`` beside
    ``W`` (its run-time overlap checks).

    The same arithmetic as :func:`besinger_vd_at` (its start and Halley step), arranged so that
    a compiler can run the lanes side by side in vector registers: every lane's start, then
    each iteration for all lanes at once with the lanes that have converged (or need none:
    above the knee, on the plateau) masked, until none is left. Each lane takes the steps its
    single run takes, so the bits are the same.
    """
    fhi = p[e, _B_FHI]
    flo = p[e, _B_FLO]
    vlim = p[e, _B_VLIM]
    icb = p[e, _B_ICB]
    k1 = p[e, _B_K1]
    k2 = p[e, _B_K2]
    for l in range(LANES):  # the states into the scratch row (see the docstring)
        W[6 * LANES + l] = S[l, o]
    nact = 0
    for l in range(LANES):
        y = W[6 * LANES + l]
        f = y * fma(k2 * y, y, k1)
        W[7 * LANES + l] = f
        v, lo, hi, tol = _besinger_start_at(p, e, f)
        top = f >= fhi
        act = not top and not f >= flo
        W[l] = fma(f - fhi, icb, vlim) if top else vlim
        W[1 * LANES + l] = v
        W[2 * LANES + l] = lo
        W[3 * LANES + l] = hi
        W[4 * LANES + l] = tol
        W[5 * LANES + l] = 1.0 if act else 0.0
        nact += 1 if act else 0
    for _ in range(BESINGER_MAXIT):
        if nact == 0:
            break
        nact = 0
        for l in range(LANES):
            a = W[5 * LANES + l] != 0.0
            v = W[1 * LANES + l]
            vn, lo, hi, exact = _besinger_halley_at(p, e, W[7 * LANES + l], v,
                                                    W[2 * LANES + l], W[3 * LANES + l])
            done = exact or abs(vn - v) <= W[4 * LANES + l]
            go = a and not done
            W[l] = (v if exact else vn) if (a and done) else W[l]
            W[1 * LANES + l] = vn if go else v
            W[2 * LANES + l] = lo if a else W[2 * LANES + l]
            W[3 * LANES + l] = hi if a else W[3 * LANES + l]
            W[5 * LANES + l] = 1.0 if go else 0.0
            nact += 1 if go else 0
    for l in range(LANES):
        # a lane still going after the last iteration takes its last step
        vd = W[1 * LANES + l] if W[5 * LANES + l] != 0.0 else W[l]
        DS[l, o] = V[e, l] - vd
        F[e, l] = W[7 * LANES + l]


@njit(cache=True, fastmath=False)
def besinger_kernel(p: np.ndarray, x: float, v: float, s: np.ndarray, ds: np.ndarray) -> float:
    """Row form of :func:`besinger_kernel_at` (one packed row ``p``)."""
    return besinger_kernel_at(p.reshape((1, p.shape[0])), 0, x, v, s, 0, ds)


@njit(cache=True, fastmath=False)
def _sdirk_stage(p: np.ndarray, a: float, hg: float, vs: float, w0: float) -> float:
    """Solve ``Fc(w) = Fk(a + hg (vs - w))`` for ``w`` (strictly increasing residual)."""
    k1 = p[_B_K1]
    k2 = p[_B_K2]
    lo = -np.inf
    hi = np.inf
    w = w0
    scale = p[_B_ALPHA] + abs(vs)
    for _ in range(100):
        y = a + hg * (vs - w)
        r = besinger_fc(p, w) - y * (k1 + k2 * y * y)
        if r == 0.0:
            return w
        if r > 0.0:
            hi = min(hi, w)
        else:
            lo = max(lo, w)
        dr = besinger_fc_slope(p, w) + hg * (k1 + 3.0 * k2 * y * y)
        wn = w - r / dr
        if not (lo < wn < hi):
            if math.isfinite(lo) and math.isfinite(hi):
                wn = 0.5 * (lo + hi)
        if abs(wn - w) <= 1e-13 * (abs(w) + scale):
            return wn
        w = wn
    return w


@njit(cache=True)
def besinger_drive_implicit(p: np.ndarray, t: np.ndarray, v: np.ndarray, y0: float, nsub: int,
                            f_out: np.ndarray, y_out: np.ndarray) -> None:
    """Drive a Besinger damper along the piston speed ``v(t)`` with an L-stable implicit scheme.

    Two-stage, second-order, stiffly accurate SDIRK (Alexander 1977, ``gamma = 1 - 1/sqrt 2``)
    on ``dy/dt = v - v_d(Fk(y))``, ``nsub`` steps per sample interval with ``v`` linear inside
    the interval. Each stage equation is solved for the damper speed ``w`` from
    ``Fc(w) = Fk(a + h gamma (v - w))``, a strictly increasing function of ``w`` (no inversion of
    the damper law needed). L-stability makes it exact in the rigid limit ``k1 -> inf``, where
    the explicit RK4 of :mod:`truckdyn.rig.drive` would need ``h < 2.8 tau``.
    """
    g = 1.0 - 1.0 / math.sqrt(2.0)
    n = t.shape[0]
    y = y0
    w = v[0]
    f_out[0] = y * (p[_B_K1] + p[_B_K2] * y * y)
    y_out[0] = y
    for i in range(n - 1):
        h = (t[i + 1] - t[i]) / nsub
        dv = (v[i + 1] - v[i]) / nsub
        for m in range(nsub):
            va = v[i] + m * dv
            v1 = va + g * dv
            w = _sdirk_stage(p, y, h * g, v1, w)
            k1 = v1 - w
            a = y + h * (1.0 - g) * k1
            v2 = va + dv
            w = _sdirk_stage(p, a, h * g, v2, w)
            y = a + h * g * (v2 - w)
        f_out[i + 1] = y * (p[_B_K1] + p[_B_K2] * y * y)
        y_out[i + 1] = y


@dataclass(frozen=True)
class BesingerDamper(_DamperBase):
    """Besinger damper: a nonlinear spring in series with a nonlinear asymmetric damper.

    After Besinger, Cebon & Cole, *Vehicle System Dynamics* 24 (1995), in the form of Yang, Chen &
    Li (2015), ch. 2, eqs. 2.3-2.5. With ``y`` the series-spring extension (the internal state, m)
    and ``v_d`` the speed of the damper element (m/s, extension positive):

    * spring (eq. 2.3): ``F = Fk(y) = k1 y + k2 y^3``;
    * damper (eq. 2.4): ``Fc(v) = C(v) v`` for ``v < vlim`` with the smooth asymmetric damping
      function ``C(v) = c1 (v/alpha)/sqrt(1 + (v/alpha)^2) + c2``, ``c1 = (Ce - Cc)/2``,
      ``c2 = (Ce + Cc)/2`` (so ``C -> Cc`` in compression, ``Ce`` in rebound); for ``v >= vlim``
      the saturated (blow-off) branch ``Fc = Ce vlim + Cb (v - vlim)``;
    * series condition (the exact form of eq. 2.5): ``Fk(y) = Fc(v_d)`` and ``v = dy/dt + v_d``,
      i.e. ``dy/dt = v - Fc^-1(Fk(y))``. ``Fc`` is increasing when
      ``max(Ce, Cc)/min(Ce, Cc) < 23.5`` (checked), so its inverse exists and is unique; it has a
      flat part at ``vlim``, where ``Fc`` jumps by ``(Ce - C(vlim)) vlim``.

    Parameters (SI): ``Cc``, ``Ce``, ``Cb`` in N*s/m (compression, low-speed rebound, high-speed
    rebound damping), ``vlim`` in m/s (rebound knee speed), ``alpha`` in m/s (compression-rebound
    transition speed), ``k1`` in N/m and ``k2`` in N/m^3 (series stiffness, ``k2 >= 0``).
    Limits: ``k1 -> inf`` gives the static law ``F = Fc(v)``; ``alpha -> 0`` gives the bilinear
    law ``Cc``/``Ce`` with blow-off (:class:`BilinearDamper`).
    """

    Cc: float
    Ce: float
    Cb: float
    vlim: float
    alpha: float
    k1: float
    k2: float = 0.0

    kind: ClassVar[int] = K.BESINGER_DAMPER
    n_states: ClassVar[int] = 1
    model: ClassVar[str] = "besinger"

    def __post_init__(self) -> None:
        _as_floats(self, ("Cc", "Ce", "Cb", "vlim", "alpha", "k1", "k2"))
        for name in ("Cc", "Ce", "Cb", "vlim", "alpha", "k1"):
            _positive(name, float(getattr(self, name)))
        _positive("k2", float(self.k2), allow_zero=True)
        ratio = max(self.Ce, self.Cc) / min(self.Ce, self.Cc)
        if ratio >= MAX_DAMPING_RATIO:
            raise InputError(f"Ce, Cc: ratio {ratio:.3g} makes the damper law non-monotone "
                             f"(must be < {MAX_DAMPING_RATIO:.4g})")

    @property
    def c1(self) -> float:
        """``(Ce - Cc)/2`` in N*s/m."""
        return 0.5 * (self.Ce - self.Cc)

    @property
    def c2(self) -> float:
        """``(Ce + Cc)/2`` in N*s/m."""
        return 0.5 * (self.Ce + self.Cc)

    def packed(self) -> np.ndarray:
        c1, c2 = self.c1, self.c2
        q = self.vlim / self.alpha
        flo = self.vlim * (c1 * q / math.sqrt(1.0 + q * q) + c2)
        return pack([self.Cc, self.Ce, self.Cb, self.vlim, self.alpha, 1.0 / self.alpha, c1, c2,
                     self.k1, self.k2, self.Ce * self.vlim, flo, 1.0 / self.Cb,
                     min(self.Cc, self.Ce), max(self.Cc, self.Ce)])

    # --- the static law, vectorised (also the pure-Python reference) ---
    def damping_function(self, v: np.ndarray | float) -> np.ndarray:
        """``C(v)`` of eq. 2.4 (N*s/m), the smooth part, for any ``v``."""
        q = np.asarray(v, dtype=float) / self.alpha
        return self.c1 * q / np.sqrt(1.0 + q * q) + self.c2

    def static_force(self, v: np.ndarray | float) -> np.ndarray:
        """Damper law ``Fc(v)`` of eq. 2.4 (N), vectorised."""
        v = np.asarray(v, dtype=float)
        low = self.damping_function(v) * v
        high = self.Ce * self.vlim + self.Cb * (v - self.vlim)
        return np.where(v < self.vlim, low, high)

    def spring_force(self, y: np.ndarray | float) -> np.ndarray:
        """Series-spring force ``k1 y + k2 y^3`` (N)."""
        y = np.asarray(y, dtype=float)
        return y * (self.k1 + self.k2 * y * y)

    def _fc(self, v: float) -> float:
        if v >= self.vlim:
            return self.Ce * self.vlim + self.Cb * (v - self.vlim)
        q = v / self.alpha
        return v * (self.c1 * q / math.sqrt(1.0 + q * q) + self.c2)

    def damper_speed(self, f: float) -> float:
        """Reference inverse of the damper law, by bracketing + Brent's method (scipy)."""
        from scipy.optimize import brentq

        fhi = self.Ce * self.vlim
        if f >= fhi:
            return self.vlim + (f - fhi) / self.Cb
        if f >= self._fc(self.vlim * (1.0 - 1e-15)):
            return self.vlim
        cmin, cmax = min(self.Cc, self.Ce), max(self.Cc, self.Ce)
        if f == 0.0:
            return 0.0
        a, b = (f / cmax, min(f / cmin, self.vlim)) if f > 0 else (f / cmin, f / cmax)
        a, b = a - 1e-12 * abs(a), b + 1e-12 * abs(b)
        b = min(b, self.vlim * (1.0 - 1e-15))
        return float(brentq(lambda u: self._fc(u) - f, a, b, xtol=1e-15, rtol=1e-15,
                            maxiter=200))

    def spring_deflection(self, f: float) -> float:
        """Inverse of the spring law ``k1 y + k2 y^3 = f`` (``k2 >= 0``: unique).

        ``f / k1`` when ``k2 = 0``; otherwise Newton's method from ``y0 = f / k1``: the law is
        odd and convex for ``y > 0``, so ``|y0|`` lies above the root and the iterates fall to
        it monotonically (quadratic convergence; no bracket needed, no scipy import at every
        model's assembly)."""
        f = float(f)
        if f == 0.0 or self.k2 == 0.0:
            return f / self.k1
        a = abs(f)
        y = a / self.k1
        for _ in range(200):
            step = (y * (self.k1 + self.k2 * y * y) - a) / (self.k1 + 3.0 * self.k2 * y * y)
            y -= step
            if step <= 4e-16 * y:
                break
        return math.copysign(y, f)

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        """Quasi-static state: the spring carries the damper force at piston speed ``v``."""
        return np.array([self.spring_deflection(float(self._fc(v)))])

    def force(self, x: float, v: float, s: np.ndarray) -> float:
        y = float(s[0])
        return y * (self.k1 + self.k2 * y * y)

    def state_rate(self, x: float, v: float, s: np.ndarray) -> np.ndarray:
        return np.array([v - self.damper_speed(self.force(x, v, s))])

    def min_slope(self) -> float:
        """Smallest ``dFc/dv`` over all speeds (N*s/m): ``min(c2 - G_MAX |c1|, Cb)``."""
        return min(self.c2 - G_MAX * abs(self.c1), self.Cb)

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Smallest relaxation time (s) of the series spring for damper speeds ``|v_d| <= v_max``.

        Linearising ``dy/dt = v - Fc^-1(Fk(y))`` gives the time constant ``Fc'(v_d) / Fk'(y)``;
        the bound uses the smallest slope of the damper law and the largest spring stiffness at
        the largest force in the range.
        """
        fmax = max(abs(self._fc(-v_max)), abs(self._fc(v_max)))
        ymax = self.spring_deflection(fmax)
        return self.min_slope() / (self.k1 + 3.0 * self.k2 * ymax * ymax)

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        """Series spring-damper: ``F = Fk(y)``, ``y' = v - Fc^-1(Fk(y))``; so ``F_y = Fk'(y)``,
        ``d(y')/dv = 1`` and ``d(y')/dy = -Fk'(y) / Fc'(v_d)`` at the damper speed ``v_d``."""
        if s is None:
            s = self.initial_state(x, v)
        y = float(s[0])
        fk1 = self.k1 + 3.0 * self.k2 * y * y
        vd = self.damper_speed(self.force(x, v, s))
        if vd >= self.vlim:
            slope = self.Cb
        else:
            q = vd / self.alpha
            slope = self.c2 + self.c1 * q * (2.0 + q * q) / (1.0 + q * q) ** 1.5
        return Linearization(0.0, 0.0, np.array([fk1]), np.zeros(1), np.ones(1),
                             np.array([[-fk1 / slope]]))


# --------------------------------------------------------------------------------------------
# Bouc-Wen
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def bouc_wen_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                       ds: np.ndarray) -> float:
    """Compiled Bouc-Wen damper; ``p = [c0, a k, (1-a) k, A, beta, gamma, n]``, ``s[o + 0] = z``."""
    z = s[o + 0]
    az = abs(z)
    n = p[e, 6]
    if n == 1.0:
        zn1 = 1.0
    elif n == 2.0:
        zn1 = az
    else:
        zn1 = az ** (n - 1.0)
    ds[o + 0] = p[e, 3] * v - p[e, 4] * abs(v) * zn1 * z - p[e, 5] * v * zn1 * az
    return p[e, 0] * v + p[e, 1] * x + p[e, 2] * z


@njit(cache=True, fastmath=False)
def bouc_wen_kernel(p: np.ndarray, x: float, v: float, s: np.ndarray, ds: np.ndarray) -> float:
    """Row form of :func:`bouc_wen_kernel_at` (one packed row ``p``)."""
    return bouc_wen_kernel_at(p.reshape((1, p.shape[0])), 0, x, v, s, 0, ds)


#: the largest Bouc-Wen exponent accepted (a larger one only sharpens the elastic-plastic
#: corner; n = 1e9 made a run that never ended)
BOUC_WEN_MAX_N = 100.0

@dataclass(frozen=True)
class BoucWenDamper(_DamperBase):
    """Bouc-Wen hysteretic element with a parallel viscous term.

    After Bouc (1967) and Wen (1976); the damper form of Spencer et al., *J. Eng. Mech.* 123
    (1997) 230-238 without the MR parts: ``F = c0 v + a k x + (1 - a) k z`` and
    ``dz/dt = A v - beta |v| |z|^(n-1) z - gamma v |z|^n``, ``z`` in m. Units: ``c0`` N*s/m,
    ``k`` N/m, ``a`` and ``A`` dimensionless, ``beta`` and ``gamma`` in m^-n, ``n >= 1``. Under
    monotone loading ``|z|`` tends to ``(A/(beta + gamma))^(1/n)``. Dissipative (a positive loop
    area) for ``beta >= |gamma|``, checked. ``x`` is the deflection from the free position.
    """

    k: float
    beta: float
    gamma: float
    c0: float = 0.0
    a: float = 0.0
    A: float = 1.0
    n: float = 1.0

    kind: ClassVar[int] = K.BOUC_WEN
    n_states: ClassVar[int] = 1
    model: ClassVar[str] = "bouc_wen"

    def __post_init__(self) -> None:
        _as_floats(self, ("k", "beta", "gamma", "c0", "a", "A", "n"))
        _positive("k", self.k)
        _positive("c0", self.c0, allow_zero=True)
        _positive("A", self.A)
        if not (math.isfinite(self.a) and 0.0 <= self.a < 1.0):
            raise InputError(f"a: must be in [0, 1), got {self.a!r}")
        if not (math.isfinite(self.n) and 1.0 <= self.n <= BOUC_WEN_MAX_N):
            raise InputError(f"n: must be between 1 and {BOUC_WEN_MAX_N:g} (a larger n only "
                             f"sharpens the elastic-plastic corner further), got {self.n!r}")
        if not (math.isfinite(self.beta) and math.isfinite(self.gamma)):
            raise InputError("beta, gamma: must be finite")
        if not (self.beta + self.gamma > 0.0 and self.beta >= abs(self.gamma)):
            raise InputError(f"beta, gamma: need beta + gamma > 0 and beta >= |gamma| "
                             f"(got {self.beta!r}, {self.gamma!r})")

    @property
    def z_max(self) -> float:
        """Saturation value ``(A/(beta + gamma))^(1/n)`` of ``|z|`` (m)."""
        return (self.A / (self.beta + self.gamma)) ** (1.0 / self.n)

    def packed(self) -> np.ndarray:
        return pack([self.c0, self.a * self.k, (1.0 - self.a) * self.k, self.A, self.beta,
                     self.gamma, self.n])

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        """Virgin state ``z = 0``."""
        return np.zeros(1)

    def force(self, x: float, v: float, s: np.ndarray) -> float:
        return self.c0 * v + self.a * self.k * x + (1.0 - self.a) * self.k * float(s[0])

    def state_rate(self, x: float, v: float, s: np.ndarray) -> np.ndarray:
        z = float(s[0])
        zn1 = abs(z) ** (self.n - 1.0)
        return np.array([self.A * v - self.beta * abs(v) * zn1 * z
                         - self.gamma * v * zn1 * abs(z)])

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Relaxation time of ``z`` near saturation at speed ``v_max``: ``z_max/(n A v_max)``."""
        return self.z_max / (self.n * self.A * v_max)

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        z = 0.0 if s is None else float(s[0])
        az = abs(z)
        n = self.n
        zn1 = az ** (n - 1.0)
        sgn_v = 1.0 if v >= 0.0 else -1.0
        sgn_z = 1.0 if z > 0.0 else (-1.0 if z < 0.0 else 0.0)
        dz_dv = self.A - self.beta * sgn_v * zn1 * z - self.gamma * zn1 * az
        # d(|z|^(n-1) z)/dz = n |z|^(n-1);  d(|z|^n)/dz = n |z|^(n-1) sign(z)
        dz_dz = -self.beta * abs(v) * n * zn1 - self.gamma * v * n * zn1 * sgn_z
        return Linearization(self.a * self.k, self.c0, np.array([(1.0 - self.a) * self.k]),
                             np.zeros(1), np.array([dz_dv]), np.array([[dz_dz]]))


# --------------------------------------------------------------------------------------------
# Registry and config
# --------------------------------------------------------------------------------------------

Damper = LinearDamper | BilinearDamper | TableDamper | BesingerDamper | BoucWenDamper

_CS = "N*s/m"


def _sample_speed(rng: np.random.Generator, d: Any) -> tuple[float, float, np.ndarray]:
    x = rng.uniform(-0.05, 0.05)
    v = rng.uniform(-1.2, 1.2) * rng.choice([1e-2, 0.1, 1.0])
    return x, v, d.initial_state(x, v) if d.n_states == 0 else np.zeros(0)


def _sample_besinger(rng: np.random.Generator, d: Any) -> tuple[float, float, np.ndarray]:
    # the series spring's state carries the damper force at a damper speed within +-1 m/s
    vd = rng.uniform(-1.0, 1.0) * rng.choice([1e-2, 0.1, 1.0])
    y = float(d.initial_state(0.0, vd)[0])
    return rng.uniform(-0.05, 0.05), rng.uniform(-1.0, 1.0), np.array([y])


def _sample_bouc_wen(rng: np.random.Generator, d: Any) -> tuple[float, float, np.ndarray]:
    return (rng.uniform(-0.02, 0.02), rng.uniform(-0.5, 0.5),
            np.array([rng.uniform(-0.9, 0.9) * d.z_max]))


register(registry.ModelSpec(
    "damper", "linear", LinearDamper, linear_kernel_at,
    (Param("c", _CS, "damping coefficient"),), ("c",),
    "linear viscous damper F = c v",
    examples=lambda: [LinearDamper(c=1.2e4)], sample=_sample_speed))
register(registry.ModelSpec(
    "damper", "bilinear", BilinearDamper, bilinear_kernel_at,
    (Param("Cc", _CS, "compression damping (low speed)"),
     Param("Ce", _CS, "rebound (extension) damping (low speed)"),
     Param("vbc", "m/s", "compression blow-off speed (a magnitude; inf: none)"),
     Param("Cbc", _CS, "compression damping beyond blow-off (default Cc)"),
     Param("vbe", "m/s", "rebound blow-off speed (inf: none)"),
     Param("Cbe", _CS, "rebound damping beyond blow-off (default Ce)")),
    ("Cc", "Ce", "vbc", "Cbc", "vbe", "Cbe", "Fbc", "Fbe"),
    "asymmetric piecewise-linear damper with optional blow-off",
    examples=lambda: [BilinearDamper(Cc=6e3, Ce=2.4e4, vbc=0.3, Cbc=2e3, vbe=0.2, Cbe=5e3)],
    sample=_sample_speed))
register(registry.ModelSpec(
    "damper", "table", TableDamper, table_kernel_at,
    (Param("velocities", "m/s", "force-velocity points: velocities, increasing", "list"),
     Param("forces", "N", "force-velocity points: forces (tension positive)", "list")),
    ("n", "v_0..v_(n-1)", "F_0..F_(n-1)"),
    "damper from its force-velocity points (monotone cubic interpolation)",
    examples=lambda: [TableDamper(velocities=(-1.0, -0.3, -0.05, 0.05, 0.3, 1.0),
                                  forces=(-5e3, -2.4e3, -600.0, 1500.0, 6e3, 1.1e4))],
    sample=_sample_speed))
register(registry.ModelSpec(
    "damper", "besinger", BesingerDamper, besinger_kernel_at,
    (Param("Cc", _CS, "compression damping"), Param("Ce", _CS, "low-speed rebound damping"),
     Param("Cb", _CS, "high-speed (blow-off) rebound damping"),
     Param("vlim", "m/s", "rebound knee (blow-off) speed"),
     Param("alpha", "m/s", "compression-rebound transition speed"),
     Param("k1", "N/m", "series stiffness (linear)"),
     Param("k2", "N/m**3", "series stiffness (cubic)")),
    ("Cc", "Ce", "Cb", "vlim", "alpha", "1/alpha", "c1", "c2", "k1", "k2", "F_hi", "F_lo",
     "1/Cb", "C_min", "C_max"),
    "Besinger: nonlinear series spring and asymmetric damper (Besinger, Cebon & Cole 1995)",
    examples=lambda: [BesingerDamper(Cc=5e3, Ce=2.4e4, Cb=6e3, vlim=0.15, alpha=0.03, k1=1e6,
                                     k2=1e10)],
    sample=_sample_besinger, lanes=besinger_lanes_at))
register(registry.ModelSpec(
    "damper", "bouc_wen", BoucWenDamper, bouc_wen_kernel_at,
    (Param("k", "N/m", "stiffness of the hysteretic part"),
     Param("beta", "m**-{n}", "Bouc-Wen shape parameter (units m^-n)"),
     Param("gamma", "m**-{n}", "Bouc-Wen shape parameter (units m^-n)"),
     Param("c0", _CS, "parallel viscous damping"),
     Param("a", "", "ratio of post- to pre-yield stiffness, in [0, 1)"),
     Param("A", "", "Bouc-Wen amplitude parameter"),
     Param("n", "", "Bouc-Wen exponent, >= 1")),
    ("c0", "a*k", "(1-a)*k", "A", "beta", "gamma", "n"),
    "Bouc-Wen hysteresis with a parallel viscous term (Bouc 1967, Wen 1976)",
    examples=lambda: [BoucWenDamper(k=2e5, beta=300.0, gamma=100.0, c0=3e3, a=0.1, n=1.0),
                      BoucWenDamper(k=2e5, beta=4e4, gamma=1e4, c0=3e3, a=0.1, n=2.0)],
    sample=_sample_bouc_wen))

#: damper models by their name in files (a view of the component registry)
DAMPER_MODELS: dict[str, type] = {s.name: s.cls for s in registry.registered("damper")}


def damper_from_dict(d: Mapping[str, Any], where: str = "") -> Damper:
    """Build a damper from a config mapping: ``{"model": "besinger", "Cc": "4 kN*s/m", ...}``.

    Values are SI numbers or strings with units (parsed by :func:`truckdyn.units.to_si`). A
    ``meta`` table (written by :meth:`truckdyn.identify.result.FitResult.to_toml`) is ignored.
    Errors name ``where`` and the field: ``"axles[0].suspension.damper.Cc: ..."``. The one parser
    of every component (:func:`truckdyn.components.registry.parse_component`).
    """
    return registry.parse_component(d, where, "damper", other_families=False)  # type: ignore


def damper_from_toml(path: str | Any) -> Damper:
    """Read a damper from a TOML file (top-level ``model`` + parameters, or a ``[damper]`` table).

    This is the file ``truckdyn fit damper --out`` writes.
    """
    return registry.component_from_toml(path, "damper")  # type: ignore[no-any-return]
