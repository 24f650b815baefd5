"""Least-squares identification of damper models from bench-test data.

:func:`fit_damper` follows the flowchart of Yang, Chen & Li (2015), Fig. 2.12, for the Besinger
model (:class:`~truckdyn.components.dampers.BesingerDamper`):

1. **Damping parameters** ``Cc, Ce, Cb, vlim, alpha`` from the force-velocity points by the
   piecewise objective of eq. 2.6 (``C(v) v`` below ``vlim``, ``Ce vlim + Cb (v - vlim)``
   above). For fixed ``(alpha, vlim)`` the law is linear in ``(Ce, Cc, Cb)``, so a grid over
   ``alpha`` (log-spaced from 1e-3 to 0.5 of the largest speed) and ``vlim`` (quantiles of the
   rebound speeds) is searched with a non-negative linear least-squares fit at each node
   (variable projection), then refined by bounded nonlinear least squares. No starting value is
   fixed in advance: all come from the data.
2. **Stiffness parameters** ``k1, k2`` from the force histories through the dynamic model (the
   series spring), damping held. The starting ``k1`` comes from the loops: regressing the force
   on displacement and velocity, ``F ~ a x + b v``, gives for a spring ``k`` in series with a
   damper ``c`` the lag ratio ``r = a/(omega b) = omega c/k`` and ``k = a (1 + r^2)/r^2``
   (a memoryless damper gives ``a = 0`` over whole cycles).
3. **Joint refinement** of all seven parameters on the force histories.

Each test's residuals are divided by its force range, so the objective is the sum of the
squared per-test NRMSE and every test counts. Parameters are searched as logarithms (positive)
with ``Ce/Cc`` bounded so the damper law stays monotone, and ``k2 >= 0``. The model is simulated
with the L-stable implicit driver of :mod:`truckdyn.components.dampers`, started for each sine
test from the state one period later (the periodic steady state) and for other tests from the
quasi-static state. Standard errors: ``sqrt(diag(s^2 (J^T J)^-1))`` with the Jacobian mapped
to SI parameters. ``"bilinear"`` (``Cc, Ce``) and ``"linear"`` (``c``) are linear least-squares
fits of the force-velocity points with the same weights; for ``"besinger"`` they are also
reported beside it (``result.extra["baselines"]``).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import least_squares, nnls

from truckdyn import _jitcache
from truckdyn.components.dampers import (
    MAX_DAMPING_RATIO,
    BesingerDamper,
    BilinearDamper,
    LinearDamper,
    besinger_drive_implicit,
    besinger_fc,
)
from truckdyn.errors import InputError
from truckdyn.identify.result import FitResult, nrmse, stderr_from_jacobian
from truckdyn.rig.damper_data import DamperTest, DamperTestData, check_test, read_damper_csv

_jitcache.refresh(__file__)  # cached kernels here call the component kernels of other files

MODELS = ("besinger", "bilinear", "linear")
BESINGER_PARAMS = ("Cc", "Ce", "Cb", "vlim", "alpha", "k1", "k2")
_LOG_RATIO_MAX = math.log(0.98 * MAX_DAMPING_RATIO)


@dataclass
class _Data:
    """The tests concatenated for the compiled simulation."""

    tests: list[DamperTest]
    t: np.ndarray
    v: np.ndarray
    x: np.ndarray
    f: np.ndarray
    w: np.ndarray          # per-sample residual weight 1/range of the test's force
    offsets: np.ndarray    # start index of each test (and the end)
    nwarm: np.ndarray      # samples of one period (0: start quasi-static)
    nsub: int = 1

    def slices(self) -> list[slice]:
        return [slice(int(self.offsets[i]), int(self.offsets[i + 1]))
                for i in range(len(self.tests))]


def _prepare(data: DamperTestData) -> _Data:
    tests = list(data)
    offsets = np.zeros(len(tests) + 1, dtype=np.int64)
    nwarm = np.zeros(len(tests), dtype=np.int64)
    for i, tst in enumerate(tests):
        offsets[i + 1] = offsets[i] + tst.n
        if tst.is_sine and tst.cycles >= 1.5:
            nwarm[i] = int(np.searchsorted(tst.time, tst.time[0] + 1.0 / tst.frequency))
    cat = {k: np.ascontiguousarray(np.concatenate([getattr(t, k) for t in tests]))
           for k in ("time", "velocity", "displacement", "force")}
    w = np.concatenate([np.full(t.n, 1.0 / max(float(np.ptp(t.force)), 1e-12)) for t in tests])
    return _Data(tests, cat["time"], cat["velocity"], cat["displacement"], cat["force"], w,
                 offsets, nwarm)


@njit(cache=True)
def _spring_deflection(k1: float, k2: float, f: float) -> float:
    y = f / k1
    if k2 == 0.0:
        return y
    for _ in range(60):  # Newton on the convex-concave odd cubic, started at the linear root
        g = y * (k1 + k2 * y * y) - f
        dy = g / (k1 + 3.0 * k2 * y * y)
        y -= dy
        if abs(dy) <= 1e-15 * (abs(y) + 1e-300):
            break
    return y


@njit(cache=True)
def _predict_besinger(p: np.ndarray, t: np.ndarray, v: np.ndarray, offsets: np.ndarray,
                      nwarm: np.ndarray, nsub: int, out: np.ndarray) -> None:
    """Force histories of all tests (warm-started over one period for sine tests)."""
    ntest = offsets.shape[0] - 1
    ytmp = np.empty(t.shape[0])
    for i in range(ntest):
        a = offsets[i]
        b = offsets[i + 1]
        y0 = _spring_deflection(p[8], p[9], besinger_fc(p, v[a]))
        nw = nwarm[i]
        if nw > 1:
            besinger_drive_implicit(p, t[a:a + nw + 1], v[a:a + nw + 1], y0, nsub,
                                    out[a:a + nw + 1], ytmp[a:a + nw + 1])
            y0 = ytmp[a + nw]
        besinger_drive_implicit(p, t[a:b], v[a:b], y0, nsub, out[a:b], ytmp[a:b])


def _as_data(data: DamperTestData | str | os.PathLike[str] | list[DamperTest]
             ) -> DamperTestData:
    if isinstance(data, str | os.PathLike):
        return read_damper_csv(data)
    if isinstance(data, DamperTestData):
        return data
    if isinstance(data, list | tuple) and all(isinstance(t, DamperTest) for t in data):
        return DamperTestData(list(data))
    raise InputError(f"fit_damper: expected damper test data or a CSV path, got {type(data)}")


def _check_directions(d: _Data, source: str, need_both: bool) -> None:
    if need_both:
        if not np.any(d.v < 0.0):
            raise InputError(f"{source}: no compression samples (velocity < 0): cannot "
                             "identify the compression damping")
        if not np.any(d.v > 0.0):
            raise InputError(f"{source}: no rebound samples (velocity > 0): cannot identify "
                             "the rebound damping")


# --------------------------------------------------------------------------------------------
# Besinger, stage 1: the static law from the force-velocity points (eq. 2.6)
# --------------------------------------------------------------------------------------------


def _static_columns(v: np.ndarray, alpha: float, vlim: float) -> np.ndarray:
    q = v / alpha
    g = q / np.sqrt(1.0 + q * q)
    low = v < vlim
    ce = np.where(low, 0.5 * v * (1.0 + g), vlim)
    cc = np.where(low, 0.5 * v * (1.0 - g), 0.0)
    cb = np.where(low, 0.0, v - vlim)
    return np.column_stack([ce, cc, cb])


def _static_law(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    cc = math.exp(theta[0])
    ce = cc * math.exp(theta[1])
    cb, vlim, alpha = (math.exp(a) for a in theta[2:5])
    c1, c2 = 0.5 * (ce - cc), 0.5 * (ce + cc)
    q = v / alpha
    low = v * (c1 * q / np.sqrt(1.0 + q * q) + c2)
    return np.where(v < vlim, low, ce * vlim + cb * (v - vlim))


def _fit_static(d: _Data) -> tuple[dict[str, float], bool, list[str]]:
    """Stage 1: (Cc, Ce, Cb, vlim, alpha) from F(v); returns params, knee found, warnings."""
    v, f, w = d.v, d.f, d.w
    vmax = float(np.max(np.abs(v)))
    vpos = v[v > 0.0]
    step = max(1, v.size // 4000)
    vs, fs_, ws = v[::step], f[::step], w[::step]
    alphas = np.geomspace(1e-3 * vmax, 0.5 * vmax, 25)
    vlims = [*np.quantile(vpos, np.linspace(0.3, 0.97, 18)), math.inf]
    best = (math.inf, 0.0, 0.0, np.zeros(3))
    for vl in vlims:
        for al in alphas:
            a = _static_columns(vs, al, vl) * ws[:, None]
            if not math.isfinite(vl):
                a = a[:, :2]
            coef, rnorm = nnls(a, fs_ * ws)
            if coef[0] <= 0.0 or coef[1] <= 0.0:
                continue
            if not math.isfinite(vl):
                coef = np.append(coef, coef[0])
            elif coef[2] <= 0.0:
                continue
            if max(coef[0], coef[1]) / min(coef[0], coef[1]) >= 0.98 * MAX_DAMPING_RATIO:
                continue
            if rnorm < best[0]:
                best = (rnorm, vl, al, coef)
    if not math.isfinite(best[0]):
        raise InputError("the force-velocity data do not fit a dissipative asymmetric damper "
                         "law (check the sign convention: force tension-positive, velocity "
                         "extension-positive)")
    _, vl, al, (ce, cc, cb) = best
    msgs: list[str] = []
    knee = math.isfinite(vl)
    if not knee:
        vl = 1.5 * float(np.max(vpos))
        msgs.append(f"no rebound knee in the data (largest rebound speed {np.max(vpos):.3g} "
                    f"m/s): vlim set to {vl:.3g} m/s and Cb = Ce; both are not identified")
    theta0 = np.log([cc, ce / cc, cb, vl, al])
    lo = np.array([-np.inf, -_LOG_RATIO_MAX, -np.inf, math.log(0.05 * vmax),
                   math.log(1e-4 * vmax)])
    hi = np.array([np.inf, _LOG_RATIO_MAX, np.inf, math.log(2.0 * vmax), math.log(2.0 * vmax)])
    theta0 = np.clip(theta0, lo + 1e-9, hi - 1e-9)
    free = np.array([True, True, knee, knee, True])

    def res(th: np.ndarray) -> np.ndarray:
        full = theta0.copy()
        full[free] = th
        return (_static_law(full, v) - f) * w

    sol = least_squares(res, theta0[free], bounds=(lo[free], hi[free]), method="trf")
    th = theta0.copy()
    th[free] = sol.x
    cc = math.exp(th[0])
    out = {"Cc": cc, "Ce": cc * math.exp(th[1]), "Cb": math.exp(th[2]),
           "vlim": math.exp(th[3]), "alpha": math.exp(th[4])}
    if not knee:
        out["Cb"] = out["Ce"]
    return out, knee, msgs


def _k1_start(d: _Data, c: float) -> float:
    """Series stiffness from the loops' lag (see the module docstring), median over tests."""
    ests: list[float] = []
    for sl, tst in zip(d.slices(), d.tests, strict=True):
        x = d.x[sl] - np.mean(d.x[sl])
        v = d.v[sl]
        f = d.f[sl]
        if tst.is_sine:
            n = int(math.floor(tst.cycles + 1e-9) * (tst.n - 1) / max(tst.cycles, 1e-9))
            n = max(min(n, tst.n - 1), 2)
            x, v, f = x[:n], v[:n], f[:n]
            om = 2.0 * math.pi * tst.frequency
        else:
            om = math.sqrt(float(np.mean(v * v)) / max(float(np.mean(x * x)), 1e-30))
        coef, *_ = np.linalg.lstsq(np.column_stack([x, v, np.ones_like(x)]), f, rcond=None)
        a, b = float(coef[0]), float(coef[1])
        if a > 0.0 and b > 0.0:
            r = a / (om * b)
            ests.append(a * (1.0 + r * r) / (r * r))
    if not ests:
        return 1e4 * c * 2.0 * math.pi * 10.0  # no measurable lag: a stiff start (tau ~ 0.02 ms)
    return float(np.median(ests))


