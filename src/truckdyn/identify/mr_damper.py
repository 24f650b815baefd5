"""Identification of magnetorheological (MR) damper models from rig tests at several currents.

The models are those of :mod:`truckdyn.components.controlled`; the data are damper tests
(:class:`~truckdyn.rig.damper_data.DamperTest`) each at a known, fixed coil current
(``DamperTest.current``, the ``current`` column of a damper CSV). At a fixed current the
element's lagged-current state has settled, so the lag is not excited and not fitted (the
fitted element has ``lag = 0``; a measured current step response would be needed). The
element's ``i_max`` (``u_max``) is the largest tested current: the fit says nothing beyond it.

**Bingham** (``"mr-bingham"``, Stanway, Sproston & Stevens 1987 with the current dependence of
Spencer, Dyke, Sain & Carlson 1997): ``F = (c0 + c0_i I) v + (fy + fy_i I) tanh(v / v0)``.
Parameters ``(c0, fy, c0_i, fy_i, v0)``, all >= 0, fitted linearly (scaled by the data's force
and speed ranges) so that the limits are finite points on the bounds:

* ``c0_i = 0``: no current dependence of the viscous coefficient;
* ``fy_i = 0``: a yield force independent of the current;
* ``v0 = 0``: the ideal Bingham model, ``tanh(v/v0) -> sgn(v)``.

Stages: (1) the simpler model per current, ``F = c v + f tanh(v / v0)`` by linear least squares
on a grid of ``v0``, reported in ``extra["per_current"]`` (``c(I)`` and ``f(I)``: whether they
are linear in the current is visible there); (2) for each ``v0`` of the grid (and ``v0 = 0``)
the four linear coefficients by non-negative least squares over all currents (variable
projection), the best node the start; (3) bounded nonlinear least squares of all five with the
analytic Jacobian. Bounds from the data: the coefficients at most 20 times the force the data
reach, ``v0 <= 0.5 v_max``.

**Bouc-Wen** (``"mr-bouc-wen"``, Spencer et al. 1997): the element's state equations are
integrated by the rig's compiled driver (:func:`_bw_histories` over
:func:`truckdyn.rig.drive.drive_element`'s loop: RK4 with the engine's kernel, substeps from
the element's time constant) for every test at its current. The model
has an exact scale invariance (``z -> s z``, ``A -> A/s``, ``alpha -> s alpha``, ``gamma, beta
-> s^(n-1) gamma, beta``): ``A`` is fixed at 1 (a normalisation, no loss of generality) and the
exponent ``n`` is fixed (default 2, the paper's). Fitted: ``alpha_a, c0_a, c1_a, gamma, beta``
(logarithms), ``alpha_b, c0_b, c1_b`` (>= 0, limit 0: no current dependence), ``k0, k1`` (>= 0)
and ``x0``. The start comes from the Bingham fit: at high velocity the Bouc-Wen force tends to
``c0 c1/(c0 + c1) v + alpha z_max c1/(c0 + c1)``, so ``c0 ~ c_B``, ``alpha z_max ~ f_B`` with
``z_max = (A/(beta + gamma))^(1/n)`` from the Bingham transition speed ``v0`` (the relative
displacement ``v0^2 / (2 a omega^2)`` after a reversal of a sine ``a sin(omega t)``), and a
small grid over ``z_max`` and ``c1/c0`` picks the best; then bounded least squares (finite-
difference Jacobian of the compiled histories) and the limit tests on at most three tests per
current (:func:`_subset`), then at most four iterations on all tests. Bounds from the data:
``z_max`` at least a quarter of the travel in one sample interval at the largest speed (a
sharper transition is the Bingham limit, see below), ``alpha z_max``, ``c0``, ``c1`` within the
data's force and damping scales. Sine tests start two periods before their record
from rest (``z = 0``, ``y`` the mean displacement; the first period of the record is run twice
first), as the virtual rig settles them (:mod:`truckdyn.rig.damper`, ``settle_cycles = 2``);
other tests at rest at their first sample. The internal displacement ``y`` has a slow mode (time
constant ``(c0 + c1)/k0``, seconds) that is not settled after two periods: a rig that settled
its tests differently leaves a force offset, which the fit puts into ``k1 (x - x0)``.

Residuals: each test's divided by its force range (every test counts). **Identifiability** as
in :mod:`truckdyn.identify.damper`: :func:`~.identifiability.assess` (standard errors inflated
by the residuals' autocorrelation time, correlations > 0.99, limits within two standard errors),
then for every limit parameter not identified a refit at the limit and the likelihood-ratio
test :func:`~.identifiability.limit_test`: the fit falls back to the limit model when the data
are consistent with it (``extra["limits"]`` lists the limits taken). The Bingham model is the
Bouc-Wen's limit ``c1 -> inf``, ``z_max -> 0``, ``k0, k1 -> 0``: when the Bouc-Wen fit is not
better than the Bingham fit by more than the ``chi^2`` 99 % quantile, the result is the
Bingham fit (with a warning). At the ideal-Bingham limit
the element handed over keeps the largest ``v0`` that the same test cannot tell from ``v0 = 0``
(an explicit integrator needs a finite slope at rest).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import least_squares, nnls
from scipy.stats import chi2

from truckdyn import _jitcache
from truckdyn.components import registry
from truckdyn.components.base import MAXSTATE
from truckdyn.components.controlled import MRBingham, MRBoucWen
from truckdyn.errors import InputError
from truckdyn.identify.identifiability import (
    Identifiability,
    Limit,
    ParameterFlag,
    assess,
    autocorrelation_factor,
    limit_test,
)
from truckdyn.identify.result import FitResult, nrmse
from truckdyn.rig.damper_data import DamperTest
from truckdyn.rig.drive import _drive

_jitcache.refresh(__file__)  # the cached histories call the rig driver of another file

MR_MODELS = ("mr-bingham", "mr-bouc-wen")
BINGHAM_PARAMS = ("c0", "fy", "c0_i", "fy_i", "v0")
BINGHAM_LIMITS = {
    "c0_i": Limit(0.0, "no current dependence of the viscous coefficient (c0_i = 0)"),
    "fy_i": Limit(0.0, "a yield force independent of the current (fy_i = 0)"),
    "v0": Limit(0.0, "the ideal Bingham model (v0 -> 0, sgn v)"),
}
BW_PARAMS = ("alpha_a", "alpha_b", "c0_a", "c0_b", "c1_a", "c1_b", "k0", "k1", "x0", "gamma",
             "beta")
#: parameters fitted as logarithms (the others linearly, scaled)
_BW_LOG = ("alpha_a", "c0_a", "c1_a", "gamma", "beta")
BW_LIMITS = {
    "alpha_b": Limit(0.0, "no current dependence of alpha (alpha_b = 0)"),
    "c0_b": Limit(0.0, "no current dependence of c0 (c0_b = 0)"),
    "c1_b": Limit(0.0, "no current dependence of c1 (c1_b = 0)"),
}
_COEF_MAX = 20.0  # largest scaled coefficient (times the force the data reach)
_V0_MAX = 0.5     # largest v0 / v_max
_BW_MAX_NSUB = 16


def _fit_free(residual: Any, x0: np.ndarray, free: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              jac: Any = None, **options: Any) -> tuple[np.ndarray, Any]:
    """Bounded least squares (scipy's trust-region reflective) of the parameters ``free`` of
    ``x0`` (clipped into ``[lo, hi]``), the others held; ``jac`` (of the full vector) is
    restricted to the free columns. Returns the full vector and scipy's result."""
    x0 = np.clip(x0, lo, hi)

    def full(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[free] = z
        return x

    if jac is not None:
        options["jac"] = lambda z: jac(full(z))[:, free]
    sol = least_squares(lambda z: residual(full(z)), x0[free], bounds=(lo[free], hi[free]),
                        method="trf", x_scale=1.0, **options)
    return full(sol.x), sol


class _MRData:
    """Tests concatenated, with the current of each sample."""

    def __init__(self, tests: list[DamperTest], source: str) -> None:
        self.tests = tests
        self.source = source
        self.v = np.concatenate([t.velocity for t in tests])
        self.x = np.concatenate([t.displacement for t in tests])
        self.t = np.concatenate([t.time for t in tests])
        self.f = np.concatenate([t.force for t in tests])
        self.i = np.concatenate([np.full(t.n, t.current) for t in tests])
        self.w = np.concatenate([np.full(t.n, 1.0 / max(float(np.ptp(t.force)), 1e-12))
                                 for t in tests])
        self.offsets = np.cumsum([0] + [t.n for t in tests]).astype(np.int64)
        self.currents = np.array(sorted({float(t.current) for t in tests}))
        self.vref = float(np.max(np.abs(self.v)))
        self.fref = float(np.max(np.abs(self.f)))
        self.imax = float(self.currents[-1])

    def slices(self) -> list[slice]:
        return [slice(int(self.offsets[k]), int(self.offsets[k + 1]))
                for k in range(len(self.tests))]


def check_currents(tests: list[DamperTest], source: str, model: str) -> None:
    """Every test has a current, and there are at least two different ones."""
    for t in tests:
        if not math.isfinite(t.current):
            raise InputError(f"{source}, test '{t.name}', column 'current': no coil current "
                             f"given; the {model} fit needs the current of every test (a "
                             "'current' column, or --current per file)")
    cur = {float(t.current) for t in tests}
    if len(cur) < 2:
        raise InputError(f"{source}, column 'current': all tests at {cur.pop():g} A; the "
                         f"{model} fit is current-dependent and needs tests at two or more "
                         "currents")
    if max(cur) <= 0.0:
        raise InputError(f"{source}, column 'current': no test at a current above 0 A")


# --------------------------------------------------------------------------------------------
# Bingham
# --------------------------------------------------------------------------------------------


def _nnls_tall(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """``min |a x - b|, x >= 0`` for a tall ``a`` by NNLS on its QR factor (same solution);
    returns ``x`` and the residual sum of squares."""
    q, r = np.linalg.qr(a)
    qb = q.T @ b
    x, rn = nnls(r, qb)
    return x, float(rn * rn + max(float(b @ b) - float(qb @ qb), 0.0))


def _sgn(v: np.ndarray, v0: float) -> np.ndarray:
    """``tanh(v / v0)``; at the limit ``v0 = 0`` the sign, 0 for speeds below ``1e-9`` of the
    largest (the rounding of a sampled reversal, ``a omega cos(pi/2)``, is a zero speed)."""
    if v0 > 0.0:
        return np.tanh(v / v0)
    tiny = 1e-9 * float(np.max(np.abs(v))) if v.size else 0.0
    return np.where(np.abs(v) <= tiny, 0.0, np.sign(v))


class _Bingham:
    """Scaled parameters ``q = (c0/cr, fy/fr, c0_i imax/cr, fy_i imax/fr, v0/vr)``."""

    def __init__(self, d: _MRData) -> None:
        self.d = d
        self.scale = np.array([d.fref / d.vref, d.fref, d.fref / d.vref / d.imax,
                               d.fref / d.imax, d.vref])
        self.lo = np.zeros(5)
        self.hi = np.array([_COEF_MAX] * 4 + [_V0_MAX])

    def si(self, q: np.ndarray) -> dict[str, float]:
        return dict(zip(BINGHAM_PARAMS, map(float, q * self.scale), strict=True))

    def force(self, q: np.ndarray) -> np.ndarray:
        c0, fy, c0i, fyi, v0 = q * self.scale
        d = self.d
        return (c0 + c0i * d.i) * d.v + (fy + fyi * d.i) * _sgn(d.v, v0)

    def residual(self, q: np.ndarray) -> np.ndarray:
        return (self.force(q) - self.d.f) * self.d.w

    def jac(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the residuals in the scaled parameters."""
        _, fy, _, fyi, v0 = q * self.scale
        d = self.d
        g = _sgn(d.v, v0)
        if v0 > 0.0:
            dg = -(d.v / (v0 * v0)) * (1.0 - g * g)
        else:
            dg = np.zeros_like(d.v)
        cols = np.column_stack([d.v, g, d.i * d.v, d.i * g, (fy + fyi * d.i) * dg])
        return cols * self.scale * d.w[:, None]

    def linear_at(self, v0: float, fixed_zero: tuple[int, ...] = ()) -> tuple[np.ndarray, float]:
        """The four linear coefficients at ``v0`` by NNLS (those in ``fixed_zero`` held at 0)."""
        d = self.d
        g = _sgn(d.v, v0)
        cols = np.column_stack([d.v, g, d.i * d.v, d.i * g]) * self.scale[:4]
        keep = [k for k in range(4) if k not in fixed_zero]
        coef, cost = _nnls_tall(cols[:, keep] * d.w[:, None], d.f * d.w)
        q = np.zeros(5)
        q[keep] = np.minimum(coef, _COEF_MAX * (1 - 1e-9))
        q[4] = v0 / self.scale[4]
        return q, cost

    def solve(self, q0: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, Any]:
        """Bounded least squares of the free scaled parameters from ``q0``."""
        return _fit_free(self.residual, q0, free, self.lo, self.hi, jac=self.jac, max_nfev=200)


def _per_current(d: _MRData, v0s: np.ndarray) -> list[dict[str, float]]:
    """Stage 1: ``F = c v + f tanh(v/v0)`` by least squares at each current (best ``v0``)."""
    rows = []
    for cur in d.currents:
        m = d.i == cur
        v, f, w = d.v[m], d.f[m], d.w[m]
        best = (math.inf, 0.0, 0.0, 0.0)
        for v0 in v0s:
            a = np.column_stack([v, _sgn(v, v0)]) * w[:, None]
            coef, rn = _nnls_tall(a, f * w)
            if rn < best[0]:
                best = (rn, float(coef[0]), float(coef[1]), float(v0))
        pred = best[1] * v + best[2] * _sgn(v, best[3])
        rows.append({"current": float(cur), "c": best[1], "f": best[2], "v0": best[3],
                     "nrmse": nrmse(f, pred)})
    return rows


def _bingham_limit_v0(model: _Bingham, q: np.ndarray, free: np.ndarray, cost0: float,
                      m: int, kappa: float) -> float:
    """The largest ``v0`` the likelihood-ratio test cannot tell from the ideal Bingham fit
    ``q`` (``v0 = 0``, cost ``cost0``): the element's ``v0`` at that limit."""
    best = 0.0
    for v0 in np.geomspace(1e-6, 0.1, 41) * model.d.vref:
        qq = q.copy()
        qq[4] = v0 / model.scale[4]
        r = model.residual(qq)
        if not limit_test(cost0, float(r @ r), m, int(free.sum()), kappa):
            break
        best = float(v0)
    return best if best > 0.0 else 1e-6 * model.d.vref


def fit_bingham(d: _MRData, progress: Callable[[str], None]) -> FitResult:
    warn: list[str] = []
    model = _Bingham(d)
    v0s = np.concatenate([[0.0], np.geomspace(1e-4, _V0_MAX, 30) * d.vref])
    progress(f"stage 1/3: c and f per current ({len(d.currents)} currents, "
             f"{d.currents.min():g}-{d.currents.max():g} A)")
    per = _per_current(d, v0s)
    progress("stage 2/3: current-dependent Bingham law on a grid of v0 (NNLS)")
    starts = [model.linear_at(float(v0)) for v0 in v0s]
    q0 = min(starts, key=lambda s: s[1])[0]
    progress("stage 3/3: all five parameters (bounded least squares)")
    free = np.ones(5, dtype=bool)
    q, sol = model.solve(q0, free)
    r = model.residual(q)
    cost = float(r @ r)
    kappa = autocorrelation_factor(r, d.slices())
    m = r.size
    limits_taken: list[str] = []
    # limit tests: each limit parameter not identified is tried at its limit (likelihood ratio)
    ident = _bingham_assess(model, q, free, r, [])
    for name in ("fy_i", "c0_i", "v0"):
        k = BINGHAM_PARAMS.index(name)
        if ident.flags[name].identifiable and q[k] > 1e-9:
            continue
        ql = q.copy()
        ql[k] = 0.0
        fl = free.copy()
        fl[k] = False
        ql, sl = model.solve(ql, fl)
        rl = model.residual(ql)
        if limit_test(cost, float(rl @ rl), m, int(free.sum()), kappa):
            progress(f"likelihood ratio: data consistent with {BINGHAM_LIMITS[name].description}"
                     "; the fit falls back to that limit")
            q, free, r, sol = ql, fl, rl, sl
            cost = float(r @ r)
            limits_taken.append(name)
            ident = _bingham_assess(model, q, free, r, limits_taken)
    params = model.si(q)
    v0_element = params["v0"]
    if "v0" in limits_taken:
        v0_element = _bingham_limit_v0(model, q, free, cost, m, kappa)
        warn.append(f"v0 -> 0 (the ideal Bingham model): the element keeps v0 = "
                    f"{v0_element:.3g} m/s, the largest the data cannot tell from 0")
        params["v0"] = v0_element
    ident.flags = {k: ident.flags[k] for k in BINGHAM_PARAMS}
    if "v0" in limits_taken:
        ident.flags["v0"].value = v0_element
    for k in BINGHAM_PARAMS:
        f = ident.flags[k]
        if not f.identifiable and k not in limits_taken:
            warn.append(f"{k} is not identifiable: {f.reason}")
    element = MRBingham(c0=params["c0"], fy=params["fy"], c0_i=params["c0_i"],
                        fy_i=params["fy_i"], v0=params["v0"], i_max=d.imax)
    pred = model.force(q) if "v0" not in limits_taken else _bingham_force(element, d)
    stderr = {k: ident.flags[k].stderr for k in BINGHAM_PARAMS}
    params["i_max"] = d.imax
    stderr["i_max"] = math.nan
    res = FitResult(model_name="mr-bingham", params=params, stderr=stderr,
                    nrmse=nrmse(d.f, pred), tests=_test_table(d, pred), model=element,
                    success=bool(sol.status > 0), message=str(sol.message), warnings=warn,
                    identifiability=ident)
    res.extra["per_current"] = per
    res.extra["limits"] = [BINGHAM_LIMITS[k].description for k in limits_taken]
    res.extra["currents"] = [float(c) for c in d.currents]
    return res


def _bingham_force(el: MRBingham, d: _MRData) -> np.ndarray:
    out = np.empty_like(d.f)
    for sl, t in zip(d.slices(), d.tests, strict=True):
        out[sl] = el.force_at(d.v[sl], t.current)
    return out


def _bingham_assess(model: _Bingham, q: np.ndarray, free: np.ndarray, r: np.ndarray,
                    at_limit: list[str]) -> Identifiability:
    """Identifiability in SI units (the Jacobian's columns divided by the scales)."""
    names = [n for n, f in zip(BINGHAM_PARAMS, free, strict=True) if f]
    j = model.jac(q)[:, free] / model.scale[free]
    vals = (q * model.scale)[free]
    at_bound = [n for k, n in enumerate(BINGHAM_PARAMS)
                if free[k] and q[k] >= model.hi[k] * (1.0 - 1e-6)]
    return assess(j, r, names, vals, limits=BINGHAM_LIMITS, segments=model.d.slices(),
                  fixed_at_limit=at_limit, at_bound=at_bound)


def _test_table(d: _MRData, pred: np.ndarray) -> list[dict[str, Any]]:
    rows = []
    for sl, t in zip(d.slices(), d.tests, strict=True):
        err = pred[sl] - d.f[sl]
        rows.append({"name": t.name, "current": t.current, "frequency": t.frequency,
                     "amplitude": t.amplitude, "samples": t.n, "nrmse": nrmse(d.f[sl], pred[sl]),
                     "rms_error": float(np.sqrt(np.mean(err ** 2))),
                     "force_range": float(np.ptp(d.f[sl]))})
    return rows


# --------------------------------------------------------------------------------------------
# Bouc-Wen
# --------------------------------------------------------------------------------------------


#: kernel code of the Bouc-Wen element (the rig driver's dispatch)
_BW_KIND = registry.get("controlled", "mr-bouc-wen").kind

#: periods of warm-up of a sine test before its record (from rest: z = 0, y = x)
WARM_PERIODS = 2


@njit(cache=True)
def _bw_histories(kind: int, rows: np.ndarray, t: np.ndarray, x: np.ndarray, v: np.ndarray,
                  offsets: np.ndarray, nwarm: np.ndarray, y0: np.ndarray, nsub: int,
                  warm: int, out: np.ndarray) -> None:
    """Force histories of the Bouc-Wen element ``rows[k]`` (its packed row, ``lag = 0``, kernel
    code ``kind``) along test ``k``'s record, by the rig's driver
    (:func:`truckdyn.rig.drive.drive_element`: RK4 with ``x, v`` linear inside each sample
    interval, ``nsub`` steps per interval); a test with ``nwarm[k] > 1`` first runs its first
    ``nwarm[k]`` intervals (one period, sample ``nwarm[k]`` at one period after the first)
    ``warm`` times from rest (``z = 0``, ``y = y0[k]``)."""
    ns = 3  # z, y and the command (constant: lag = 0)
    s0 = np.zeros(MAXSTATE)
    for k in range(offsets.shape[0] - 1):
        a = offsets[k]
        b = offsets[k + 1]
        s0[0] = 0.0
        s0[1] = y0[k]
        s0[2] = rows[k, 0]
        if nwarm[k] > 1:
            m = nwarm[k] + 1
            fw = np.empty(m)
            sw = np.empty((m, ns))
            for _ in range(warm):
                _drive(kind, rows[k], ns, t[a:a + m], x[a:a + m], v[a:a + m], s0, nsub,
                       False, fw, sw)
                for j in range(ns):
                    s0[j] = sw[m - 1, j]
            # (one period later: the phase of the record's start; the state is kept as it
            # is, not shifted by x[a] - x[a + nwarm]: a noisy displacement there would leave
            # an offset of y that the slow mode keeps for the whole test)
        _drive(kind, rows[k], ns, t[a:b], x[a:b], v[a:b], s0, nsub, False, out[a:b],
               np.empty((b - a, ns)))


class _BoucWen:
    """Parameters ``theta``: logarithms of ``_BW_LOG``, the others scaled linearly."""

    def __init__(self, d: _MRData, n: float) -> None:
        self.d, self.n = d, n
        amp = max(0.5 * float(np.ptp(d.x)), 1e-6)
        cr = d.fref / d.vref
        kr = d.fref / amp
        self.lin_scale = {"alpha_b": kr / d.imax * 10.0, "c0_b": cr / d.imax,
                          "c1_b": 10.0 * cr / d.imax, "k0": kr, "k1": kr, "x0": amp}
        self.nwarm = np.zeros(len(d.tests), dtype=np.int64)
        self.y0 = np.zeros(len(d.tests))
        for k, (sl, tst) in enumerate(zip(d.slices(), d.tests, strict=True)):
            self.y0[k] = float(np.mean(d.x[sl]))
            if tst.is_sine and tst.cycles >= 1.5:
                self.nwarm[k] = int(np.searchsorted(tst.time, tst.time[0] + 1.0 / tst.frequency))
            else:
                self.y0[k] = float(d.x[sl][0])
        self.nsub = 1
        self.nfev = 0
        self.out = np.empty(d.f.size)
        # bounds from the data: z_max between a quarter of the travel in one sample interval at
        # the largest speed (a sharper transition is invisible: the Bingham limit) and the
        # stroke; alpha z_max, c0, c1 within 20 times (1e-4 to 1e3 for c1) the data's scales
        dt = float(np.median(np.diff(d.tests[0].time)))
        self.z_min = 0.25 * d.vref * dt
        amax = max(0.5 * float(np.ptp(d.x)), 10.0 * self.z_min)
        bnd = {"alpha_a": (1e-6 * d.fref / amax, _COEF_MAX * d.fref / self.z_min),
               "c0_a": (1e-4 * cr, _COEF_MAX * cr), "c1_a": (1e-4 * cr, 1e3 * cr),
               "gamma": (1e-3 * amax ** -n, self.z_min ** -n),
               "beta": (1e-3 * amax ** -n, self.z_min ** -n)}
        self.alpha_b_max = _COEF_MAX * d.fref / self.z_min / d.imax
        lo, hi = [], []
        for name in BW_PARAMS:
            if name in _BW_LOG:
                lo.append(math.log(bnd[name][0]))
                hi.append(math.log(bnd[name][1]))
            elif name == "alpha_b":
                lo.append(0.0)
                hi.append(self.alpha_b_max / self.lin_scale[name])
            elif name == "x0":
                lo.append(-1e3)
                hi.append(1e3)
            else:
                lo.append(0.0)
                hi.append(1e3)
        self.lo, self.hi = np.array(lo), np.array(hi)

    def params(self, th: np.ndarray) -> dict[str, float]:
        out = {}
        for name, val in zip(BW_PARAMS, th, strict=True):
            out[name] = math.exp(val) if name in _BW_LOG else val * self.lin_scale[name]
        return out

    def theta(self, p: dict[str, float]) -> np.ndarray:
        return np.array([math.log(p[k]) if k in _BW_LOG else p[k] / self.lin_scale[k]
                         for k in BW_PARAMS])

    def dp_dtheta(self, th: np.ndarray) -> np.ndarray:
        p = self.params(th)
        return np.array([p[k] if k in _BW_LOG else self.lin_scale[k] for k in BW_PARAMS])

    def element(self, p: dict[str, float], command: float = 0.0) -> MRBoucWen:
        return MRBoucWen(**p, A=1.0, n=self.n, u_max=self.d.imax, command=command)

    def rows(self, p: dict[str, float]) -> np.ndarray:
        el = self.element(p)
        base = el.packed()
        rows = np.repeat(base[None, :], len(self.d.tests), axis=0)
        rows[:, 0] = [t.current for t in self.d.tests]
        return rows

    def set_nsub(self, th: np.ndarray, tol: float = 1e-4) -> None:
        """Substeps per sample by step doubling: the fewest ``n`` (1, 2, 4, ...) whose weighted
        histories differ from those of ``2 n`` by less than ``tol`` RMS (a tenth of the
        NRMSE digit that matters, well below 1 % noise)."""
        n = 1
        self.nsub = n
        f1 = self.force(th).copy()
        while n < _BW_MAX_NSUB:
            self.nsub = 2 * n
            f2 = self.force(th).copy()
            if not np.all(np.isfinite(f1)) or float(
                    np.sqrt(np.mean(((f1 - f2) * self.d.w) ** 2))) >= tol:
                n *= 2
                f1 = f2
                continue
            break
        self.nsub = n

    def force(self, th: np.ndarray) -> np.ndarray:
        d = self.d
        self.nfev += 1
        try:
            rows = self.rows(self.params(th))
        except InputError:
            self.out[:] = 1e30
            return self.out
        _bw_histories(_BW_KIND, rows, d.t, d.x, d.v, d.offsets, self.nwarm, self.y0,
                      self.nsub, WARM_PERIODS, self.out)
        return self.out

    def residual(self, th: np.ndarray) -> np.ndarray:
        r = (self.force(th) - self.d.f) * self.d.w
        r[~np.isfinite(r)] = 1e6
        return r

    def solve(self, th0: np.ndarray, free: np.ndarray, max_nfev: int) -> tuple[np.ndarray, Any]:
        return _fit_free(self.residual, th0, free, self.lo, self.hi, diff_step=1e-5,
                         max_nfev=max_nfev, ftol=1e-8, xtol=1e-8)

    def jac(self, th: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Central-difference Jacobian of the residuals in ``theta`` (free columns)."""
        cols = []
        for k in np.flatnonzero(free):
            h = 1e-4 * max(1.0, abs(th[k]))
            tp, tm = th.copy(), th.copy()
            tp[k] += h
            tm[k] = max(tm[k] - h, self.lo[k]) if self.lo[k] == 0.0 else tm[k] - h
            cols.append((self.residual(tp) - self.residual(tm)) / (tp[k] - tm[k]))
        return np.column_stack(cols)


def _subset(d: _MRData, per_current: int = 3) -> _MRData:
    """At most ``per_current`` tests per current (the slowest, the median and the fastest by
    peak speed) for the Bouc-Wen search; the data themselves when that is not much smaller."""
    pick: list[DamperTest] = []
    for cur in d.currents:
        ts = sorted((t for t in d.tests if t.current == cur),
                    key=lambda t: float(np.max(np.abs(t.velocity))))
        idx = sorted({0, len(ts) // 2, len(ts) - 1}) if len(ts) > per_current else range(len(ts))
        pick += [ts[i] for i in idx]
    if 2 * len(pick) > len(d.tests):
        return d
    return _MRData(pick, d.source)


def fit_bouc_wen(d: _MRData, progress: Callable[[str], None], n: float = 2.0) -> FitResult:
    warn: list[str] = []
    progress("stage 1/3: the Bingham fit (start)")
    bing = fit_bingham(d, lambda s: None)
    b = bing.params
    work = _subset(d)
    model = _BoucWen(work, n)
    # start: c0 ~ c_B, alpha z_max ~ f_B, z_max from v0 (module docstring), k1 from a regression
    amps = [t.amplitude for t in d.tests if t.is_sine] or [0.5 * float(np.ptp(d.x))]
    oms = [2 * math.pi * t.frequency for t in d.tests if t.is_sine] or [
        d.vref / max(0.5 * float(np.ptp(d.x)), 1e-6)]
    v0 = max(b["v0"], 1e-3 * d.vref)
    zm_b = float(np.median([v0 * v0 / (2.0 * a * w * w) for a in amps for w in oms]))
    resid = d.f - _bingham_force(bing.model, d)  # type: ignore[arg-type]
    coef, *_ = np.linalg.lstsq(np.column_stack([d.x, np.ones_like(d.x)]) * d.w[:, None],
                               resid * d.w, rcond=None)
    k1 = max(float(coef[0]), 0.0)
    x0 = -float(coef[1]) / k1 if k1 > 0.0 else 0.0
    best: tuple[float, np.ndarray] = (math.inf, np.zeros(len(BW_PARAMS)))
    progress("stage 2/3: start from the Bingham fit (grid over z_max and c1/c0)")
    for zf in (0.3, 1.0, 3.0):
        zm = max(zm_b * zf, 1e-6)
        for ratio in (5.0, 15.0):
            fac = (1.0 + ratio) / ratio  # the high-speed force c1/(c0 + c1) of the Bouc-Wen
            p = {"alpha_a": max(b["fy"], 1e-3 * d.fref) * fac / zm,
                 "alpha_b": b["fy_i"] * fac / zm,
                 "c0_a": max(b["c0"], 1e-3 * d.fref / d.vref) * fac, "c0_b": b["c0_i"] * fac,
                 "c1_a": ratio * max(b["c0"], 1e-3 * d.fref / d.vref) * fac,
                 "c1_b": ratio * b["c0_i"] * fac, "k0": 0.1 * k1 + 1e-3 * d.fref / zm_b,
                 "k1": k1, "x0": x0, "gamma": 0.5 / zm ** n, "beta": 0.5 / zm ** n}
            th = model.theta(p)
            if not math.isfinite(best[0]):
                model.set_nsub(th)
            r = model.residual(th)
            c = float(r @ r)
            if c < best[0]:
                best = (c, th)
    th0 = best[1]
    model.set_nsub(th0)
    progress(f"stage 3/3: all {len(BW_PARAMS)} parameters (bounded least squares, "
             f"{model.nsub} RK4 substeps per sample) on {len(work.tests)} of the "
             f"{len(d.tests)} tests")
    free = np.ones(len(BW_PARAMS), dtype=bool)
    th, sol = model.solve(th0, free, 25)
    nsub = model.nsub
    model.set_nsub(th)
    if model.nsub > nsub:
        th, sol = model.solve(th, free, 10)
    r = model.residual(th).copy()
    cost = float(r @ r)
    m = r.size
    kappa = autocorrelation_factor(r, work.slices())
    limits_taken: list[str] = []
    ident = _bw_assess(model, th, free, r, limits_taken)
    for name in ("alpha_b", "c0_b", "c1_b"):
        k = BW_PARAMS.index(name)
        if ident.flags[name].identifiable and th[k] > 1e-9:
            continue
        tl = th.copy()
        tl[k] = 0.0
        fl = free.copy()
        fl[k] = False
        tl, sl = model.solve(tl, fl, 10)
        rl = model.residual(tl).copy()
        if limit_test(cost, float(rl @ rl), m, int(free.sum()), kappa):
            progress(f"likelihood ratio: data consistent with {BW_LIMITS[name].description}; "
                     "the fit falls back to that limit")
            th, free, r, sol = tl, fl, rl, sl
            cost = float(r @ r)
            limits_taken.append(name)
            ident = _bw_assess(model, th, free, r, limits_taken)
    # the Bingham limit (c1 -> inf, z_max -> 0, k0, k1 -> 0): taken when the Bouc-Wen fit is not
    # significantly better (likelihood ratio, chi^2 with the difference of free parameters)
    rb = (_bingham_force(bing.model, work) - work.f) * work.w  # type: ignore[arg-type]
    cost_b = float(rb @ rb)
    dof = int(free.sum()) - sum(1 for f in bing.identifiability.flags.values()  # type: ignore
                                if not f.at_limit)
    s2 = kappa * cost / max(m - int(free.sum()), 1)
    if cost_b - cost <= float(chi2.ppf(0.99, max(dof, 1))) * s2:
        progress(f"likelihood ratio: the Bouc-Wen fit (NRMSE {nrmse(work.f, model.force(th)):.3%})"
                 f" is not significantly better than its Bingham limit (NRMSE "
                 f"{bing.nrmse:.3%}); the fit falls back to the Bingham model")
        bing.warnings.insert(0, "mr-bouc-wen: data consistent with the Bingham limit of the "
                             "Bouc-Wen model (c1 -> inf, z_max -> 0, k0, k1 -> 0); the result "
                             "is the Bingham fit")
        bing.extra["limits"] = ["the Bingham limit of the Bouc-Wen model",
                                *bing.extra["limits"]]
        bing.extra["bouc_wen"] = {"params": model.params(th), "nrmse": nrmse(
            work.f, model.force(th)), "evaluations": model.nfev, "tests": len(work.tests)}
        bing.extra["stages"] = {"evaluations": model.nfev, "substeps": model.nsub}
        return bing
    if work is not d:  # polish on all the tests
        progress(f"all {int(free.sum())} free parameters on all {len(d.tests)} tests")
        full = _BoucWen(d, n)
        full.nfev = model.nfev
        th = np.clip(full.theta(model.params(th)), full.lo, full.hi)
        full.set_nsub(th)
        th, sol = full.solve(th, free, 4)
        model = full
        r = model.residual(th).copy()
        ident = _bw_assess(model, th, free, r, limits_taken)
    params = model.params(th)
    for k in limits_taken:
        params[k] = 0.0
    ident.flags = {k: ident.flags[k] for k in BW_PARAMS}
    for k in BW_PARAMS:
        f = ident.flags[k]
        if not f.identifiable and k not in limits_taken:
            warn.append(f"{k} is not identifiable: {f.reason}")
    pred = model.force(th).copy()
    element = model.element(params)
    stderr = {k: ident.flags[k].stderr for k in BW_PARAMS}
    out = {**params, "A": 1.0, "n": n, "u_max": d.imax}
    stderr.update({"A": math.nan, "n": math.nan, "u_max": math.nan})
    res = FitResult(model_name="mr-bouc-wen", params=out, stderr=stderr,
                    nrmse=nrmse(d.f, pred), tests=_test_table(d, pred), model=element,
                    success=bool(sol.status > 0), message=str(sol.message), warnings=warn,
                    identifiability=ident)
    ident.notes.append("A = 1 and n fixed (the Bouc-Wen scale invariance z -> s z makes A, "
                       "alpha, gamma, beta redundant); compare alpha A, gamma A^(n-1), "
                       "beta A^(n-1) with parameters of another normalisation")
    res.extra["limits"] = [BW_LIMITS[k].description for k in limits_taken]
    res.extra["currents"] = [float(c) for c in d.currents]
    res.extra["bingham"] = {"params": bing.params, "nrmse": bing.nrmse}
    res.extra["stages"] = {"evaluations": model.nfev, "substeps": model.nsub}
    return res


def _bw_assess(model: _BoucWen, th: np.ndarray, free: np.ndarray, r: np.ndarray,
               at_limit: list[str]) -> Identifiability:
    names = [n for n, f in zip(BW_PARAMS, free, strict=True) if f]
    j = model.jac(th, free) / model.dp_dtheta(th)[free]
    p = model.params(th)
    # (a linear parameter at 0 is at its physical limit, not at a search bound)
    at_bound = [n for k, n in enumerate(BW_PARAMS) if free[k] and n not in BW_LIMITS
                and (abs(th[k] - model.hi[k]) < 1e-6
                     or (n in _BW_LOG and abs(th[k] - model.lo[k]) < 1e-6))]
    return assess(j, r, names, [p[k] for k in names], limits=BW_LIMITS,
                  segments=model.d.slices(), fixed_at_limit=at_limit, at_bound=at_bound)


def fit_mr(tests: list[DamperTest], source: str, model: str,
           progress: Callable[[str], None]) -> FitResult:
    """Fit ``model`` (``"mr-bingham"`` or ``"mr-bouc-wen"``) to tests at several currents."""
    check_currents(tests, source, model)
    d = _MRData(tests, source)
    if model == "mr-bingham":
        return fit_bingham(d, progress)
    return fit_bouc_wen(d, progress)


__all__ = ["BINGHAM_LIMITS", "BW_LIMITS", "MR_MODELS", "ParameterFlag", "check_currents",
           "fit_mr"]
