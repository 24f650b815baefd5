"""Modes of a linear vehicle and the 96/53/EC road-friendly suspension check.

Damped modes: the eigenvalues ``lambda`` of the state matrix ``A`` of
:func:`~truckdyn.solve.statespace.state_space` (equivalently of the quadratic eigenproblem
``(lambda^2 M + lambda C + K) phi = 0``). For a complex pair ``lambda = -zeta w_n +- j w_n
sqrt(1 - zeta^2)`` the undamped natural frequency is ``|lambda| / 2 pi`` (Hz), the damping ratio
``zeta = -Re(lambda) / |lambda|`` and the damped frequency ``|Im lambda| / 2 pi``; this is the
standard modal reading of a viscously damped system (e.g. D. J. Inman, *Engineering Vibration*,
ch. 4; with non-proportional damping each complex mode has its own ``zeta``). A real eigenvalue
(overdamped motion or a first-order lag) is reported as non-oscillatory with ``zeta = 1``
and its rate ``|lambda|``.

Undamped modes: ``K phi = w^2 M phi`` (:func:`scipy.linalg.eigh`).

Each mode is labelled by the coordinate that holds the largest share of its kinetic energy,
``e_j = Re(conj(phi_j) (M phi)_j) / phi^H M phi`` (dimensionally consistent between
translations and rotations, unlike the raw shape).

Road-friendly check (Council Directive 96/53/EC, Annex II, through
:func:`truckdyn.metrics.eu_road_friendly`): for each axle the *body mode over the axle* is the
oscillatory mode, normalised to unit modal mass (``phi^H M phi = 1``), in which the body point
above the axle (``over_<axle>``) moves most; its natural frequency and damping ratio stand for
the directive's "frequency and damping of the sprung mass above the axle in a free transient
oscillation". Point 2.4 (damping without the hydraulic dampers) takes the same mode of the
vehicle with every suspension damper removed (the springs keep their own damping, e.g. the
leaf-spring friction of a linearised Fancher spring). Point 2.2 holds when every axle has a
suspension damper with damping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.linalg import eigh

from truckdyn.components.linearized import LinearizedElement
from truckdyn.errors import InputError
from truckdyn.solve.statespace import LinearSystem, as_system, state_space
from truckdyn.vehicle.model import VehicleModel


@dataclass(frozen=True)
class Mode:
    """One mode of a linear vehicle (see the module docstring).

    ``frequency_hz``: undamped natural frequency ``|lambda|/2pi``; ``damping_ratio``;
    ``damped_frequency_hz``; ``eigenvalue`` (1/s); ``dominant``: coordinate with the largest
    kinetic-energy share; ``shape``: displacement part of the eigenvector, scaled to unit modal
    mass with its largest component real positive; ``energy``: kinetic-energy share per
    coordinate (sums to 1); ``oscillatory``: False for a real eigenvalue.
    """

    frequency_hz: float
    damping_ratio: float
    damped_frequency_hz: float
    eigenvalue: complex
    dominant: str
    shape: dict[str, complex] = field(repr=False)
    energy: dict[str, float] = field(repr=False)
    oscillatory: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "damped_frequency_hz": self.damped_frequency_hz, "dominant": self.dominant,
                "oscillatory": self.oscillatory,
                "energy": {k: round(v, 6) for k, v in self.energy.items()}}


def _energy(phi: np.ndarray, mass: np.ndarray) -> np.ndarray:
    mp = mass @ phi
    e = np.real(np.conj(phi) * mp)
    tot = float(np.real(np.vdot(phi, mp)))
    return e / tot if tot > 0 else np.abs(phi) ** 2 / max(float(np.sum(np.abs(phi) ** 2)), 1e-300)


def _normalise(phi: np.ndarray, mass: np.ndarray) -> np.ndarray:
    m = float(np.real(np.vdot(phi, mass @ phi)))
    phi = phi / math.sqrt(m) if m > 0 else phi
    j = int(np.argmax(np.abs(phi)))
    if abs(phi[j]) > 0:
        phi = phi * (abs(phi[j]) / phi[j])
    return phi


def modes(model: VehicleModel | LinearSystem) -> list[Mode]:
    """Damped modes of a linear vehicle, sorted by natural frequency (one per complex pair)."""
    s = as_system(model)
    ss = state_space(s, outputs=[])
    lam, vec = np.linalg.eig(ss.A)
    n = s.n_dof
    out = []
    for i in range(lam.size):
        li = complex(lam[i])
        if li.imag < -1e-9 * max(abs(li), 1.0):
            continue  # the conjugate of a listed pair
        osc = abs(li.imag) > 1e-9 * max(abs(li), 1.0)
        phi = vec[:n, i].astype(complex)
        phi = _normalise(phi, s.M)
        en = _energy(phi, s.M)
        wn = abs(li)
        zeta = -li.real / wn if (osc and wn > 0) else 1.0
        out.append(Mode(frequency_hz=wn / (2 * math.pi), damping_ratio=float(zeta),
                        damped_frequency_hz=abs(li.imag) / (2 * math.pi) if osc else 0.0,
                        eigenvalue=li, dominant=s.dofs[int(np.argmax(en))],
                        shape={d: complex(v) for d, v in zip(s.dofs, phi, strict=True)},
                        energy={d: float(v) for d, v in zip(s.dofs, en, strict=True)},
                        oscillatory=osc))
    out.sort(key=lambda m: (not m.oscillatory, m.frequency_hz))
    return out


def undamped_modes(model: VehicleModel | LinearSystem) -> list[Mode]:
    """Undamped modes ``K phi = w^2 M phi`` (damping ratio 0), sorted by frequency."""
    s = as_system(model)
    if np.allclose(s.K, s.K.T, rtol=0.0, atol=1e-12 * float(np.max(np.abs(s.K)))):
        w2, vec = eigh(s.K, s.M)
    else:  # position feedback of a controller (LQR): K is not symmetric
        from scipy.linalg import eig

        w2c, vec = eig(s.K, s.M)
        order = np.argsort(w2c.real)
        w2, vec = w2c.real[order], vec[:, order]
    out = []
    for i in range(w2.size):
        phi = _normalise(vec[:, i].astype(complex), s.M)
        en = _energy(phi, s.M)
        f = math.sqrt(max(float(w2[i]), 0.0)) / (2 * math.pi)
        out.append(Mode(frequency_hz=f, damping_ratio=0.0, damped_frequency_hz=f,
                        eigenvalue=complex(0.0, 2 * math.pi * f),
                        dominant=s.dofs[int(np.argmax(en))],
                        shape={d: complex(v) for d, v in zip(s.dofs, phi, strict=True)},
                        energy={d: float(v) for d, v in zip(s.dofs, en, strict=True)}))
    return out


def body_mode_over_axle(model: VehicleModel | LinearSystem, axle: str) -> Mode:
    """The oscillatory mode in which the body above ``axle`` moves most per unit modal mass."""
    s = as_system(model)
    row = s.points.get(f"over_{axle}")
    if row is None:
        raise InputError(f"vehicle '{s.name}': no body point over axle {axle!r}")
    best, amp = None, -1.0
    for m in modes(s):
        if not m.oscillatory:
            continue
        a = abs(sum(c * m.shape[s.dofs[j]] for j, c in row.items()))
        if a > amp:
            best, amp = m, a
    if best is None:
        raise InputError(f"vehicle '{s.name}': no oscillatory mode (overdamped suspension)")
    return best


def without_dampers(model: VehicleModel | LinearSystem) -> LinearSystem:
    """The linear system with every suspension damper (role ``damper``) removed."""
    s = as_system(model)
    keep = np.array([e.role != "damper" for e in s.elements], dtype=float)
    k = s.k * keep
    c = s.c * keep
    gm = s.G
    kr = np.zeros_like(s.Kr)
    cr = np.zeros_like(s.Cr)
    for i, ci in enumerate(s.contact):
        if ci >= 0:
            kr[:, ci] += k[i] * gm[i]
            cr[:, ci] += c[i] * gm[i]
    zero = LinearizedElement(k=0.0, c=0.0, source="removed damper")
    elems = [e if e.role != "damper" else replace(e, component=zero) for e in s.elements]
    return replace(s, name=f"{s.name} (dampers removed)", K=gm.T @ (k[:, None] * gm),
                   C=gm.T @ (c[:, None] * gm), Kr=kr, Cr=cr, k=k, c=c, elements=elems)


def road_friendly(model: VehicleModel | LinearSystem) -> dict[str, dict[str, Any]]:
    """The 96/53/EC Annex II check per axle (see the module docstring).

    Returns, per axle name, the verdict of :func:`truckdyn.metrics.eu_road_friendly` as a dict
    plus ``frequency_hz``, ``damping_ratio`` and ``damping_ratio_without_dampers`` of the body
    mode over the axle and its ``dominant`` coordinate.
    """
    from truckdyn.metrics import eu_road_friendly

    s = as_system(model)
    bare = without_dampers(s)
    out: dict[str, dict[str, Any]] = {}
    for a in s.axles:
        m = body_mode_over_axle(s, a)
        try:
            m0 = body_mode_over_axle(bare, a)
            # an undamped mode may come out at -1e-16: that is zero damping
            z0: float | None = max(m0.damping_ratio, 0.0) if m0.damping_ratio > -1e-9 \
                else m0.damping_ratio
        except InputError:  # no oscillatory mode left: not assessed
            z0 = None
        has = any(e.role == "damper" and e.axle == a and c > 0
                  for e, c in zip(s.elements, s.c, strict=True))
        v = eu_road_friendly(m.frequency_hz, m.damping_ratio, z0, hydraulic_dampers=has)
        out[a] = {"frequency_hz": m.frequency_hz, "damping_ratio": m.damping_ratio,
                  "damping_ratio_without_dampers": z0, "dominant": m.dominant,
                  **v.to_dict()}
    return out


__all__ = ["Mode", "body_mode_over_axle", "modes", "road_friendly", "undamped_modes",
           "without_dampers"]
