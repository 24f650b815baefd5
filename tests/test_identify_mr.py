"""MR damper identification (truckdyn.identify.mr_damper) from rig tests at several currents.

Oracles: the parameters the virtual rig simulated with (recovered within a few of the fit's own
standard errors, which the noise level sets), the noise level itself (the residual of a fit of
the true model form is the added noise), the limit models (a current-independent damper, a
Bingham law sharper than the data resolve), the exact scale invariance of the Bouc-Wen model.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from truckdyn.components.controlled import MRBingham, MRBoucWen
from truckdyn.components.dampers import damper_from_toml
from truckdyn.errors import InputError
from truckdyn.identify import fit_damper
from truckdyn.rig import current_matrix_test, read_damper_csv, write_damper_csv
from truckdyn.rig.damper import simulate_damper

NOISE = 0.01
CURRENTS = (0.0, 0.5, 1.0, 1.5, 2.0)
FREQS = (1.0, 2.0)
AMPS = (0.01, 0.02)
BINGHAM = MRBingham(c0=2e3, fy=300.0, c0_i=4e3, fy_i=2500.0, i_max=2.0, lag=0.01, v0=0.005)
#: the Spencer-like example of the registry rescaled to A = 1 (z -> z/30, see test below)
BOUC_WEN = MRBoucWen(alpha_a=4.2e5, alpha_b=2.1e6, c0_a=2.1e3, c0_b=350.0, c1_a=2.8e4,
                     c1_b=3e3, k0=4.7e3, k1=500.0, x0=0.0, gamma=1.08e6, beta=1.08e6, A=1.0,
                     n=2.0, u_max=2.0, lag=0.005)


def _data(damper, currents=CURRENTS, seed=1, noise=NOISE):
    return current_matrix_test(damper, currents, FREQS, AMPS, noise=noise, seed=seed)


def _within(res, truth: dict[str, float], k: float) -> None:
    for name, val in truth.items():
        se = res.stderr[name]
        assert math.isfinite(se) and se > 0.0, name
        assert abs(res.params[name] - val) <= k * se, (name, res.params[name], val, se)


def _noise_ratio(res, data) -> np.ndarray:
    """Per test: fit RMS error over the added noise's standard deviation (NOISE x force RMS)."""
    out = []
    for row, t in zip(res.tests, data, strict=True):
        sd = NOISE * float(np.sqrt(np.mean(t.force ** 2)))
        out.append(row["rms_error"] / sd)
    return np.array(out)


@pytest.fixture(scope="module")
def bingham_data():
    return _data(BINGHAM)


def test_bingham_recovers_parameters_at_five_currents(bingham_data):
    res = fit_damper(bingham_data, "mr-bingham")
    assert res.success
    truth = {k: getattr(BINGHAM, k) for k in ("c0", "fy", "c0_i", "fy_i", "v0")}
    _within(res, truth, 4.0)
    assert not res.unidentified()
    assert res.params["i_max"] == 2.0 and res.extra["limits"] == []
    # the residual is the added noise (the velocity is the rig's exact one)
    r = _noise_ratio(res, bingham_data)
    assert np.all((r > 0.85) & (r < 1.15)), r
    # the per-current stage (the simpler model) sees c and f linear in the current
    for row in res.extra["per_current"]:
        i = row["current"]
        assert row["c"] == pytest.approx(BINGHAM.c0 + BINGHAM.c0_i * i, rel=0.01)
        assert row["f"] == pytest.approx(BINGHAM.fy + BINGHAM.fy_i * i, rel=0.02)


def test_bingham_current_independent_falls_back_to_the_limit():
    truth = MRBingham(c0=2.5e3, fy=400.0, c0_i=0.0, fy_i=0.0, i_max=2.0)
    res = fit_damper(_data(truth, (0.0, 1.0, 2.0)), "mr-bingham")
    assert res.params["c0_i"] == 0.0 and res.params["fy_i"] == 0.0
    flags = res.identifiability.flags
    for k in ("c0_i", "fy_i"):
        assert not flags[k].identifiable and "fitted at the limit" in flags[k].reason
    assert len(res.extra["limits"]) == 2
    _within(res, {"c0": truth.c0, "fy": truth.fy, "v0": truth.v0}, 4.0)
    assert res.model.c0_i == 0.0 and res.model.fy_i == 0.0


