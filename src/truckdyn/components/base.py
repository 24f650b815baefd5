"""The force-element contract shared by dampers, springs and tires.

A force element is **data plus a kernel**:

* a frozen parameter object (a dataclass) with a readable ``repr`` and the model's own parameter
  names in SI units;
* a pure-Python reference (:meth:`ForceElement.force` and :meth:`ForceElement.state_rate`), used
  by the tests and as the oracle of the compiled kernel;
* a compiled kernel, reached through :func:`truckdyn.components.kernels.element_eval`, that the
  vehicle engine and the rigs call with the packed parameter row :meth:`ForceElement.packed`.

Conventions (DESIGN.md):

* ``x`` is the element's deflection in m, **extension positive** (rebound, tension); ``v = dx/dt``
  in m/s.
* The returned force is in N, **positive in tension**: a linear spring gives ``F = k x``, a
  linear damper ``F = c v``. A force on the element's upper end is ``-F`` along the extension
  direction.
* Elements with memory (series springs, hysteresis) own ``n_states`` internal states; they evolve
  by ``ds/dt = state_rate(x, v, s)``. The engine stacks them in its state vector and never needs
  to know what they mean.

Packed rows have a fixed width :data:`NPAR` so that many elements of different kinds can live in
one ``(n_elements, NPAR)`` float64 table; each model precomputes its constants (reciprocals and
the like) into its row at packing time, so the kernel does no divisions it can avoid.
"""

from __future__ import annotations

from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

#: Width of a packed parameter row (a table damper's 15 points, ``1 + 2 n``, set it; the engine's
#: time does not depend on it).
NPAR = 32
#: Largest number of internal states of one element.
MAXSTATE = 2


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


def pack(values: list[float] | tuple[float, ...]) -> np.ndarray:
    """Put ``values`` at the start of a zero row of width :data:`NPAR`."""
    if len(values) > NPAR:
        raise ValueError(f"too many packed values ({len(values)} > {NPAR})")
    row = np.zeros(NPAR)
    row[: len(values)] = values
    return row
