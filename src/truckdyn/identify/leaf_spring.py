"""Least-squares identification of leaf-spring models from test records.

The chapter identifies the five Fancher parameters of a truck leaf spring from its stepwise
loading and unloading test by least squares (Yang, Chen & Li 2015, sec. 2.1.2; model of Fancher
et al., SAE 800905, 1980). The Fancher load depends on the path, so the fit is made **through
the model's response along the recorded path**, never point by point:

    minimise  1/2 sum_tests sum_i (P_model(d_0..d_i; theta, P0_test) - P_i)^2

with ``theta = (k_upper, f_upper, k_lower, f_lower, beta)`` and one nuisance parameter per test,
the initial load ``P0`` (the state of the spring when the record starts, unknown in real data).
The model response is the exact closed form on each sample interval
(:func:`truckdyn.components.springs.fancher_path_jac`), whose forward sensitivities give the
exact Jacobian.

**Parametrisation: the limits as finite points.** A record may be consistent with one of the
model's two limits: the *frictionless* spring (equal envelopes; ``beta`` then has no effect and
the envelope differences trade against each other along a flat valley) and the *Coulomb band*
(``beta -> 0``, the load switches between the envelopes at once). Neither is a finite point of
logarithmic parameters. The fit therefore works in (:data:`FIT_PARAMS`)

    k_mean = (k_upper + k_lower)/2,  f_mean = (f_upper + f_lower)/2     (mean envelope)
    band_low, band_high = (P_u - P_l)/2 at the ends d_lo, d_hi of the tested range,  >= 0
    beta >= 0                                                           (transition length, m)

a linear map of the envelopes (so the exact Jacobian carries over by one matrix product). The
band half-widths, rather than ``k_upper - k_lower`` and ``f_upper - f_lower``, because the model
describes a hysteresis only where ``P_u >= P_l``: over the tested range that is exactly
``band_low, band_high >= 0`` (the band is linear in ``d``), and the frictionless spring is the
one point ``band_low = band_high = 0``. ``beta`` itself, not its inverse (it is a length in this
model, the decay length of ``exp(-|d - d0|/beta)``): ``beta = 0`` is the Coulomb band and is
evaluated exactly (every moving interval lands on the envelope). Bounds from the data: the band
half-widths up to the force range, ``beta`` up to ten deflection ranges, the initial loads within
a force range of the measured ones. The optimiser is a bounded Levenberg-Marquardt on the
damped normal equations with the exact Jacobian (:func:`_solve`).

**Sequence, limit tests and fall-back** (:mod:`.identifiability`): (1) the frictionless limit
``P = k d + f`` in closed form; (2) the score test of ``band_low = band_high = 0`` there
(``chi^2_2``; ``beta`` is a nuisance parameter only the alternative knows, so the test must
accept for every ``beta`` of a scan); if it accepts, the fit ends at the limit without the full
model; (3) the full fit from data-derived starts; (4) likelihood-ratio tests of the frictionless
limit and of the Coulomb band (refitted with ``beta = 0``). At the frictionless limit the result
has ``k_upper = k_lower``, ``f_upper = f_lower``, ``beta = nan`` and the element is a
:class:`LinearSpring` (when ``f = 0`` passes a further test) or a one-envelope Fancher spring; at
the Coulomb limit ``beta = 0`` is reported and the element uses the largest ``beta`` the data
cannot tell from it (the element needs ``beta > 0``). ``extra["limit"]`` names the limit model,
the flags give the reasons. Derivation and checks: ``docs/theory/identification.md``.

Starting values come from the data: each sample is labelled with its direction of motion and its
travel since the last reversal; on the long monotone runs, the samples far from a reversal lie on
an envelope, and straight lines through the loading and the unloading ones start
``k_upper, f_upper`` and ``k_lower, f_lower`` (the band clipped to ``>= 0``); ``beta`` starts at
the best point of a logarithmic scan of the objective with those envelopes, from ``1e-8`` to
``0.5`` of the deflection range (:data:`BETA_SCAN`; a nearly Coulomb band, ``beta`` far below
a sample's travel, has its minimum near the bottom); each ``P0`` at the first measured load.

Standard errors of the five reported parameters are ``sqrt(diag(s^2 (J^T J)^-1))`` at the optimum
(``s^2`` the residual variance), valid for independent noise of constant variance; the flags
(:func:`~truckdyn.identify.identifiability.assess`) inflate them by the residuals' correlation
time. ``model="linear"`` fits ``P = k d`` (the :class:`~truckdyn.components.springs.LinearSpring`
of the same data, the linearised spring a simple model would use) in closed form.

Noise on the measured deflection matters far more than its size suggests: fed to a
path-dependent model, every small spurious reversal (in a hold, near a turning point) is a small
friction loop, and a few hundredths of a millimetre bias ``beta`` and the offsets by tens of per
cent. ``deadband`` passes each record through a reversal dead band first
(:func:`reversal_deadband`, a centred play operator): a reversal counts only once the
deflection has come back by more than the dead band, and on monotone stretches the path is
unchanged. ``deadband="auto"`` sizes it from the data, six times a robust estimate of the
deflection noise (:func:`deflection_noise`).
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np
from numba import njit

from truckdyn import _jitcache
from truckdyn.components.base import pack
from truckdyn.components.springs import (
    FancherLeafSpring,
    LinearSpring,
    Spring,
    fancher_path,
    fancher_path_jac,
    fancher_row,
)
from truckdyn.errors import InputError
from truckdyn.identify.identifiability import (
    CHI2_1_99,
    Limit,
    ParameterFlag,
    assess,
    autocorrelation_factor,
    chi2_quantile,
    limit_test,
    score_test,
)
from truckdyn.identify.result import FitResult, nrmse, stderr_from_jacobian
from truckdyn.rig.leaf_spring import LeafSpringTest

_jitcache.refresh(__file__)  # cached kernels here call the component kernels of other files

FANCHER_PARAMS = ("k_upper", "f_upper", "k_lower", "f_lower", "beta")
LEAF_SPRING_FIT_MODELS = ("fancher", "linear")

TestData = LeafSpringTest | str | os.PathLike[str]


#: The fit parametrisation (see the module docstring): mean envelope, band half-widths at the
#: ends of the tested range, transition length
FIT_PARAMS = ("k_mean", "f_mean", "band_low", "band_high", "beta")

#: ``beta``'s starting scan: from this fraction of the deflection range to that one, this many
#: points, logarithmic (about six a decade)
BETA_SCAN = (1e-8, 0.5, 49)
#: Limits of the fit parametrisation: finite points at which the Fancher model is simpler
FANCHER_LIMITS = {
    "beta": Limit(0.0, "a Coulomb friction band (beta -> 0: the load switches between the "
                       "envelopes at once)"),
    "band_low": Limit(0.0, "envelopes that meet at the low end of the tested range"),
    "band_high": Limit(0.0, "envelopes that meet at the high end of the tested range"),
}
#: The joint limit band_low = band_high = 0: one envelope, no loss
FRICTIONLESS = Limit(0.0, "a frictionless spring (no hysteresis band)", implies=("beta",))
#: f_mean = 0 at the frictionless limit: the linear spring P = k d
NO_OFFSET = Limit(0.0, "a spring unloaded at its free position (no offset)")


def _as_tests(data: TestData | Sequence[TestData]) -> list[LeafSpringTest]:
    if data is None or not isinstance(data, LeafSpringTest | str | os.PathLike | Sequence):
        raise InputError(f"data: expected leaf-spring tests (LeafSpringTest) or CSV paths, "
                         f"got {type(data).__name__}")
    items = [data] if isinstance(data, LeafSpringTest | str | os.PathLike) else list(data)
    if not items:
        raise InputError("data: no test data given")
    tests = []
    for item in items:
        if isinstance(item, LeafSpringTest):
            tests.append(item)
        elif isinstance(item, str | os.PathLike):
            tests.append(LeafSpringTest.read_csv(item))
        else:
            raise InputError(f"fit_leaf_spring: expected LeafSpringTest or a CSV path, got "
                             f"{type(item).__name__}")
    return tests


def _label(test: LeafSpringTest, i: int) -> str:
    return test.meta.get("source") or test.name or f"test {i + 1}"


# --------------------------------------------------------------------------- deflection noise
@njit(cache=True)
def _deadband(d: np.ndarray, r: float, out: np.ndarray) -> None:
    y = d[0]
    direction = 0.0
    out[0] = d[0]
    for i in range(1, d.shape[0]):
        yn = y
        if yn < d[i] - r:
            yn = d[i] - r
        elif yn > d[i] + r:
            yn = d[i] + r
        if yn > y:
            direction = 1.0
        elif yn < y:
            direction = -1.0
        y = yn
        out[i] = y + r * direction


def reversal_deadband(deflection: np.ndarray, width: float) -> np.ndarray:
    """The deflection path with reversals smaller than ``width`` (m) removed.

    A play (backlash) operator of half-width ``width/2``, re-centred on the direction of its last
    motion: while the input moves one way the output equals it; a reversal passes only once the
    input has come back by ``width``, and the output then jumps to the input. Noise whose spread
    (peak to peak) is below ``width/2`` therefore leaves no reversal in a hold or on a monotone
    ramp. Compiled.
    """
    d = np.ascontiguousarray(deflection, dtype=float)
    if not (math.isfinite(width) and width >= 0.0):
        raise InputError(f"deadband must be a non-negative length, got {width!r}")
    out = np.empty_like(d)
    if d.size:
        _deadband(d, 0.5 * float(width), out)
    return out


def deflection_noise(deflection: np.ndarray) -> float:
    """Robust estimate (m) of white noise on a quasi-static deflection record.

    ``1.4826 MAD(second difference) / sqrt(6)``: second differences remove ramps and holds (zero
    for noise-free stepwise records) and leave the noise with variance ``6 s^2``; the median
    ignores the corners. Smooth sine records add their curvature, so the estimate is then an
    upper bound.
    """
    d2 = np.diff(np.asarray(deflection, dtype=float), 2)
    if d2.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def _small_reversal_fraction(d: np.ndarray) -> float:
    """Fraction of the samples that lie on monotone runs shorter than 1 % of the range."""
    direction, _, run_len = _branches(d)
    span = float(np.ptp(d))
    moving = direction != 0.0
    if span == 0.0 or not np.any(moving):
        return 0.0
    return float(np.count_nonzero(moving & (run_len < 0.01 * span)) / d.size)


# --------------------------------------------------------------------------- branch analysis
def _branches(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: direction of motion (+1 loading, -1 unloading, 0 before any motion), travel
    since the last reversal, and the length of the monotone run the sample belongs to."""
    dd = np.diff(d)
    tol = 1e-9 * max(float(np.ptp(d)), 1e-300)
    sgn = np.where(np.abs(dd) > tol, np.sign(dd), 0.0)
    idx = np.where(sgn != 0.0, np.arange(sgn.size), -1)
    idx = np.maximum.accumulate(idx)
    direc = np.where(idx >= 0, sgn[np.maximum(idx, 0)], 0.0)
    direction = np.concatenate([[0.0], direc])
    change = np.concatenate([[True], direction[1:] != direction[:-1]])
    run = np.cumsum(change) - 1
    step = np.concatenate([[0.0], np.abs(dd) * (sgn != 0.0)])
    cum = np.cumsum(step)
    first = np.flatnonzero(change)
    start_cum = cum[first] - step[first]
    travel = cum - start_cum[run]
    run_len = np.bincount(run, weights=step)[run]
    return direction, travel, run_len


