"""The force-element contract shared by dampers, springs, air springs and tyres.

A force element is **data plus a kernel**:

* a frozen parameter object (a dataclass) with a readable ``repr`` and the model's own parameter
  names in SI units;
* a pure-Python reference (:meth:`ForceElement.force` and :meth:`ForceElement.state_rate`), used
  by the tests and as the oracle of the compiled kernel;
* a compiled kernel with one signature for every model, ``kernel(p, e, x, v, s, o, ds) -> F``,
  reached through :func:`truckdyn.components.kernels.element_eval` and called by the vehicle
  engine and the rigs with the packed parameter table (row ``e`` is :meth:`ForceElement.packed`);
* a registration (:func:`truckdyn.components.registry.register`) that names the model in files,
  lists its parameters with units and meanings, and names the slots of its packed row.

Conventions:

* ``x`` is the element's deflection in m, **extension positive** (rebound, tension); ``v = dx/dt``
  in m/s.
* The returned force is in N, **positive in tension**: a linear spring gives ``F = k x``, a
  linear damper ``F = c v``. A force on the element's upper end is ``-F`` along the extension
  direction.
* Elements with memory (series springs, hysteresis, gas in an air spring) own ``n_states``
  internal states; they evolve by ``ds/dt = state_rate(x, v, s)``. The engine stacks them in its
  state vector and never needs to know what they mean.

Packed rows have a fixed width :data:`NPAR` so that many elements of different kinds can live in
one ``(n_elements, NPAR)`` float64 table; each model precomputes its constants (reciprocals and
the like) into its row at packing time, so the kernel does no divisions it can avoid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

#: Width of a packed parameter row (a table damper's 15 points, ``1 + 2 n``, set it; the engine's
#: time does not depend on it).
NPAR = 32
#: Largest number of internal states of one element.
MAXSTATE = 3
#: Lanes of a batch (:mod:`truckdyn.solve.lanes`): runs of one vehicle integrated side by side,
#: a compile-time constant so that every loop over them is one vector of 8 doubles (AVX-512)
LANES = 32
#: Length of the scratch row ``W`` a lane form may use (:mod:`truckdyn.solve.lanes`)
LANE_SCRATCH = 8 * LANES
#: LLVM fast-math flags of the element kernels and of every loop over them (the engines,
#: :mod:`truckdyn.solve.engine` and :mod:`truckdyn.solve.lanes`): contraction (FMA) and no
#: signed zeros; no reassociation, no 'nnan'/'ninf' (see the engine) and no 'arcp'
#: (reciprocals): with it, a division by a number that does not change in a loop over the
#: lanes became a multiplication by its reciprocal there, and not in the single run, so a
#: lane's last digit differed (a kernel that wants a reciprocal packs it into its row).
#: A kernel that is a called function rather than inlined states them itself: numba compiles
#: a callee without flags of its own with those of the first caller in the process, so that
#: its bits would depend on which caller ran first.
KERNEL_FASTMATH = {"contract", "nsz"}
#: Deflection rate (m/s) up to which :meth:`ForceElement.time_constant` bounds an element's
#: fastest relaxation (the time-step check uses it).
V_MAX = 1.0


@dataclass(frozen=True)
class Linearization:
    """Small-signal model of an element about an operating point ``(x, v, s)``.

    ``dF = F_x dx + F_v dv + F_s . ds`` and ``d(s')= s_x dx + s_v dv + s_s ds`` (SI; ``F_s`` has
    one entry per internal state, ``s_s`` is square). Memoryless elements have empty state parts.
    """

    F_x: float
    F_v: float
    F_s: np.ndarray
    s_x: np.ndarray
    s_v: np.ndarray
    s_s: np.ndarray

    def dynamic_stiffness(self, frequency: float) -> complex:
        """Complex stiffness ``K*(i w) = dF/dx`` for a harmonic deflection at ``frequency`` Hz:
        ``F_x + i w F_v + F_s (i w I - s_s)^-1 (s_x + i w s_v)``; ``k = Re K*``, ``c = Im K*/w``.
        """
        w = 2.0 * math.pi * float(frequency)
        k = complex(self.F_x, w * self.F_v)
        if self.F_s.size:
            a = 1j * w * np.eye(self.F_s.size) - self.s_s
            k += complex(self.F_s @ np.linalg.solve(a, self.s_x + 1j * w * self.s_v))
        return k


def memoryless_linearization(f_x: float, f_v: float) -> Linearization:
    """The :class:`Linearization` of an element without internal states."""
    e = np.zeros(0)
    return Linearization(float(f_x), float(f_v), e, e, e, np.zeros((0, 0)))


@runtime_checkable
class ForceElement(Protocol):
    """What every force element provides (see the module docstring for conventions)."""

    #: Integer kernel code, one of :mod:`truckdyn.components.kinds`.
    kind: ClassVar[int]
    #: Number of internal states (0 for memoryless elements).
    n_states: ClassVar[int]
    #: Model name as used in config files and fit results (``"besinger"``, ``"fancher"``, ...).
    model: ClassVar[str]

    def packed(self) -> np.ndarray:
        """Parameter row of length :data:`NPAR` for the compiled kernel."""
        ...

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        """Internal state of an element held at deflection ``x`` (at rest unless ``v`` is given)."""
        ...

    def force(self, x: float, v: float, s: np.ndarray) -> float:
        """Force in N (tension positive) at deflection ``x``, rate ``v`` and state ``s``."""
        ...

    def state_rate(self, x: float, v: float, s: np.ndarray) -> np.ndarray:
        """Time derivative of the internal state."""
        ...

    def params(self) -> dict[str, float]:
        """The model's parameters by their own names, SI units."""
        ...

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Smallest relaxation time (s) of the internal states for deflection rates up to
        ``v_max`` (``inf`` for memoryless elements): the explicit integrators need
        ``dt <= 2.78 tau``."""
        ...

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        """Analytic small-signal model about ``(x, v, s)`` (``s`` default: the rest state)."""
        ...

    def is_linear(self) -> bool:
        """True when the force is affine in ``x`` and ``v`` with no internal state (the frequency
        domain then uses :meth:`linear_kc` directly)."""
        ...


class ElementBase:
    """Shared methods of the built-in elements (frozen dataclasses)."""

    model: ClassVar[str]
    n_states: ClassVar[int] = 0

    def params(self) -> dict[str, float]:
        """The model's parameters by their own names, SI units."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}  # type: ignore

    def to_dict(self) -> dict[str, Any]:
        """Config form: ``{"model": ..., <parameters in SI>}`` (read back by the registry)."""
        return {"model": self.model, **self.params()}

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        """No internal state: an empty array (elements with states override this)."""
        return np.zeros(self.n_states)

    def state_rate(self, x: float, v: float, s: np.ndarray | None = None) -> np.ndarray:
        """No internal state: an empty array (elements with states override this)."""
        return np.zeros(0)

    def rest_force(self, x: float) -> float:
        """Force (N, tension positive) of the element held at rest at deflection ``x``."""
        s = self.initial_state(float(x), 0.0)
        return float(self.force(float(x), 0.0, s))  # type: ignore[attr-defined]

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Memoryless: ``inf``."""
        return math.inf

    def is_linear(self) -> bool:
        return False

    def linear_kc(self) -> tuple[float, float]:
        """``(k, c)`` of a linear element (N/m, N s/m); ValueError for a nonlinear one."""
        if not self.is_linear():
            raise ValueError(f"{self.model} element is not linear")
        lin = self.linearize(0.0, 0.0)
        return lin.F_x, lin.F_v

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        raise NotImplementedError

    def stiffness_damping(self, x: float, frequency: float = 0.0) -> tuple[float, float]:
        """Equivalent linear ``(k, c)`` for small motions about rest at deflection ``x`` at
        ``frequency`` Hz (from :meth:`linearize`; at 0 Hz ``c`` is the zero-frequency limit)."""
        s = self.initial_state(float(x), 0.0)
        lin = self.linearize(float(x), 0.0, s)
        if frequency > 0:
            kk = lin.dynamic_stiffness(frequency)
            return float(kk.real), float(kk.imag / (2 * math.pi * frequency))
        kk0 = lin.dynamic_stiffness(0.0)
        eps = 1e-6
        kk1 = lin.dynamic_stiffness(eps)
        return float(kk0.real), float(kk1.imag / (2 * math.pi * eps))


def pack(values: list[float] | tuple[float, ...]) -> np.ndarray:
    """Put ``values`` at the start of a zero row of width :data:`NPAR`."""
    if len(values) > NPAR:
        raise ValueError(f"too many packed values ({len(values)} > {NPAR})")
    row = np.zeros(NPAR)
    row[: len(values)] = values
    return row
