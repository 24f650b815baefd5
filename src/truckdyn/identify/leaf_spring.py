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
exact Jacobian; the optimiser is scipy's ``least_squares`` with MINPACK's Levenberg-Marquardt
method on ``log k_upper``, ``log k_lower`` and ``log beta`` (so that they stay positive without
bounds) and the offsets and initial loads as they are.

Starting values come from the data: each sample is labelled with its direction of motion and its
travel since the last reversal; on the long monotone runs, the samples far from a reversal lie on
an envelope, and straight lines through the loading and the unloading ones start
``k_upper, f_upper`` and ``k_lower, f_lower``; ``beta`` starts at the best point of a
logarithmic scan of the objective with those envelopes; each ``P0`` at the first measured load.

Standard errors are ``sqrt(diag(s^2 (J^T J)^-1))`` at the optimum (``s^2`` the residual
variance), valid for independent noise of constant variance. ``model="linear"`` fits
``P = k d`` (the :class:`~truckdyn.components.springs.LinearSpring` of the same data, the
linearised spring a simple model would use) in closed form.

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

import numpy as np
from numba import njit
from scipy.optimize import least_squares

from truckdyn import _jitcache
from truckdyn.components.springs import (
    FancherLeafSpring,
    LinearSpring,
    fancher_path,
    fancher_path_jac,
    fancher_row,
)
from truckdyn.errors import InputError
from truckdyn.identify.identifiability import Limit, assess
from truckdyn.identify.result import FitResult, nrmse, stderr_from_jacobian
from truckdyn.rig.leaf_spring import LeafSpringTest

_jitcache.refresh(__file__)  # cached kernels here call the component kernels of other files

FANCHER_PARAMS = ("k_upper", "f_upper", "k_lower", "f_lower", "beta")
LEAF_SPRING_FIT_MODELS = ("fancher", "linear")

TestData = LeafSpringTest | str | os.PathLike[str]