def _envelope_start(d: np.ndarray, p: np.ndarray, direction: np.ndarray, travel: np.ndarray,
                    run_len: np.ndarray, sign: float) -> tuple[float, float] | None:
    on = direction == sign
    if not np.any(on):
        return None
    longest = float(np.max(run_len[on]))
    sel = on & (run_len >= 0.5 * longest) & (travel >= 0.4 * run_len)
    if np.unique(d[sel]).size < 3:
        sel = on
    if np.unique(d[sel]).size < 2:
        return None
    k, f = np.polyfit(d[sel], p[sel], 1)
    return float(k), float(f)


# --------------------------------------------------------------------------- the Fancher fit
def _row(theta: np.ndarray, beta_floor: float) -> np.ndarray:
    """Packed Fancher row of ``theta[:5]``; ``beta <= beta_floor`` is the Coulomb band itself
    (``1/beta = inf``: every step lands on the envelope, ``exp(-|dx|/beta) = 0``; the beta slot
    only scales a sensitivity that is then exactly zero)."""
    if theta[4] <= beta_floor:
        return pack([theta[0], theta[1], theta[2], theta[3], math.inf, 1.0])
    return fancher_row(*theta[:5])


class _FancherProblem:
    """Residuals and exact Jacobian of the Fancher fit over several tests (physical parameters
    ``k_upper, f_upper, k_lower, f_lower, beta`` and one initial load per test)."""

    def __init__(self, tests: list[LeafSpringTest]) -> None:
        self.x = [-t.deflection for t in tests]
        self.p = [t.force for t in tests]
        self.n = [len(t) for t in tests]
        self.m = len(tests)
        self.out = [np.empty(n) for n in self.n]
        self.jac_buf = [np.empty((n, 6)) for n in self.n]
        self.total = int(sum(self.n))
        span = max(float(np.ptp(np.concatenate(self.x))), 1e-300)
        self.beta_floor = 1e-12 * span
        self.nfev = 0

    def model(self, theta: np.ndarray) -> list[np.ndarray]:
        row = _row(theta, self.beta_floor)
        preds = []
        for i in range(self.m):
            fancher_path(row, self.x[i], -theta[5 + i], self.out[i])
            preds.append(-self.out[i].copy())
        return preds

    def residual(self, theta: np.ndarray) -> np.ndarray:
        self.nfev += 1
        row = _row(theta, self.beta_floor)
        for i in range(self.m):
            fancher_path(row, self.x[i], -theta[5 + i], self.out[i])
        return np.concatenate([-o - pp for o, pp in zip(self.out, self.p, strict=True)])

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        row = _row(theta, self.beta_floor)
        jac = np.zeros((self.total, 5 + self.m))
        at = 0
        for i in range(self.m):
            buf = self.jac_buf[i]
            fancher_path_jac(row, self.x[i], -theta[5 + i], self.out[i], buf)
            n = self.n[i]
            jac[at:at + n, :5] = -buf[:, :5]   # P = -F
            jac[at:at + n, 5 + i] = buf[:, 5]  # F0 = -P0, so dP/dP0 = dF/dF0
            at += n
        return jac

    def sse(self, theta: np.ndarray) -> float:
        r = self.residual(theta)
        return float(r @ r)


