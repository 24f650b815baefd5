"""Generation of ISO 8608 road profiles, checked against the target PSD and analytic variances.

Oracles: the ISO 8608 formula Gd(n) = Gd(n0) (n/n0)^-w and its exact integral (written out here,
not taken from the library); the stationary variance of the first-order filtered noise derived
in docs/theory/roads.md, (pi/2) Gd(n0) n0^2 / n00; the exact PSD of a sampled AR(1) sequence;
Basset's integral (by quadrature) for the isotropic coherence.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.signal import csd, welch

from truckdyn.errors import InputError
from truckdyn.road import (
    CLASS_GD,
    generate_profile,
    isotropic_coherency,
    parametric_coherence,
    road_psd,
)
from truckdyn.road.generate import harmonic_components, phase_differences

N0 = 0.1
BAND = (0.011, 2.83)


def iso(n: np.ndarray, gd: float = 256e-6, w: float = 2.0) -> np.ndarray:
    return gd * (np.asarray(n) / N0) ** (-w)


def iso_integral(a: float, b: float, gd: float, w: float) -> float:
    if w == 1.0:
        return gd * N0 * math.log(b / a)
    return gd * N0**w * (b ** (1 - w) - a ** (1 - w)) / (1 - w)


def octave_ratios(n: np.ndarray, g: np.ndarray, target, band=BAND) -> np.ndarray:
    """Welch PSD averaged over octave bands [n1 2^k, n1 2^(k+1)) divided by the target's exact
    band average (its integral over the band divided by the band width)."""
    out = []
    lo = band[0]
    while lo * 2.0 <= band[1] * (1 + 1e-9):
        hi = 2.0 * lo
        sel = (n >= lo) & (n < hi)
        out.append(np.mean(g[sel]) / (integrate.quad(target, lo, hi)[0] / (hi - lo)))
        lo = hi
    return np.array(out)


# ---------------------------------------------------------------------------- variance oracles
@pytest.mark.parametrize(("cls", "w", "band"), [("C", 2.0, BAND), ("A", 2.0, (0.01, 10.0)),
                                                 ("H", 2.5, (0.05, 5.0)), ("E", 1.5, BAND)])
def test_ifft_variance_is_the_band_integral_exactly(cls, w, band) -> None:
    # n = 2^16 points is its own fast FFT length, so Parseval makes the variance exact:
    # sigma^2 = Gd(n0) n0^w int n^-w dn (= Gd n0^2 (1/n1 - 1/n2) for w = 2)
    dx = 0.05
    p = generate_profile(cls, waviness=w, length=(2**16 - 1) * dx, dx=dx, band=band, seed=3)
    assert p.n == 2**16 and p.meta["n_fft"] == 2**16
    expected = iso_integral(band[0], band[1], CLASS_GD[cls], w)
    if w == 2.0:
        assert expected == pytest.approx(CLASS_GD[cls] * N0**2 * (1 / band[0] - 1 / band[1]))
    # the Nyquist bin carries no power; for band[1] = 10 = 1/(2 dx) half a bin is lost
    lost = iso_integral(10.0 - 0.5 / (2**16 * dx), 10.0, CLASS_GD[cls], w) if band[1] == 10 else 0
    assert np.mean(p.z[0] ** 2) == pytest.approx(expected - lost, rel=1e-9)
    assert abs(np.mean(p.z[0])) < 1e-12


def test_harmonic_amplitudes_carry_the_band_integral() -> None:
    rng = np.random.default_rng(0)
    f, a, _ = harmonic_components(256e-6, 2.0, BAND, rng, per_octave=64)
    assert np.all((f >= BAND[0]) & (f <= BAND[1]))
    assert np.sum(a**2 / 2) == pytest.approx(256e-6 * N0**2 * (1 / BAND[0] - 1 / BAND[1]),
                                             rel=1e-12)


def test_harmonic_kernel_matches_a_direct_sum() -> None:
    p = generate_profile("B", length=300.0, dx=0.05, method="harmonic", seed=7,
                         harmonics_per_octave=16)
    rng = np.random.default_rng(7)
    f, a, ph = harmonic_components(CLASS_GD["B"], 2.0, BAND, rng, per_octave=16)
    x = p.x
    direct = (a[None, :] * np.cos(2 * np.pi * f[None, :] * x[:, None] + ph[None, :])).sum(1)
    assert np.max(np.abs(p.z[0] - direct)) < 1e-12 * np.max(np.abs(direct)) * f.size


def test_harmonic_variance_over_long_profiles() -> None:
    # E[z^2] = sum A_i^2/2 = sigma^2 exactly for random phases; the sample mean over L = 60 km
    # scatters by less than 1/sqrt(3 L n1) = 2.2 % (the Gaussian-process bound); 3 seeds: 3 sigma
    sigma2 = 256e-6 * N0**2 * (1 / BAND[0] - 1 / BAND[1])
    v = [np.mean(generate_profile("C", length=60000, dx=0.15, method="harmonic", seed=s,
                                  harmonics_per_octave=64).z ** 2) for s in range(3)]
    tol = 3 * (1 / math.sqrt(3 * 60000 * BAND[0])) / math.sqrt(3)
    assert np.mean(v) / sigma2 == pytest.approx(1.0, abs=tol)


def _ar1_reference(gd: float, n00: float, dx: float) -> tuple[float, float]:
    a = math.exp(-2 * math.pi * n00 * dx)
    var = 0.5 * math.pi * gd * N0**2 / n00
    return a, var


def test_filtered_noise_variance_has_the_low_frequency_cutoff_oracle() -> None:
    # q' = -2 pi n00 u q + 2 pi n0 sqrt(Gd u) w, w of one-sided PSD 1: the stationary variance
    # is int_0^inf Gd n0^2 / (n^2 + n00^2) dn = (pi/2) Gd n0^2 / n00 (about 1.58 times the band
    # formula for n00 = 0.011 cycles/m): not the band variance.
    gd, n00, dx, length = 1024e-6, 0.011, 0.5, 400_000.0
    p = generate_profile("D", length=length, dx=dx, method="filtered_noise", seed=11)
    a, var = _ar1_reference(gd, n00, dx)
    assert var == pytest.approx(integrate.quad(lambda n: gd * N0**2 / (n * n + n00 * n00),
                                               0, np.inf)[0], rel=1e-8)
    band_var = gd * N0**2 * (1 / n00 - 1 / 2.83)
    assert var / band_var > 1.5
    # standard error of the sample variance of an AR(1) sequence: sqrt(2 (1+a^2)/(N (1-a^2)))
    se = math.sqrt(2 * (1 + a * a) / (p.n * (1 - a * a)))
    assert np.var(p.z[0]) / var == pytest.approx(1.0, abs=4 * se)
    assert 4 * se < 0.06


def test_filtered_noise_psd_and_speed_independence() -> None:
    gd, n00, dx = 256e-6, 0.011, 0.1
    p = generate_profile("C", length=100_000, dx=dx, method="filtered_noise", seed=5)
    n, g = road_psd(p, segment_length=1638.4)
    a, var = _ar1_reference(gd, n00, dx)

    def sampled(f):  # exact one-sided PSD of q_k = a q_{k-1} + e_k, Var e = var (1 - a^2)
        return 2 * dx * var * (1 - a * a) / abs(1 - a * np.exp(-2j * np.pi * f * dx)) ** 2

    r = octave_ratios(n, g, sampled)
    assert np.all(np.abs(r - 1) < 0.10), r
    # far below the Nyquist frequency the sampled spectrum is the continuous one
    r_cont = octave_ratios(n, g, lambda f: gd * N0**2 / (f * f + n00 * n00), (0.011, 1.41))
    assert np.all(np.abs(r_cont - 1) < 0.10), r_cont
    # the exact discretisation makes the spatial profile independent of the speed
    p1 = generate_profile("C", length=2000, dx=0.05, method="filtered_noise", seed=2, speed=8)
    p2 = generate_profile("C", length=2000, dx=0.05, method="filtered_noise", seed=2, speed=33)
    np.testing.assert_allclose(p1.z, p2.z, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("method", ["ifft", "harmonic"])
def test_psd_matches_target_in_octave_bands(method: str) -> None:
    length = 100_000.0 if method == "ifft" else 40_000.0
    p = generate_profile("C", length=length, dx=0.1, method=method, seed=4,
                         harmonics_per_octave=64)
    n, g = road_psd(p, segment_length=1638.4)
    r = octave_ratios(n, g, iso)
    assert r.size == 8
    assert np.all(np.abs(r - 1) < 0.10), r


def test_waviness_other_than_two() -> None:
    p = generate_profile(gd_n0=50e-6, waviness=3.0, length=50_000, dx=0.1, seed=1)
    n, g = road_psd(p, segment_length=1638.4)
    r = octave_ratios(n, g, lambda f: iso(f, 50e-6, 3.0))
    assert np.all(np.abs(r - 1) < 0.10), r
    assert p.meta["class"] == "B" and p.meta["gd_n0"] == 50e-6


# ---------------------------------------------------------------------------- two tracks
def _band_coherence(p, lo: float, hi: float, seg: float = 409.6) -> float:
    fs = 1 / p.dx
    nper = round(seg / p.dx)
    f, pxy = csd(p.z[0], p.z[1], fs=fs, nperseg=nper)
    _, pxx = welch(p.z[0], fs=fs, nperseg=nper)
    sel = (f >= lo) & (f < hi)
    return float(np.real(np.sum(pxy[sel])) / np.sum(pxx[sel]))


@pytest.mark.parametrize("method", ["ifft", "harmonic", "filtered_noise"])
def test_two_tracks_keep_the_psd_and_get_the_coherency(method: str) -> None:
    length = 60_000.0 if method != "harmonic" else 20_000.0
    per_octave = 256
    p = generate_profile("C", length=length, dx=0.1, method=method, seed=9, n_tracks=2,
                         track_width=1.8, coherence="isotropic", harmonics_per_octave=per_octave)
    assert p.n_tracks == 2 and p.track_width == 1.8 and p.meta["coherence"] == "isotropic"
    one = generate_profile("C", length=length, dx=0.1, method=method, seed=9,
                           harmonics_per_octave=per_octave)
    np.testing.assert_array_equal(p.z[0], one.z[0])  # left track = the one-track profile
    if method == "filtered_noise":
        target = lambda f: 256e-6 * N0**2 / (f * f + 0.011**2)  # noqa: E731
        band = (0.011, 1.41)
    else:
        target, band = iso, BAND
    for t in (0, 1):
        n, g = road_psd(p, t, segment_length=1638.4)
        r = octave_ratios(n, g, target, band)
        assert np.all(np.abs(r - 1) < 0.10), (t, r)
    # Re(cross-spectrum) / PSD over a band = the PSD-weighted mean of rho(n) = b K1(b),
    # b = 2 pi n B (the closed form is checked against quadrature below). The harmonic method
    # has only per_octave lines per octave, each with its own random phase difference
    # (std of cos(delta) < 0.75), hence its wider tolerance.
    tol = 0.06 if method != "harmonic" else 4 * 0.75 / math.sqrt(per_octave)
    for lo, hi in [(0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8)]:
        nn = np.linspace(lo, hi, 400)
        rho = np.sum(isotropic_coherency(nn, 1.8) * target(nn)) / np.sum(target(nn))
        assert _band_coherence(p, lo, hi) == pytest.approx(rho, abs=tol), (lo, hi)


def test_two_tracks_limits_and_constant_correlation() -> None:
    kw = dict(length=20_000.0, dx=0.1, seed=2, n_tracks=2, track_width=2.0)
    same = generate_profile("C", coherence="identical", **kw)
    np.testing.assert_allclose(same.z[0], same.z[1], atol=1e-15)
    ind = generate_profile("C", coherence="independent", **kw)
    assert abs(np.corrcoef(ind.z[0], ind.z[1])[0, 1]) < 0.15
    assert abs(_band_coherence(ind, 0.2, 2.0)) < 0.03
    for method in ("ifft", "filtered_noise"):
        c = generate_profile("C", coherence=0.6, method=method, **kw)
        assert _band_coherence(c, 0.1, 2.0) == pytest.approx(0.6, abs=0.04)
        assert np.var(c.z[1]) / np.var(c.z[0]) == pytest.approx(1.0, abs=0.15)


def test_phase_differences_have_the_asked_mean_cosine() -> None:
    rng = np.random.default_rng(1)
    for rho in (0.0, 0.3, 0.8, 1.0):
        d = phase_differences(np.full(200_000, rho), rng)
        assert np.mean(np.cos(d)) == pytest.approx(rho, abs=0.01)
        assert abs(np.mean(np.sin(d))) < 0.01


@pytest.mark.parametrize("w", [2.0, 2.5, 3.0])
def test_isotropic_coherency_closed_form_matches_quadrature(w: float) -> None:
    # isotropic surface: radial 2-D PSD ~ kappa^-(w+1); rho(n) = int_0^inf (n^2+m^2)^(-(w+1)/2)
    # cos(2 pi m B) dm / int_0^inf (n^2+m^2)^(-(w+1)/2) dm
    B = 1.8
    for n in (0.02, 0.1, 0.3, 1.0):
        f = lambda m: (n * n + m * m) ** (-(w + 1) / 2)  # noqa: E731, B023
        num = integrate.quad(f, 0, np.inf, weight="cos", wvar=2 * np.pi * B)[0]
        den = integrate.quad(f, 0, np.inf)[0]
        assert float(isotropic_coherency(np.array([n]), B, w)[0]) == pytest.approx(
            num / den, rel=1e-6, abs=1e-9)
    assert float(isotropic_coherency(np.array([0.0]), B)[0]) == 1.0


def test_parametric_coherence_form() -> None:
    # [1 + (Omega B^a / Omega_p)^w]^-p: 1 at n = 0, 2^-p where Omega B^a = Omega_p
    om_p, p_, B = 3.0, 1.3, 2.0
    n_half = om_p / B / (2 * np.pi)
    assert parametric_coherence(np.array([0.0]), B, om_p, p_)[0] == 1.0
    assert parametric_coherence(np.array([n_half]), B, om_p, p_)[0] == pytest.approx(2**-p_)
    prof = generate_profile("C", length=2000, n_tracks=2, track_width=2.0,
                            coherence="parametric", seed=1)
    assert prof.meta["coherence"] == "parametric (class C)"


# ---------------------------------------------------------------------------- reproducibility
def test_seed_reproducibility_and_recorded_seed() -> None:
    for method in ("ifft", "harmonic", "filtered_noise"):
        a = generate_profile("D", length=500, method=method, seed=42)
        b = generate_profile("D", length=500, method=method, seed=42)
        c = generate_profile("D", length=500, method=method, seed=43)
        np.testing.assert_array_equal(a.z, b.z)
        assert not np.allclose(a.z, c.z)
        assert a.meta["method"] == method and a.meta["seed"] == 42
    d = generate_profile("D", length=500)
    e = generate_profile("D", length=500, seed=d.meta["seed"])
    np.testing.assert_array_equal(d.z, e.z)


def test_grid_and_metadata() -> None:
    p = generate_profile("C", length=1000.0, dx=0.05, seed=1)
    assert p.n == 20001 and p.length == pytest.approx(1000.0) and p.x0 == 0.0
    assert p.meta["gd_n0"] == 256e-6 and p.meta["class"] == "C"
    assert p.meta["band"] == [0.011, 2.83]
    short = generate_profile("C", length=30.0, dx=0.05, seed=1)  # shorter than 1/n1: padded FFT
    assert short.n == 601 and short.meta["n_fft"] * 0.05 >= 2 / 0.011


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"road_class": "Z"}, "road class 'Z'"),
    ({"band": (2.0, 1.0)}, "n1 = 2 must be below n2 = 1"),
    ({"band": (0.011, 0.011)}, "must be below"),
    ({"band": (0.011, 12.0)}, "Nyquist"),
    ({"road_class": None}, "give a road class"),
    ({"gd_n0": -1.0}, "gd_n0"),
    ({"method": "fourier"}, "method 'fourier'"),
    ({"n_tracks": 2}, "track_width"),
    ({"n_tracks": 3}, "n_tracks"),
    ({"n_tracks": 2, "track_width": 2.0, "coherence": "magic"}, "unknown model"),
    ({"n_tracks": 2, "track_width": 2.0, "coherence": 1.5}, r"in \[0, 1\]"),
    ({"method": "filtered_noise", "waviness": 2.5}, "waviness 2 only"),
    ({"length": 0.01}, "length"),
    ({"dx": 0.0}, "dx"),
    ({"road_class": "G", "n_tracks": 2, "track_width": 2.0, "coherence": "parametric"},
     "classes A-E"),
])
def test_bad_input(kwargs, match) -> None:
    base = {"length": 200.0, "seed": 1}
    with pytest.raises(InputError, match=match):
        generate_profile(**(base | kwargs))


def test_smooth_length_is_scipys_fast_length() -> None:
    """The FFT length of the generator (2^a 3^b 5^c) equals scipy's next_fast_len for a real
    transform, which it replaced to spare every road generation the import of scipy.fft."""
    from scipy.fft import next_fast_len

    from truckdyn.road.generate import smooth_length

    rng = np.random.default_rng(5)
    for n in [*range(1, 2000), *rng.integers(2000, 10**8, 500).tolist()]:
        assert smooth_length(n) == next_fast_len(n, real=True), n


def test_cached_coherency_gives_the_road_of_a_fresh_one() -> None:
    # a two-track road's coherency is computed once per model and grid (the same for every
    # seed): a road made with it cached is the road made with the cache empty, bit for bit
    import truckdyn.road.generate as gen

    kw = dict(length=800.0, n_tracks=2, track_width=1.9, coherence="isotropic")
    gen._SPREADS.clear()
    first = generate_profile("C", seed=5, **kw).z
    assert len(gen._SPREADS) == 1
    generate_profile("C", seed=6, **kw)  # the second seed finds it cached
    assert len(gen._SPREADS) == 1
    again = generate_profile("C", seed=5, **kw).z
    gen._SPREADS.clear()
    fresh = generate_profile("C", seed=5, **kw).z
    assert np.array_equal(first, again) and np.array_equal(again, fresh)
    # another model or track width is another entry; a user's callable is never cached
    generate_profile("C", seed=5, **{**kw, "track_width": 2.1})
    assert len(gen._SPREADS) == 2
    calls = []

    def rho(n):
        calls.append(1)
        return np.full(np.shape(n), 0.5)

    for _ in range(2):
        generate_profile("C", seed=5, **{**kw, "coherence": rho})
    assert len(calls) == 2 and len(gen._SPREADS) == 2
    c = generate_profile("C", seed=5, **{**kw, "coherence": 0.5}).z
    assert np.array_equal(generate_profile("C", seed=5, **{**kw, "coherence": rho}).z, c)
