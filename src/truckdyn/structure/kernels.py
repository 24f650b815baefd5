"""Compiled kernels of the structures: shapes at a contact, loads, modal accelerations, outputs.

Every function takes a :class:`~truckdyn.structure.data.StructureData` ``sd`` (arrays only) and is
``@njit(cache=True, inline="always")``: inlined into the engine's right-hand side, allocating
nothing (they compile under the engine's no-NRT options), compiled once for every structure.

Conventions (see :mod:`truckdyn.structure.model`): ``x`` road position (m), ``y`` lateral
position (m, to the left), ``eta`` modal coordinates (kg^1/2 m), mode shapes mass-normalised
(kg^-1/2), forces upward positive on the structure (a tyre pressing down gives ``f < 0``),
deflection upward positive. Outside every structure the road is rigid: the shapes are zero.

The modal equations are ``eta'' = Q + f_nl(eta) - D eta' - omega^2 eta``, with the generalised
forces ``Q_i = sum_c phi_i(x_c, y_c) f_c`` (:func:`add_point_force`), the cubic foundation's
modal forces ``f_nl`` (:func:`foundation_forces`) and ``D`` diagonal (``2 zeta omega``) or the
full block (``sd.damping``) where ``sd.full_damping`` says so.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from truckdyn.structure.data import BEAM


@njit(cache=True, inline="always")
def structure_at(sd, x: float, y: float) -> int:
    """Index of the structure under the road point ``(x, y)``, -1 on rigid road."""
    for s in range(sd.x0.shape[0]):
        if sd.x0[s] <= x <= sd.x1[s] and sd.y0[s] <= y <= sd.y1[s]:
            return s
    return -1


@njit(cache=True, inline="always")
def _element(sd, s: int, x: float) -> int:
    lo = sd.e0[s]
    hi = sd.e1[s] - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if sd.el_x[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(cache=True, inline="always")
def _beam_xi(sd, s: int, x: float) -> tuple[int, float, float]:
    e = _element(sd, s, x)
    h = sd.el_h[e]
    xi = (x - sd.el_x[e]) / h
    if xi < 0.0:
        xi = 0.0
    elif xi > 1.0:
        xi = 1.0
    return e, xi, h


@njit(cache=True, inline="always")
def shapes_at(sd, x: float, y: float, phi: np.ndarray, dphi: np.ndarray) -> int:
    """Write ``phi_i(x, y)`` (kg^-1/2) and ``d phi_i / dx`` (kg^-1/2 / m) of the modes of the
    structure under ``(x, y)``, and return its index ``s`` (-1 on rigid road).

    ``phi`` and ``dphi`` have length ``nm``; only the entries ``sd.m0[s] .. sd.m1[s] - 1`` (the
    modes of structure ``s``) are written, the others are left as they are: every other mode's
    shape is zero there, and a caller sums over that range alone, so that the cost per contact
    is the modes under it, not all the run's modes.
    """
    s = structure_at(sd, x, y)
    if s < 0:
        return s
    m0 = sd.m0[s]
    if sd.kind[s] == BEAM:
        e, xi, h = _beam_xi(sd, s, x)
        for j in range(sd.m1[s] - m0):
            c0 = sd.coef[e, j, 0]
            c1 = sd.coef[e, j, 1]
            c2 = sd.coef[e, j, 2]
            c3 = sd.coef[e, j, 3]
            phi[m0 + j] = c0 + xi * (c1 + xi * (c2 + xi * c3))
            dphi[m0 + j] = (c1 + xi * (2.0 * c2 + 3.0 * xi * c3)) / h
    else:
        xl = x - sd.x0[s]
        yl = y - sd.y0[s]
        for i in range(m0, sd.m1[s]):
            sy = math.sin(sd.ky[i] * yl) * sd.amp[i]
            phi[i] = math.sin(sd.kx[i] * xl) * sy
            dphi[i] = sd.kx[i] * math.cos(sd.kx[i] * xl) * sy
    return s


@njit(cache=True, inline="always")
def deflection_at(sd, x: float, y: float, vx: float, eta: np.ndarray,
                  etad: np.ndarray) -> tuple[float, float]:
    """``(w, dw/dt)`` of the structure at a contact point moving at ``vx`` (m/s) along x.

    ``w = sum phi_i eta_i`` (m), ``dw/dt = sum phi_i eta_i' + vx sum dphi_i/dx eta_i`` (m/s);
    ``(0, 0)`` on rigid road.
    """
    s = structure_at(sd, x, y)
    if s < 0:
        return 0.0, 0.0
    m0 = sd.m0[s]
    w = 0.0
    wt = 0.0
    wx = 0.0
    if sd.kind[s] == BEAM:
        e, xi, h = _beam_xi(sd, s, x)
        for j in range(sd.m1[s] - m0):
            c0 = sd.coef[e, j, 0]
            c1 = sd.coef[e, j, 1]
            c2 = sd.coef[e, j, 2]
            c3 = sd.coef[e, j, 3]
            p = c0 + xi * (c1 + xi * (c2 + xi * c3))
            dp = (c1 + xi * (2.0 * c2 + 3.0 * xi * c3)) / h
            w += p * eta[m0 + j]
            wt += p * etad[m0 + j]
            wx += dp * eta[m0 + j]
    else:
        xl = x - sd.x0[s]
        yl = y - sd.y0[s]
        for i in range(m0, sd.m1[s]):
            sy = math.sin(sd.ky[i] * yl) * sd.amp[i]
            p = math.sin(sd.kx[i] * xl) * sy
            dp = sd.kx[i] * math.cos(sd.kx[i] * xl) * sy
            w += p * eta[i]
            wt += p * etad[i]
            wx += dp * eta[i]
    return w, wt + vx * wx


@njit(cache=True, inline="always")
def add_point_force(sd, x: float, y: float, f: float, gen: np.ndarray) -> int:
    """Add the generalised forces ``phi_i(x, y) f`` of an upward force ``f`` (N) to ``gen``.

    Returns the structure index (-1 on rigid road: nothing added).
    """
    s = structure_at(sd, x, y)
    if s < 0:
        return s
    m0 = sd.m0[s]
    if sd.kind[s] == BEAM:
        e, xi, _ = _beam_xi(sd, s, x)
        for j in range(sd.m1[s] - m0):
            c0 = sd.coef[e, j, 0]
            c1 = sd.coef[e, j, 1]
            c2 = sd.coef[e, j, 2]
            c3 = sd.coef[e, j, 3]
            gen[m0 + j] += (c0 + xi * (c1 + xi * (c2 + xi * c3))) * f
    else:
        xl = x - sd.x0[s]
        yl = y - sd.y0[s]
        for i in range(m0, sd.m1[s]):
            gen[i] += math.sin(sd.kx[i] * xl) * math.sin(sd.ky[i] * yl) * sd.amp[i] * f
    return s


@njit(cache=True, inline="always")
def foundation_forces(sd, eta: np.ndarray, gen: np.ndarray) -> None:
    """Add the modal forces of the cubic foundation term, ``-int k3 w^3 phi_i dx``, to ``gen``.

    Gauss quadrature over the elements (``sd.g_phi``, ``sd.g_w``); nothing for linear
    foundations.
    """
    for s in range(sd.x0.shape[0]):
        m0 = sd.m0[s]
        nms = sd.m1[s] - m0
        for g in range(sd.g0[s], sd.g1[s]):
            w = 0.0
            for j in range(nms):
                w += sd.g_phi[g, j] * eta[m0 + j]
            fg = -sd.g_w[g] * w * w * w
            for j in range(nms):
                gen[m0 + j] += fg * sd.g_phi[g, j]


@njit(cache=True, inline="always")
def modal_accelerations(sd, eta: np.ndarray, etad: np.ndarray, gen: np.ndarray,
                        acc: np.ndarray) -> None:
    """``acc = gen + f_nl(eta) - D eta' - omega^2 eta`` for every mode.

    ``gen`` holds the contact forces' generalised forces (:func:`add_point_force`) and is
    left unchanged; the nonlinear foundation's forces are added here.
    """
    for i in range(acc.shape[0]):
        acc[i] = gen[i]
    foundation_forces(sd, eta, acc)
    for s in range(sd.x0.shape[0]):
        m0 = sd.m0[s]
        m1 = sd.m1[s]
        if sd.full_damping[s] != 0:
            for i in range(m0, m1):
                a = acc[i] - sd.omega[i] * sd.omega[i] * eta[i]
                for j in range(m0, m1):
                    a -= sd.damping[i, j] * etad[j]
                acc[i] = a
        else:
            for i in range(m0, m1):
                w = sd.omega[i]
                acc[i] -= 2.0 * sd.zeta[i] * w * etad[i] + w * w * eta[i]


@njit(cache=True, inline="always")
def recover(rec: np.ndarray, eta: np.ndarray, out: np.ndarray) -> None:
    """Outputs at the stations: ``out[k] = sum_i rec[k, i] eta[i]`` (a recovery matrix of the
    structure's ``StructureModel.recovery``, with ``eta`` that structure's modes)."""
    for k in range(rec.shape[0]):
        v = 0.0
        for i in range(rec.shape[1]):
            v += rec[k, i] * eta[i]
        out[k] = v


@njit(cache=True, inline="always")
def modal_energy(sd, eta: np.ndarray, etad: np.ndarray) -> tuple[float, float]:
    """``(kinetic, potential)`` energy (J) of all structures, the cubic foundation's
    ``int k3 w^4 / 4 dx`` included."""
    T = 0.0
    V = 0.0
    for i in range(eta.shape[0]):
        T += 0.5 * etad[i] * etad[i]
        V += 0.5 * sd.omega[i] * sd.omega[i] * eta[i] * eta[i]
    for s in range(sd.x0.shape[0]):
        m0 = sd.m0[s]
        for g in range(sd.g0[s], sd.g1[s]):
            w = 0.0
            for j in range(sd.m1[s] - m0):
                w += sd.g_phi[g, j] * eta[m0 + j]
            V += 0.25 * sd.g_w[g] * w * w * w * w
    return T, V


@njit(cache=True, inline="always")
def dissipation_power(sd, etad: np.ndarray) -> float:
    """Power (W) dissipated by the structure's damping: ``eta'^T D eta'``."""
    P = 0.0
    for s in range(sd.x0.shape[0]):
        m0 = sd.m0[s]
        m1 = sd.m1[s]
        if sd.full_damping[s] != 0:
            for i in range(m0, m1):
                for j in range(m0, m1):
                    P += etad[i] * sd.damping[i, j] * etad[j]
        else:
            for i in range(m0, m1):
                P += 2.0 * sd.zeta[i] * sd.omega[i] * etad[i] * etad[i]
    return P


__all__ = ["add_point_force", "deflection_at", "dissipation_power", "foundation_forces",
           "modal_accelerations", "modal_energy", "recover", "shapes_at", "structure_at"]