def test_bingham_sharper_than_the_data_falls_back_to_the_ideal_bingham():
    # v0 = 10 um/s: the sampled speeds near a reversal are >= 0.4 mm/s apart, tanh = sgn there
    truth = MRBingham(c0=2e3, fy=300.0, c0_i=4e3, fy_i=2500.0, i_max=2.0, v0=1e-5)
    data = _data(truth, (0.0, 1.0, 2.0))
    res = fit_damper(data, "mr-bingham")
    f = res.identifiability.flags["v0"]
    assert not f.identifiable and "ideal Bingham" in f.reason
    assert any("ideal Bingham" in lim for lim in res.extra["limits"])
    # the element keeps a v0 the data cannot tell from 0: below the smallest sampled |v| scale
    vmin = min(float(np.min(np.abs(t.velocity[np.abs(t.velocity) > 1e-9]))) for t in data)
    assert 0.0 < res.model.v0 == res.params["v0"] <= vmin
    _within(res, {k: getattr(truth, k) for k in ("c0", "fy", "c0_i", "fy_i")}, 4.0)
    r = _noise_ratio(res, data)
    assert np.all(r < 1.15), r


def test_bouc_wen_scale_invariance_of_the_normalisation():
    # A fixed at 1 loses nothing: (alpha, A, gamma, beta) -> (s alpha, A/s, s^(n-1) gamma, ...)
    spencer = dataclasses.replace(BOUC_WEN, alpha_a=1.4e4, alpha_b=7e4, gamma=3.6e4,
                                  beta=3.6e4, A=30.0, command=1.3)
    ours = dataclasses.replace(BOUC_WEN, command=1.3)
    t = np.linspace(0.0, 2.0, 1001)
    x = 0.015 * np.sin(2 * math.pi * 1.5 * t)
    v = 0.015 * 2 * math.pi * 1.5 * np.cos(2 * math.pi * 1.5 * t)
    f1 = simulate_damper(spencer, t, x, v)
    f2 = simulate_damper(ours, t, x, v)
    assert np.max(np.abs(f1 - f2)) <= 1e-9 * np.max(np.abs(f1))


@pytest.fixture(scope="module")
def bouc_wen_data():
    return _data(BOUC_WEN, (0.0, 1.0, 2.0), seed=2)


def test_bouc_wen_recovers_parameters_at_three_currents(bouc_wen_data):
    res = fit_damper(bouc_wen_data, "mr-bouc-wen")
    assert res.success
    names = ("alpha_a", "alpha_b", "c0_a", "c0_b", "c1_a", "c1_b", "k0", "k1", "x0", "gamma",
             "beta")
    _within(res, {k: getattr(BOUC_WEN, k) for k in names}, 4.0)
    assert not res.unidentified()
    r = _noise_ratio(res, bouc_wen_data)
    assert np.all((r > 0.85) & (r < 1.2)), r
    assert res.params["A"] == 1.0 and res.params["n"] == 2.0 and res.params["u_max"] == 2.0


def test_bouc_wen_current_independent_falls_back_to_the_limit():
    truth = dataclasses.replace(BOUC_WEN, alpha_b=0.0, c0_b=0.0, c1_b=0.0)
    res = fit_damper(_data(truth, (0.0, 2.0), seed=3), "mr-bouc-wen")
    for k in ("alpha_b", "c0_b", "c1_b"):
        assert res.params[k] == 0.0, k
        assert not res.identifiability.flags[k].identifiable
    assert len(res.extra["limits"]) == 3
    _within(res, {k: getattr(truth, k) for k in ("alpha_a", "c0_a", "c1_a", "gamma", "beta")},
            4.0)
    # at zero current alone the two stiffnesses are told apart only in their sum (flagged)
    for k in ("k0", "k1"):
        f = res.identifiability.flags[k]
        assert f.identifiable or "correlated" in f.reason


