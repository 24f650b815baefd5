"""Compiled inner loops of the per-point reduction of a pass (no allocation per point)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def add_powers(f: np.ndarray, weight: float, exponents: np.ndarray, out: np.ndarray) -> None:
    """``out[n, k] += weight * f[k] ** exponents[n]`` (integer exponents by multiplication)."""
    for n in range(exponents.size):
        e = exponents[n]
        ie = int(e)
        integer = ie == e and ie >= 0
        for k in range(f.size):
            x = f[k]
            if integer:
                v = 1.0
                for _ in range(ie):
                    v *= x
            else:
                v = x ** e
            out[n, k] += weight * v


@njit(cache=True, inline="always")
def _grid_load(x: float, dl: float, kk: int) -> tuple[float, int]:
    """A tyre load ``x`` (N) clamped to a grid of ``kk`` loads of step ``dl`` from 0, and the
    grid row at or below it (at most the last but one)."""
    f = min(max(x, 0.0), dl * (kk - 1))
    return f, min(int(f / dl), kk - 2)


@njit(cache=True)
def load_rows(f_tyre: np.ndarray, dl: float, kk: int) -> tuple[int, int]:
    """The rows ``lo, hi`` (``hi`` exclusive) of a per-load table of ``kk`` loads on a grid of
    step ``dl`` from 0 that :func:`add_damage` reads for the tyre loads ``f_tyre``: every row
    if a load is not finite."""
    lo = kk
    hi = 0
    for k in range(f_tyre.size):
        x = f_tyre[k]
        if not np.isfinite(x):
            return 0, kk
        j = _grid_load(x, dl, kk)[1]
        lo = min(lo, j)
        hi = max(hi, j + 2)
    return min(lo, hi), hi


@njit(cache=True)
def add_damage(f_tyre: np.ndarray, dl: float, kk: int, tables: np.ndarray, j0: int,
               weight: float, fatigue: np.ndarray, subgrade: np.ndarray, rut: np.ndarray,
               centre: int) -> int:
    """Interpolate the per-load damage tables (L, rows, 3 + S) of one wheel at L points across
    its path (columns: strain, 1/N_f, 1/N_d, rut increments) linearly at the tyre loads
    ``f_tyre`` (n_x,) and add ``weight`` times the result to ``fatigue``, ``subgrade`` (L, n_x)
    and ``rut`` (L, S, n_x). The tables hold the rows from ``j0`` on (at least those
    :func:`load_rows` gives) of a grid of ``kk`` loads of step ``dl`` from 0. Returns how
    many points have a tensile strain above the 1000 microstrain of the fatigue law's
    calibration at the point across the path ``centre`` (none if it is negative)."""
    nl = tables.shape[0]
    ns = tables.shape[2] - 3
    out = 0
    for k in range(f_tyre.size):
        f, j = _grid_load(f_tyre[k], dl, kk)
        u = f / dl - j
        a = 1.0 - u
        t = j - j0
        for li in range(nl):
            tb = tables[li]
            if li == centre and tb[t, 0] * a + tb[t + 1, 0] * u > 1e-3:
                out += 1
            fatigue[li, k] += weight * (tb[t, 1] * a + tb[t + 1, 1] * u)
            subgrade[li, k] += weight * (tb[t, 2] * a + tb[t + 1, 2] * u)
            for s in range(ns):
                rut[li, s, k] += weight * (tb[t, 3 + s] * a + tb[t + 1, 3 + s] * u)
    return out
