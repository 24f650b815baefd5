"""Road friendliness (DLC, stress factors, lift-off, load sharing, aggregate force), working
space and the 96/53/EC road-friendly check, against closed forms and Monte Carlo."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy import integrate

from truckdyn.errors import InputError
from truckdyn.metrics import (
    damping_ratio_from_decay,
    dlc,
    dlsf,
    dlsf_gaussian,
    eu_road_friendly,
    force_at_road_positions,
    liftoff_fraction,
    load_sharing,
    peak_dynamic_load,
    road_friendliness,
    spatial_aggregate_force,
    workspace,
)

FS = 40000.0  # N, a static wheel load


def _phase(n: int) -> np.ndarray:
    """Phases of n samples over whole periods (exact discrete averages of low harmonics)."""
    return 2 * np.pi * np.arange(n) / n * 7


def test_dlc_dlsf_and_peak_of_a_sinusoidal_load() -> None:
    # F = Fs (1 + d sin): std = Fs d / sqrt2; E[(1 + d sin)^4] = 1 + 3 d^2 + 3 d^4 / 8
    d = 0.3
    f = FS * (1 + d * np.sin(_phase(7000)))
    assert dlc(f, FS) == pytest.approx(d / math.sqrt(2), rel=1e-12)
    assert dlc(f) == pytest.approx(d / math.sqrt(2), rel=1e-12)  # mean = static here
    assert dlsf(f, FS) == pytest.approx(1 + 3 * d ** 2 + 3 * d ** 4 / 8, rel=1e-12)
    assert peak_dynamic_load(f, FS) == pytest.approx(1 + d, rel=1e-6)
    assert liftoff_fraction(f) == 0.0


def test_gaussian_stress_factor_is_the_fourth_moment_of_a_normal_load() -> None:
    # E[(1 + X)^4], X ~ N(0, s^2), by quadrature of the density: 1 + 6 s^2 + 3 s^4
    for s in (0.05, 0.1, 0.2, 0.3):
        val, _ = integrate.quad(lambda x, s=s: (1 + x) ** 4 * math.exp(-0.5 * (x / s) ** 2)
                                / (s * math.sqrt(2 * math.pi)), -12 * s, 12 * s)
        assert dlsf_gaussian(s) == pytest.approx(val, rel=1e-10)
    np.testing.assert_allclose(dlsf_gaussian(np.array([0.0, 0.1])), [1.0, 1.0603])


def test_gaussian_stress_factor_against_monte_carlo() -> None:
    # a large Gaussian sample of DLC 0.15 (no lift-off at 6.7 sigma): the stress factor of the
    # record and the Gaussian estimate from its DLC agree within the sampling error (~0.1 %)
    rng = np.random.default_rng(2026)
    f = FS * (1 + 0.15 * rng.standard_normal(2_000_000))
    assert f.min() > 0.0
    r = road_friendliness(f, FS)
    assert r.dlc == pytest.approx(0.15, rel=3e-3)
    assert r.dlsf == pytest.approx(r.dlsf_gaussian, rel=2e-3)
    assert r.dlsf == pytest.approx(dlsf_gaussian(0.15), rel=5e-3)


def test_liftoff_fraction_of_a_clipped_sine() -> None:
    # F = max(0, Fs (1 + 2 sin)): off the road while sin < -1/2, a third of the time
    f = np.maximum(0.0, FS * (1 + 2 * np.sin(_phase(70000))))
    assert liftoff_fraction(f) == pytest.approx(1 / 3, abs=1e-4)
    r = road_friendliness(f, FS)
    assert r.liftoff_fraction == pytest.approx(1 / 3, abs=1e-4)
    assert r.peak == pytest.approx(3.0, rel=1e-6)


def test_per_wheel_rows() -> None:
    f = np.vstack([FS * (1 + 0.1 * np.sin(_phase(700))), 2 * FS * (1 + 0.2 * np.sin(_phase(700)))])
    np.testing.assert_allclose(dlc(f, [FS, 2 * FS]), [0.1 / math.sqrt(2), 0.2 / math.sqrt(2)],
                               rtol=1e-12)
    np.testing.assert_allclose(dlc(f), dlc(f, [FS, 2 * FS]), rtol=1e-12)


def test_load_sharing_of_a_tandem() -> None:
    ph = _phase(7000)
    # a perfect equaliser: both axles always carry the same
    same = np.vstack([FS * (1 + 0.2 * np.sin(ph))] * 2)
    ls = load_sharing(same)
    np.testing.assert_allclose(ls.lsc, 1.0, rtol=1e-12)
    np.testing.assert_allclose(ls.instantaneous_std, 0.0, atol=1e-12)
    # static shares 60/40: LSC = 2 x 0.6 and 2 x 0.4
    ls = load_sharing(np.vstack([np.full(100, 0.6 * FS), np.full(100, 0.4 * FS)]))
    np.testing.assert_allclose(ls.lsc, [1.2, 0.8], rtol=1e-12)
    assert ls.group_mean == pytest.approx(FS)
    # anti-phase dynamic loads (tandem hop): constant total 2 Fs, share 1 +- d sin -> std d/sqrt2
    d = 0.25
    hop = np.vstack([FS * (1 + d * np.sin(ph)), FS * (1 - d * np.sin(ph))])
    ls = load_sharing(hop)
    np.testing.assert_allclose(ls.lsc, 1.0, rtol=1e-12)
    np.testing.assert_allclose(ls.instantaneous_std, d / math.sqrt(2), rtol=1e-12)
    assert set(ls.to_dict()) == {"lsc", "instantaneous_std", "mean_force", "group_mean"}


def test_load_sharing_skips_the_samples_where_the_group_is_off_the_road() -> None:
    # the instantaneous shares over the loaded samples only, as a plain loop computes them
    ph = _phase(5000)
    f = np.vstack([FS * np.maximum(0.0, 1 + 1.3 * np.sin(ph)),
                   FS * np.maximum(0.0, 1 + 1.2 * np.sin(ph + 0.1))])
    off = [k for k in range(f.shape[1]) if f[0, k] + f[1, k] == 0.0]
    assert 0 < len(off) < f.shape[1]
    ls = load_sharing(f)
    for i in range(2):
        shares = [2 * f[i, k] / (f[0, k] + f[1, k]) for k in range(f.shape[1]) if k not in off]
        mean = math.fsum(shares) / len(shares)
        std = math.sqrt(math.fsum((s - mean) ** 2 for s in shares) / len(shares))
        assert ls.instantaneous_std[i] == pytest.approx(std, rel=1e-13)


def _profile_force(x: np.ndarray) -> np.ndarray:
    """A tire force that depends on the road position only (a spatially repeatable load)."""
    return FS * (1 + 0.2 * np.sin(2 * np.pi * x / 7.3) + 0.1 * np.cos(2 * np.pi * x / 2.1))


def test_resampling_onto_road_positions_and_aggregate_force() -> None:
    # two axles 1.4 m apart at 20 m/s (a tandem) and a third run at a varying speed; each force
    # history is a function of the axle's road position, so on the road grid all three equal
    # the same function and the aggregate is 3 g(x)^4
    dt = 1e-4
    t = np.arange(0.0, 10.0, dt)
    x_road = np.arange(20.0, 150.0, 0.5)
    runs = []
    for axle_x in (0.0, -1.4):
        pos = 20.0 * t + axle_x
        runs.append(force_at_road_positions(t, _profile_force(pos), 20.0, x_road, axle_x))
    v0, acc = 15.0, 1.2  # v = v0 + acc t, x = v0 t + acc t^2 / 2 (trapezoid rule is exact)
    pos = 5.0 + v0 * t + 0.5 * acc * t ** 2
    runs.append(force_at_road_positions(t, _profile_force(pos), v0 + acc * t, x_road, x0=5.0))
    forces = np.vstack(runs)
    g = _profile_force(x_road)
    np.testing.assert_allclose(forces, np.vstack([g] * 3), rtol=1e-6)
    agg = spatial_aggregate_force(forces)
    np.testing.assert_allclose(agg, 3 * g ** 4, rtol=1e-5)
    # normalised by the static load: n_runs on a smooth road, here 3 (g/Fs)^4
    np.testing.assert_allclose(spatial_aggregate_force(forces, static=FS), 3 * (g / FS) ** 4,
                               rtol=1e-5)
    smooth = np.full((4, 10), FS)
    np.testing.assert_allclose(spatial_aggregate_force(smooth, static=FS), 4.0)


def test_workspace_of_a_sine() -> None:
    # x = A sin: RMS A/sqrt2, peak A; |sin| > L/A for a fraction 1 - (2/pi) asin(L/A) of the time
    amp, lim = 0.05, 0.04
    x = amp * np.sin(_phase(700000))
    w = workspace(x, lim)
    assert w.rms == pytest.approx(amp / math.sqrt(2), rel=1e-9)
    assert w.peak == pytest.approx(amp, rel=1e-6)
    assert w.p_exceed == pytest.approx(1 - 2 / math.pi * math.asin(lim / amp), abs=1e-5)
    assert workspace(x).p_exceed is None
    # asymmetric stops: only the lower one is reached
    w = workspace(x, (-0.03, 0.08))
    assert w.p_exceed == pytest.approx(0.5 - 1 / math.pi * math.asin(0.03 / amp), abs=1e-5)


def test_workspace_gaussian_estimate_against_a_gaussian_sample() -> None:
    rng = np.random.default_rng(11)
    x = 0.01 + 0.02 * rng.standard_normal(1_000_000)
    w = workspace(x, 0.04)
    # P(x > 0.04) + P(x < -0.04) for N(0.01, 0.02^2): 1 - Phi(1.5) + Phi(-2.5)
    exact = 0.0668072 + 0.0062097
    assert w.p_exceed_gaussian == pytest.approx(exact, rel=5e-3)
    assert w.p_exceed == pytest.approx(exact, rel=2e-2)


def test_eu_road_friendly_verdicts() -> None:
    ok = eu_road_friendly(1.5, 0.25, 0.10)
    assert ok.passes is True and ok.reasons == ()
    # limits: 2.0 Hz is allowed, D = 20 % is not "more than 20 %", Dr = 50 % of D is allowed
    assert eu_road_friendly(2.0, 0.25, 0.125).passes is True
    r = eu_road_friendly(2.0, 0.20, 0.05)
    assert r.passes is False and any("2.3" in s for s in r.reasons)
    r = eu_road_friendly(2.1, 0.3, 0.2)
    assert r.passes is False
    assert [c.point for c in r.checks if c.ok is False] == ["2.4", "2.5"]
    assert any("2.5" in s and "NOT met" in s for s in r.reasons)
    # without the undamped ratio nothing failed but 2.4 is open
    r = eu_road_friendly(1.6, 0.3)
    assert r.passes is None and len(r.reasons) == 1 and "not assessed" in r.reasons[0]
    r = eu_road_friendly(1.6, 0.3, 0.1, hydraulic_dampers=False)
    assert r.passes is False and "2.2" in r.reasons[0]
    assert r.to_dict()["passes"] is False


def test_damping_ratio_from_a_free_decay() -> None:
    # x = exp(-zeta wn t) cos(wd t): the ratio of two samples n damped periods apart is
    # exp(zeta wn n Td) exactly, whatever the phase
    zeta, fn = 0.23, 1.7
    wn = 2 * np.pi * fn
    wd = wn * math.sqrt(1 - zeta ** 2)
    td = 2 * np.pi / wd
    t1 = 0.1 * td

    def x(t: float) -> float:
        return math.exp(-zeta * wn * t) * math.cos(wd * t)

    assert damping_ratio_from_decay(x(t1), x(t1 + td)) == pytest.approx(zeta, rel=1e-12)
    assert damping_ratio_from_decay(x(t1), x(t1 + 2 * td), cycles=2) == pytest.approx(zeta,
                                                                                     rel=1e-12)


def test_bad_input_names_the_argument() -> None:
    with pytest.raises(InputError, match="force: empty signal"):
        dlc([])
    with pytest.raises(InputError, match="force: negative tire force at index"):
        dlc([1.0, -2.0, 3.0])
    with pytest.raises(InputError, match="static: the static load must be positive"):
        dlsf([1.0, 2.0], static=0.0)
    with pytest.raises(InputError, match="force: the mean force is zero"):
        dlc([0.0, 0.0])
    with pytest.raises(InputError, match="dlc: must be finite"):
        dlsf_gaussian(-0.1)
    with pytest.raises(InputError, match=re.escape("forces_of_axles: need shape (n_axles >= 2")):
        load_sharing([[1.0, 2.0]])
    with pytest.raises(InputError, match="speed: must be positive"):
        force_at_road_positions([0.0, 1.0], [1.0, 1.0], 0.0, [0.5])
    with pytest.raises(InputError, match="x_road: points 0-5 m outside the axle's path"):
        force_at_road_positions([0.0, 1.0], [1.0, 1.0], 2.0, [0.0, 5.0])
    with pytest.raises(InputError, match="t: times must be strictly increasing"):
        force_at_road_positions([1.0, 0.0], [1.0, 1.0], 2.0, [0.5])
    with pytest.raises(InputError, match="travel: empty signal"):
        workspace([])
    with pytest.raises(InputError, match="limit: need lower < 0 < upper"):
        workspace([0.0, 0.1], (0.1, 0.2))
    with pytest.raises(InputError, match="body_frequency_hz: must be positive"):
        eu_road_friendly(0.0, 0.3)
    with pytest.raises(InputError, match="damping_ratio: must not be negative"):
        eu_road_friendly(1.5, -0.3)
    with pytest.raises(InputError, match=r"a2: .* larger than a1"):
        damping_ratio_from_decay(1.0, 2.0)