class _Band:
    """The fit parametrisation ``(k_mean, f_mean, band_low, band_high)`` of the envelopes.

    ``k_mean, f_mean``: the mean envelope ``(P_u + P_l)/2 = k_mean d + f_mean``; ``band_low``,
    ``band_high``: the band half-widths ``(P_u - P_l)/2`` at the ends ``d_lo, d_hi`` of the
    tested compression range. The map to ``(k_upper, f_upper, k_lower, f_lower)`` is linear
    (``M``), so the exact Jacobian is ``J_phys M``.
    """

    def __init__(self, d_lo: float, d_hi: float) -> None:
        self.d_lo, self.d_hi = d_lo, d_hi
        w = d_hi - d_lo
        c = d_lo / w
        self.M = np.array([[1.0, 0.0, -1.0 / w, 1.0 / w],        # k_upper
                           [0.0, 1.0, 1.0 + c, -c],              # f_upper
                           [1.0, 0.0, 1.0 / w, -1.0 / w],        # k_lower
                           [0.0, 1.0, -(1.0 + c), c]])           # f_lower
        self.M_inv = np.linalg.inv(self.M)

    def physical(self, u: np.ndarray) -> np.ndarray:
        th = u.copy()
        th[:4] = self.M @ u[:4]
        return th

    def fit_params(self, theta: np.ndarray) -> np.ndarray:
        u = theta.copy()
        u[:4] = self.M_inv @ theta[:4]
        return u

    def jacobian(self, jac_phys: np.ndarray) -> np.ndarray:
        j = jac_phys.copy()
        j[:, :4] = jac_phys[:, :4] @ self.M
        return j