# --------------------------------------------------------------------------------------------
# Besinger, stages 2-3: dynamic fit
# --------------------------------------------------------------------------------------------


class _Besinger:
    """Parameter map theta -> SI and the dynamic residual."""

    def __init__(self, d: _Data, k1_0: float) -> None:
        self.d = d
        fmax = float(np.max(np.abs(d.f)))
        self.yref2 = (fmax / k1_0) ** 2
        self.out = np.empty(d.t.size)

    def to_si(self, th: np.ndarray) -> dict[str, float]:
        cc = math.exp(th[0])
        k1 = math.exp(th[5])
        return {"Cc": cc, "Ce": cc * math.exp(th[1]), "Cb": math.exp(th[2]),
                "vlim": math.exp(th[3]), "alpha": math.exp(th[4]), "k1": k1,
                "k2": float(max(th[6], 0.0)) * k1 / self.yref2}

    def from_si(self, p: dict[str, float]) -> np.ndarray:
        return np.array([math.log(p["Cc"]), math.log(p["Ce"] / p["Cc"]), math.log(p["Cb"]),
                         math.log(p["vlim"]), math.log(p["alpha"]), math.log(p["k1"]),
                         p["k2"] * self.yref2 / p["k1"]])

    def dp_dtheta(self, th: np.ndarray) -> np.ndarray:
        p = self.to_si(th)
        m = np.zeros((7, 7))
        m[0, 0] = p["Cc"]
        m[1, 0] = m[1, 1] = p["Ce"]
        m[2, 2] = p["Cb"]
        m[3, 3] = p["vlim"]
        m[4, 4] = p["alpha"]
        m[5, 5] = p["k1"]
        m[6, 5] = p["k2"]
        m[6, 6] = p["k1"] / self.yref2
        return m

    def predict(self, th: np.ndarray) -> np.ndarray:
        p = self.to_si(th)
        row = BesingerDamper(**p).packed()
        _predict_besinger(row, self.d.t, self.d.v, self.d.offsets, self.d.nwarm, self.d.nsub,
                          self.out)
        return self.out

    def residual(self, th: np.ndarray) -> np.ndarray:
        return (self.predict(th) - self.d.f) * self.d.w


