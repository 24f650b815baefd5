"""Identification of leaf-spring models: exact recovery, noise, standard errors, failures."""

from __future__ import annotations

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