def _solve(prob: _FancherProblem, band: _Band, u0: np.ndarray, free: np.ndarray,
           lo: np.ndarray, hi: np.ndarray, scale: np.ndarray, max_nfev: int) -> Any:
    """Bounded Levenberg-Marquardt over ``u[free]`` with the exact Jacobian.

    Marquardt's damped normal equations ``(H + lambda diag H) du = -g`` in the variables divided
    by ``scale`` (``H = J^T J`` and ``g = J^T r`` are ``n x n`` and ``n``: the tall Jacobian is
    reduced once per iteration, which is what makes this cheaper than an SVD-based trust region
    on records of thousands of samples), the step projected on the bounds, and the parameters
    that sit on a bound with the descent pointing outwards held for the step (an active set;
    Marquardt 1963, Kanzow, Yamashita & Fukushima 2004). Returns an object with ``u``, ``fun``
    (the residual), ``nfev``, ``status`` (``> 0`` converged, ``0`` the evaluation limit) and
    ``message``.
    """
    idx = np.flatnonzero(free)
    sc = scale[idx]
    lo_s, hi_s = lo[idx] / sc, hi[idx] / sc
    u = u0.copy()
    u[idx] = np.clip(u[idx], lo[idx], hi[idx])

    def evaluate(uu: np.ndarray) -> np.ndarray:
        return prob.residual(band.physical(uu))

    r = evaluate(u)
    cost = float(r @ r)
    nfev, lam, status = 1, 1e-3, 0
    message = f"the evaluation limit ({max_nfev}) was reached"
    while nfev < max_nfev:
        jac = band.jacobian(prob.jacobian(band.physical(u)))[:, idx] * sc
        hess = jac.T @ jac
        grad = jac.T @ r
        x = u[idx] / sc
        held = ((x <= lo_s) & (grad > 0.0)) | ((x >= hi_s) & (grad < 0.0))
        act = ~held
        if not np.any(act) or float(np.max(np.abs(grad[act]))) <= 1e-14 * max(cost, 1e-300):
            status, message = 1, "the gradient vanishes (a stationary point)"
            break
        diag = np.maximum(np.diag(hess)[act], 1e-30 * max(float(np.max(np.diag(hess))), 1e-300))
        improved = False
        while nfev < max_nfev:
            try:
                step = np.linalg.solve(hess[np.ix_(act, act)] + lam * np.diag(diag), -grad[act])
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            x_new = x.copy()
            x_new[act] += step
            x_new = np.clip(x_new, lo_s, hi_s)
            u_new = u.copy()
            u_new[idx] = x_new * sc
            r_new = evaluate(u_new)
            nfev += 1
            cost_new = float(r_new @ r_new) if np.all(np.isfinite(r_new)) else math.inf
            if cost_new < cost:
                dx = float(np.max(np.abs(x_new - x) / (np.abs(x) + 1.0)))
                small = cost - cost_new <= 1e-12 * cost or dx <= 1e-12
                u, r, cost, improved = u_new, r_new, cost_new, True
                lam = max(lam / 3.0, 1e-12)
                if small:
                    status, message = 2, "the cost and the step no longer change"
                break
            lam *= 4.0
            if lam > 1e16:
                status, message = 3, "no further decrease of the cost (a minimum)"
                break
        if status or not improved:
            break
    sol = SimpleNamespace(u=u, fun=r, nfev=nfev, status=status, message=message,
                          x=u[idx])
    return sol


def _affine(d: np.ndarray, p: np.ndarray, origin: bool) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    """The frictionless limit: ``P = k d + f`` (or ``k d`` with ``origin``) by least squares.
    Returns ``(coefficients, residual, jacobian)`` (residual = model - data)."""
    x = d[:, None] if origin else np.column_stack([d, np.ones_like(d)])
    coef, *_ = np.linalg.lstsq(x, p, rcond=None)
    return coef, x @ coef - p, x


def _segments(tests: list[LeafSpringTest]) -> list[slice]:
    sizes = np.cumsum([0] + [len(t) for t in tests])
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(sizes)]


def _with_fancher_flags(ident: Any, params: dict[str, float], stderr: dict[str, float],
                        limit_reasons: dict[str, str]) -> None:
    """Add flags for the four envelope parameters (reported) to the flags of the fit
    parametrisation (tested): standard errors from the fit, ``limit_reasons`` for those the
    fit set at a limit; the fit's own quantities follow."""
    flags: dict[str, ParameterFlag] = {}
    for k in FANCHER_PARAMS:
        if k == "beta":
            flags[k] = ident.flags[k]
            continue
        f = ParameterFlag(k, params[k], stderr[k])
        if k in limit_reasons:
            f.identifiable, f.reason, f.at_limit = False, limit_reasons[k], True
        elif not math.isfinite(f.stderr):
            f.identifiable, f.reason = False, "not determined by the data (unbounded " \
                                              "standard error)"
        elif k.startswith("k_") and not f.stderr < abs(f.value):
            f.identifiable, f.reason = False, "not determined by the data (standard error " \
                                              "exceeds the value)"
        flags[k] = f
    flags.update({k: f for k, f in ident.flags.items() if k not in flags})
    ident.flags = flags


