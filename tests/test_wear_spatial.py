"""Loads along the road: stress factors, spatial repeatability, the per-point reduction."""

from __future__ import annotations

import numpy as np
import pytest

from truckdyn.damage.pavement import parse_pavement, response_table
from truckdyn.wear import passes as P
from truckdyn.wear import spatial


@pytest.fixture(scope="module")
def settings() -> dict:
    pav = parse_pavement({})
    subs = pav.sublayers()
    return {"table": response_table(pav).to_dict(),
            "rut_laws": [(pav.rut[li].law.c, pav.rut[li].law.b) for _z, _h, li in subs],
            "lateral": list(P.LATERAL), "fingerprint": "test-table",
            "vehicles": [{"tyres": {"front": "single", "rear": "dual", "dual_spacing": 0.35}},
                         {"tyres": {"front": "single", "rear": "single",
                                    "dual_spacing": 0.35}}]}


def _sums(settings: dict, n_x: int) -> dict:
    return P.empty_sums(len(settings["vehicles"]), n_x, len(settings["rut_laws"]))


def _wheels(forces: list[np.ndarray], static: float) -> list[dict]:
    return [{"axle": f"a{i}", "index": i, "side": s, "force": f, "static": static}
            for i, f in enumerate(forces) for s in (0, 1)]


@pytest.mark.parametrize("s", [0.1, 0.25])
def test_gaussian_stress_factor_closed_form(settings: dict, s: float) -> None:
    """E[(1 + s X)^4] = 1 + 6 s^2 + 3 s^4 for X ~ N(0, 1): the fourth-power weighted stress
    factor of Gaussian loads, accumulated pass by pass, averaged along the road."""
    rng = np.random.default_rng(11)
    n_x, fs = 4000, 30e3
    sums = _sums(settings, n_x)
    sample = {"type": 1, "wander": 0.0}
    for _ in range(50):
        f = fs * (1.0 + s * rng.standard_normal(n_x))
        P.reduce_pass(settings, sums, _wheels([np.clip(f, 0, None)], fs), sample, 2.0)
    wsf = spatial.weighted_stress_factor(sums["agg"], sums["agg_static"])
    n4 = list(P.EXPONENTS).index(4.0)
    n2 = list(P.EXPONENTS).index(2.0)
    expected = 1 + 6 * s ** 2 + 3 * s ** 4
    # 200 000 samples per path: the standard error of the mean of (1+sX)^4 is below 0.3 %
    assert wsf[n4].mean() == pytest.approx(expected, rel=0.01)
    assert wsf[n2].mean() == pytest.approx(1 + s ** 2, rel=0.005)
    assert wsf[0].mean() == pytest.approx(1.0, abs=0.003)


def test_static_loads_give_stress_factor_one_and_linear_damage(settings: dict) -> None:
    n_x, fs = 200, 40e3
    one, two = _sums(settings, n_x), _sums(settings, n_x)
    f = np.full(n_x, fs)
    sample = {"type": 0, "wander": 0.0}
    P.reduce_pass(settings, one, _wheels([f, f], fs), sample, 3.0)
    for _ in range(2):
        P.reduce_pass(settings, two, _wheels([f, f], fs), sample, 3.0)
    wsf = spatial.weighted_stress_factor(one["agg"], one["agg_static"])
    assert np.allclose(wsf, 1.0)
    # Miner and the strain-hardening sums are additive: two equal passes, twice the sums
    for k in ("fatigue", "subgrade", "rut", "agg", "esal", "weight"):
        assert np.allclose(two[k], 2 * one[k]), k
    assert np.all(one["fatigue"] > 0)
    # chunks add up to the same sums
    merged = _sums(settings, n_x)
    P.add_sums(merged, one)
    P.add_sums(merged, one)
    for k in two:
        assert np.allclose(merged[k], two[k]), k


def test_wander_moves_the_damage_across_the_path(settings: dict) -> None:
    n_x, fs = 50, 40e3
    f = np.full(n_x, fs)
    a, b = _sums(settings, n_x), _sums(settings, n_x)
    P.reduce_pass(settings, a, _wheels([f], fs), {"type": 1, "wander": 0.0}, 1.0)
    P.reduce_pass(settings, b, _wheels([f], fs), {"type": 1, "wander": 0.3}, 1.0)
    lat = list(P.LATERAL)
    ia, ib = lat.index(0.0), lat.index(0.3)
    assert a["fatigue"][0, ia, 0] == pytest.approx(b["fatigue"][0, ib, 0], rel=1e-9)
    assert b["fatigue"][0, ia, 0] < 0.5 * a["fatigue"][0, ia, 0]


def test_identical_patterns_correlate_fully() -> None:
    rng = np.random.default_rng(2)
    p = rng.standard_normal(500)
    p -= p.mean()
    assert spatial.pattern_correlation(p, p) == pytest.approx(1.0)
    assert spatial.pattern_correlation(p, 3 * p) == pytest.approx(1.0)
    n = 7
    assert spatial.mean_pairwise_correlation(n * p, n * float(p @ p), n) == pytest.approx(1.0)


