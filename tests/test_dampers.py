"""Damper models against independent oracles: closed forms, limits, energy, second solvers."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from truckdyn.components import kinds
from truckdyn.components.base import NPAR, ForceElement
from truckdyn.components.dampers import (
    DAMPER_MODELS,
    G_MAX,
    MAX_DAMPING_RATIO,
    BesingerDamper,
    BilinearDamper,
    BoucWenDamper,
    LinearDamper,
    TableDamper,
    besinger_vd,
    damper_from_dict,
    damper_from_toml,
)
from truckdyn.components.kernels import element_eval
from truckdyn.errors import InputError
from truckdyn.identify.result import FitResult
from truckdyn.rig.damper import loop_energy, simulate_damper, sine_test
from truckdyn.rig.drive import drive_element

BES = BesingerDamper(Cc=5e3, Ce=2.4e4, Cb=6e3, vlim=0.15, alpha=0.03, k1=1e6, k2=1e10)
ALL = [
    LinearDamper(c=1.2e4),
    BilinearDamper(Cc=4e3, Ce=1.5e4, vbc=0.3, Cbc=2e3, vbe=0.2, Cbe=5e3),
    TableDamper(velocities=(-1.0, -0.3, -0.05, 0.05, 0.3, 1.0),
                forces=(-3000.0, -1200.0, -150.0, 600.0, 4000.0, 7000.0)),
    BES,
    BoucWenDamper(k=2e5, beta=400.0, gamma=100.0, c0=2e3, a=0.1, n=1.5),
    # a full dyno sheet: 7 compression and 7 rebound speeds plus the origin (the most a row holds)
    TableDamper(velocities=(-1.5, -1.0, -0.6, -0.3, -0.13, -0.05, -0.02, 0.02, 0.05, 0.13, 0.3,
                            0.6, 1.0, 1.5),
                forces=(-4100.0, -3200.0, -2300.0, -1500.0, -800.0, -300.0, -90.0, 200.0, 700.0,
                        2100.0, 4200.0, 6100.0, 7800.0, 9500.0)),
]


def _eval(d: object, x: float, v: float, s: np.ndarray) -> tuple[float, np.ndarray]:
    st = np.zeros(2)
    st[: len(s)] = s
    ds = np.zeros(2)
    f = element_eval(d.kind, d.packed(), x, v, st, ds)  # type: ignore[attr-defined]
    return f, ds[: d.n_states]  # type: ignore[attr-defined]


@pytest.mark.parametrize("d", ALL, ids=lambda d: d.model)
def test_contract_and_kernel_equals_reference(d: object) -> None:
    assert isinstance(d, ForceElement)
    assert DAMPER_MODELS[d.model] is type(d)  # type: ignore[attr-defined]
    assert d.packed().shape == (NPAR,)  # type: ignore[attr-defined]
    rng = np.random.default_rng(0)
    for _ in range(300):
        x = rng.uniform(-0.05, 0.05)
        v = rng.uniform(-1.5, 1.5) * rng.choice([1e-3, 0.1, 1.0])
        s = rng.uniform(-6e-3, 6e-3, d.n_states)  # type: ignore[attr-defined]
        f, ds = _eval(d, x, v, s)
        assert f == pytest.approx(d.force(x, v, s), rel=1e-12, abs=1e-9)  # type: ignore
        np.testing.assert_allclose(ds, d.state_rate(x, v, s), rtol=1e-10, atol=1e-12)  # type: ignore


@pytest.mark.parametrize("d", ALL, ids=lambda d: d.model)
def test_config_round_trip_and_toml(d: object, tmp_path) -> None:
    again = damper_from_dict(d.to_dict())  # type: ignore[attr-defined]
    assert again == d
    res = FitResult(model_name=d.model, params=d.params(), stderr={}, nrmse=0.01)  # type: ignore
    if isinstance(d, TableDamper):
        return  # a table is not a fit result (its params() are flattened)
    path = res.to_toml(tmp_path / "p.toml", source="test")
    assert damper_from_toml(path) == d


def test_units_and_error_messages_name_the_field() -> None:
    d = damper_from_dict({"model": "besinger", "Cc": "5 kN*s/m", "Ce": "24 kN*s/m",
                          "Cb": 6e3, "vlim": "150 mm/s", "alpha": "3 cm/s", "k1": "1 MN/m",
                          "k2": "1e10 N/m^3", "meta": {"nrmse": 0.1}})
    assert d == BES
    where = "axles[0].suspension.damper"
    cases = [
        ({"Cc": 1.0}, "model: missing"),
        ({"model": "nope"}, "model: unknown damper model"),
        ({"model": "linear"}, "c: missing"),
        ({"model": "linear", "c": 1.0, "d": 2.0}, "d: unknown parameter"),
        ({"model": "linear", "c": "3 m"}, "c: '3 m' has units"),
        ({"model": "linear", "c": -1.0}, "c: must be"),
        ({"model": "besinger", **{k: 1.0 for k in ("Cc", "Ce", "Cb", "vlim", "alpha")},
          "k1": 0.0}, "k1: must be"),
    ]
    for cfg, text in cases:
        with pytest.raises(InputError, match="^" + re.escape(f"{where}.{text}")):
            damper_from_dict(cfg, where)
    with pytest.raises(InputError, match="velocities"):
        TableDamper(velocities=(0.1, 0.0, 0.3), forces=(1.0, 0.0, 3.0))
    with pytest.raises(InputError, match="at most 15"):
        TableDamper(velocities=tuple(np.linspace(-1, 1, 16)), forces=tuple(np.linspace(-1, 1, 16)))
    with pytest.raises(InputError, match="dissipative"):
        TableDamper(velocities=(-1.0, 0.0, 1.0), forces=(-1.0, 0.5, 2.0))
    with pytest.raises(InputError, match="beta"):
        BoucWenDamper(k=1.0, beta=1.0, gamma=2.0)


def test_besinger_inverse_compiled_newton_matches_brent() -> None:
    p = BES.packed()
    for v in np.concatenate([-np.geomspace(1e-7, 3, 200), np.geomspace(1e-7, 3, 200), [0.0]]):
        f = float(BES.static_force(v))
        vd = besinger_vd(p, f)
        assert vd == pytest.approx(BES.damper_speed(f), rel=1e-10, abs=1e-14)
        if not (BES.vlim * 0.999999 < v < BES.vlim):
            assert vd == pytest.approx(v, rel=1e-10, abs=1e-14)
    # forces inside the jump of Fc at vlim map to vlim (the flat part of the inverse)
    flo, fhi = float(BES.static_force(BES.vlim * (1 - 1e-12))), BES.Ce * BES.vlim
    assert fhi > flo
    assert besinger_vd(p, 0.5 * (flo + fhi)) == BES.vlim


def test_besinger_inverse_over_random_parameters_up_to_the_monotonicity_limit() -> None:
    # asymmetry ratios up to 20 (the law stays monotone below 23.5), both signs of Ce - Cc,
    # transition speeds and knees over two decades: the safeguarded Halley iteration must agree
    # with Brent's method everywhere, including at the far end of the compression side
    rng = np.random.default_rng(7)
    for _ in range(40):
        cc = float(rng.uniform(1e3, 3e4))
        ratio = float(np.exp(rng.uniform(np.log(1 / 20), np.log(20))))
        d = BesingerDamper(Cc=cc, Ce=cc * ratio, Cb=float(rng.uniform(5e2, 2e4)),
                           vlim=float(rng.uniform(0.02, 1.0)), alpha=float(rng.uniform(0.003, 0.3)),
                           k1=1e6)
        p = d.packed()
        for v in np.concatenate([-np.geomspace(1e-6, 5, 40), np.geomspace(1e-6, 5, 40)]):
            f = float(d.static_force(v))
            assert besinger_vd(p, f) == pytest.approx(d.damper_speed(f), rel=1e-10, abs=1e-14)


def test_monotonicity_bound_is_the_true_minimum_slope() -> None:
    # G_MAX is max |q (2 + q^2)/(1 + q^2)^1.5|, derived in the docs; check it on a dense grid
    q = np.linspace(-20, 20, 400001)
    g = q * (2 + q * q) / (1 + q * q) ** 1.5
    assert np.max(np.abs(g)) == pytest.approx(G_MAX, rel=1e-9)
    d = BesingerDamper(Cc=1e3, Ce=1e3 * 0.999 * MAX_DAMPING_RATIO, Cb=1e3, vlim=10.0,
                       alpha=0.05, k1=1e6)
    v = np.linspace(-1, 1, 200001)
    slope = np.diff(d.static_force(v)) / np.diff(v)
    assert slope.min() > 0.0
    assert slope.min() == pytest.approx(d.min_slope(), rel=1e-3)
    with pytest.raises(InputError, match="non-monotone"):
        BesingerDamper(Cc=1e3, Ce=1.001e3 * MAX_DAMPING_RATIO, Cb=1e3, vlim=1, alpha=1, k1=1)


def test_alpha_to_zero_gives_the_sharp_bilinear_law() -> None:
    bil = BilinearDamper(Cc=BES.Cc, Ce=BES.Ce, vbe=BES.vlim, Cbe=BES.Cb)
    v = np.concatenate([-np.geomspace(0.05, 1, 50), np.geomspace(0.05, 1, 50)])
    errs = []
    for alpha in (1e-2, 1e-3, 1e-4):
        d = BesingerDamper(BES.Cc, BES.Ce, BES.Cb, BES.vlim, alpha, BES.k1)
        err = np.abs(d.static_force(v) - bil.static_force(v))
        # analytic bound: |v| c1 (1 - |q|/sqrt(1+q^2)) <= c1 alpha^2 / (2 |v|)
        assert np.all(err <= d.c1 * alpha**2 / (2 * np.abs(v)) * (1 + 1e-9) + 1e-9)
        errs.append(err.max())
    assert errs[1] / errs[0] < 0.011 and errs[2] / errs[1] < 0.011  # second order in alpha
    d = BesingerDamper(BES.Cc, BES.Ce, BES.Cb, BES.vlim, 1e-6, BES.k1)
    assert d.damping_function(-0.05) == pytest.approx(BES.Cc, rel=1e-6)
    assert d.damping_function(0.05) == pytest.approx(BES.Ce, rel=1e-6)


def test_equal_damping_and_linear_spring_is_a_maxwell_element() -> None:
    # Cc = Ce = Cb = c, vlim beyond the test, k2 = 0: a spring k in series with a damper c.
    # Steady state under x = A sin(wt): F = Re(K* A e^{iwt}), K* = i w c k / (k + i w c).
    c, k, a, f = 1.5e4, 4e5, 0.01, 2.0
    d = BesingerDamper(Cc=c, Ce=c, Cb=c, vlim=100.0, alpha=0.03, k1=k, k2=0.0)
    w = 2 * math.pi * f
    kstar = 1j * w * c * k / (k + 1j * w * c)
    for method in ("rk4", "implicit"):
        tst = sine_test(d, f, a, cycles=2, settle_cycles=4, fs=2000.0, method=method)
        exact = np.real(kstar * a * np.exp(1j * w * tst.time) / 1j)  # x = A sin = Im(A e^iwt)
        assert np.max(np.abs(tst.force - exact)) < 2e-4 * np.ptp(exact), method
    # loop energy: pi A^2 Im(K*)
    assert loop_energy(tst) == pytest.approx(math.pi * a * a * kstar.imag, rel=1e-4)


def test_k1_to_infinity_gives_the_static_curve() -> None:
    # The series condition gives v - v_d = dy/dt = (dF/dt) / Fk'(y): the piston and damper
    # speeds differ by O(1/k1), so max |v - Fc^-1(F)| must fall tenfold per decade of k1.
    # (Peak speed 0.126 m/s < vlim: across the knee, where Fc jumps, the lag is O(k1^-1/2).)
    dev = []
    for k1 in (1e7, 1e8, 1e9):
        d = BesingerDamper(BES.Cc, BES.Ce, BES.Cb, BES.vlim, BES.alpha, k1, 0.0)
        tst = sine_test(d, 2.0, 0.010, cycles=1, settle_cycles=1, fs=1000.0, method="rk4")
        vd = np.array([d.damper_speed(float(f)) for f in tst.force])
        dev.append(np.max(np.abs(tst.velocity - vd)))
    assert 8 < dev[0] / dev[1] < 12 and 8 < dev[1] / dev[2] < 12
    # and in the limit the force is the static curve (implicit driver, L-stable)
    d = BesingerDamper(BES.Cc, BES.Ce, BES.Cb, BES.vlim, BES.alpha, 1e14, 0.0)
    tst = sine_test(d, 2.0, 0.015, cycles=1, settle_cycles=1, fs=1000.0)  # auto -> implicit
    np.testing.assert_allclose(tst.force, d.static_force(tst.velocity), rtol=0,
                               atol=1e-7 * np.ptp(tst.force))


def test_implicit_and_rk4_drivers_agree() -> None:
    rk4 = sine_test(BES, 2.5, 0.02, cycles=1, settle_cycles=1, fs=2000.0, method="rk4")
    imp = sine_test(BES, 2.5, 0.02, cycles=1, settle_cycles=1, fs=2000.0, method="implicit")
    assert np.max(np.abs(imp.force - rk4.force)) < 1e-4 * np.ptp(rk4.force)
    # and from a given state, the compiled drivers agree with the pure-Python reference
    t = rk4.time[:200]
    f_ref = np.empty(t.size)
    y = BES.initial_state(0.0, float(rk4.velocity[0]))
    f_ref[0] = BES.force(0.0, 0.0, y)
    for i in range(t.size - 1):  # RK4 on the reference state_rate, 8 substeps, v linear
        h = (t[i + 1] - t[i]) / 8
        for m in range(8):
            va = rk4.velocity[i] + (rk4.velocity[i + 1] - rk4.velocity[i]) * m / 8
            dv = (rk4.velocity[i + 1] - rk4.velocity[i]) / 8
            k1 = BES.state_rate(0, va, y)
            k2 = BES.state_rate(0, va + dv / 2, y + h / 2 * k1)
            k3 = BES.state_rate(0, va + dv / 2, y + h / 2 * k2)
            k4 = BES.state_rate(0, va + dv, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        f_ref[i + 1] = BES.force(0.0, 0.0, y)
    f_imp = simulate_damper(BES, t, rk4.displacement[:200], rk4.velocity[:200],
                            method="implicit")
    assert np.max(np.abs(f_imp - f_ref)) < 1e-4 * np.ptp(rk4.force)


def test_energy_per_cycle_positive_growing_and_balanced() -> None:
    energies = []
    for f in (1.0, 1.5, 2.0, 2.5):
        tst = sine_test(BES, f, 0.01, cycles=1, settle_cycles=2, fs=4000.0)
        e = loop_energy(tst)
        # energy balance: the spring stores and returns, the damper element dissipates
        # integral Fc(v_d) v_d dt with v_d = Fc^-1(F); Fc(v_d) = F by the series condition
        vd = np.array([BES.damper_speed(float(fi)) for fi in tst.force])
        e_d = float(np.trapezoid(tst.force * vd, tst.time))
        assert e == pytest.approx(e_d, rel=2e-3)
        energies.append(e)
    assert energies[0] > 0 and np.all(np.diff(energies) > 0)


def test_hysteresis_loops_open_with_frequency() -> None:
    # the F-v loop's width at v = 0: memoryless models have none, Besinger's grows with f
    widths = []
    for f in (1.0, 2.5):
        tst = sine_test(BES, f, 0.01, cycles=1, settle_cycles=2, fs=4000.0)
        i_up = np.argmin(np.abs(tst.time - 0.75 / f))   # v = 0 going up... x at minimum
        i_dn = np.argmin(np.abs(tst.time - 0.25 / f))   # x at maximum
        widths.append(tst.force[i_dn] - tst.force[i_up])
    assert widths[0] > 0 and widths[1] > 2 * widths[0]
    bil = BilinearDamper(Cc=BES.Cc, Ce=BES.Ce)
    tst = sine_test(bil, 2.5, 0.01, cycles=1, settle_cycles=0, fs=1000.0)
    np.testing.assert_allclose(tst.force, bil.static_force(tst.velocity))


def test_time_constant_bounds_the_linearised_rate() -> None:
    d = BesingerDamper(BES.Cc, BES.Ce, BES.Cb, BES.vlim, BES.alpha, 1e6, 0.0)
    assert d.time_constant() == pytest.approx(d.min_slope() / d.k1)
    tau = BES.time_constant(1.0)
    p = BES.packed()
    for v in np.linspace(-1.0, 1.0, 81):
        y = BES.initial_state(0.0, v)[0]
        h = 1e-9
        s1, s2 = np.array([y - h]), np.array([y + h])
        rate = -(_eval(BES, 0, v, s2)[1][0] - _eval(BES, 0, v, s1)[1][0]) / (2 * h)
        assert rate * tau <= 1.0 + 1e-6
    assert np.isfinite(tau) and tau > 0
    assert besinger_vd(p, 0.0) == 0.0
    for d in ALL[:3]:
        assert d.time_constant() == math.inf


def test_table_kernel_matches_scipy_pchip_and_extrapolates_linearly() -> None:
    t = ALL[2]
    vv = np.asarray(t.velocities)
    ff = np.asarray(t.forces)
    ip = PchipInterpolator(vv, ff)
    v = np.linspace(vv[0], vv[-1], 2001)
    ker = np.array([_eval(t, 0.0, float(a), np.zeros(0))[0] for a in v])
    np.testing.assert_allclose(ker, ip(v), rtol=1e-12, atol=1e-9)
    assert np.all(np.diff(ker) >= -1e-9)  # monotone, no overshoot
    d1 = float(ip.derivative()(vv[-1]))
    assert _eval(t, 0, 2.0, np.zeros(0))[0] == pytest.approx(ff[-1] + d1 * (2.0 - vv[-1]))
    assert 0.0 in t.velocities  # the origin was added


def test_bouc_wen_monotone_loading_closed_form() -> None:
    # n = 1, z(0) = 0, v > 0: dz/dx = A - (beta + gamma) z, z = A/(b+g) (1 - exp(-(b+g) x))
    d = BoucWenDamper(k=1e5, beta=300.0, gamma=100.0, c0=0.0, a=0.2, A=1.5, n=1.0)
    t = np.linspace(0, 1, 2001)
    x = 0.02 * t
    f, s = drive_element(d, t, x, np.full_like(t, 0.02), substeps=4)
    z = 1.5 / 400.0 * (1 - np.exp(-400.0 * x))
    np.testing.assert_allclose(s[:, 0], z, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(f, 0.2 * 1e5 * x + 0.8 * 1e5 * z, rtol=1e-7, atol=1e-6)
    assert d.z_max == pytest.approx(1.5 / 400.0)
    tst = sine_test(ALL[4], 1.5, 0.01, cycles=1, settle_cycles=2, fs=2000.0)
    assert loop_energy(tst) > 0.0


def test_kind_codes() -> None:
    assert [d.kind for d in ALL] == [kinds.LINEAR_DAMPER, kinds.BILINEAR_DAMPER,
                                     kinds.TABLE_DAMPER, kinds.BESINGER_DAMPER, kinds.BOUC_WEN,
                                     kinds.TABLE_DAMPER]


def test_besinger_spring_inverse_matches_brent() -> None:
    """The series spring's inverse (Newton from f/k1) against scipy's Brent on the same law."""
    from scipy.optimize import brentq

    from truckdyn.components.dampers import BesingerDamper

    for k2 in (0.0, 1e9, 4e12):
        d = BesingerDamper(Cc=14000.0, Ce=42000.0, Cb=14000.0, vlim=0.2, alpha=0.03, k1=6e6,
                           k2=k2)
        for f in (-6e4, -1234.5, -1e-3, 0.0, 2e-9, 987.0, 3e4, 2e5):
            y = d.spring_deflection(f)
            assert abs(y * (d.k1 + d.k2 * y * y) - f) <= 1e-14 * max(abs(f), 1e-300)
            if f:
                b = 2.0 * f / d.k1
                yb = brentq(lambda u, f=f, d=d: u * (d.k1 + d.k2 * u * u) - f, min(0.0, b),
                            max(0.0, b), xtol=1e-18, rtol=1e-15)
                assert y == pytest.approx(yb, rel=1e-13)
