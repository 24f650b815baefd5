"""Identification of leaf-spring models: exact recovery, noise, standard errors, failures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from truckdyn.components.springs import (
    DEFAULT_LEAF_SPRING,
    FancherLeafSpring,
    LinearSpring,
    spring_from_toml,
)
from truckdyn.errors import InputError
from truckdyn.identify.leaf_spring import (
    FANCHER_PARAMS,
    deflection_noise,
    fit_leaf_spring,
    reversal_deadband,
)
from truckdyn.rig.leaf_spring import (
    LeafSpringTest,
    preload_cycle_test,
    sine_cycles_test,
    stepwise_test,
)
from truckdyn.rig.truth import MultiLeafFriction

S = DEFAULT_LEAF_SPRING
# a light front spring with a short transition, and a balanced-beam spring whose unloading
# envelope is the steeper one: the starting values must come from the data, not from S
LIGHT = FancherLeafSpring(3.2e5, 1.8e3, 2.7e5, -1.1e3, 2.5e-3)
BEAM = FancherLeafSpring(2.1e6, 1.5e4, 2.2e6, -9.0e3, 1.5e-2)


@pytest.mark.parametrize("spring, top", [(S, 70e3), (LIGHT, 25e3), (BEAM, 150e3)],
                         ids=["rear", "light", "beam"])
def test_noise_free_data_give_the_parameters_back(spring: FancherLeafSpring,
                                                  top: float) -> None:
    step = stepwise_test(spring, max_load=top)
    d_mid = 0.5 * step.deflection.max()
    sine = sine_cycles_test(spring, (0.1 * d_mid, 0.3 * d_mid), mean=d_mid)
    res = fit_leaf_spring([step, sine])
    assert res.success, res.message
    for k in FANCHER_PARAMS:
        assert res.params[k] == pytest.approx(getattr(spring, k), rel=1e-6), k
    assert res.nrmse < 1e-8
    assert res.tests[0]["initial_load"] == pytest.approx(0.0, abs=1e-3)
    assert res.model == FancherLeafSpring(**res.params)
    start = res.extra["start"]
    assert start != spring.params()  # the optimiser did the work ...
    for k in ("k_upper", "k_lower"):  # ... from data-derived starting values
        assert start[k] == pytest.approx(getattr(spring, k), rel=0.3)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_two_percent_noise_recovers_all_five_within_five_percent(seed: int) -> None:
    tests = [stepwise_test(S, cycles=2, noise=0.02, seed=seed),
             sine_cycles_test(S, noise=0.02, seed=seed + 100)]
    res = fit_leaf_spring(tests)
    assert res.success
    for k in FANCHER_PARAMS:
        true = getattr(S, k)
        assert res.params[k] == pytest.approx(true, rel=0.05), k
        assert abs(res.params[k] - true) < 4.0 * res.stderr[k], k
    assert res.nrmse < 0.03
    for t, data in zip(res.tests, tests, strict=True):
        # a fit to the noise level: the residual RMS is the noise, 2 % of the force RMS
        rms = np.sqrt(np.mean(data.force**2))
        assert t["nrmse"] * np.ptp(data.force) == pytest.approx(0.02 * rms, rel=0.1)


def test_standard_errors_match_the_scatter_over_seeds() -> None:
    """Single 2000-sample stepwise tests: the z-scores (error / stderr) have RMS near 1."""
    z = []
    for seed in range(16):
        data = stepwise_test(S, noise=0.02, seed=1000 + seed, sample_rate=11.6)
        assert 1950 < len(data) < 2050
        res = fit_leaf_spring(data)
        assert res.success and res.nrmse < 0.03
        for k in FANCHER_PARAMS:
            assert res.params[k] == pytest.approx(getattr(S, k), rel=0.05), (seed, k)
        z.append([(res.params[k] - getattr(S, k)) / res.stderr[k] for k in FANCHER_PARAMS])
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    assert np.all(rms > 0.55) and np.all(rms < 1.6), rms


def test_cycles_only_data_also_converge() -> None:
    tests = [sine_cycles_test(S, (0.008, 0.02, 0.035), cycles=3, noise=0.01, seed=4),
             preload_cycle_test(S, noise=0.01, seed=5)]
    res = fit_leaf_spring(tests)
    assert res.success
    for k in FANCHER_PARAMS:
        assert res.params[k] == pytest.approx(getattr(S, k), rel=0.1), k


def test_linear_fit_is_the_least_squares_line_through_the_origin() -> None:
    lin = LinearSpring(7.5e5)
    res = fit_leaf_spring(stepwise_test(lin), model="linear")
    assert res.params["k"] == pytest.approx(7.5e5, rel=1e-12)
    assert res.model == LinearSpring(res.params["k"])
    data = stepwise_test(S, noise=0.02, seed=3)
    res = fit_leaf_spring(data, model="linear")
    k_ref, *_ = np.linalg.lstsq(data.deflection[:, None], data.force, rcond=None)
    assert res.params["k"] == pytest.approx(float(k_ref[0]), rel=1e-10)
    assert res.nrmse > 2 * fit_leaf_spring(data).nrmse  # the loop is not represented
    assert res.warnings


def test_non_convergence_is_reported(tmp_path) -> None:
    res = fit_leaf_spring(stepwise_test(S, noise=0.02, seed=1), max_nfev=1)
    assert not res.success
    assert "did not converge" in res.message


def test_fit_from_a_csv_and_toml_round_trip(tmp_path) -> None:
    path = stepwise_test(S, noise=0.01, seed=2).write_csv(tmp_path / "test.csv")
    res = fit_leaf_spring(str(path))
    assert res.tests[0]["name"] == str(path)
    out = res.to_toml(tmp_path / "params.toml", source=str(path))
    assert spring_from_toml(out) == res.model
    js = res.to_json()
    assert js["model"] == "fancher" and set(js["params"]) == set(FANCHER_PARAMS)
    assert set(js["stderr"]) == set(FANCHER_PARAMS) and js["nrmse"] == res.nrmse


def test_bad_data_are_refused() -> None:
    up = stepwise_test(S, max_load=30e3, n_steps=2)
    half = slice(0, int(np.argmax(up.deflection)) + 1)
    loading_only = LeafSpringTest(up.time[half], up.deflection[half], up.force[half],
                                  name="up.csv")
    with pytest.raises(InputError, match=r"up\.csv.*no unloading"):
        fit_leaf_spring(loading_only)
    flat = LeafSpringTest(np.arange(20.0), np.full(20, 0.01), np.linspace(0, 1, 20), name="flat")
    with pytest.raises(InputError, match="deflection never changes"):
        fit_leaf_spring(flat)
    with pytest.raises(InputError, match="unknown leaf-spring fit model"):
        fit_leaf_spring(up, model="bouc-wen")
    with pytest.raises(InputError, match="no test data"):
        fit_leaf_spring([])


# --------------------------------------------------------------------------- deflection noise
def _reversals(d: np.ndarray) -> int:
    step = np.sign(np.diff(d))
    step = step[step != 0]
    return int(np.count_nonzero(step[1:] != step[:-1]))


def test_reversal_deadband_keeps_true_reversals_and_drops_noise() -> None:
    clean = stepwise_test(S).deflection
    # a noise-free path whose steps exceed the band passes unchanged
    np.testing.assert_allclose(reversal_deadband(clean, 1e-5), clean, rtol=0, atol=1e-15)
    rng = np.random.default_rng(0)
    noisy = clean + rng.uniform(-2e-5, 2e-5, clean.size)
    assert _reversals(noisy) > 100
    filtered = reversal_deadband(noisy, 1e-4)  # half-width 50 um > the noise spread 40 um
    assert _reversals(filtered) == _reversals(clean) == 1
    assert np.max(np.abs(filtered - clean)) <= 1e-4 + 2e-5
    with pytest.raises(InputError, match="deadband"):
        reversal_deadband(clean, -1.0)


def test_deflection_noise_estimate() -> None:
    assert deflection_noise(stepwise_test(S).deflection) == 0.0
    for sd in (1e-5, 1e-4):
        data = stepwise_test(S, deflection_noise=sd, seed=3)
        assert deflection_noise(data.deflection) == pytest.approx(sd, rel=0.1)


def test_deflection_noise_biases_a_raw_fit_and_the_deadband_removes_it() -> None:
    tests = [stepwise_test(S, noise=0.02, deflection_noise=3e-5, seed=5),
             sine_cycles_test(S, noise=0.02, deflection_noise=3e-5, seed=6)]
    raw = fit_leaf_spring(tests)
    assert abs(raw.params["beta"] / S.beta - 1) > 0.08  # a few hundredths of a mm matter
    assert any("deflection noise" in w for w in raw.warnings)
    res = fit_leaf_spring(tests, deadband="auto")
    assert res.success and not any("deflection noise" in w for w in res.warnings)
    for k in FANCHER_PARAMS:
        assert res.params[k] == pytest.approx(getattr(S, k), rel=0.05), k
    assert res.extra["deadband"] == pytest.approx([1.8e-4, 1.8e-4], rel=0.15)
    with pytest.raises(InputError, match="deadband"):
        fit_leaf_spring(tests, deadband="wide")


def test_fancher_fit_reports_identifiability() -> None:
    """Fancher data identify every parameter; an elastic truth (equal envelopes) leaves beta
    undetermined (it has no effect without a hysteresis band)."""
    res = fit_leaf_spring([stepwise_test(S, noise=0.002, seed=5),
                           sine_cycles_test(S, noise=0.002, seed=6)])
    assert res.identifiability is not None
    assert res.unidentified() == {}
    assert res.to_json()["identifiability"]["parameters"]["beta"]["identifiable"] is True
    elastic = FancherLeafSpring(k_upper=S.k_upper, f_upper=S.f_upper, k_lower=S.k_upper,
                                f_lower=S.f_upper, beta=S.beta)
    res = fit_leaf_spring([stepwise_test(elastic, noise=0.002, seed=5),
                           sine_cycles_test(elastic, noise=0.002, seed=6)])
    assert "beta" in res.unidentified()


# --- limits: the frictionless and the Coulomb spring, and other physics ---------------------


def _coulomb_band(spring: FancherLeafSpring, d: np.ndarray, p0: float) -> np.ndarray:
    """The Coulomb limit of the Fancher model (beta -> 0), written out independently: on any
    sample interval that moves, the load lands on the envelope of the direction of motion; a
    hold keeps it."""
    p = np.empty_like(d)
    p[0] = p0
    for i in range(1, d.size):
        if d[i] > d[i - 1]:
            p[i] = spring.k_upper * d[i] + spring.f_upper
        elif d[i] < d[i - 1]:
            p[i] = spring.k_lower * d[i] + spring.f_lower
        else:
            p[i] = p[i - 1]
    return p


def _with_load(tests: list[LeafSpringTest], loads: list[np.ndarray], noise: float,
               seed: int) -> list[LeafSpringTest]:
    rng = np.random.default_rng(seed)
    out = []
    for t, p in zip(tests, loads, strict=True):
        p = p + noise * np.sqrt(np.mean(p**2)) * rng.standard_normal(p.size)
        out.append(LeafSpringTest(t.time, t.deflection, p, name=t.name))
    return out


def test_linear_spring_data_give_the_linear_limit_exactly(tmp_path) -> None:
    lin = LinearSpring(7.5e5)
    tests = [stepwise_test(lin), sine_cycles_test(lin, mean=0.04)]
    res = fit_leaf_spring(tests)
    assert res.success
    assert res.model == LinearSpring(res.params["k_upper"])
    assert res.params["k_upper"] == res.params["k_lower"] == pytest.approx(7.5e5, rel=1e-12)
    assert res.params["f_upper"] == res.params["f_lower"] == 0.0
    assert math.isnan(res.params["beta"])
    assert "linear spring" in res.extra["limit"]
    why = res.unidentified()
    assert "frictionless spring" in why["band_low"] and "frictionless spring" in why["band_high"]
    assert "no effect" in why["beta"]
    assert res.extra["nfev"] == 0  # decided at the limit: the full model is never fitted
    js = res.to_json()
    assert js["identifiability"]["parameters"]["band_low"]["identifiable"] is False
    assert js["params"]["beta"] is None and js["limit"] == res.extra["limit"]
    assert spring_from_toml(res.to_toml(tmp_path / "lin.toml")) == res.model


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_linear_spring_falls_back_with_the_true_rate(seed: int) -> None:
    lin = LinearSpring(7.5e5)
    tests = [stepwise_test(lin, noise=0.02, seed=seed),
             sine_cycles_test(lin, mean=0.04, noise=0.02, seed=seed + 50)]
    res = fit_leaf_spring(tests)
    assert res.success and isinstance(res.model, LinearSpring)
    assert abs(res.params["k_upper"] - 7.5e5) < 4.0 * res.stderr["k_upper"]
    assert res.params["k_upper"] == pytest.approx(7.5e5, rel=0.01)


def test_elastic_spring_with_an_offset_falls_back_to_one_envelope() -> None:
    """Equal envelopes (no band) but a load offset at the free position: the frictionless
    limit keeps the offset (one envelope P = k d + f) and hands over a Fancher element with
    equal envelopes."""
    k, f = 9.0e5, 4.0e3
    elastic = FancherLeafSpring(k_upper=k, f_upper=f, k_lower=k, f_lower=f, beta=S.beta)
    tests = [stepwise_test(elastic, noise=0.005, seed=5),
             sine_cycles_test(elastic, noise=0.005, seed=6)]
    res = fit_leaf_spring(tests)
    assert res.success and "frictionless" in res.extra["limit"]
    assert res.params["k_upper"] == res.params["k_lower"]
    assert res.params["k_upper"] == pytest.approx(k, rel=0.01)
    assert abs(res.params["f_upper"] - f) < 4.0 * res.stderr["f_upper"]
    assert isinstance(res.model, FancherLeafSpring) and float(res.model.band(0.05)) == 0.0
    assert res.identifiability.flags["f_mean"].identifiable


def test_coulomb_band_gives_beta_at_its_limit(tmp_path) -> None:
    step, sine = stepwise_test(S), sine_cycles_test(S)
    tests = _with_load([step, sine], [_coulomb_band(S, t.deflection, float(t.force[0]))
                                      for t in (step, sine)], 0.0, 0)
    res = fit_leaf_spring(tests)
    assert res.success and "Coulomb" in res.extra["limit"]
    assert res.params["beta"] == 0.0
    assert "Coulomb friction band" in res.unidentified()["beta"]
    for k in ("k_upper", "f_upper", "k_lower", "f_lower"):
        assert res.params[k] == pytest.approx(getattr(S, k), rel=1e-9), k
    assert res.nrmse < 1e-9
    # the element handed over (beta > 0, which it needs) cannot be told from the data
    assert res.model is not None and 0.0 < res.model.beta < 1e-4 * np.ptp(step.deflection)
    back = spring_from_toml(res.to_toml(tmp_path / "c.toml"))
    assert back == res.model
    # with noise: still the limit, the envelopes within their errors
    noisy = _with_load([step, sine], [_coulomb_band(S, t.deflection, float(t.force[0]))
                                      for t in (step, sine)], 0.02, 3)
    res = fit_leaf_spring(noisy)
    assert res.success and res.params["beta"] == 0.0
    for k in ("k_upper", "f_upper", "k_lower", "f_lower"):
        true = getattr(S, k)
        assert abs(res.params[k] - true) < 4.0 * res.stderr[k], k
        assert res.params[k] == pytest.approx(true, rel=0.05), k


@pytest.mark.parametrize("beta", [1e-7, 1e-6])
def test_a_nearly_coulomb_band_is_fitted_not_mistaken_for_the_limit(beta: float) -> None:
    """A transition far shorter than a sample's travel (1e-7 m against steps of 1e-4 m), except
    near the reversals, where the travel shrinks (the stepwise test's first unloading step
    moves 1.7e-7 m at beta = 1e-7 m): the data tell it from the Coulomb band, and
    the fit must find its minimum, not a nearby one with a wrong unloading envelope that then
    passes for the Coulomb limit."""
    spring = FancherLeafSpring(S.k_upper, S.f_upper, S.k_lower, S.f_lower, beta)
    res = fit_leaf_spring([stepwise_test(spring), sine_cycles_test(spring)])
    assert res.success and res.extra["limit"] is None
    for k in FANCHER_PARAMS:
        assert res.params[k] == pytest.approx(getattr(spring, k), rel=1e-6), k
    assert res.nrmse < 1e-8
    noisy = [stepwise_test(spring, noise=0.02, seed=1),
             sine_cycles_test(spring, noise=0.02, seed=51)]
    res = fit_leaf_spring(noisy)
    assert res.success
    for k in ("k_upper", "f_upper", "k_lower", "f_lower"):
        assert abs(res.params[k] - getattr(spring, k)) < 4.0 * res.stderr[k], k


def test_multi_leaf_friction_truth_is_fitted_with_bounded_work() -> None:
    """Other physics: Dahl interleaf friction whose slip force grows with the load. The fit
    ends within its evaluation budget, reports its quality and the correlated residuals, and
    finds the band wider at the heavy end of the range, as the truth's clamping force says."""
    truth = MultiLeafFriction()
    step, sine = stepwise_test(S, max_load=60e3), sine_cycles_test(S)
    tests = _with_load([step, sine], [truth.load_history(t.deflection) for t in (step, sine)],
                       0.01, 8)
    res = fit_leaf_spring(tests)
    assert res.success and res.extra["limit"] is None
    assert res.extra["nfev"] < 100 * (5 + len(tests))
    assert 0.0 < res.nrmse < 0.05 and all(np.isfinite([t["nrmse"] for t in res.tests]))
    flags = res.identifiability.flags
    assert flags["band_high"].value > flags["band_low"].value > 0.0
    assert res.identifiability.kappa > 3.0  # model-form error shows as correlated residuals
    assert any("model-form" in n for n in res.identifiability.notes)