def test_bingham_on_bouc_wen_data_other_physics(bouc_wen_data):
    res = fit_damper(bouc_wen_data, "mr-bingham")
    assert res.success
    # the Bingham law cannot make the pre-yield hysteresis: residuals far above the noise,
    # smooth (model-form note), but the force-velocity backbone is there (a few % NRMSE)
    r = _noise_ratio(res, bouc_wen_data)
    assert np.median(r) > 3.0
    assert 0.01 < res.nrmse < 0.06
    assert any("model-form" in n for n in res.identifiability.notes)


def test_bouc_wen_on_bingham_data_falls_back_to_the_bingham_limit(bingham_data):
    sub = [t for t in bingham_data if t.current in (0.0, 2.0) and t.amplitude == 0.02]
    res = fit_damper(sub, "mr-bouc-wen")
    # bounded work: within the stages' caps (6 starts, 5 substep checks, 25 + 10 iterations of
    # 12 evaluations, 3 limit refits of 10, a central-difference Jacobian of 22)
    assert res.extra["stages"]["evaluations"] <= 6 + 5 + 12 * (25 + 10 + 3 * 10) + 22
    # a Bingham truth is the Bouc-Wen's limit: the result is the Bingham fit, at noise level
    assert res.model_name == "mr-bingham" and isinstance(res.model, MRBingham)
    assert "Bingham limit" in res.warnings[0]
    r = _noise_ratio(res, sub)
    assert np.all(r < 1.15), r
    _within(res, {k: getattr(BINGHAM, k) for k in ("c0", "fy", "c0_i", "fy_i", "v0")}, 4.0)


# -------------------------------------------------------------------------------------------
# data and bad input
# -------------------------------------------------------------------------------------------


def test_current_column_round_trip_and_old_files(tmp_path, bingham_data):
    p = write_damper_csv(bingham_data, tmp_path / "mr.csv")
    back = read_damper_csv(p)
    assert [t.current for t in back] == [t.current for t in bingham_data]
    assert "current [A]" in p.read_text().splitlines()[0]
    # a file without the column reads as unknown current; given per file when read
    one = [t for t in bingham_data if t.current == 1.0]
    plain = write_damper_csv([dataclasses.replace(t, current=math.nan) for t in one],
                             tmp_path / "plain.csv")
    assert "current" not in plain.read_text().splitlines()[0]
    assert all(math.isnan(t.current) for t in read_damper_csv(plain))
    assert all(t.current == 1.0 for t in read_damper_csv(plain, current=1.0))
    with pytest.raises(InputError, match="column 'current'"):
        read_damper_csv(p, current=1.0)


def test_bad_input(tmp_path, bingham_data):
    nocur = [dataclasses.replace(t, current=math.nan) for t in bingham_data]
    with pytest.raises(InputError, match=r"column 'current'.*no coil current"):
        fit_damper(nocur, "mr-bingham")
    single = [t for t in bingham_data if t.current == 1.0]
    with pytest.raises(InputError, match="two or more currents"):
        fit_damper(single, "mr-bouc-wen")
    zero = [dataclasses.replace(t, current=0.0) for t in bingham_data[:2]] + [
        dataclasses.replace(t, current=0.0) for t in bingham_data[2:4]]
    with pytest.raises(InputError, match="two or more currents"):
        fit_damper(zero, "mr-bingham")
    p = write_damper_csv(bingham_data[:2], tmp_path / "neg.csv")
    lines = p.read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0] + ",-1"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"neg.csv.*column 'current'"):
        read_damper_csv(p)


def test_fitted_elements_load_from_toml(tmp_path, bingham_data, bouc_wen_data):
    bw = [t for t in bouc_wen_data if t.current in (0.0, 2.0)]
    for data, model in ((bingham_data, "mr-bingham"), (bw, "mr-bouc-wen")):
        res = fit_damper(data, model)
        assert res.model_name == model
        el = damper_from_toml(res.to_toml(tmp_path / f"{model}.toml"))
        assert type(el) is type(res.model)
        assert np.array_equal(el.packed(), res.model.packed())
