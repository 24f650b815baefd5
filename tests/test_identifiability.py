"""Identifiability machinery and the compliance-form Besinger sensitivities.

Oracles: the autocorrelation time of an AR(1) series, ``(1 + phi)/(1 - phi)``; the covariance of
ordinary linear regression, ``s^2 (X^T X)^-1`` in closed form; for a linear model the score
statistic equals the cost decrease exactly; the Besinger histories against the component's own
SDIRK driver (a second implementation) and the sensitivities against central differences.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from truckdyn.components.dampers import BesingerDamper, besinger_drive_implicit
from truckdyn.identify import besinger_sensitivity as bs
from truckdyn.identify.identifiability import (
    CHI2_1_99,
    Limit,
    assess,
    autocorrelation_factor,
    chi2_quantile,
    covariance,
    limit_test,
    score_test,
)
from truckdyn.rig import sine_matrix_test


def test_autocorrelation_time_of_white_and_ar1_noise() -> None:
    rng = np.random.default_rng(1)
    assert autocorrelation_factor(rng.standard_normal(200_000)) == pytest.approx(1.0, abs=0.05)
    phi = 0.8
    e = rng.standard_normal(400_000)
    x = np.empty_like(e)
    x[0] = e[0]
    for i in range(1, e.size):
        x[i] = phi * x[i - 1] + e[i]
    assert autocorrelation_factor(x) == pytest.approx((1 + phi) / (1 - phi), rel=0.05)
    # segments: two records are not joined (each pooled separately)
    two = autocorrelation_factor(x, [slice(0, 200_000), slice(200_000, None)])
    assert two == pytest.approx(9.0, rel=0.05)


def test_covariance_matches_linear_regression_and_flags_singular_directions() -> None:
    rng = np.random.default_rng(2)
    m = 500
    x = np.column_stack([np.ones(m), rng.uniform(0, 1e3, m)])  # columns decades apart
    y = x @ np.array([2.0, 3e-3]) + rng.normal(0, 0.1, m)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    r = x @ coef - y
    expect = (r @ r) / (m - 2) * np.linalg.inv(x.T @ x)
    np.testing.assert_allclose(covariance(x, r), expect, rtol=1e-9)
    # a duplicated column: only the sum is determined; both get an unbounded error
    xs = np.column_stack([x, x[:, 1]])
    cov = covariance(xs, r)
    assert cov[0, 0] == pytest.approx(expect[0, 0] * (m - 2) / (m - 3), rel=1e-6)  # dof
    assert math.isinf(cov[1, 1]) and math.isinf(cov[2, 2])
    ident = assess(xs, r, ["a", "b", "c"], [coef[0], coef[1], 0.0])
    assert ident.flags["a"].identifiable
    assert not ident.flags["b"].identifiable and "unbounded" in ident.flags["b"].reason


def test_covariance_with_one_variance_per_record() -> None:
    """A line through the origin, y = a x, from two records of different noise and regressor
    size: Var(a) = sum_g s_g^2 sum_(i in g) x_i^2 / (sum x^2)^2 with each record's own
    variance (the least-squares estimate a = sum x y / sum x^2 is linear in y), which the
    pooled s^2 / sum x^2 misses; equal record variances give the plain formula back; records
    that do not cover the residuals are refused."""
    rng = np.random.default_rng(5)
    m1, m2 = 300, 700
    m = m1 + m2
    x = np.concatenate([rng.uniform(0.5, 1.0, m1), rng.uniform(5.0, 10.0, m2)])[:, None]
    y = 2.0 * x[:, 0] + np.concatenate([rng.normal(0.0, 0.1, m1), rng.normal(0.0, 2.0, m2)])
    a = float(x[:, 0] @ y / (x[:, 0] @ x[:, 0]))
    r = a * x[:, 0] - y
    recs = [slice(0, m1), slice(m1, m)]
    sxx = float(x[:, 0] @ x[:, 0])
    expect = sum(float(r[sg] @ r[sg]) / (sg.stop - sg.start) * m / (m - 1)
                 * float(x[sg, 0] @ x[sg, 0]) for sg in recs) / sxx**2
    assert covariance(x, r, records=recs)[0, 0] == pytest.approx(expect, rel=1e-12)
    assert covariance(x, r, kappa=3.0, records=recs)[0, 0] == pytest.approx(3 * expect,
                                                                           rel=1e-12)
    pooled = float(r @ r) / (m - 1) / sxx
    assert covariance(x, r)[0, 0] == pytest.approx(pooled, rel=1e-12)
    assert covariance(x, r, records=recs)[0, 0] > 1.2 * pooled  # the noisy record weighs more
    # equal variances: the sandwich is s^2 (X^T X)^-1 again (a regression, two records)
    xr = np.column_stack([np.ones(m), rng.uniform(0.0, 1e3, m)])
    rr = rng.normal(0.0, 0.1, m)
    rr[m1:] *= np.sqrt(float(rr[:m1] @ rr[:m1]) / m1 / (float(rr[m1:] @ rr[m1:]) / m2))
    rr -= xr @ np.linalg.lstsq(xr, rr, rcond=None)[0]  # residuals of a least-squares fit
    np.testing.assert_allclose(covariance(xr, rr, records=recs), covariance(xr, rr),
                               rtol=0.05)
    with pytest.raises(ValueError, match="cover"):
        covariance(x, r, records=[slice(0, m1)])


def test_assess_limits_correlation_and_irrelevant_parameters() -> None:
    rng = np.random.default_rng(3)
    m = 400
    t = np.linspace(0, 1, m)
    r = rng.normal(0, 1.0, m)
    # c's value is within 2 standard errors of its limit 0; a and b nearly collinear
    jac = np.column_stack([t, t + 1e-3 * rng.normal(size=m), np.ones(m)])
    se_c = math.sqrt(np.linalg.inv(jac.T @ jac)[2, 2] * (r @ r) / (m - 3))
    ident = assess(jac, r, ["a", "b", "c"], {"a": 1e3, "b": 1e3, "c": 0.5 * se_c},
                   limits={"c": Limit(0.0, "a rigid series spring")}, kappa=1.0)
    assert "rigid series spring" in ident.flags["c"].reason
    assert "correlated with b" in ident.flags["a"].reason
    assert "correlated with a" in ident.flags["b"].reason
    ident = assess(jac[:, :1], r, ["a"], [1.0], limits={"u": Limit(0.0, "X", implies=("a",))},
                   fixed_at_limit=["u"])
    assert not ident.flags["u"].identifiable and ident.flags["u"].at_limit
    assert ident.flags["a"].reason == "has no effect with X"
    doc = ident.to_json()
    assert doc["parameters"]["u"]["identifiable"] is False
    assert doc["parameters"]["u"]["stderr"] is None


def test_score_and_likelihood_ratio_tests_on_a_linear_model() -> None:
    rng = np.random.default_rng(4)
    m = 1000
    x = np.column_stack([np.ones(m), np.linspace(-1, 1, m)])
    noise = rng.normal(0, 0.1, m)
    for slope, expect_limit in ((0.0, True), (0.05, False)):
        y = 1.0 + slope * x[:, 1] + noise
        r0 = np.full(m, 1.0) * np.mean(y) - y  # the limit model: slope held at 0
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        r1 = x @ coef - y
        # for a linear model the score statistic is the cost decrease over s^2, exactly
        ok, stat = score_test(x, r0, 1)
        s2 = (r0 @ r0) / (m - 1)
        if stat > 0.0:
            assert stat == pytest.approx((r0 @ r0 - r1 @ r1) / s2, rel=1e-9)
        assert limit_test(r1 @ r1, r0 @ r0, m, 2) == expect_limit
        if not expect_limit:
            assert not ok
    # one-sided: a cost that rises towards the feasible side accepts the limit at once
    y = 1.0 - 0.05 * x[:, 1] + noise
    r0 = np.mean(y) - y
    assert score_test(x, r0, 1) == (True, 0.0)


TRUE = BesingerDamper(Cc=5e3, Ce=2.4e4, Cb=6e3, vlim=0.15, alpha=0.03, k1=1e6, k2=1e10)


@pytest.fixture(scope="module")
def records():
    from truckdyn.identify.damper import _prepare

    # 1.5 Hz: a period of 333 1/3 samples, the warm-up ends between two samples
    d = _prepare(sine_matrix_test(TRUE, [1.0, 1.5], [0.01, 0.02], cycles=2))
    d.nsub = 2
    fref = float(np.max(np.abs(d.f)))
    u = 1.0 / TRUE.k1
    q = np.array([TRUE.Cc, TRUE.Ce, TRUE.Cb, TRUE.vlim, TRUE.alpha, u,
                  TRUE.k2 * (u * fref) ** 2 / TRUE.k1])
    return d, fref, q


def _predict(d, fref, q, want=True):
    f = np.empty(d.t.size)
    j = np.empty((d.t.size, bs.NQ))
    bs.predict_all(q, fref, d.t, d.v, d.offsets, d.nwarm, d.nsub, f, j, want, d.f_start,
                   d.period)
    return f, j


def test_compliance_histories_match_the_component_driver(records) -> None:
    d, fref, q = records
    f, _ = _predict(d, fref, q)
    assert np.sqrt(np.mean((f - d.f) ** 2)) < 1e-5 * np.ptp(d.f)  # the rig's settled records
    row = TRUE.packed()
    for i in range(len(d.tests)):
        a, b = int(d.offsets[i]), int(d.offsets[i + 1])
        ref = np.empty(b - a)
        y = np.empty(b - a)
        y0 = TRUE.spring_deflection(float(TRUE.static_force(d.v[a])))
        nw = int(d.nwarm[i])
        if nw > 1:  # one period exactly: the samples before t0 + T, then t0 + T itself
            tw = np.append(d.t[a:a + nw], d.t[a] + d.period[i])
            vw = np.append(d.v[a:a + nw], d.v[a])
            fw, yw = np.empty(tw.size), np.empty(tw.size)
            besinger_drive_implicit(row, tw, vw, y0, d.nsub, fw, yw)
            y0 = yw[-1]
        besinger_drive_implicit(row, d.t[a:b], d.v[a:b], y0, d.nsub, ref, y)
        np.testing.assert_allclose(f[a + 1:b], ref[1:], atol=1e-9 * np.ptp(ref))


def test_sensitivities_match_central_differences(records) -> None:
    d, fref, q = records
    _, jac = _predict(d, fref, q)
    for k in range(bs.NQ):
        h = 1e-6 * abs(q[k])
        qp, qm = q.copy(), q.copy()
        qp[k] += h
        qm[k] -= h
        fd = (_predict(d, fref, qp, False)[0] - _predict(d, fref, qm, False)[0]) / (2 * h)
        assert np.max(np.abs(fd - jac[:, k])) < 1e-6 * np.max(np.abs(fd)), k


def test_rigid_limit_is_the_static_law_with_a_first_order_compliance_derivative(records):
    d, fref, q = records
    q0 = q.copy()
    q0[5] = 0.0
    f0, j0 = _predict(d, fref, q0)
    np.testing.assert_allclose(f0, TRUE.static_force(d.v), atol=1e-9 * np.ptp(f0))
    # one-sided differences converge to dF/du at u = 0 at first order
    errs = []
    for h in (1e-9, 1e-10):
        qp = q0.copy()
        qp[5] = h
        fd = (_predict(d, fref, qp, False)[0] - f0) / h
        errs.append(np.max(np.abs(fd - j0[:, 5])) / np.max(np.abs(fd)))
    assert errs[1] < 0.2 * errs[0] and errs[1] < 0.05
    assert np.all(j0[:, 6] == 0.0)  # the stiffening has no effect on a rigid spring


def test_random_test_starts_from_the_measured_force() -> None:
    """A record that does not start at rest: the series spring carries the measured first force,
    so the histories follow the rig's (which ran through a fade-in first) from the first sample;
    the quasi-static start would carry a transient of a few time constants."""
    from truckdyn.identify.damper import _prepare
    from truckdyn.rig import random_test

    soft = BesingerDamper(Cc=5e3, Ce=2.4e4, Cb=6e3, vlim=0.15, alpha=0.03, k1=3e5, k2=1e9)
    d = _prepare(random_test(soft, duration=4.0, seed=2))
    d.nsub = 16
    fref = float(np.max(np.abs(d.f)))
    u = 1.0 / soft.k1
    q = np.array([soft.Cc, soft.Ce, soft.Cb, soft.vlim, soft.alpha, u,
                  soft.k2 * (u * fref) ** 2 / soft.k1])
    f, jac = _predict(d, fref, q)
    assert np.max(np.abs(f - d.f)) < 1e-4 * np.ptp(d.f)
    quasi = d.f_start.copy()
    quasi[:] = np.nan
    fq = np.empty_like(f)
    bs.predict_all(q, fref, d.t, d.v, d.offsets, d.nwarm, d.nsub, fq, jac.copy(), False, quasi,
                   d.period)
    assert np.max(np.abs(fq - d.f)) > 1e-2 * np.ptp(d.f)
    for k in (0, 4, 5, 6):  # the sensitivities of this start too (rho's effect is small:
        h = 1e-4 * abs(q[k])  # a larger step keeps the differences above round-off)
        qp, qm = q.copy(), q.copy()
        qp[k] += h
        qm[k] -= h
        fd = (_predict(d, fref, qp, False)[0] - _predict(d, fref, qm, False)[0]) / (2 * h)
        assert np.max(np.abs(fd - jac[:, k])) < 1e-6 * np.max(np.abs(fd)), k


def test_joint_score_test_of_two_columns_is_the_cost_decrease() -> None:
    """Two parameters at their limit together: for a linear model the score statistic is the
    cost decrease of the full least-squares fit over s^2 (an exact identity), tested against
    the chi^2 quantile of 2 degrees of freedom."""
    rng = np.random.default_rng(7)
    m = 800
    t = np.linspace(-1.0, 1.0, m)
    x = np.column_stack([np.ones(m), t, t**2])
    noise = rng.normal(0.0, 0.1, m)
    assert chi2_quantile(1) == pytest.approx(CHI2_1_99, rel=1e-12)
    for c, expect_limit in ((0.0, True), (0.08, False)):
        y = 2.0 + c * (t + t**2) + noise
        r0 = np.mean(y) - y
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        r1 = x @ coef - y
        ok, stat = score_test(x, r0, [1, 2], quantile=chi2_quantile(2))
        s2 = (r0 @ r0) / (m - 1)
        if stat > 0.0:
            assert stat == pytest.approx((r0 @ r0 - r1 @ r1) / s2, rel=1e-9)
        assert ok == expect_limit