def _frictionless_result(tests: list[LeafSpringTest], labels: list[str], how: str,
                         warnings: list[str], nfev: int) -> FitResult:
    """The frictionless limit of the Fancher model: one envelope, no band (``beta`` has no
    effect); with no offset either (a test ``f = 0``) the :class:`LinearSpring`."""
    d = np.concatenate([t.deflection for t in tests])
    p = np.concatenate([t.force for t in tests])
    segs = _segments(tests)
    coef, r, x = _affine(d, p, origin=False)
    coef0, r0, x0 = _affine(d, p, origin=True)
    kappa = autocorrelation_factor(r, segs)
    cost, cost0 = float(r @ r), float(r0 @ r0)
    exact = float(np.sqrt(np.mean(r0**2))) <= 1e-9 * float(np.ptp(p))
    origin = exact or limit_test(cost, cost0, d.size, 2, kappa)
    fixed = ["band_low", "band_high"]
    limits = {"band_low": FRICTIONLESS, "band_high": FRICTIONLESS, "f_mean": NO_OFFSET}
    if origin:
        k, f = float(coef0[0]), 0.0
        ident = assess(x0, r0, ["k_mean"], [k], segments=segs, limits=limits,
                       fixed_at_limit=[*fixed, "f_mean"])
        model: Spring | None = None
        try:
            model = LinearSpring(k)
        except InputError:
            pass
        limit = "linear spring (frictionless: no hysteresis band, unloaded at the free position)"
        pred = k * d
    else:
        k, f = float(coef[0]), float(coef[1])
        ident = assess(x, r, ["k_mean", "f_mean"], [k, f], segments=segs, limits=limits,
                       fixed_at_limit=fixed)
        model = None
        try:  # one envelope: beta has no effect (any positive value gives the same spring)
            model = FancherLeafSpring(k, f, k, f, float(np.ptp(d)))
        except InputError:
            pass
        limit = "frictionless spring (one envelope P = k d + f, no hysteresis band)"
        pred = k * d + f
    fl = ident.flags.get("f_mean")  # an offset may well be near zero
    if fl is not None and fl.reason is not None and fl.reason.startswith(
            "not determined by the data (standard error exceeds"):
        fl.identifiable, fl.reason = True, None
    ident.flags["beta"] = ParameterFlag("beta", math.nan, math.inf, False,
                                        "has no effect on a frictionless spring")
    ident.flags = {k: ident.flags[k] for k in FIT_PARAMS if k in ident.flags}
    se_k = ident.flags["k_mean"].stderr
    se_f = ident.flags["f_mean"].stderr if not origin else 0.0
    params = {"k_upper": k, "f_upper": f, "k_lower": k, "f_lower": f, "beta": math.nan}
    stderr = {"k_upper": se_k, "f_upper": se_f, "k_lower": se_k, "f_lower": se_f,
              "beta": math.inf}
    same = f"data consistent with {FRICTIONLESS.description}: equal to the upper envelope"
    reasons = {"k_lower": same, "f_lower": same}
    if origin:
        reasons["f_upper"] = f"data consistent with {NO_OFFSET.description}: fitted at the limit"
    _with_fancher_flags(ident, params, stderr, reasons)
    at = 0
    per_test = []
    for i, t in enumerate(tests):
        pm = pred[at:at + len(t)]
        at += len(t)
        per_test.append({"name": labels[i], "n": len(t), "nrmse": nrmse(t.force, pm),
                         "initial_load": float(pm[0]), "initial_load_stderr": 0.0})
    ok = model is not None
    warnings = [*warnings, f"no hysteresis: data consistent with a frictionless spring ({how}); "
                f"the fit falls back to the limit model, a {limit}"]
    return FitResult(
        model_name="fancher", params=params, stderr=stderr, nrmse=nrmse(p, pred),
        tests=per_test, model=model, success=ok,
        message=f"frictionless limit ({how})" if ok else
        f"the frictionless limit has a non-positive stiffness ({k:g} N/m)",
        warnings=warnings, identifiability=ident,
        extra={"n_samples": int(d.size), "nfev": int(nfev), "limit": limit,
               "element": model.to_dict() if model is not None else None,
               "frame": "compression positive (deflection = compression, force = load)"})


def _score_frictionless(prob: _FancherProblem, band: _Band, tests: list[LeafSpringTest],
                        span: float) -> tuple[bool, float]:
    """Score test of the frictionless limit (both band half-widths 0) at the fit of the limit
    model, for a scan of ``beta`` (it has no effect at the limit, so it is a nuisance parameter
    only the alternative knows: the limit is accepted when the test accepts it for every beta
    of the scan, the conservative choice, Davies 1987). White residuals are assumed (the null
    hypothesis: a frictionless spring and independent noise); a wrong form of the limit model
    then rejects it, and the full fit and its likelihood-ratio tests decide."""
    d = np.concatenate([t.deflection for t in tests])
    p = np.concatenate([t.force for t in tests])
    coef, r, _ = _affine(d, p, origin=False)
    k, f = float(coef[0]), float(coef[1])
    if float(np.sqrt(np.mean(r**2))) <= 1e-9 * float(np.ptp(p)):
        return True, 0.0  # the limit model fits to round-off: nothing left to explain
    worst = 0.0
    cols = [0, 1, 2, 3]  # k_mean, f_mean and the two band half-widths
    quantile = chi2_quantile(2)
    for beta in np.geomspace(1e-3 * span, span, 9):
        th = np.array([k, f, k, f, beta, *(k * t.deflection[0] + f for t in tests)])
        j = band.jacobian(prob.jacobian(th))[:, cols]
        ok, stat = score_test(j, r, [2, 3], kappa=1.0, quantile=quantile)
        worst = max(worst, stat)
        if not ok:
            return False, stat
    return True, worst