def test_independent_patterns_decorrelate_and_average_out() -> None:
    """Independent roads or random phases: the variation along the road of the aggregate
    force of N vehicle types falls as 1/sqrt(N) of one type's."""
    rng = np.random.default_rng(5)
    x = np.linspace(0, 1000, 8001)
    one = []
    for n in (1, 4, 16, 64):
        vals = []
        for _ in range(20):
            # each type: a dynamic load pattern of random phases (body and wheel-hop waves)
            ph = rng.uniform(0, 2 * np.pi, (n, 2))
            pats = (0.08 * np.sin(2 * np.pi * x / 13.9 + ph[:, :1])
                    + 0.05 * np.sin(2 * np.pi * x / 1.9 + ph[:, 1:]))
            vals.append(spatial.aggregate_variation(pats) ** 2)
        one.append(np.sqrt(np.mean(vals)))  # RMS over realisations: the variance adds up
    one = np.array(one)
    expected = one[0] / np.sqrt([1, 4, 16, 64])
    assert one == pytest.approx(expected, rel=0.2)
    # and identical patterns (one road, one phase) do not average out
    same = np.tile(0.08 * np.sin(2 * np.pi * x / 13.9), (16, 1))
    assert spatial.aggregate_variation(same) == pytest.approx(0.08 / np.sqrt(2), rel=1e-3)
    # the mean pairwise correlation of independent noise patterns is about zero
    pats = rng.standard_normal((50, 2000))
    pats -= pats.mean(axis=1, keepdims=True)
    c = spatial.mean_pairwise_correlation(pats.sum(axis=0), float((pats ** 2).sum()), 50)
    assert abs(c) < 0.01


def test_identical_vehicles_at_identical_speeds_repeat() -> None:
    """Two runs of one vehicle at one speed load the same points identically (correlation 1);
    a different speed does not."""
    from truckdyn.road import generate_profile
    from truckdyn.solve.simulate import simulate
    from truckdyn.vehicle.library import load_vehicle

    model = load_vehicle("two-axle-spatial")
    road = generate_profile(road_class="C", length=160.0, n_tracks=2, track_width=1.8, seed=3)
    grid = np.arange(40.0, 140.0, 0.25)
    pats = []
    for speed in (20.0, 20.0, 14.0):
        ds = simulate(model, road, speed, distance=150.0, dt=0.004, output_dt=0.008)
        wh = P.wheel_loads(ds, model, grid)
        rear = next(w for w in wh if w["axle"] == "rear" and w["side"] == 0)
        pats.append(rear["force"] / rear["static"] - 1.0)
    assert spatial.pattern_correlation(pats[0], pats[1]) == pytest.approx(1.0, abs=1e-12)
    assert spatial.pattern_correlation(pats[0], pats[2]) < 0.9


def test_peaks() -> None:
    x = np.arange(10.0)
    v = np.array([1, 1, 1, 5, 1, 1, 1, 1, 1, 2.0])
    pk = spatial.peaks(v, x)
    assert pk["max"] == 5 and pk["x_max_m"] == 3.0 and pk["mean"] == pytest.approx(1.5)


def test_a_pass_that_fails_in_its_reduction_adds_nothing(settings: dict, monkeypatch) -> None:
    # a road life keeps going past a failed pass (its row says so); the chunk's sums must then
    # hold the other passes only. The error comes after every wheel's loads were read (the
    # damage tables), where the reduction used to have added their load powers already
    from truckdyn.damage.pavement import ResponseTable

    n_x, fs = 120, 40e3
    sums = _sums(settings, n_x)
    sample = {"type": 0, "wander": 0.0}
    f = fs * (1.0 + 0.1 * np.sin(np.linspace(0.0, 9.0, n_x)))
    P.reduce_pass(settings, sums, _wheels([f, f], fs), sample, 2.0)
    before = {k: v.copy() for k, v in sums.items()}

    def broken(*_a, **_k):
        raise FloatingPointError("a table that cannot be made")

    monkeypatch.setattr(ResponseTable, "damage_tables_many", broken)
    with pytest.raises(FloatingPointError):
        P.reduce_pass(settings, sums, _wheels([1.1 * f, f], fs), sample, 2.0)
    for k, v in before.items():
        assert np.array_equal(sums[k], v), k
    monkeypatch.undo()
    # and a pass that succeeds after it adds as it would have without the failure
    again = {k: v.copy() for k, v in before.items()}
    P.reduce_pass(settings, sums, _wheels([f, f], fs), sample, 2.0)
    P.reduce_pass(settings, again, _wheels([f, f], fs), sample, 2.0)
    for k in sums:
        assert np.array_equal(sums[k], again[k]), k
