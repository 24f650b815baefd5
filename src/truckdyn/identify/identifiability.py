"""Identifiability of fitted parameters: standard errors, correlations, limits and flags.

One function, :func:`assess`, takes the Jacobian of the weighted residuals of *any* least-squares
fit at its optimum (columns in the units the parameters are reported in), the residuals and the
parameter values, and says for each parameter whether the data determine it, and if not why:

* **singular direction**: the Jacobian has (numerically) no rank in a direction that involves
  the parameter: the standard error is unbounded (``inf``);
* **limit**: a parameter with a *limit* (a finite point of the parametrisation at which the
  model reduces to a simpler one: a series compliance ``1/k1 = 0`` for a rigid spring, a
  hysteresis width 0 for an elastic spring, ``alpha = 0`` for the bilinear law) whose value lies
  within ``z`` standard errors of it (default 2): the data are consistent with the limit model,
  and the reason says which (e.g. "data consistent with a rigid series spring");
* **correlation**: ``|corr(i, j)| > max_corr`` (default 0.99): only a combination of the two is
  determined;
* **relative error**: a standard error larger than the value itself (parameters without a limit);
* **irrelevant**: a parameter that has no effect once another sits at its limit (the cubic
  series stiffness of a rigid spring), named by the limit's ``implies``.

Covariance: ``C = s^2 kappa (J^T J)^-1`` with ``s^2 = r^T r / (m - n)`` and ``kappa`` the
integrated autocorrelation time of the residuals (:func:`autocorrelation_factor`), so that the
errors stay honest when the residuals are not white: model-form error (a real damper is not a
Besinger damper) leaves smooth, correlated residuals whose effective number of independent
samples is ``m / kappa``, not ``m`` (the variance inflation of the mean of a correlated series;
Priestley, *Spectral Analysis and Time Series*, Academic Press 1981, ch. 5; the window of
Sokal, "Monte Carlo methods in statistical mechanics: foundations and new algorithms", 1997, for
the sum). This inflation is exact for regressors that vary slowly over the residuals'
correlation time and conservative otherwise. The inverse is taken
by an SVD of the column-scaled Jacobian (columns span many decades in SI). A fit whose records
have noise levels of their own (the air spring's: bench noise a fraction of each test's spread)
asks for one residual variance per record (``record_variance``; :func:`covariance` with
``records``, White's sandwich).

:func:`limit_test` is the likelihood-ratio check a fit uses before it falls back to a limit
model: the fall-back is taken when the cost rises by less than the ``chi^2_1`` quantile
(default 99 %) of the residual variance (inflated by ``kappa``). The machinery knows nothing of
dampers: the damper, leaf-spring and air-spring fits use it, and so can any later fit (an MR
damper) that supplies its Jacobian and its limits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: chi^2 quantile with one degree of freedom at 99 %: the default threshold of limit_test
CHI2_1_99 = 6.634896601021213


@dataclass(frozen=True)
class Limit:
    """A finite point of a parameter at which the model reduces to a simpler one.

    ``value``: the limit in the parameter's reported units (e.g. ``0.0`` for a compliance);
    ``description``: what the data are then consistent with ("a rigid series spring");
    ``implies``: parameters that have no effect at the limit.
    """

    value: float
    description: str
    implies: tuple[str, ...] = ()


@dataclass
class ParameterFlag:
    """Identifiability of one parameter."""

    name: str
    value: float
    stderr: float
    identifiable: bool = True
    reason: str | None = None
    at_limit: bool = False

    def to_json(self) -> dict[str, Any]:
        se = self.stderr if math.isfinite(self.stderr) else None
        val = self.value if math.isfinite(self.value) else None
        return {"value": val, "stderr": se, "identifiable": self.identifiable,
                "reason": self.reason}


@dataclass
class Identifiability:
    """Result of :func:`assess`: one flag per parameter, the correlation matrix, ``kappa``."""

    flags: dict[str, ParameterFlag]
    correlation: np.ndarray
    names: list[str]
    kappa: float = 1.0
    notes: list[str] = field(default_factory=list)

    def stderr(self) -> dict[str, float]:
        return {k: f.stderr for k, f in self.flags.items()}

    def unidentified(self) -> list[str]:
        return [k for k, f in self.flags.items() if not f.identifiable]

    def to_json(self) -> dict[str, Any]:
        corr = [[float(c) if math.isfinite(c) else None for c in row] for row in self.correlation]
        return {"parameters": {k: f.to_json() for k, f in self.flags.items()},
                "correlation": {"names": list(self.names), "matrix": corr},
                "residual_correlation_time": float(self.kappa), "notes": list(self.notes)}


def autocorrelation_factor(residual: np.ndarray, segments: Sequence[slice] | None = None,
                           max_lag: int = 2000) -> float:
    """Integrated autocorrelation time ``kappa = 1 + 2 sum_k rho_k`` of the residuals (>= 1).

    ``rho_k`` is the lag-``k`` autocorrelation, pooled over ``segments`` (one per test, so that
    no lag spans two records); the sum runs up to Sokal's self-consistent window (the first
    ``K`` with ``K >= 5 kappa(K)``) or ``max_lag``. White residuals give about 1; the smooth
    residuals of a wrong model form give tens to hundreds.
    """
    r = np.asarray(residual, dtype=float)
    segs = list(segments) if segments else [slice(0, r.size)]
    parts = [r[s] - np.mean(r[s]) for s in segs if r[s].size > 2]
    if not parts:
        return 1.0
    nmax = max(p.size for p in parts)
    lags = int(min(max_lag, nmax - 1))
    acf = np.zeros(lags + 1)
    var = 0.0
    for p in parts:
        n = p.size
        nfft = 1 << math.ceil(math.log2(2 * n))
        f = np.fft.rfft(p, nfft)
        c = np.fft.irfft(f * np.conj(f), nfft)[: lags + 1]
        k = min(lags + 1, n)
        acf[:k] += c[:k]
        var += float(c[0])
    if var <= 0.0:
        return 1.0
    rho = acf / var
    kappa = 1.0
    for k in range(1, lags + 1):
        kappa += 2.0 * rho[k]
        if k >= 5.0 * kappa:
            break
    return float(max(kappa, 1.0))


def covariance(jac: np.ndarray, residual: np.ndarray, kappa: float = 1.0,
               dof: int | None = None, records: Sequence[slice] | None = None) -> np.ndarray:
    """``s^2 kappa (J^T J)^+``; unbounded directions give ``inf`` on the diagonal they touch.

    With ``records`` (slices of the residual vector that are separate records, together all of
    it) each record keeps its own residual variance, ``s_g^2 = r_g^T r_g / (m_g (m - n) / m)``,
    and the covariance is the sandwich ``kappa (J^T J)^+ (sum_g s_g^2 J_g^T J_g) (J^T J)^+``
    (White's heteroscedasticity-consistent form with one variance per record; H. White,
    "A heteroskedasticity-consistent covariance matrix estimator and a direct test for
    heteroskedasticity", *Econometrica* 48, 1980, 817-838): the errors stay honest when the
    noise differs between records (a bench whose noise is a fraction of each test's spread).
    Equal variances give ``s^2 kappa (J^T J)^+`` again."""
    jac = np.asarray(jac, dtype=float)
    r = np.asarray(residual, dtype=float)
    m, n = jac.shape
    dof = max(m - n, 1) if dof is None else max(int(dof), 1)
    norms = np.linalg.norm(jac, axis=0)
    safe = np.where(norms > 0.0, norms, 1.0)
    js = jac / safe
    _, sv, vt = np.linalg.svd(js, full_matrices=False)
    tol = 1e-10 * (sv[0] if sv.size and sv[0] > 0 else 1.0)
    good = sv > tol
    inv = np.where(good, 1.0 / np.where(good, sv, 1.0) ** 2, 0.0)
    bread = (vt.T * inv) @ vt
    if records is None:
        cov = bread * (float(r @ r) / dof * kappa)
    else:
        segs = [sg for sg in records if r[sg].size]
        if sum(r[sg].size for sg in segs) != m:
            raise ValueError("covariance: the records must cover the residual vector")
        meat = np.zeros((n, n))
        for sg in segs:
            rg, jg = r[sg], js[sg]
            s2g = float(rg @ rg) / (rg.size * dof / m) * kappa
            meat += s2g * (jg.T @ jg)
        cov = bread @ meat @ bread
    # a singular direction: every parameter with a noticeable share in it is unbounded
    for i in np.flatnonzero(~good):
        touched = np.abs(vt[i]) > 1e-3
        cov[touched, touched] = np.inf
    for i in np.flatnonzero(norms == 0.0):  # no effect at all on the residuals
        cov[i, :] = 0.0
        cov[:, i] = 0.0
        cov[i, i] = np.inf
    return cov / np.outer(safe, safe)


def assess(jac: np.ndarray, residual: np.ndarray, names: Sequence[str],
           values: Sequence[float] | Mapping[str, float], *,
           limits: Mapping[str, Limit] | None = None,
           segments: Sequence[slice] | None = None, max_corr: float = 0.99, z: float = 2.0,
           at_bound: Sequence[str] = (), fixed_at_limit: Sequence[str] = (),
           kappa: float | None = None, record_variance: bool = False) -> Identifiability:
    """Flags for every parameter of a least-squares fit; see the module docstring.

    ``jac``: Jacobian of the (weighted) residuals with respect to the parameters ``names``
    (columns in the reported units), ``residual`` the residuals at the optimum, ``values`` the
    parameter values. ``limits``: name -> :class:`Limit`. ``segments``: slices of the residual
    vector that are separate records (for ``kappa``). ``at_bound``: parameters that ended on a
    search bound that is not a limit. ``fixed_at_limit``: parameters the fit has set to their
    limit (they are not in ``names``; they are reported as not identified, with the reason).
    ``record_variance``: each of the ``segments`` has a residual variance of its own
    (:func:`covariance` with ``records``).
    """
    names = list(names)
    vals = [float(values[k]) for k in names] if isinstance(values, Mapping) \
        else [float(v) for v in values]
    limits = dict(limits or {})
    r = np.asarray(residual, dtype=float)
    k = autocorrelation_factor(r, segments) if kappa is None else float(kappa)
    n = len(names)
    if n:
        cov = covariance(np.asarray(jac, dtype=float).reshape(r.size, n), r, k,
                         records=segments if record_variance and segments else None)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(se, se)
        corr[~np.isfinite(corr)] = np.nan
        np.fill_diagonal(corr, 1.0)
    else:
        se = np.zeros(0)
        corr = np.zeros((0, 0))
    flags: dict[str, ParameterFlag] = {}
    irrelevant: dict[str, str] = {}
    for name in fixed_at_limit:
        lim = limits[name]
        flags[name] = ParameterFlag(name, lim.value, math.inf, False,
                                    f"data consistent with {lim.description}: fitted at the "
                                    "limit", at_limit=True)
        for other in lim.implies:
            irrelevant[other] = f"has no effect with {lim.description}"
    for i, name in enumerate(names):
        f = ParameterFlag(name, vals[i], float(se[i]))
        lim = limits.get(name)
        if not math.isfinite(f.stderr):
            f.identifiable = False
            f.reason = "not determined by the data (unbounded standard error)"
            if lim is not None:
                f.reason = f"data consistent with {lim.description} (unbounded standard error)"
        elif lim is not None and abs(vals[i] - lim.value) <= z * f.stderr:
            f.identifiable = False
            f.reason = (f"data consistent with {lim.description} (within {z:g} standard "
                        "errors of the limit)")
        elif lim is None and f.stderr > abs(vals[i]):
            f.identifiable = False
            f.reason = "not determined by the data (standard error exceeds the value)"
        if name in at_bound and f.identifiable:
            f.identifiable = False
            f.reason = "at its search bound: not determined by these data"
        flags[name] = f
    for i, a in enumerate(names):
        for j in range(i + 1, n):
            c = corr[i, j]
            if math.isfinite(c) and abs(c) > max_corr:
                for p, q in ((a, names[j]), (names[j], a)):
                    if flags[p].identifiable:
                        flags[p].identifiable = False
                        flags[p].reason = (f"correlated with {q} (r = {c:+.4f}): the data "
                                           "determine only a combination")
    for name, why in irrelevant.items():
        if name in flags:
            flags[name].identifiable = False
            flags[name].reason = why
    notes = []
    if k > 3.0:
        notes.append(f"residuals are correlated (integrated autocorrelation time {k:.3g} "
                     "samples): model-form error; standard errors inflated accordingly")
    return Identifiability(flags, corr, names, k, notes)


def limit_test(cost_full: float, cost_limit: float, n_samples: int, n_params: int,
               kappa: float = 1.0, quantile: float = CHI2_1_99) -> bool:
    """True when the limit model (one parameter fewer) is consistent with the data.

    Costs are residual sums of squares (``r^T r``) of the full fit and of the fit with the
    parameter at its limit. The likelihood-ratio statistic ``(cost_limit - cost_full) / s^2``
    with ``s^2 = kappa cost_full / (m - n)`` is compared with ``quantile`` (``chi^2_1``, 99 %).
    """
    s2 = kappa * cost_full / max(n_samples - n_params, 1)
    delta = cost_limit - cost_full
    return bool(delta <= quantile * s2 + 1e-12 * max(cost_full, 1e-300))


def chi2_quantile(dof: int, level: float = 0.99) -> float:
    """``chi^2`` quantile with ``dof`` degrees of freedom (the threshold of a joint limit test
    of ``dof`` parameters; ``chi2_quantile(1) == CHI2_1_99``)."""
    from scipy.stats import chi2

    return float(chi2.ppf(level, max(int(dof), 1)))


def score_test(jac: np.ndarray, residual: np.ndarray, column: int | Sequence[int],
               n_samples: int | None = None, kappa: float = 1.0,
               quantile: float = CHI2_1_99) -> tuple[bool, float]:
    """Score (Lagrange-multiplier) test of a one-sided limit at the fit of the limit model.

    ``jac``: Jacobian of the residuals at the limit model's optimum, the free parameters of the
    limit model *and* (``column``) the parameter held at its limit, whose feasible side is
    ``>= limit``. The statistic ``r^T J (J^T J)^-1 J^T r / s^2`` (``s^2 = kappa r^T r / (m - n
    + 1)``) is the cost decrease the full model can achieve to second order, in units of the
    residual variance (Rao's score test; asymptotically the likelihood ratio of
    :func:`limit_test`; e.g. Seber & Wild, *Nonlinear Regression*, Wiley 1989, sec. 5.9). When
    the cost rises towards the feasible side (``J_col^T r >= 0``) the limit is a constrained
    minimum and the test accepts it at once. Returns ``(limit accepted, statistic)``.

    A joint limit of several parameters (``column`` a sequence, e.g. both half-widths of a
    hysteresis band at 0) is tested the same way with ``quantile`` the ``chi^2`` quantile of
    that many degrees of freedom (:func:`chi2_quantile`); the shortcut then needs the cost to
    rise towards the feasible side of every one of them.
    """
    jac = np.asarray(jac, dtype=float)
    r = np.asarray(residual, dtype=float)
    m, n = jac.shape
    cols = [column] if isinstance(column, int | np.integer) else list(column)
    m = r.size if n_samples is None else n_samples
    if all(float(jac[:, c] @ r) >= 0.0 for c in cols):
        return True, 0.0
    norms = np.linalg.norm(jac, axis=0)
    js = jac / np.where(norms > 0.0, norms, 1.0)
    coef, *_ = np.linalg.lstsq(js, r, rcond=1e-12)
    proj = js @ coef
    s2 = kappa * float(r @ r) / max(m - n + len(cols), 1)
    stat = float(proj @ proj) / s2 if s2 > 0.0 else math.inf
    return bool(stat <= quantile), stat


__all__ = ["CHI2_1_99", "Identifiability", "Limit", "ParameterFlag", "assess",
           "autocorrelation_factor", "chi2_quantile", "covariance", "limit_test", "score_test"]