def _coulomb_beta(prob: _FancherProblem, theta: np.ndarray, cost0: float, s2: float,
                  span: float) -> float:
    """Largest ``beta`` (m) the data cannot tell from the abrupt switch (the other parameters
    held at the Coulomb fit): the cost may rise by the ``chi^2_1`` 99 % quantile of the
    residual variance. Bisection on ``log beta``; a conservative (small) value."""
    target = cost0 + CHI2_1_99 * s2
    lo, hi = prob.beta_floor, span
    th = theta.copy()

    def cost(b: float) -> float:
        th[4] = b
        return prob.sse(th)

    if cost(hi) <= target:
        return hi
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if cost(mid) <= target:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1.01:
            break
    return max(lo, 1e-9 * span)


def _fit_fancher(tests: list[LeafSpringTest], max_nfev: int | None) -> FitResult:
    labels = [_label(t, i) for i, t in enumerate(tests)]
    all_d = np.concatenate([t.deflection for t in tests])
    all_p = np.concatenate([t.force for t in tests])
    span = float(np.ptp(all_d))
    prange = float(np.ptp(all_p))
    if span <= 0.0:
        raise InputError(f"{labels[0]}: the deflection never changes; nothing to fit")
    if prange <= 0.0:
        raise InputError(f"{labels[0]}: the force never changes; nothing to fit")
    if all_d.size < 5 + len(tests) + 2:
        raise InputError(f"{labels[0]}: {all_d.size} samples are too few for the Fancher model "
                         f"(5 parameters and {len(tests)} initial load(s))")
    up, lo_env = [], []
    for t in tests:
        direction, travel, run_len = _branches(t.deflection)
        u = _envelope_start(t.deflection, t.force, direction, travel, run_len, 1.0)
        low = _envelope_start(t.deflection, t.force, direction, travel, run_len, -1.0)
        if u is not None:
            up.append((u, np.count_nonzero(direction > 0)))
        if low is not None:
            lo_env.append((low, np.count_nonzero(direction < 0)))
    where = ", ".join(labels)
    if not up:
        raise InputError(f"{where}: no loading branch (deflection never increases); the Fancher "
                         "model needs loading and unloading")
    if not lo_env:
        raise InputError(f"{where}: no unloading branch (deflection never decreases); the "
                         "Fancher model needs loading and unloading")
    warnings: list[str] = []
    for lab, t in zip(labels, tests, strict=True):
        frac = _small_reversal_fraction(t.deflection)
        if frac > 0.05:
            warnings.append(f"{lab}: {frac:.0%} of the samples are on reversals smaller than "
                            "1 % of the range (deflection noise?); each acts as a small "
                            "friction loop: fit with deadband='auto' (CLI --deadband auto)")
    prob = _FancherProblem(tests)
    band = _Band(float(np.min(all_d)), float(np.max(all_d)))
    nt = len(tests)
    # 1. the frictionless limit (closed form) and the score test there
    frictionless, score = _score_frictionless(prob, band, tests, span)
    if frictionless:
        return _frictionless_result(tests, labels, f"score statistic {score:.3g} <= "
                                    f"{chi2_quantile(2):.3g}", warnings, prob.nfev)
    # 2. starting values: envelope lines through the far-from-reversal samples (weighted mean
    # over the tests), the band clipped to >= 0 at the ends of the range, beta from a scan
    ku, fu = np.average([u for u, _ in up], axis=0, weights=[w for _, w in up])
    kl, fl = np.average([low for low, _ in lo_env], axis=0, weights=[w for _, w in lo_env])
    k_secant = abs(float(np.polyfit(all_d, all_p, 1)[0])) or prange / span
    ku = ku if ku > 0.0 else k_secant
    kl = kl if kl > 0.0 else k_secant
    p0s = [float(t.force[0]) for t in tests]
    u_env = band.fit_params(np.array([ku, fu, kl, fl, 1.0, *p0s]))
    u_env[2:4] = np.clip(u_env[2:4], 0.0, prange)
    th_env = band.physical(u_env)
    # down to 1e-8 of the range: a band that is nearly Coulomb (beta well below a sample's
    # travel, except near the reversals) has its own minimum there, which a scan starting at
    # 1e-4 of the range missed for a nearby one at a wrong lower envelope
    betas = np.geomspace(BETA_SCAN[0] * span, BETA_SCAN[1] * span, BETA_SCAN[2])
    costs = []
    for b in betas:
        th_env[4] = b
        costs.append(prob.sse(th_env))
    u0 = u_env.copy()
    u0[4] = float(betas[int(np.argmin(costs))])
    start = dict(zip(FANCHER_PARAMS, map(float, band.physical(u0)[:5]), strict=True))
    # 3. the full fit in the limit-friendly form, bounds from the data's ranges
    pmin, pmax = float(np.min(all_p)), float(np.max(all_p))
    lo = np.array([0.0, -np.inf, 0.0, 0.0, 0.0] + [pmin - prange] * nt)
    hi = np.array([np.inf, np.inf, prange, prange, 10.0 * span] + [pmax + prange] * nt)
    scale = np.array([prange / span, prange, prange, prange, span] + [prange] * nt)
    free = np.ones(5 + nt, dtype=bool)
    nfev = max_nfev if max_nfev is not None else 100 * (5 + nt)
    sol = _solve(prob, band, u0, free, lo, hi, scale, nfev)
    u = sol.u
    theta = band.physical(u)
    r = sol.fun.copy()
    cost = float(r @ r)
    m = r.size
    segs = _segments(tests)
    kappa = autocorrelation_factor(r, segs)
    ok = bool(sol.status > 0 and np.all(np.isfinite(theta)) and np.all(np.isfinite(r)))
    if sol.status == 0:
        message = (f"fit of the fancher model to {where} did not converge in {sol.nfev} "
                   "model evaluations")
    elif not ok:
        message = f"fit of the fancher model to {where} failed: {sol.message}"
    else:
        message = str(sol.message)
    # 4. likelihood-ratio tests of the limits: frictionless (2 band widths; the initial loads
    # and beta lose their meaning with them: 2 + tests degrees of freedom), then Coulomb
    limit = None
    if ok:
        _, r_f, _ = _affine(all_d, all_p, origin=False)
        if limit_test(cost, float(r_f @ r_f), m, 5 + nt, kappa, chi2_quantile(2 + nt)):
            return _frictionless_result(tests, labels, "likelihood ratio after the full fit",
                                        warnings, prob.nfev)
        # (a beta many standard errors from 0 cannot pass: the refit is skipped)
        jb = band.jacobian(prob.jacobian(theta))
        with np.errstate(invalid="ignore"):  # (beta = 0: its column vanishes)
            se_b = stderr_from_jacobian(np.linalg.qr(jb, mode="r"), r, jb.shape[1])[4]
        coulomb = False
        if not u[4] > 3.0 * se_b:
            u_c = u.copy()
            u_c[4] = 0.0
            free_c = free.copy()
            free_c[4] = False
            sol_c = _solve(prob, band, u_c, free_c, lo, hi, scale, nfev)
            r_c = sol_c.fun.copy()
            cost_c = float(r_c @ r_c)
            coulomb = sol_c.status > 0 and limit_test(cost, cost_c, m, 5 + nt, kappa)
        if coulomb:
            limit = "coulomb"
            sol, u, r, cost = sol_c, sol_c.u, r_c, cost_c
            theta = band.physical(u)
            free = free_c
    params = dict(zip(FANCHER_PARAMS, map(float, theta[:5]), strict=True))
    # identifiability in the fit parametrisation (its limits are finite points)
    jac_u = band.jacobian(prob.jacobian(theta))
    names_all = [*FIT_PARAMS, *(f"initial_load[{i}]" for i in range(nt))]
    names = [n for n, f in zip(names_all, free, strict=True) if f]
    at_bound = [n for i, n in enumerate(names_all) if free[i] and i < 5 and math.isfinite(hi[i])
                and abs(u[i] - hi[i]) <= 1e-6 * scale[i]]
    ident = assess(jac_u[:, free], r, names, u[free], limits=FANCHER_LIMITS, segments=segs,
                   at_bound=at_bound, fixed_at_limit=["beta"] if limit == "coulomb" else [])
    for i in range(nt):  # nuisance parameters: reported per test, not flagged
        ident.flags.pop(f"initial_load[{i}]")
    f = ident.flags["f_mean"]  # an offset may well be near zero
    if f.reason is not None and f.reason.startswith("not determined by the data (standard "
                                                    "error exceeds"):
        f.identifiable, f.reason = True, None
    ident.flags = {k: ident.flags[k] for k in FIT_PARAMS if k in ident.flags}
    # standard errors of the Fancher parameters: J^T J = R^T R (the small factor of a QR)
    jac_p = prob.jacobian(theta)[:, free]
    with np.errstate(invalid="ignore"):  # (an unbounded direction: inf, reported as such)
        se_free = stderr_from_jacobian(np.linalg.qr(jac_p, mode="r"), r, int(free.sum()))
    se = np.full(theta.size, math.inf)
    se[free] = se_free
    if limit == "coulomb":
        se[4] = 0.0
    stderr = dict(zip(FANCHER_PARAMS, map(float, se[:5]), strict=True))
    _with_fancher_flags(ident, params, stderr, {})
    preds = prob.model(theta)
    per_test = []
    for i, (t, pm) in enumerate(zip(tests, preds, strict=True)):
        per_test.append({"name": labels[i], "n": len(t), "nrmse": nrmse(t.force, pm),
                         "initial_load": float(theta[5 + i]),
                         "initial_load_stderr": float(se[5 + i])})
    extra: dict[str, Any] = {"n_samples": int(all_d.size), "nfev": int(prob.nfev),
                             "start": start, "limit": None,
                             "frame": "compression positive (deflection = compression, "
                                      "force = load)"}
    model: FancherLeafSpring | None = None
    element_params = dict(params)
    if limit == "coulomb":
        s2 = kappa * cost / max(m - int(free.sum()) - 1, 1)
        element_params["beta"] = _coulomb_beta(prob, theta, cost, s2, span)
        extra["limit"] = ("Coulomb friction band (beta = 0: the load switches between the "
                          "envelopes at once)")
        warnings.append(f"beta is not identifiable: data consistent with a Coulomb friction band; "
                        f"the fit falls back to beta = 0; the element handed over uses beta = "
                        f"{element_params['beta']:.3g} m, the largest transition length these "
                        "data cannot tell from an abrupt switch (the element needs beta > 0)")
    elif ok and not 1e-4 * span <= params["beta"] <= 10.0 * span:
        warnings.append(f"beta = {params['beta']:.3g} m is far outside the tested deflection "
                        f"range ({span:.3g} m): the data do not determine it")
    for k, fl in ident.flags.items():
        if ok and not fl.identifiable and not (limit == "coulomb" and k == "beta") \
                and (k not in params or k == "beta"):
            warnings.append(f"{k} is not identifiable: {fl.reason}")
    try:
        model = FancherLeafSpring(**element_params)
    except InputError as exc:
        ok = False
        message = f"fitted parameters are not a valid spring: {exc}"
    if model is not None:
        if limit == "coulomb":
            extra["element"] = model.to_dict()
        cross = model.envelope_crossing()
        if math.isfinite(cross) and float(np.min(all_d)) < cross < float(np.max(all_d)):
            warnings.append(f"the fitted envelopes cross at {cross * 1e3:.1f} mm, inside the "
                            "tested range: the model has no hysteresis band there")
    return FitResult(
        model_name="fancher", params=params, stderr=stderr,
        nrmse=nrmse(all_p, np.concatenate(preds)), tests=per_test, model=model, success=ok,
        message=message, warnings=warnings, identifiability=ident, extra=extra)