def _substeps(d: _Data, p: dict[str, float]) -> int:
    dmp = BesingerDamper(**p)
    tau = dmp.time_constant(max(float(np.max(np.abs(d.v))), 1e-3))
    dt = float(np.max(np.diff(d.t)[np.diff(d.t) > 0]))
    return int(min(max(1, math.ceil(dt / tau)), 50))


def _test_table(d: _Data, pred: np.ndarray) -> list[dict[str, Any]]:
    rows = []
    for sl, tst in zip(d.slices(), d.tests, strict=True):
        err = pred[sl] - d.f[sl]
        rows.append({"name": tst.name, "frequency": tst.frequency, "amplitude": tst.amplitude,
                     "samples": tst.n, "nrmse": nrmse(d.f[sl], pred[sl]),
                     "rms_error": float(np.sqrt(np.mean(err ** 2))),
                     "force_range": float(np.ptp(d.f[sl]))})
    return rows


def _fit_besinger(d: _Data, progress: Callable[[str], None]) -> FitResult:
    warn: list[str] = []
    progress("stage 1/3: damping parameters from the force-velocity points (eq. 2.6)")
    static, knee, msgs = _fit_static(d)
    warn += msgs
    c_mid = 0.5 * (static["Cc"] + static["Ce"])
    k1_0 = _k1_start(d, c_mid)
    p0 = dict(static, k1=k1_0, k2=0.0)
    d.nsub = _substeps(d, p0)
    model = _Besinger(d, k1_0)
    th0 = model.from_si(p0)
    n = 7
    lo = np.array([-np.inf, -_LOG_RATIO_MAX, -np.inf, -np.inf, -np.inf,
                   math.log(k1_0) - 3 * math.log(10.0), 0.0])
    hi = np.array([np.inf, _LOG_RATIO_MAX, np.inf, np.inf, np.inf,
                   math.log(k1_0) + 3 * math.log(10.0), 10.0])
    # stage 2: stiffness only
    progress(f"stage 2/3: stiffness k1, k2 from the loops (start k1 = {k1_0:.3g} N/m)")
    stiff = np.array([5, 6])

    def res_k(tk: np.ndarray) -> np.ndarray:
        th = th0.copy()
        th[stiff] = tk
        return model.residual(th)

    s2 = least_squares(res_k, th0[stiff], bounds=(lo[stiff], hi[stiff]), method="trf",
                       max_nfev=60)
    th1 = th0.copy()
    th1[stiff] = s2.x
    stage2 = model.to_si(th1)
    # stage 3: joint refinement
    progress("stage 3/3: joint refinement of all seven parameters")
    free = np.ones(n, dtype=bool)
    if not knee:
        free[2] = free[3] = False
    d.nsub = _substeps(d, model.to_si(th1))

    def res_all(tf: np.ndarray) -> np.ndarray:
        th = th1.copy()
        th[free] = tf
        return model.residual(th)

    s3 = least_squares(res_all, np.clip(th1[free], lo[free], hi[free]),
                       bounds=(lo[free], hi[free]), method="trf", max_nfev=200)
    th = th1.copy()
    th[free] = s3.x
    params = model.to_si(th)
    r = model.residual(th)
    pred = model.predict(th).copy()
    # standard errors in SI: J_p = J_theta (dp/dtheta)^-1 over the free parameters
    jac = np.zeros((r.size, n))
    jac[:, free] = s3.jac
    m = model.dp_dtheta(th)
    jp = jac[:, free] @ np.linalg.pinv(m[np.ix_(free, free)])
    # relative scaling keeps the SVD well conditioned (columns span ~15 decades in SI)
    scale = np.array([abs(params[k]) for k in BESINGER_PARAMS])[free]
    scale[scale == 0.0] = m[6, 6]
    se_free = stderr_from_jacobian(jp * scale, r, int(free.sum())) * scale
    stderr = dict.fromkeys(BESINGER_PARAMS, math.inf)
    for name, val in zip(np.array(BESINGER_PARAMS)[free], se_free, strict=True):
        stderr[str(name)] = float(val)
    success = bool(s3.status > 0)
    if not success:
        warn.append(f"fit did not converge: {s3.message}")
    for i, name in enumerate(BESINGER_PARAMS):
        if free[i] and (abs(th[i] - lo[i]) < 1e-6 or abs(th[i] - hi[i]) < 1e-6):
            if name == "k2" and th[i] <= 1e-6:
                continue  # k2 = 0 (a linear series spring) is a legitimate answer
            warn.append(f"{name} is at its search bound ({params[name]:.4g}): not identified "
                        "by these data")
    if stderr["k1"] > 0.5 * params["k1"]:
        warn.append("k1 is poorly identified (the loops show little series-spring lag)")
    tests = _test_table(d, pred)
    result = FitResult(model_name="besinger", params=params, stderr=stderr,
                       nrmse=nrmse(d.f, pred), tests=tests, model=BesingerDamper(**params),
                       success=success, message=str(s3.message), warnings=warn)
    result.extra["stages"] = {"static": static, "stiffness": stage2,
                              "evaluations": int(s2.nfev + s3.nfev)}
    return result


