"""Compiled Besinger force histories and their exact parameter sensitivities, compliance form.

The fit of :mod:`truckdyn.identify.damper` works on the parameter vector

    q = (Cc, Ce, Cb, vlim, alpha, u, rho)

with the series *compliance* ``u = 1/k1`` (m/N, ``u = 0``: a rigid series spring, the static
law ``F = Fc(v)``) and the dimensionless stiffening ``rho = k2 (u F_ref)^2 / k1`` (the relative
cubic stiffening of the series spring at the reference force ``F_ref``, ``rho = 0``: a linear
spring), and ``alpha >= 0`` (``alpha = 0``: the bilinear law ``Cc``/``Ce`` with blow-off). All
three limits are finite points of the parametrisation, so an optimiser can reach them instead of
wandering along a flat valley towards ``k1 -> inf``.

Model (Besinger, Cebon & Cole, *Vehicle System Dynamics* 24 (1995) 35-64; the form of Yang,
Chen & Li 2015, eqs. 2.3-2.5, as :class:`~truckdyn.components.dampers.BesingerDamper`): the
series spring ``u F = y (1 + b y^2)``, ``b = k2/k1 = rho/(u F_ref)^2``, carries the damper force
``F = Fc(w)`` at the damper speed ``w``, and ``dy/dt = v - w``. Integration: the two-stage,
L-stable, stiffly accurate SDIRK of Alexander (1977), ``gamma = 1 - 1/sqrt 2``, as
:func:`~truckdyn.components.dampers.besinger_drive_implicit`; each stage solves

    R(w) = u Fc(w) - y(w) (1 + b y(w)^2) = 0,     y(w) = a + h gamma (v_s - w),

for ``w`` by safeguarded Newton (``R' = u Fc'(w) + h gamma (1 + 3 b y^2) > 0``), which is
regular at ``u = 0`` (then ``y = 0`` and ``w = v``: the static law, exactly). The output force
is ``Fc(w)`` of the last stage. Sensitivities follow by differentiating each stage equation
(implicit-function theorem): ``dw = -(R_q + R_a da) / R_w``, ``dy = da - h gamma dw``,
``dF = Fc_w dw + Fc_q``; they are the exact derivatives of the discrete scheme, so the
least-squares Jacobian costs about one more model evaluation rather than seven.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NQ = 7  # Cc, Ce, Cb, vlim, alpha, u, rho
_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


@njit(cache=True, inline="always")
def _fc(q: np.ndarray, v: float, dq: np.ndarray) -> tuple[float, float]:
    """Static law Fc(v), its slope, and dFc/dq[0:5] into ``dq`` (eq. 2.4, alpha >= 0)."""
    cc, ce, cb, vlim, alpha = q[0], q[1], q[2], q[3], q[4]
    if v >= vlim:
        dq[0] = 0.0
        dq[1] = vlim
        dq[2] = v - vlim
        dq[3] = ce - cb
        dq[4] = 0.0
        return ce * vlim + cb * (v - vlim), cb
    c1 = 0.5 * (ce - cc)
    c2 = 0.5 * (ce + cc)
    s2 = v * v + alpha * alpha
    if s2 > 0.0:
        s = math.sqrt(s2)
        g = v / s
        s3 = s2 * s
        dgdv = alpha * alpha / s3
        dgda = -v * alpha / s3
    else:
        g = 0.0
        dgdv = 0.0
        dgda = 0.0
    dq[0] = 0.5 * v * (1.0 - g)
    dq[1] = 0.5 * v * (1.0 + g)
    dq[2] = 0.0
    dq[3] = 0.0
    dq[4] = v * c1 * dgda
    return v * (c1 * g + c2), c2 + c1 * (g + v * dgdv)


@njit(cache=True, inline="always")
def _stiffening(q: np.ndarray, fref: float, y: float) -> tuple[float, float]:
    """``b y^2`` and ``y / (u F_ref)`` (both 0 for a rigid spring)."""
    u = q[5]
    if u <= 0.0:
        return 0.0, 0.0
    z = y / (u * fref)
    return q[6] * z * z, z


@njit(cache=True)
def _stage(q: np.ndarray, fref: float, a: float, hg: float, vs: float, w0: float,
           da: np.ndarray, dw: np.ndarray, dfo: np.ndarray, dfc: np.ndarray,
           want: bool) -> tuple[float, float]:
    """Solve the stage equation for ``w``; returns ``(w, F)``, and if ``want`` dw/dq in ``dw``
    and dF/dq in ``dfo``.

    ``F = Fc(w)``, except where the damper speed sits on the knee ``w = vlim`` while the spring
    force lies inside the jump of ``Fc`` there (the flat part of the inverse law): then ``F`` is
    the spring force ``y (1 + b y^2) / u`` and ``w = vlim``.
    """
    u = q[5]
    vlim = q[3]
    w = w0
    lo = -np.inf
    hi = np.inf
    scale = abs(vs) + q[4] + 1e-3 * vlim
    fc = 0.0
    slope = 0.0
    for _ in range(100):
        y = a + hg * (vs - w)
        by2, _z = _stiffening(q, fref, y)
        fc, slope = _fc(q, w, dfc)
        r = u * fc - y * (1.0 + by2)
        if r > 0.0:
            hi = min(hi, w)
        elif r < 0.0:
            lo = max(lo, w)
        else:
            break
        rw = u * slope + hg * (1.0 + 3.0 * by2)
        wn = w - r / rw
        if not (lo < wn < hi) and math.isfinite(lo) and math.isfinite(hi):
            wn = 0.5 * (lo + hi)
        if abs(wn - w) <= 1e-13 * scale:
            w = wn
            fc, slope = _fc(q, w, dfc)
            break
        w = wn
    pinned = False
    fs = 0.0
    if u > 0.0 and abs(w - vlim) <= 1e-9 * scale:
        y = a + hg * (vs - vlim)
        by2, z = _stiffening(q, fref, y)
        fs = y * (1.0 + by2) / u
        c1 = 0.5 * (q[1] - q[0])
        c2 = 0.5 * (q[1] + q[0])
        flo = vlim * (c1 * vlim / math.sqrt(vlim * vlim + q[4] * q[4]) + c2)
        if flo <= fs <= q[1] * vlim:
            pinned = True
            w = vlim
    if not want:
        return w, fs if pinned else fc
    y = a + hg * (vs - w)
    by2, z = _stiffening(q, fref, y)
    if pinned:
        for k in range(NQ):
            dw[k] = 0.0
        dw[3] = 1.0
        fy = (1.0 + 3.0 * by2) / u
        for k in range(NQ):
            dfo[k] = fy * (da[k] - hg * dw[k])
        dfo[5] -= (fs + 2.0 * q[6] * fref * z * z * z) / u
        dfo[6] += y * z * z / u
        return w, fs
    rw = u * slope + hg * (1.0 + 3.0 * by2)
    ra = -(1.0 + 3.0 * by2)
    for k in range(5):
        dw[k] = -(u * dfc[k] + ra * da[k]) / rw
    if u <= 0.0:
        # rigid limit: y = u zeta + O(u^2) with the spring law zeta (1 + rho (zeta/F_ref)^2)
        # = F, so dy/du = zeta and dw/du = -(zeta - dy_a/du) / (h gamma); rho has no effect
        zeta = fref * _zhat(q[6], fc / fref)
        dw[5] = (da[5] - zeta) / hg
        dw[6] = 0.0
        for k in range(5):
            dfo[k] = slope * dw[k] + dfc[k]
        dfo[5] = slope * dw[5]
        dfo[6] = 0.0
        return w, fc
    # R_u = Fc + 2 b y^3 / u = Fc + 2 rho F_ref z^3;  R_rho = -y z^2
    dw[5] = -(fc + 2.0 * q[6] * fref * z * z * z + ra * da[5]) / rw
    dw[6] = -(-y * z * z + ra * da[6]) / rw
    for k in range(5):
        dfo[k] = slope * dw[k] + dfc[k]
    dfo[5] = slope * dw[5]
    dfo[6] = slope * dw[6]
    return w, fc


@njit(cache=True, inline="always")
def _zhat(rho: float, t: float) -> float:
    """Root of ``z (1 + rho z^2) = t`` (unique for ``rho >= 0``), by Newton from ``z = t``."""
    z = t
    for _ in range(60):
        g = z * (1.0 + rho * z * z) - t
        dz = g / (1.0 + 3.0 * rho * z * z)
        z -= dz
        if abs(dz) <= 1e-15 * (abs(z) + 1e-300):
            break
    return z


@njit(cache=True)
def _initial(q: np.ndarray, fref: float, v0: float, dy: np.ndarray, dfc: np.ndarray,
             want: bool) -> float:
    """Quasi-static spring extension at piston speed ``v0`` (and dy/dq)."""
    f0, _ = _fc(q, v0, dfc)
    u = q[5]
    rho = q[6]
    # z (1 + rho z^2) = F/F_ref, y = u F_ref z
    z = _zhat(rho, f0 / fref)
    if u <= 0.0:
        if want:
            for k in range(NQ):
                dy[k] = 0.0
            dy[5] = fref * z  # y = u F_ref z to first order in u
        return 0.0
    if want:
        den = 1.0 + 3.0 * rho * z * z
        for k in range(5):
            dy[k] = u * dfc[k] / den
        dy[5] = fref * z
        dy[6] = -u * fref * z * z * z / den
    return u * fref * z


@njit(cache=True)
def _interval(q: np.ndarray, fref: float, y: float, w: float, dy: np.ndarray, h_total: float,
              v0: float, v1: float, nsub: int, want: bool, da: np.ndarray, dw1: np.ndarray,
              dw2: np.ndarray, dfo: np.ndarray, dfc: np.ndarray) -> tuple[float, float, float]:
    """``nsub`` SDIRK steps over one interval of length ``h_total`` with the piston speed
    linear from ``v0`` to ``v1``; returns ``(y, w, F)`` at its end, ``dy`` updated in place and
    dF/dq in ``dfo``."""
    g = _GAMMA
    h = h_total / nsub
    dv = (v1 - v0) / nsub
    hg = h * g
    f = 0.0
    for m in range(nsub):
        va = v0 + m * dv
        vs1 = va + g * dv
        w, _f1 = _stage(q, fref, y, hg, vs1, w, dy, dw1, dfo, dfc, want)
        k1 = vs1 - w
        ya = y + h * (1.0 - g) * k1
        if want:
            for k in range(NQ):
                da[k] = dy[k] - h * (1.0 - g) * dw1[k]
        vs2 = va + dv
        w, f = _stage(q, fref, ya, hg, vs2, w, da, dw2, dfo, dfc, want)
        y = ya + hg * (vs2 - w)
        if want:
            for k in range(NQ):
                dy[k] = da[k] - hg * dw2[k]
    return y, w, f


@njit(cache=True)
def _run(q: np.ndarray, fref: float, t: np.ndarray, v: np.ndarray, a: int, b: int, y0: float,
         dy0: np.ndarray, nsub: int, f_out: np.ndarray, j_out: np.ndarray, want: bool,
         f0: float, j0: np.ndarray, dy_end: np.ndarray, j_end: np.ndarray, t_end: float,
         v_end: float) -> tuple[float, float]:
    """Integrate samples ``a..b-1`` from the state ``y0`` (sensitivity ``dy0``) at sample ``a``
    whose force is ``f0`` (sensitivity ``j0``), and, if ``t_end`` is finite, one more interval
    to the time ``t_end`` where the speed is ``v_end`` (not stored); returns the last state and
    force, with their sensitivities in ``dy_end`` and ``j_end``."""
    y = y0
    dy = dy0.copy()
    da = np.empty(NQ)
    dw1 = np.zeros(NQ)
    dw2 = np.zeros(NQ)
    dfo = np.zeros(NQ)
    dfc = np.empty(5)
    w = v[a]
    f = f0
    f_out[a] = f0
    if want:
        for k in range(NQ):
            j_out[a, k] = j0[k]
            dfo[k] = j0[k]
    for i in range(a, b - 1):
        y, w, f = _interval(q, fref, y, w, dy, t[i + 1] - t[i], v[i], v[i + 1], nsub, want,
                            da, dw1, dw2, dfo, dfc)
        f_out[i + 1] = f
        if want:
            for k in range(NQ):
                j_out[i + 1, k] = dfo[k]
    if math.isfinite(t_end) and t_end > t[b - 1]:
        y, w, f = _interval(q, fref, y, w, dy, t_end - t[b - 1], v[b - 1], v_end, nsub, want,
                            da, dw1, dw2, dfo, dfc)
    for k in range(NQ):
        dy_end[k] = dy[k]
        j_end[k] = dfo[k] if want else 0.0
    return y, f


@njit(cache=True)
def predict_all(q: np.ndarray, fref: float, t: np.ndarray, v: np.ndarray, offsets: np.ndarray,
                nwarm: np.ndarray, nsub: int, f_out: np.ndarray, j_out: np.ndarray,
                want: bool, f_start: np.ndarray, period: np.ndarray) -> None:
    """Force histories (and dF/dq if ``want``) of all tests.

    A sine test with ``nwarm > 1`` starts quasi-static (``F = Fc(v_0)``), is run over one period
    ``period[i]`` (the samples before ``t_0 + period``, ``nwarm`` of them, and a last partial
    interval to exactly one period, where the speed is ``v_0`` again) and restarted from the
    state reached, so that the record is fitted in its periodic steady state (also when the
    period is not a whole number of samples). Any other test starts with its series spring
    carrying the force ``f_start[i]`` (the measured first force: the state the record starts
    in, whatever the damper did before), or quasi-static where ``f_start[i]`` is NaN; at the
    rigid limit the force is ``Fc(v)`` from the first sample on.
    """
    dfc = np.empty(5)
    dy0 = np.zeros(NQ)
    dy1 = np.zeros(NQ)
    j0 = np.zeros(NQ)
    j1 = np.zeros(NQ)
    for i in range(offsets.shape[0] - 1):
        a = offsets[i]
        b = offsets[i + 1]
        nw = nwarm[i]
        fs = f_start[i]
        if nw <= 1 and q[5] > 0.0 and math.isfinite(fs):
            # the spring carries the measured force: y0 = u F_ref z, z (1 + rho z^2) = fs/F_ref
            z = _zhat(q[6], fs / fref)
            y0 = q[5] * fref * z
            f0 = fs
            for k in range(NQ):
                dy0[k] = 0.0
                j0[k] = 0.0
            if want:
                dy0[5] = fref * z
                dy0[6] = -q[5] * fref * z * z * z / (1.0 + 3.0 * q[6] * z * z)
            _run(q, fref, t, v, a, b, y0, dy0, nsub, f_out, j_out, want, f0, j0, dy1, j1,
                 math.nan, 0.0)
            continue
        y0 = _initial(q, fref, v[a], dy0, dfc, want)
        f0, _s = _fc(q, v[a], dfc)
        for k in range(5):
            j0[k] = dfc[k]
        j0[5] = 0.0
        j0[6] = 0.0
        if nw > 1:
            y0, f0 = _run(q, fref, t, v, a, a + nw, y0, dy0, nsub, f_out, j_out, want,
                          f0, j0, dy1, j1, t[a] + period[i], v[a])
            for k in range(NQ):
                dy0[k] = dy1[k]
                j0[k] = j1[k]
        _run(q, fref, t, v, a, b, y0, dy0, nsub, f_out, j_out, want, f0, j0, dy1, j1,
             math.nan, 0.0)


@njit(cache=True)
def static_law(q: np.ndarray, v: np.ndarray, f_out: np.ndarray, j_out: np.ndarray) -> None:
    """The static law ``Fc(v)`` and ``dFc/dq[0:5]`` at every sample (the rigid limit)."""
    dfc = np.empty(5)
    for i in range(v.shape[0]):
        f, _s = _fc(q, v[i], dfc)
        f_out[i] = f
        for k in range(5):
            j_out[i, k] = dfc[k]


__all__ = ["NQ", "predict_all", "static_law"]