#: Limit of the Fancher parameters: ``beta -> 0`` switches between the envelopes at once
FANCHER_LIMITS = {"beta": Limit(0.0, "a Coulomb friction band (beta -> 0: the load switches "
                                     "between the envelopes at once)")}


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
class _FancherProblem:
    """Residuals and exact Jacobian of the Fancher fit over several tests."""

    def __init__(self, tests: list[LeafSpringTest]) -> None:
        self.x = [-t.deflection for t in tests]
        self.p = [t.force for t in tests]
        self.n = [len(t) for t in tests]
        self.m = len(tests)
        self.out = [np.empty(n) for n in self.n]
        self.jac_buf = [np.empty((n, 6)) for n in self.n]
        self.total = int(sum(self.n))

    def model(self, theta: np.ndarray) -> list[np.ndarray]:
        row = fancher_row(*theta[:5])
        preds = []
        for i in range(self.m):
            fancher_path_jac(row, self.x[i], -theta[5 + i], self.out[i], self.jac_buf[i])
            preds.append(-self.out[i].copy())
        return preds

    def residual(self, theta: np.ndarray) -> np.ndarray:
        row = fancher_row(*theta[:5])
        for i in range(self.m):
            fancher_path(row, self.x[i], -theta[5 + i], self.out[i])
        return np.concatenate([-o - pp for o, pp in zip(self.out, self.p, strict=True)])

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        row = fancher_row(*theta[:5])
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
    up, lo = [], []
    for t in tests:
        direction, travel, run_len = _branches(t.deflection)
        u = _envelope_start(t.deflection, t.force, direction, travel, run_len, 1.0)
        low = _envelope_start(t.deflection, t.force, direction, travel, run_len, -1.0)
        if u is not None:
            up.append((u, np.count_nonzero(direction > 0)))
        if low is not None:
            lo.append((low, np.count_nonzero(direction < 0)))
    where = ", ".join(labels)
    if not up:
        raise InputError(f"{where}: no loading branch (deflection never increases); the Fancher "
                         "model needs loading and unloading")
    if not lo:
        raise InputError(f"{where}: no unloading branch (deflection never decreases); the "
                         "Fancher model needs loading and unloading")
    # weighted mean of the per-test envelope lines
    ku, fu = np.average([u for u, _ in up], axis=0, weights=[w for _, w in up])
    kl, fl = np.average([low for low, _ in lo], axis=0, weights=[w for _, w in lo])
    k_secant = abs(float(np.polyfit(all_d, all_p, 1)[0])) or prange / span
    ku = ku if ku > 0.0 else k_secant
    kl = kl if kl > 0.0 else k_secant
    prob = _FancherProblem(tests)
    p0s = [float(t.force[0]) for t in tests]
    betas = np.geomspace(1e-4 * span, 0.5 * span, 25)
    costs = [prob.sse(np.array([ku, fu, kl, fl, b, *p0s])) for b in betas]
    beta0 = float(betas[int(np.argmin(costs))])
    theta0 = np.array([ku, fu, kl, fl, beta0, *p0s])
    start = dict(zip(FANCHER_PARAMS, map(float, theta0[:5]), strict=True))

    # k_upper, k_lower and beta are positive: the optimiser works on their logarithms, which
    # keeps them so without bounds and lets MINPACK's Levenberg-Marquardt (QR based, fast on a
    # tall Jacobian) do the work
    logs = np.array([0, 2, 4])

    def theta_of(u: np.ndarray) -> np.ndarray:
        th = u.copy()
        th[logs] = np.exp(u[logs])
        return th

    def fun(u: np.ndarray) -> np.ndarray:
        return prob.residual(theta_of(u))

    def jac(u: np.ndarray) -> np.ndarray:
        th = theta_of(u)
        j = prob.jacobian(th)
        j[:, logs] *= th[logs]
        return j

    u0 = theta0.copy()
    u0[logs] = np.log(theta0[logs])
    scale = np.array([1.0, prange, 1.0, prange, 1.0] + [prange] * len(tests))
    nfev = max_nfev if max_nfev is not None else 100 * theta0.size
    res = least_squares(fun, u0, jac=jac, method="lm", x_scale=scale, max_nfev=nfev,
                        xtol=1e-12, ftol=1e-12, gtol=1e-10)
    theta = theta_of(res.x)
    ok = bool(res.status > 0 and np.all(np.isfinite(theta)) and np.all(np.isfinite(res.fun)))
    if res.status == 0:
        message = (f"fit of the fancher model to {where} did not converge in {res.nfev} "
                   "model evaluations")
    elif not ok:
        message = f"fit of the fancher model to {where} failed: {res.message}"
    else:
        message = str(res.message)
    # standard errors in the physical parameters; J^T J = R^T R, so the small triangular factor
    # of a QR gives them cheaply
    jac_full = prob.jacobian(theta)
    jac_r = np.linalg.qr(jac_full, mode="r")
    se = stderr_from_jacobian(jac_r, res.fun, theta.size)
    sizes = np.cumsum([0] + [len(t) for t in tests])
    ident = assess(jac_full, res.fun, [*FANCHER_PARAMS, *(f"initial_load[{i}]" for i in
                                                          range(len(tests)))],
                   theta, limits=FANCHER_LIMITS,
                   segments=[slice(int(a), int(b)) for a, b in itertools.pairwise(sizes)])
    for i in range(len(tests)):  # nuisance parameters: reported per test, not flagged
        ident.flags.pop(f"initial_load[{i}]")
    for k in ("f_upper", "f_lower"):  # an offset may well be near zero
        f = ident.flags[k]
        if f.reason is not None and f.reason.startswith("not determined by the data (standard "
                                                        "error exceeds"):
            f.identifiable, f.reason = True, None
    params = dict(zip(FANCHER_PARAMS, map(float, theta[:5]), strict=True))
    stderr = dict(zip(FANCHER_PARAMS, map(float, se[:5]), strict=True))
    preds = prob.model(theta)
    per_test = []
    for i, (t, pm) in enumerate(zip(tests, preds, strict=True)):
        per_test.append({"name": labels[i], "n": len(t), "nrmse": nrmse(t.force, pm),
                         "initial_load": float(theta[5 + i]),
                         "initial_load_stderr": float(se[5 + i])})
    warnings: list[str] = []
    for lab, t in zip(labels, tests, strict=True):
        frac = _small_reversal_fraction(t.deflection)
        if frac > 0.05:
            warnings.append(f"{lab}: {frac:.0%} of the samples are on reversals smaller than "
                            "1 % of the range (deflection noise?); each acts as a small "
                            "friction loop: fit with deadband='auto' (CLI --deadband auto)")
    if ok and not 1e-4 * span <= params["beta"] <= 10.0 * span:
        warnings.append(f"beta = {params['beta']:.3g} m is far outside the tested deflection "
                        f"range ({span:.3g} m): the data do not determine it")
    for k in ("k_upper", "k_lower", "beta"):  # (an offset may well be near zero)
        if ok and not stderr[k] < abs(params[k]):
            warnings.append(f"{k} is not determined by the data (standard error "
                            f"{stderr[k]:.3g} >= |value|)")
    model: FancherLeafSpring | None = None
    try:
        model = FancherLeafSpring(**params)
    except InputError as exc:
        ok = False
        message = f"fitted parameters are not a valid spring: {exc}"
    if model is not None:
        cross = model.envelope_crossing()
        if math.isfinite(cross) and float(np.min(all_d)) < cross < float(np.max(all_d)):
            warnings.append(f"the fitted envelopes cross at {cross * 1e3:.1f} mm, inside the "
                            "tested range: the model has no hysteresis band there")
    return FitResult(
        model_name="fancher", params=params, stderr=stderr,
        nrmse=nrmse(all_p, np.concatenate(preds)), tests=per_test, model=model, success=ok,
        message=message, warnings=warnings, identifiability=ident,
        extra={"n_samples": int(all_d.size), "nfev": int(res.nfev), "start": start,
               "frame": "compression positive (deflection = compression, force = load)"})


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
    into an error, exit status 2); bad data raise :class:`~truckdyn.errors.InputError`.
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