# --------------------------------------------------------------------------------------------
# Linear and bilinear
# --------------------------------------------------------------------------------------------


def _fit_linear_ls(d: _Data, cols: np.ndarray, names: tuple[str, ...]
                   ) -> tuple[dict[str, float], dict[str, float], np.ndarray]:
    a = cols * d.w[:, None]
    b = d.f * d.w
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    r = a @ coef - b
    se = stderr_from_jacobian(a, r, len(names))
    return (dict(zip(names, map(float, coef), strict=True)),
            dict(zip(names, map(float, se), strict=True)), cols @ coef)


def _fit_memoryless(d: _Data, model: str) -> FitResult:
    warn: list[str] = []
    if model == "linear":
        params, stderr, pred = _fit_linear_ls(d, d.v[:, None], ("c",))
        if params["c"] <= 0.0:
            raise InputError("linear fit: the force does not increase with velocity (c <= 0); "
                             "check the sign convention (force tension-positive)")
        element: Any = LinearDamper(**params)
    else:
        cols = np.column_stack([np.minimum(d.v, 0.0), np.maximum(d.v, 0.0)])
        params, stderr, pred = _fit_linear_ls(d, cols, ("Cc", "Ce"))
        if params["Cc"] <= 0.0 or params["Ce"] <= 0.0:
            raise InputError(f"bilinear fit: non-positive damping (Cc = {params['Cc']:.4g}, "
                             f"Ce = {params['Ce']:.4g}); check the sign convention")
        element = BilinearDamper(**params)
    return FitResult(model_name=model, params=params, stderr=stderr, nrmse=nrmse(d.f, pred),
                     tests=_test_table(d, pred), model=element, success=True,
                     message="linear least squares", warnings=warn)


