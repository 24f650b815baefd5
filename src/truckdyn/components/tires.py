"""Tyre vertical-force models: point contact that lifts off, with optional enveloping.

Sources: the chapter's single-point-contact tyre (Yang, Chen & Li 2015, sec. 2.3); polynomial
vertical stiffness as fitted to measured truck-tyre data (e.g. the cubic fits of Calspan
measurements of a Goodyear 335/65R22.5 tyre in the FEDA vehicle data of Project Chrono,
projectchrono.org); enveloping of short wavelengths by a moving average of the profile over the
contact length (Harris, OBrien & Gonzalez, J. Sound Vib. 302, 2007), used as the documented
equivalent of the chapter's flexible roller contact model (Guo, SAE 1993), whose equations were
not available.

Convention (components/base.py): ``x`` is the tyre's extension from its free (unloaded) radius,
so a loaded tyre has ``x < 0``; the deflection is ``d = -x``. The force is tension positive; a
tyre only pushes, so its force is ``F = -max(0, P)`` with the compressive load
``P = k1 d + k2 d^2 + k3 d^3 + c d'`` (``d' = -v``). When ``P`` would be negative the wheel has
lifted off and the force is exactly zero: the tyre never pulls.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from truckdyn.components import kinds, registry
from truckdyn.components.base import (
    ElementBase,
    Linearization,
    memoryless_linearization,
    pack,
)
from truckdyn.components.registry import Param, register

#: names of the packed row's slots
SLOTS = ("k", "k2", "k3", "c")
_K, _K2, _K3, _C = range(4)


@njit(cache=True, inline="always")
def point_tire_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                         ds: np.ndarray) -> float:
    """Compiled force of :class:`PointTire` (packed row :data:`SLOTS`)."""
    d = -x
    load = d * (p[e, _K] + d * (p[e, _K2] + d * p[e, _K3])) - p[e, _C] * v
    if load <= 0.0:
        return 0.0
    return -load


@dataclass(frozen=True)
class PointTire(ElementBase):
    """Point-contact tyre with polynomial stiffness and viscous damping that lifts off.

    Parameters (SI): ``k`` linear stiffness (N/m), ``k2`` (N/m^2) and ``k3`` (N/m^3) polynomial
    terms of the load-deflection curve, ``c`` damping (N s/m), ``envelope_length`` (m): when
    positive the road seen by the tyre is the moving average of the profile over this length
    (a simple enveloping model that filters wavelengths shorter than the contact patch).
    """

    k: float
    c: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    envelope_length: float = 0.0

    kind: ClassVar[int] = kinds.POINT_TIRE
    n_states: ClassVar[int] = 0
    model: ClassVar[str] = "point"

    def __post_init__(self) -> None:
        registry.positive("k", self.k)
        registry.positive("c", self.c, allow_zero=True)
        registry.positive("k2", self.k2 + abs(self.k2), allow_zero=True)  # finite
        registry.positive("k3", self.k3 + abs(self.k3), allow_zero=True)
        registry.positive("envelope_length", self.envelope_length, allow_zero=True)

    def packed(self) -> np.ndarray:
        return pack([self.k, self.k2, self.k3, self.c])

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        return np.zeros(0)

    def load(self, d: float, ddot: float = 0.0) -> float:
        """Compressive load (N, >= 0) at deflection ``d`` (m, compression positive)."""
        p = self.k * d + self.k2 * d**2 + self.k3 * d**3 + self.c * ddot
        return max(0.0, p)

    def force(self, x: float, v: float, s: np.ndarray | None = None) -> float:
        return -self.load(-x, -v)

    def state_rate(self, x: float, v: float, s: np.ndarray | None = None) -> np.ndarray:
        return np.zeros(0)

    def static_deflection(self, load: float) -> float:
        """Deflection (m, compression positive) that carries ``load`` N at rest."""
        if load <= 0:
            return 0.0
        if self.k2 == 0 and self.k3 == 0:
            return load / self.k
        from scipy.optimize import brentq

        hi = load / self.k * 4 + 1e-6
        while self.load(hi) < load:
            hi *= 2
        return float(brentq(lambda d: self.load(d) - load, 0.0, hi, xtol=1e-12))

    def tangent_stiffness(self, d: float) -> float:
        """dP/dd at deflection ``d`` (N/m)."""
        return self.k + 2 * self.k2 * d + 3 * self.k3 * d**2

    def is_linear(self) -> bool:
        """Linear while on the ground when the polynomial terms are zero (lift-off aside)."""
        return self.k2 == 0.0 and self.k3 == 0.0

    def linear_kc(self) -> tuple[float, float]:
        """``(k, c)`` of the tyre on the ground (lift-off is ignored in the frequency domain)."""
        if not self.is_linear():
            raise ValueError("polynomial tyre is not linear")
        return self.k, self.c

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        d = -float(x)
        if self.load(d, -float(v)) <= 0.0:
            return memoryless_linearization(0.0, 0.0)
        return memoryless_linearization(self.tangent_stiffness(d), self.c)

    def params(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def _sample_tire(rng: np.random.Generator, t: Any) -> tuple[float, float, np.ndarray]:
    return -rng.uniform(0.001, 0.06), rng.uniform(-0.5, 0.5), np.zeros(0)


register(registry.ModelSpec(
    "tire", "point", PointTire, point_tire_kernel_at,
    (Param("k", "N/m", "radial stiffness (linear term)"),
     Param("c", "N*s/m", "radial damping"),
     Param("k2", "N/m**2", "quadratic term of the load-deflection curve"),
     Param("k3", "N/m**3", "cubic term of the load-deflection curve"),
     Param("envelope_length", "m", "length of the moving average of the road under the tyre "
           "(0: point contact)")),
    SLOTS, "point-contact tyre with polynomial stiffness that lifts off",
    examples=lambda: [PointTire(k=1.75e6, c=1000.0), PointTire(k=1.6e6, c=500.0, k2=1e7,
                                                               k3=1e8, envelope_length=0.25)],
    sample=_sample_tire))

#: tyre models by their name in files (a view of the component registry)
TIRE_MODELS: dict[str, type] = {s.name: s.cls for s in registry.registered("tire")}


def tire_from_dict(d: Mapping[str, Any], where: str = "tire") -> PointTire:
    """Build a tyre from a config mapping: ``model`` plus parameters (SI or unit strings).

    ``model`` defaults to ``"point"``. The one parser of every component
    (:func:`truckdyn.components.registry.parse_component`).
    """
    if isinstance(d, Mapping) and "model" not in d:
        d = {"model": "point", **d}
    return registry.parse_component(d, where, "tire", other_families=False)  # type: ignore
