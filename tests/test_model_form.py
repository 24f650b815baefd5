"""Truth models of other physics and the model-form checks (cross-validation), issue 17.

Oracles: the hydraulic damper's quasi-static force from the orifice law solved independently
(scipy's brentq on a Python transcription of the valve law), its histories against a second
solver (scipy's Radau on the same equations), and the leaf truth's Fancher limit (one friction
element with a load-independent slip force is Fancher's model: compared with the component's
own closed form and recovered exactly by the Fancher fit). No expected value comes from the code
under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from truckdyn.components.springs import FancherLeafSpring
from truckdyn.identify import fit_damper, fit_leaf_spring
from truckdyn.identify.model_form import cross_validate_damper, cross_validate_leaf_spring
from truckdyn.rig import DamperTestData, random_test, sine_matrix_test
from truckdyn.rig.leaf_spring import LeafSpringTest, load_history, sine_cycles_test, stepwise_test
from truckdyn.rig.truth import P_ATM, HydraulicDamper, MultiLeafFriction

H = HydraulicDamper()


def _q(dp: float) -> float:
    """The valve law transcribed from the docstring (flow from rebound to compression)."""
    a = abs(dp)
    if dp >= 0:
        ab, pc, g, am = H.rebound_bleed, H.rebound_crack, H.rebound_gain, H.rebound_max
    else:
        ab, pc, g, am = (H.compression_bleed, H.compression_crack, H.compression_gain,
                         H.compression_max)
    area = ab + min(max(g * (a - pc), 0.0), am)
    q = H.discharge_coefficient * area * math.sqrt(2 / H.density) * a / math.sqrt(
        a + H.laminar_pressure)
    return math.copysign(q, dp)


def _pc(x: float) -> float:
    return (H.gas_pressure + P_ATM) * (H.gas_volume / (H.gas_volume + H.rod_area * x)) \
        ** H.polytropic_index - P_ATM


def _force(pr: float, x: float, v: float) -> float:
    ap = H.annulus_area + H.rod_area
    return (pr * H.annulus_area - _pc(x) * ap + H.friction * math.tanh(v / H.friction_speed)
            + H.gas_pressure * H.rod_area)


@pytest.mark.parametrize("v", [-0.2, -0.02, 0.03, 0.25])
def test_hydraulic_damper_quasi_static_force(v: float) -> None:
    # a constant-speed stroke over 40 mm: the chamber pressure settles where Q(dp) = A_a v
    t = np.linspace(0.0, 0.04 / abs(v), 2001)
    x = -0.02 * math.copysign(1.0, v) + v * t
    f = H.simulate(t, x, np.full_like(t, v))
    dp = brentq(lambda p: _q(p) - H.annulus_area * v, -5e7, 5e7, xtol=1e-6)
    expect = _force(_pc(x[-1]) + dp, x[-1], v)
    assert f[-1] == pytest.approx(expect, rel=2e-3)
    assert H.steady_force(v, x[-1]) == pytest.approx(expect, rel=1e-6)


def test_hydraulic_damper_against_a_second_solver() -> None:
    fr, amp = 2.5, 0.02
    w = 2 * math.pi * fr
    t = np.linspace(0.0, 1.0 / fr, 1001)
    x, v = amp * np.sin(w * t), amp * w * np.cos(w * t)
    f = H.simulate(t, x, v)

    def rhs(tt: float, y: np.ndarray) -> list[float]:
        xx, vv = amp * math.sin(w * tt), amp * w * math.cos(w * tt)
        vol = H.rebound_volume - H.annulus_area * xx
        return [H.bulk_modulus / vol * (H.annulus_area * vv - _q(y[0] - _pc(xx)))]

    dp0 = brentq(lambda p: _q(p) - H.annulus_area * v[0], -5e7, 5e7, xtol=1e-6)
    sol = solve_ivp(rhs, (0.0, t[-1]), [_pc(0.0) + dp0], method="Radau", t_eval=t,
                    rtol=1e-9, atol=1.0)
    ref = np.array([_force(p, xx, vv) for p, xx, vv in zip(sol.y[0], x, v, strict=True)])
    assert np.max(np.abs(f - ref)) < 2e-3 * np.ptp(ref)
    # a real damper: dissipates over the cycle, rebound stronger than compression
    assert np.trapezoid(f * v, t) > 0.0
    assert f.max() > 1.5 * -f.min()


def test_single_dahl_element_with_constant_slip_force_is_fancher() -> None:
    k, n0, mu, sig = 6e5, 4e3, 0.05, 2e6
    truth = MultiLeafFriction(k=k, clamp_load=n0, mu=(mu,), sigma=(sig,), load_dependent=False)
    fancher = FancherLeafSpring(k_upper=k, f_upper=mu * n0, k_lower=k, f_lower=-mu * n0,
                                beta=mu * n0 / sig)
    rng = np.random.default_rng(3)
    d = 0.05 + np.cumsum(rng.normal(0.0, 4e-4, 3000))
    p_truth = truth.load_history(d)
    p_ref = load_history(fancher, d, initial_load=float(k * d[0]))
    np.testing.assert_allclose(p_truth, p_ref, atol=1e-9 * np.ptp(p_ref))
    # ... and the Fancher fit gets it back exactly
    step = stepwise_test(fancher, max_load=60e3)
    test = LeafSpringTest(step.time, step.deflection, truth.load_history(step.deflection),
                          name="stepwise")
    res = fit_leaf_spring([test])
    for name, val in fancher.params().items():
        assert res.params[name] == pytest.approx(val, rel=1e-6, abs=1e-6 * mu * n0), name


def test_multi_leaf_friction_band_widens_with_load() -> None:
    truth = MultiLeafFriction()
    up = np.linspace(0.0, 0.1, 2001)
    d = np.concatenate([up, up[::-1]])
    p = truth.load_history(d)
    load, unload = p[:2001], p[2001:][::-1]
    band = load - unload
    assert band[1500] > 1.5 * band[500] > 0.0  # friction proportional to the clamping force
    assert np.trapezoid(load, up) > np.trapezoid(unload, up)  # a loop dissipates


# --- cross-validation reports ---


@pytest.fixture(scope="module")
def hydraulic_data() -> DamperTestData:
    return DamperTestData([*sine_matrix_test(H, [1.0, 2.5], [0.01, 0.02], noise=0.01, seed=1),
                           *random_test(H, duration=8.0, noise=0.01, seed=2)])


def test_model_form_report_for_a_hydraulic_damper(hydraulic_data) -> None:
    rep = cross_validate_damper(hydraulic_data)
    assert {(r.model, r.fit_on) for r in rep.rows} == {
        (m, g) for m in ("besinger", "bilinear", "linear") for g in ("sine", "random")}
    for r in rep.rows:
        assert math.isfinite(r.fit_nrmse) and math.isfinite(r.validation_nrmse)
    # nested models: on the same fitting data the richer law is at least as good (linear c is
    # bilinear with Cc = Ce; bilinear is Besinger's alpha -> 0, k1 -> inf, no knee)
    fit = {(r.model, r.fit_on): r.fit_nrmse for r in rep.rows}
    assert fit[("besinger", "sine")] <= fit[("bilinear", "sine")] * 1.001
    # the valve-level damper is digressive and asymmetric: the linear law is the worst
    assert rep.validation_error("linear") > rep.validation_error(rep.best())
    doc = rep.to_json()
    assert doc["best"] == rep.best() and len(doc["rows"]) == 6


def test_hydraulic_data_fit_in_bounded_time_with_a_physical_series_stiffness(hydraulic_data):
    res = fit_damper(hydraulic_data, "besinger")
    assert res.success
    # the series spring of a valve-level damper is the oil column: k_h = B A_a^2 / V_r
    k_h = H.bulk_modulus * H.annulus_area ** 2 / H.rebound_volume
    k1 = res.params["k1"]
    assert math.isinf(k1) or 0.2 * k_h < k1 < 5.0 * k_h
    assert res.extra["stages"]["evaluations"] < 150


def test_leaf_spring_cross_validation_on_a_multi_leaf_truth() -> None:
    truth = MultiLeafFriction()
    ref = FancherLeafSpring(k_upper=8.4e5, f_upper=2e3, k_lower=7.6e5, f_lower=-2e3,
                            beta=4e-3)
    rng = np.random.default_rng(4)
    tests = []
    for t in (stepwise_test(ref, max_load=70e3), sine_cycles_test(ref, mean=0.05)):
        p = truth.load_history(t.deflection)
        p = p + 0.005 * np.std(p) * rng.standard_normal(p.size)
        tests.append(LeafSpringTest(t.time, t.deflection, p, name=t.name))
    rep = cross_validate_leaf_spring(tests)
    assert set(rep.groups) == {"stepwise", "other"}
    # the hysteretic model predicts the other test better than a linear spring
    assert rep.best() == "fancher"
    assert rep.validation_error("fancher") < 0.5 * rep.validation_error("linear")