def fit_damper(data: DamperTestData | str | os.PathLike[str] | list[DamperTest],
               model: str = "besinger", *, compare: bool | None = None,
               progress: Callable[[str], None] | None = None) -> FitResult:
    """Identify a damper model from bench-test data; see the module docstring.

    Parameters
    ----------
    data : test data (:class:`~truckdyn.rig.damper_data.DamperTestData`), a list of tests or
        the path of a damper CSV file.
    model : ``"besinger"``, ``"bilinear"`` or ``"linear"``.
    compare : also fit the linear and bilinear models and report them in
        ``result.extra["baselines"]`` (default: True for ``"besinger"``).
    progress : called with a line of text at each stage.

    Returns a :class:`~truckdyn.identify.result.FitResult` whose ``model`` is the fitted damper.
    A fit that does not converge is returned with ``success = False`` and a warning.
    """
    if model not in MODELS:
        raise InputError(f"model: unknown damper model {model!r} for fitting "
                         f"(one of: {', '.join(MODELS)})")
    ds = _as_data(data)
    if len(ds) == 0:
        raise InputError(f"{ds.source or 'data'}: no tests")
    for tst in ds:
        check_test(tst, ds.source)
    d = _prepare(ds)
    source = ds.source or "data"
    _check_directions(d, source, need_both=model != "linear")
    say = progress or (lambda s: None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if model == "besinger":
            res = _fit_besinger(d, say)
        else:
            res = _fit_memoryless(d, model)
    if compare is None:
        compare = model == "besinger"
    if compare:
        base = {}
        for m in ("linear", "bilinear"):
            if m == model:
                continue
            b = _fit_memoryless(d, m)
            base[m] = {"params": b.params, "stderr": b.stderr, "nrmse": b.nrmse,
                       "tests": {t["name"]: t["nrmse"] for t in b.tests}}
        res.extra["baselines"] = base
    res.extra["source"] = ds.source
    res.extra["velocity"] = sorted({t.velocity_source for t in ds})
    for w in res.warnings:
        say(f"warning: {w}")
    return res


