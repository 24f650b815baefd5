"""Strains at the bottom of a plate's top layer under a tyre: the pavement response of a plate.

The alternative to the Burmister half-space of :mod:`truckdyn.damage.pavement` for the fatigue
strain (item (b) of the road-life model): the layered Kirchhoff plate of
:mod:`truckdyn.structure.plate` (simply supported ``a x b`` panel, bonded layers about their
Q-weighted neutral surface, bending stiffness ``D``, on a Winkler/Pasternak foundation ``k``,
``k_s``), loaded statically by a tyre: a uniform pressure ``p`` on a circle of radius
``c = sqrt(F / (pi p))``. Navier's double series (Timoshenko & Woinowsky-Krieger, *Theory of
Plates and Shells*, 2nd ed., McGraw-Hill 1959, sec. 30; with the foundation, sec. 61) gives the
deflection

    w(x, y) = -(4 F / (a b)) sum_mn  J(k_mn c) sin(alpha x0) sin(beta y0) sin(alpha x) sin(beta y)
                                     / (D k_mn^4 + k_s k_mn^2 + k),

``alpha = m pi / a``, ``beta = n pi / b``, ``k_mn^2 = alpha^2 + beta^2``, with the mean of a
plane wave over the disc ``J(z) = 2 J_1(z) / z`` (the load's modal share: the product of sines is
two plane waves of the same wavenumber ``k_mn``). The strains at the bottom of the top layer, a
distance ``z_s`` below the neutral surface, are ``eps_xx = z_s w_xx`` and ``eps_yy = z_s w_yy``
(tension positive, as the plate's ``strain`` output).

The table has the layout of the Burmister :class:`~truckdyn.damage.pavement.ResponseTable`: the
evaluation point is the panel's centre and the tyre passes it on the same ``x`` at a lateral
distance ``r`` (the axle line), so the radial strain of a tyre at distance ``r`` is ``eps_yy``
and the tangential one ``eps_xx``; a wheel of several tyres superposes them as there. Terms are
kept while ``k_mn c`` is below :data:`KC_MAX` (the disc factor has decayed as ``(k c)^-1.5`` and
the curvature terms as ``(k c)^-3.5``; doubling it changes the strain under the tyre by less than
0.5 %, ``tests/test_damage_plate.py``). Only odd ``m`` contribute (the load and the point share
``x = a / 2``).

Checked against Westergaard's interior solutions for a plate on a dense liquid (Westergaard,
"Stresses in concrete pavements computed by theoretical analysis", Public Roads 7(2), 1926;
Ioannides, Thompson & Barenberg, Transportation Research Record 1043, 1985): the deflection
``P / (8 sqrt(k D))`` under a point load and the bending stress under a circular load
``sigma = 3 (1 + nu) P / (2 pi h^2) (ln(l / c) + 0.6159)``, ``l = (D / k)^(1/4)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.special import j1

#: largest ``k_mn c`` kept in the series (see the module docstring)
KC_MAX = 60.0
#: smallest patch radius the series resolves (m): smaller tyre loads use it (their strains are
#: negligible for damage, and the series of a point load diverges logarithmically)
C_MIN = 0.02


def _disc(z: np.ndarray) -> np.ndarray:
    out = np.ones_like(z)
    nz = z > 1e-12
    out[nz] = 2.0 * j1(z[nz]) / z[nz]
    return out


def plate_strains(model: Any, loads: np.ndarray, r: np.ndarray, pressure: float,
                  kc_max: float = KC_MAX) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(eps_xx, eps_yy, w)`` at the centre of the plate ``model`` (a
    :class:`~truckdyn.structure.plate.PlateModel`) for tyre ``loads`` (N, downward) at lateral
    distances ``r`` (m) on the centre's ``x``; each (len(loads), len(r)); ``w`` in m (upward
    positive)."""
    a, b = float(model.length), float(model.width)
    sec, fnd = model.section, model.foundation
    D, zs = float(sec["D_Nm"]), float(sec["strain_depth_m"])
    kf, ks = float(fnd.get("k", 0.0)), float(fnd.get("k_shear", 0.0))
    loads = np.asarray(loads, dtype=float)
    r = np.asarray(r, dtype=float)
    if np.any(r > b / 2):
        raise ValueError(f"lateral distances up to {r.max():g} m do not fit in the plate's "
                         f"half width {b / 2:g} m")
    ex = np.zeros((loads.size, r.size))
    ey, w = np.zeros_like(ex), np.zeros_like(ex)
    y_pt = b / 2
    for i, f in enumerate(loads):
        if f <= 0.0:
            continue
        c = max(math.sqrt(f / (math.pi * pressure)), C_MIN)
        kmax = kc_max / c
        m = np.arange(1, int(kmax * a / math.pi) + 2, 2)  # odd m only
        n = np.arange(1, int(kmax * b / math.pi) + 2)
        al, be = m * math.pi / a, n * math.pi / b
        k2 = al[:, None] ** 2 + be[None, :] ** 2
        keep = k2 <= kmax**2
        k = np.sqrt(k2)
        coef = (-4.0 * f / (a * b)) * _disc(k * c) / (D * k2**2 + ks * k2 + kf) * keep
        sx = np.sin(al * a / 2) ** 2  # load and point on x = a / 2: sin(alpha x)^2 = 1 (odd m)
        sy_pt = np.sin(be * y_pt)  # (N,)
        sy_ld = np.sin(np.outer(y_pt + r, be))  # (R, N)
        base = coef * sx[:, None] * sy_pt[None, :]  # (M, N)
        w[i] = sy_ld @ base.sum(axis=0)
        ex[i] = -zs * (sy_ld @ (base * al[:, None] ** 2).sum(axis=0))
        ey[i] = -zs * (sy_ld @ (base * be[None, :] ** 2).sum(axis=0))
    return ex, ey, w


__all__ = ["C_MIN", "KC_MAX", "plate_strains"]