def _fit_linear(tests: list[LeafSpringTest]) -> FitResult:
    labels = [_label(t, i) for i, t in enumerate(tests)]
    d = np.concatenate([t.deflection for t in tests])
    p = np.concatenate([t.force for t in tests])
    sdd = float(d @ d)
    if sdd == 0.0:
        raise InputError(f"{', '.join(labels)}: the deflection is zero throughout; nothing to "
                         "fit")
    k = float(d @ p) / sdd
    pred = k * d
    resid = pred - p
    se = stderr_from_jacobian(d[:, None], resid, 1)
    model: LinearSpring | None = None
    ok, message = True, "closed-form least squares"
    try:
        model = LinearSpring(k)
    except InputError:
        ok, message = False, f"fitted stiffness is not positive ({k:g} N/m)"
    per_test = [{"name": labels[i], "n": len(t), "nrmse": nrmse(t.force, k * t.deflection)}
                for i, t in enumerate(tests)]
    sizes = np.cumsum([0] + [len(t) for t in tests])
    ident = assess(d[:, None], resid, ["k"], [k],
                   segments=[slice(int(a), int(b)) for a, b in itertools.pairwise(sizes)])
    return FitResult(model_name="linear", params={"k": k}, stderr={"k": float(se[0])},
                     nrmse=nrmse(p, pred), tests=per_test, model=model, success=ok,
                     message=message, identifiability=ident,
                     warnings=["a linear spring has no hysteresis: the loop area is not "
                               "represented"],
                     extra={"n_samples": int(d.size),
                            "frame": "compression positive (deflection = compression, "
                                     "force = load)"})


