"""ISO 2631-1 frequency weightings: the analog definition against the standard's tables, the
digital filters against the analog magnitude, and the weighted RMS in the time and frequency
domains."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy import signal

from truckdyn.errors import InputError
from truckdyn.metrics import (
    WEIGHTINGS,
    analog_sections,
    apply_weighting,
    weighted_rms_from_psd,
    weighting,
    weighting_response,
    weighting_sos,
)

# ISO 2631-1:1997 weighting factors x 1000 at the nominal one-third-octave frequencies.
# Wk and Wd (Table 3) as recalled and cross-checked against a public transcription of Tables 3
# and 4; Wc, We, Wj (Table 4) and Wf (Table 3) from that transcription only. Two entries of the
# transcription are left out as misprints: Wd 10 Hz "212" (its neighbours 253 and 161 follow the
# 1/f slope of Wd above 2 Hz, which gives 202; the filter formula gives 201.7) and Wj 4 Hz "528"
# (between 524 and 793 on a rising curve; the formula gives 628.1).
ISO_TABLE: dict[str, dict[float, float]] = {
    "Wk": {0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121, 0.25: 182, 0.315: 263, 0.4: 352,
           0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531, 2.5: 631,
           3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902,
           16.0: 768, 20.0: 636, 25.0: 513, 31.5: 405, 40.0: 314, 50.0: 246, 63.0: 186,
           80.0: 132},
    "Wd": {0.1: 62.4, 0.125: 97.3, 0.16: 158, 0.2: 243, 0.25: 365, 0.315: 530, 0.4: 713,
           0.5: 853, 0.63: 944, 0.8: 992, 1.0: 1011, 1.25: 1008, 1.6: 968, 2.0: 890, 2.5: 776,
           3.15: 642, 4.0: 512, 5.0: 409, 6.3: 323, 8.0: 253, 12.5: 161, 16.0: 125,
           20.0: 100, 25.0: 80.0, 31.5: 63.2, 40.0: 49.4, 50.0: 38.8, 63.0: 29.5, 80.0: 21.1},
    "Wc": {0.1: 62.4, 0.125: 97.2, 0.16: 158, 0.2: 243, 0.25: 364, 0.315: 527, 0.4: 708,
           0.5: 843, 0.63: 929, 0.8: 972, 1.0: 991, 1.25: 1000, 1.6: 1007, 2.0: 1012,
           2.5: 1017, 3.15: 1022, 4.0: 1024, 5.0: 1013, 6.3: 974, 8.0: 891, 10.0: 776,
           12.5: 647, 16.0: 512, 20.0: 409, 25.0: 325, 31.5: 256, 40.0: 199, 50.0: 156,
           63.0: 118, 80.0: 84.4},
    "We": {0.1: 62.5, 0.125: 97.5, 0.16: 159, 0.2: 245, 0.25: 368, 0.315: 536, 0.4: 723,
           0.5: 862, 0.63: 939, 0.8: 941, 1.0: 880, 1.25: 772, 1.6: 632, 2.0: 512, 2.5: 409,
           3.15: 323, 4.0: 253, 5.0: 202, 6.3: 160, 8.0: 125, 10.0: 100, 12.5: 80.1,
           16.0: 62.5, 20.0: 50.0, 25.0: 39.9, 31.5: 31.6, 40.0: 24.7, 50.0: 19.4, 63.0: 14.8,
           80.0: 10.5},
    "Wj": {0.1: 31.0, 0.125: 48.3, 0.16: 78.5, 0.2: 120, 0.25: 181, 0.315: 262, 0.4: 351,
           0.5: 417, 0.63: 458, 0.8: 478, 1.0: 484, 1.25: 485, 1.6: 483, 2.0: 482, 2.5: 489,
           3.15: 524, 5.0: 793, 6.3: 946, 8.0: 1017, 10.0: 1030, 12.5: 1026, 16.0: 1018,
           20.0: 1012, 25.0: 1007, 31.5: 1001, 40.0: 991, 50.0: 972, 63.0: 931, 80.0: 843},
    "Wf": {0.02: 24.2, 0.025: 37.7, 0.0315: 59.7, 0.04: 97.1, 0.05: 157, 0.063: 267,
           0.08: 461, 0.1: 695, 0.125: 895, 0.16: 1006, 0.2: 992, 0.25: 854, 0.315: 619,
           0.4: 384, 0.5: 224, 0.63: 116, 0.8: 53.0, 1.0: 23.5, 1.25: 9.98, 1.6: 3.77,
           2.0: 1.55, 2.5: 0.64, 3.15: 0.25, 4.0: 0.097},
}


def _half_unit(v: float) -> float:
    """Half a unit of the last printed digit of a table value (1054 -> 0.5, 0.64 -> 0.005)."""
    text = repr(v)
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0 ** (-decimals)


@pytest.mark.parametrize("name", list(ISO_TABLE))
def test_analog_magnitude_matches_iso_2631_tables(name: str) -> None:
    # the tables round to three figures (two for the smallest); allow that plus 0.5 % for the
    # rounding of the filter parameters themselves (Q4 = 0.63, f5 = 2.37 Hz, ...)
    for f, v in ISO_TABLE[name].items():
        got = 1000.0 * weighting(name, f)
        assert abs(got - v) <= 0.005 * v + _half_unit(v), (name, f, v, got)


def test_tables_are_at_nominal_not_exact_band_frequencies() -> None:
    # a property of the standard worth knowing: at the exact frequencies 10^(n/10) the steep
    # low-frequency slope moves Wk(0.16 Hz) by almost 2 %, outside the table's rounding
    exact = 10.0 ** (-8 / 10)
    assert abs(1000.0 * weighting("Wk", exact) / 79.0 - 1.0) > 0.015
    assert abs(1000.0 * weighting("Wk", 0.16) / 79.0 - 1.0) < 0.005


def test_analog_limits() -> None:
    # DC is blocked by the band-limiting high-pass (double zero at s = 0)
    for name in WEIGHTINGS:
        assert weighting(name, 0.0) == 0.0
    # far below f1 = 0.4 Hz: |Hh| -> (f/f1)^2, Ht -> 1 and Hs -> (f5/f6)^2
    f = 1e-3
    assert weighting("Wk", f) == pytest.approx((f / 0.4) ** 2 * (2.37 / 3.35) ** 2, rel=1e-4)
    assert weighting("Wd", f) == pytest.approx((f / 0.4) ** 2, rel=1e-4)
    # the stages multiply to the response
    s = 2j * math.pi * 3.0
    h = np.prod([np.polyval(b, s) / np.polyval(a, s) for _, b, a in analog_sections("Wk")])
    assert weighting_response("Wk", 3.0) == pytest.approx(complex(h), rel=1e-14)
    # array in, array out
    assert weighting("Wk", np.array([1.0, 2.0])).shape == (2,)


RATES_BODY = [160.0, 200.0, 256.0, 300.0, 400.0, 500.0, 512.0, 1000.0, 1024.0, 2000.0, 5000.0,
              20000.0]
RATES_WF = [4.0, 10.0, 20.0, 50.0, 100.0, 1000.0, 5000.0]


@pytest.mark.parametrize("name", list(WEIGHTINGS))
def test_digital_magnitude_within_1_percent_up_to_a_third_of_fs(name: str) -> None:
    rates = RATES_WF if name == "Wf" else RATES_BODY
    f1 = WEIGHTINGS[name].f1
    for fs in rates:
        sos = weighting_sos(name, fs)
        f = np.geomspace(f1 / 40.0, fs / 3.0, 3000)
        _, hd = signal.sosfreqz(sos, worN=f, fs=fs)
        err = np.abs(np.abs(hd) / weighting(name, f) - 1.0)
        assert err.max() < 0.01, (name, fs, err.max(), f[np.argmax(err)])
        # and no gain bump between fs/3 and Nyquist
        _, hz = signal.sosfreqz(sos, worN=np.linspace(fs / 3.0, fs / 2.0, 200), fs=fs)
        assert np.abs(hz).max() <= 1.05 * abs(hd[-1])


def test_bilinear_transform_is_not_good_enough_for_the_100_hz_band_limit() -> None:
    # the 100 Hz low-pass at fs = 1 kHz: bilinear (pre-warped at 100 Hz) is exact at 100 Hz but
    # 60 % low at fs/3; the magnitude-matched section is within 0.3 %
    fs = 1000.0
    kind, num, den = analog_sections("Wk")[1]
    assert kind == "lowpass"
    f = np.array([100.0, fs / 3.0])
    ha = np.abs(np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f))
    w0 = 2 * np.pi * 100.0
    zb, pb, kb = signal.bilinear_zpk([], np.roots(den), num[0], w0 / (2 * np.tan(w0 / (2 * fs))))
    _, hb = signal.freqz_zpk(zb, pb, kb, worN=f, fs=fs)
    assert abs(hb[0]) / ha[0] == pytest.approx(1.0, abs=1e-9)
    assert abs(hb[1]) / ha[1] < 0.45
    from truckdyn.metrics.weightings import _magnitude_fit
    z, p, k = _magnitude_fit(num, den, fs)
    _, hm = signal.freqz_zpk(z, p, k, worN=f, fs=fs)
    np.testing.assert_allclose(np.abs(hm) / ha, 1.0, atol=0.003)


@pytest.mark.parametrize("name", ["Wk", "Wd", "Wc", "We", "Wj"])
def test_digital_phase_is_the_analog_phase_up_to_half_a_sample(name: str) -> None:
    # over the ISO band (0.5-80 Hz), the phase difference is a delay of at most about half a
    # sample plus a small dispersion (which is what changes a waveform's peaks)
    for fs, max_disp in [(160.0, 0.1), (256.0, 0.1), (500.0, 0.012), (1000.0, 0.003),
                         (5000.0, 0.001)]:
        sos = weighting_sos(name, fs)
        f = np.geomspace(0.5, min(80.0, fs / 3.0), 2000)
        w = 2 * np.pi * f / fs
        _, hd = signal.sosfreqz(sos, worN=f, fs=fs)
        ph = np.unwrap(np.angle(hd / weighting_response(name, f)))
        ph -= 2 * np.pi * np.round(ph[0] / (2 * np.pi))
        lead = float(np.sum(ph * w) / np.sum(w * w))
        assert abs(lead) <= 0.55, (name, fs, lead)
        assert np.abs(ph - lead * w).max() < max_disp, (name, fs)


@pytest.mark.parametrize(("name", "fs", "freqs"), [
    ("Wk", 1000.0, [0.5, 1.0, 4.0, 6.3, 16.0, 50.0, 80.0, 250.0]),
    ("Wd", 500.0, [0.5, 2.0, 10.0, 80.0]),
    ("Wf", 10.0, [0.08, 0.16, 0.5, 1.0]),
])
def test_sine_through_the_filter_has_rms_amplitude_over_sqrt2_times_w(
        name: str, fs: float, freqs: list[float]) -> None:
    # steady state of a sine A sin(2 pi f t): RMS = A / sqrt 2 |W(f)| (analog W as the oracle)
    amp = 2.0
    settle = 20.0 if name != "Wf" else 150.0
    for f in freqs:
        periods = max(10, math.ceil(20.0 * f))
        t = np.arange(round((settle + periods / f) * fs)) / fs
        y = apply_weighting(amp * np.sin(2 * np.pi * f * t), fs, name)
        tail = y[-round(periods / f * fs):]
        rms = math.sqrt(np.mean(tail ** 2))
        assert rms == pytest.approx(amp / math.sqrt(2) * weighting(name, f), rel=0.01), f


def test_white_noise_time_domain_rms_equals_the_psd_integral() -> None:
    # white noise of variance s^2 at fs has the one-sided PSD 2 s^2 / fs on 0..fs/2 (Parseval);
    # the weighted RMS from the time domain and from int |W|^2 G df agree (statistical 3 %)
    fs, dur, s = 1000.0, 300.0, 1.5
    rng = np.random.default_rng(20261212)
    x = rng.normal(0.0, s, round(dur * fs))
    y = apply_weighting(x, fs, "Wk")[round(10 * fs):]
    f = np.linspace(0.0, fs / 2.0, 50001)
    g = np.full_like(f, 2.0 * s * s / fs)
    assert math.sqrt(np.mean(y ** 2)) == pytest.approx(weighted_rms_from_psd(f, g, "Wk"),
                                                       rel=0.03)
    # without weighting the PSD integral returns the variance
    assert weighted_rms_from_psd(f, g) == pytest.approx(s, rel=1e-12)
    # a band inside the range: white PSD integral is G (f2 - f1)
    assert weighted_rms_from_psd(f, g, band=(10.0, 110.0)) == pytest.approx(
        math.sqrt(2 * s * s / fs * 100.0), rel=1e-12)


def test_multichannel_signal_is_weighted_along_the_last_axis() -> None:
    fs = 500.0
    t = np.arange(5000) / fs
    x = np.vstack([np.sin(2 * np.pi * 3 * t), np.cos(2 * np.pi * 7 * t)])
    y = apply_weighting(x, fs, "Wk")
    np.testing.assert_allclose(y[1], apply_weighting(x[1], fs, "Wk"), rtol=0, atol=1e-15)


def test_bad_input_names_the_argument() -> None:
    with pytest.raises(InputError, match="signal: empty signal"):
        apply_weighting([], 1000.0, "Wk")
    with pytest.raises(InputError, match="signal: too short"):
        apply_weighting([1.0], 1000.0, "Wk")
    with pytest.raises(InputError, match="signal: non-finite value at index"):
        apply_weighting([0.0, np.nan, 1.0], 1000.0, "Wk")
    with pytest.raises(InputError, match="fs: must be positive"):
        apply_weighting(np.zeros(10), -1.0, "Wk")
    msg = "Wk band 0.5-80 Hz is outside the sampled range 0-50"
    with pytest.raises(InputError, match=re.escape(msg)):
        apply_weighting(np.zeros(10), 100.0, "Wk")
    with pytest.raises(InputError, match="weighting: unknown name 'Wx'"):
        weighting("Wx", 1.0)
    with pytest.raises(InputError, match="f: frequencies must be finite"):
        weighting("Wk", -1.0)
    f = np.linspace(0.0, 500.0, 11)
    msg = "band 0.5-600 Hz outside the sampled range 0-500 Hz"
    with pytest.raises(InputError, match=re.escape(msg)):
        weighted_rms_from_psd(f, np.ones_like(f), "Wk", band=(0.5, 600.0))
    with pytest.raises(InputError, match="f: empty signal"):
        weighted_rms_from_psd([], [], "Wk")
    with pytest.raises(InputError, match="psd: empty signal"):
        weighted_rms_from_psd([0.0, 1.0], [], "Wk")
    with pytest.raises(InputError, match="psd: too short"):
        weighted_rms_from_psd([1.0, 2.0], [1.0], "Wk")
    with pytest.raises(InputError, match="psd: negative value"):
        weighted_rms_from_psd(f, -np.ones_like(f))
    # undersampled on purpose: allowed when asked, still the matched design below fs/3
    y = apply_weighting(np.sin(np.arange(2000) * 0.1), 100.0, "Wk", check_band=False)
    assert np.all(np.isfinite(y))
    with pytest.raises(InputError, match="fs: 2 Hz is too low for Wk"):
        weighting_sos("Wk", 2.0, check_band=False)


def test_design_is_stable_at_any_rate_it_accepts() -> None:
    # even far below the ISO band (check_band=False) every section has its poles inside the
    # unit circle; at the lowest rates the design falls back to fewer zeros or bilinear
    for name, w in WEIGHTINGS.items():
        for fs in np.r_[np.linspace(6.01 * w.f1, 160.0, 60), np.geomspace(160.0, 1e5, 12)]:
            sos = weighting_sos(name, float(fs), check_band=False)
            assert np.all(np.isfinite(sos))
            for row in sos:
                assert np.all(np.abs(np.roots(row[3:])) < 1.0), (name, fs)


# --- the compiled filter and the cached design (quick start: no scipy.signal import) -----------


@pytest.mark.parametrize("name,fs", [("Wk", 250.0), ("Wd", 1000.0), ("Wf", 8.0), ("Wj", 400.0)])
def test_compiled_filter_is_scipys_sosfilt_to_the_last_bit(name: str, fs: float) -> None:
    from truckdyn.metrics.weightings import sosfilt

    rng = np.random.default_rng(7)
    x = rng.normal(size=(2, 3, 4001)) * 3.0
    sos = weighting_sos(name, fs, check_band=False)
    ours = sosfilt(sos, x)
    theirs = signal.sosfilt(sos, x, axis=-1)
    assert ours.shape == x.shape
    assert np.array_equal(ours, theirs)
    one = sosfilt(sos, x[0, 0])  # 1-D signals too
    assert np.array_equal(one, signal.sosfilt(sos, x[0, 0]))


def test_compiled_filter_refuses_sections_without_unit_a0() -> None:
    from truckdyn.metrics.weightings import sosfilt

    with pytest.raises(InputError, match="sos"):
        sosfilt(np.array([[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]]), np.ones(4))


def test_stored_design_is_the_design_bit_for_bit(tmp_path, monkeypatch) -> None:
    from truckdyn import _jitcache
    from truckdyn.metrics import weightings as w

    monkeypatch.setenv("TRUCKDYN_CACHE_DIR", str(tmp_path))
    _jitcache.cache_dir.cache_clear()
    w._sos_cached.cache_clear()
    try:
        fresh = w.weighting_sos("Wk", 312.5)  # designed, then stored
        stored = list((tmp_path / "weightings").glob("Wk-312.5-*.json"))
        assert len(stored) == 1
        w._sos_cached.cache_clear()
        again = w.weighting_sos("Wk", 312.5)  # read back from the file
        assert again.tobytes() == fresh.tobytes()
        assert again.tobytes() == w._design_sos("Wk", 312.5).tobytes()
        # a damaged file is designed anew (and rewritten), never trusted
        stored[0].write_text("[[1, 2]", encoding="utf-8")
        w._sos_cached.cache_clear()
        assert w.weighting_sos("Wk", 312.5).tobytes() == fresh.tobytes()
        stored[0].write_text("[[1.0, 2.0, 3.0]]", encoding="utf-8")
        w._sos_cached.cache_clear()
        assert w.weighting_sos("Wk", 312.5).tobytes() == fresh.tobytes()
    finally:
        w._sos_cached.cache_clear()
        _jitcache.cache_dir.cache_clear()