def fit_leaf_spring(data: TestData | Sequence[TestData], model: str = "fancher", *,
                    max_nfev: int | None = None,
                    deadband: float | str | None = None) -> FitResult:
    """Identify a leaf-spring model from one or several test records.

    ``data``: a :class:`~truckdyn.rig.leaf_spring.LeafSpringTest`, a CSV path, or a list of
    them (fitted together, one initial load each). ``model``: ``"fancher"`` (five parameters
    ``k_upper, f_upper, k_lower, f_lower, beta`` in the compression frame) or ``"linear"``
    (``k``). ``max_nfev`` bounds the model evaluations of the Fancher fit (default ``100 n``).
    ``deadband``: reversal dead band (m) applied to each record's deflection before the Fancher
    fit, ``"auto"`` to size it from the data (see the module docstring), or ``None`` (default)
    for none; the widths used are in ``extra["deadband"]``.

    Returns a :class:`~truckdyn.identify.result.FitResult` with ``params``, ``stderr``,
    ``nrmse`` (overall and per test in ``tests``) and ``.model`` (the fitted spring). A fit that
    does not converge returns ``success=False`` and says why in ``message`` (the CLI turns that
    into an error, exit status 2); bad data raise :class:`~truckdyn.errors.InputError`. A
    Fancher fit whose data are consistent with a limit model (a frictionless spring, a Coulomb
    band) ends at that limit: ``extra["limit"]`` names it, ``.model`` is the limit element (a
    :class:`LinearSpring` for an elastic spring without offset) and ``identifiability`` says
    which parameters are at their limits and why (module docstring).
    """
    if model not in LEAF_SPRING_FIT_MODELS:
        raise InputError(f"unknown leaf-spring fit model {model!r} "
                         f"(known: {', '.join(LEAF_SPRING_FIT_MODELS)})")
    tests = _as_tests(data)
    if max_nfev is not None and (isinstance(max_nfev, bool) or not isinstance(max_nfev, int)
                                 or max_nfev < 1):
        raise InputError(f"max_nfev: must be a positive whole number, got {max_nfev!r}")
    if model == "linear":
        return _fit_linear(tests)
    widths = [_deadband_width(t, deadband) for t in tests]
    if any(w > 0.0 for w in widths):
        tests = [LeafSpringTest(t.time, reversal_deadband(t.deflection, w), t.force,
                                name=t.name, meta=dict(t.meta)) for t, w in
                 zip(tests, widths, strict=True)]
    res = _fit_fancher(tests, max_nfev)
    res.extra["deadband"] = widths
    return res


def _deadband_width(test: LeafSpringTest, deadband: float | str | None) -> float:
    if deadband is None:
        return 0.0
    if isinstance(deadband, str):
        if deadband.strip().lower() != "auto":
            raise InputError(f"deadband: expected a length in m or 'auto', got {deadband!r}")
        return 6.0 * deflection_noise(test.deflection)
    width = float(deadband)
    if not (math.isfinite(width) and width >= 0.0):
        raise InputError(f"deadband: must be a non-negative length, got {deadband!r}")
    return width


__all__ = [
    "FANCHER_PARAMS",
    "LEAF_SPRING_FIT_MODELS",
    "deflection_noise",
    "fit_leaf_spring",
    "reversal_deadband",
]
