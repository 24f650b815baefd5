"""ISO 2631-1 frequency weightings Wk, Wd, Wc, We, Wj, Wf: analog definition and digital filter.

Source: ISO 2631-1:1997 Annex A (Table A.2) and ISO 8041:2005 (the weighting-parameter table, whose
gain column is K = 1 for all six weightings here; 1.024 belongs to Wb of ISO 2631-4, not
implemented). Each weighting is the product of four analog stages, ``s = j 2 pi f``,
``w_i = 2 pi f_i``:

- band-limiting high-pass  ``Hh = 1 / (1 + w1/(Q1 s) + (w1/s)^2)``, ``Q1 = 1/sqrt 2``;
- band-limiting low-pass   ``Hl = 1 / (1 + s/(Q2 w2) + (s/w2)^2)``, ``Q2 = 1/sqrt 2``;
- a-v transition           ``Ht = (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)``
  (``f3 = inf`` makes the numerator 1; ``f3 = f4 = inf`` makes ``Ht = 1``);
- upward step              ``Hs = (1 + s/(Q5 w5) + (s/w5)^2) / (1 + s/(Q6 w6) + (s/w6)^2)``
  ``* (w5/w6)^2``
  (``f5 = f6 = inf`` makes ``Hs = 1``).

The digital filter (``weighting_sos``) is designed section by section so that its magnitude
matches the analog one within 1 % from f1/40 to a third of the sample rate (tested for sample
rates from 4 Hz (Wf) or 160 Hz (the others) to 20 kHz):

- ``Hh`` and ``Hs`` tend to 1 above their corners: the bilinear transform, pre-warped at the
  section's natural frequency, is exact there to O((f0/fs)^2) and keeps the exact zeros at DC.
- ``Hl`` and ``Ht`` fall as 1/f^2 and 1/f: the bilinear transform compresses the frequency axis
  (pre-warped at 100 Hz, the low-pass alone is 60 % low at fs/3 for fs = 1 kHz, the whole
  bilinear Wk 78 %), so it is not used for them. Instead the
  poles are matched (``z = exp(s T)``, the exact decay rates and frequencies; bilinear-mapped
  poles when a pole's damped frequency exceeds 0.45 fs) and a three-zero numerator is fitted to
  the magnitude: the squared magnitude
  ``|B|^2 = r0 + 2 sum r_k cos(k w)`` is fitted to ``|H_a|^2 |A|^2`` by relative least squares on
  [0, fs/3] (linear in ``r``), then factored into its minimum-phase root set (spectral
  factorisation, the roots inside the unit circle).
- A minimum-phase digital filter leads the analog one by a nearly constant fraction of samples at
  high frequency; an integer delay of ``round(lead)`` samples is appended so that the remaining
  time offset is within half a sample. A pure delay changes no ride metric (a_w, MTVV, VDV, crest
  factor); the phase left after removing that delay (the dispersion) is reported by the tests.

The design (scipy.signal's ``bilinear_zpk``, ``freqz_zpk`` and ``zpk2sos``) runs once per
weighting and sample rate; its sections are kept in truckdyn's cache folder
(:func:`truckdyn._jitcache.cache_dir`, a JSON file per weighting and rate, named by a hash of
this module's source and the scipy and numpy versions, floats written exactly), so that a fresh
process filters without importing scipy.signal, which imports most of scipy (0.6-1 s). The
filter itself is the direct form II transposed recursion of ``scipy.signal.sosfilt``, compiled
(:func:`sosfilt`; equal to scipy's to the last bit, ``tests/test_weighting.py``).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from truckdyn.errors import InputError
from truckdyn.metrics._checks import array_nd, positive, signal_1d

_Q_BUTTER = 1.0 / math.sqrt(2.0)
_INF = math.inf
_MATCHED_LIMIT = 0.9 * math.pi  # largest |Im p| T of a matched pole (rad/sample)


@dataclass(frozen=True)
class Weighting:
    """Parameters of one ISO 2631-1 / ISO 8041 frequency weighting (frequencies in Hz).

    ``band`` is the frequency range the evaluation of ISO 2631-1 covers with this weighting
    (0.5-80 Hz for health, comfort and perception, 0.1-0.5 Hz for motion sickness, clause 1).
    """

    name: str
    description: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float
    q5: float
    f6: float
    q6: float
    k: float
    band: tuple[float, float]


#: The six weightings of ISO 2631-1:1997 Table A.2 / ISO 8041:2005 (K = 1 for all of them).
WEIGHTINGS: dict[str, Weighting] = {
    w.name: w
    for w in (
        Weighting("Wk", "vertical (z) on the seat, feet, standing, recumbent",
                  0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0, (0.5, 80.0)),
        Weighting("Wd", "horizontal (x, y) on the seat, standing, recumbent",
                  0.4, 100.0, 2.0, 2.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0, (0.5, 80.0)),
        Weighting("Wc", "seat back, x direction",
                  0.4, 100.0, 8.0, 8.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0, (0.5, 80.0)),
        Weighting("We", "rotational (roll, pitch, yaw) on the seat",
                  0.4, 100.0, 1.0, 1.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0, (0.5, 80.0)),
        Weighting("Wj", "vertical under the head, recumbent",
                  0.4, 100.0, _INF, _INF, 1.0, 3.75, 0.91, 5.32, 0.91, 1.0, (0.5, 80.0)),
        Weighting("Wf", "vertical, motion sickness",
                  0.08, 0.63, _INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80, 1.0, (0.1, 0.5)),
    )
}


def get_weighting(name: str) -> Weighting:
    """The :class:`Weighting` called ``name`` (case-insensitive, ``"Wk"`` or ``"wk"``)."""
    if isinstance(name, Weighting):
        return name
    key = str(name).strip()
    for k, w in WEIGHTINGS.items():
        if k.lower() == key.lower():
            return w
    raise InputError(f"weighting: unknown name {name!r} (known: {', '.join(WEIGHTINGS)})")


def analog_sections(name: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The analog stages of a weighting as ``(kind, num, den)``, polynomials in ``s``.

    ``kind`` is ``"highpass"``, ``"lowpass"``, ``"transition"`` or ``"step"``; ``num`` and
    ``den`` are coefficient arrays in descending powers of ``s`` (rad/s). The product of the
    stages (times ``K``) is ``H(s)``. Stages equal to 1 (``f4 = inf`` or ``f5 = inf``) are left out.
    """
    w = get_weighting(name)
    tau = 2.0 * math.pi
    w1, w2 = tau * w.f1, tau * w.f2
    out = [
        ("highpass", np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / _Q_BUTTER, w1 * w1])),
        ("lowpass", np.array([w2 * w2]), np.array([1.0, w2 / _Q_BUTTER, w2 * w2])),
    ]
    if math.isfinite(w.f4):
        w4 = tau * w.f4
        if math.isfinite(w.f3):
            w3 = tau * w.f3
            num = np.array([w4 * w4 / w3, w4 * w4])
        else:
            num = np.array([w4 * w4])
        out.append(("transition", num, np.array([1.0, w4 / w.q4, w4 * w4])))
    if math.isfinite(w.f5):
        w5, w6 = tau * w.f5, tau * w.f6
        # (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2
        out.append(("step", np.array([1.0, w5 / w.q5, w5 * w5]),
                    np.array([1.0, w6 / w.q6, w6 * w6])))
    return out


def _freqs(f: Any, name: str = "f") -> np.ndarray:
    try:
        a = np.asarray(f, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: not a numeric array") from exc
    if a.size and (not np.all(np.isfinite(a)) or np.any(a < 0.0)):
        raise InputError(f"{name}: frequencies must be finite and >= 0 Hz")
    return a


def weighting_response(name: str, f: Any) -> np.ndarray | complex:
    """Complex analog frequency response ``H(j 2 pi f)`` of weighting ``name`` at ``f`` (Hz).

    ISO 2631-1:1997 Annex A / ISO 8041:2005; dimensionless (output acceleration per input
    acceleration, for We rad/s^2 per rad/s^2). Scalar in, scalar out.
    """
    w = get_weighting(name)
    fa = _freqs(f)
    s = 2j * math.pi * fa
    h = np.full(fa.shape, w.k, dtype=complex)
    for _, num, den in analog_sections(w.name):
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return complex(h) if np.ndim(f) == 0 else h


def weighting(name: str, f: Any) -> np.ndarray | float:
    """Magnitude ``|H(j 2 pi f)|`` of weighting ``name`` at ``f`` (Hz), e.g. Wk(1 Hz) = 0.482.

    The values of ISO 2631-1:1997 Tables 3 and 4 are this function at the nominal one-third-octave
    frequencies, rounded to three figures.
    """
    h = np.abs(weighting_response(name, f))
    return float(h) if np.ndim(f) == 0 else h


# ---------------------------------------------------------------------------------------------
# digital design


def _fit_grid(fs: float, f_low: float) -> np.ndarray:
    """Digital frequencies (rad/sample) on [0, 2 pi/3]: a linear and a log-spaced grid."""
    top = 2.0 * math.pi / 3.0
    lo = min(max(2.0 * math.pi * f_low / fs * 1e-2, 1e-9), top * 1e-3)
    return np.unique(np.concatenate([np.linspace(0.0, top, 801), np.geomspace(lo, top, 801)]))


def _bilinear_prewarped(num: np.ndarray, den: np.ndarray, fs: float,
                        ) -> tuple[np.ndarray, np.ndarray, float]:
    """Bilinear transform of a second-order section, pre-warped at its natural frequency."""
    w0 = math.sqrt(abs(den[-1] / den[0]))
    x = w0 / (2.0 * fs)
    fs_w = fs if x >= math.pi / 2 * 0.999 else w0 / (2.0 * math.tan(x))
    b = np.trim_zeros(num, "f")
    z_a = np.roots(b) if b.size > 1 else np.array([])
    p_a = np.roots(den)
    if len(num) == 3 and num[1] == 0.0 and num[2] == 0.0:  # s^2: double zero at DC
        z_a = np.zeros(2)
    from scipy import signal as _sig

    z, p, k = _sig.bilinear_zpk(z_a, p_a, b[0] / den[0], fs_w)
    return np.asarray(z, complex), np.asarray(p, complex), float(np.real(k))


def _magnitude_fit(num: np.ndarray, den: np.ndarray, fs: float, nzeros: int = 3,
                   ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Matched poles and a minimum-phase numerator fitted to the analog magnitude (see module).

    None when the fitted squared magnitude is not positive on the whole circle (it has no spectral
    factor); that happens only far below any sensible sample rate (Wk at fs < 4.5 Hz).
    """
    p_a = np.roots(den)
    if np.max(np.abs(p_a.imag)) / fs < _MATCHED_LIMIT:
        zp = np.exp(p_a / fs)
    else:
        zp = (1.0 + p_a / (2.0 * fs)) / (1.0 - p_a / (2.0 * fs))
    az = np.real(np.poly(zp))
    w = _fit_grid(fs, float(np.min(np.abs(p_a))) / (2.0 * math.pi))
    s = 1j * w * fs
    ha = np.polyval(num, s) / np.polyval(den, s)
    a_resp = np.polyval(az[::-1], np.exp(-1j * w))
    t = np.abs(ha) ** 2 * np.abs(a_resp) ** 2
    t = t / t.max()
    m = nzeros + 1
    basis = np.stack([np.ones_like(w)] + [2.0 * np.cos(k * w) for k in range(1, m)], axis=1)
    r, *_ = np.linalg.lstsq(basis / t[:, None], np.ones_like(t), rcond=None)
    wf = np.linspace(0.0, math.pi, 4001)
    rf = np.stack([np.ones_like(wf)] + [2.0 * np.cos(k * wf) for k in range(1, m)], axis=1) @ r
    if rf.min() <= 0.0:
        return None
    laurent = np.concatenate([r[::-1], r[1:]])
    roots = np.roots(laurent)
    zeros = roots[np.argsort(np.abs(roots))][:nzeros]
    bz = np.real(np.poly(zeros))
    hd = np.polyval(bz[::-1], np.exp(-1j * w)) / a_resp
    gain = float(np.exp(np.mean(np.log(np.abs(ha) / np.abs(hd)))))
    # H(z) = gain * prod(1 - z_i/z) / prod(1 - p_i/z): as zpk in z add poles at the origin
    poles = np.concatenate([zp, np.zeros(nzeros - len(zp))])
    return zeros.astype(complex), poles.astype(complex), gain


def _design_zpk(name: str, fs: float) -> tuple[np.ndarray, np.ndarray, float, int]:
    w = get_weighting(name)
    zs: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    k = w.k
    for kind, num, den in analog_sections(w.name):
        if kind in ("highpass", "step"):
            z, p, g = _bilinear_prewarped(num, den, fs)
        else:  # fewer zeros, then bilinear, only at absurdly low rates (see _magnitude_fit)
            fit = _magnitude_fit(num, den, fs) or _magnitude_fit(num, den, fs, nzeros=2)
            z, p, g = fit if fit is not None else _bilinear_prewarped(num, den, fs)
        zs.append(z)
        ps.append(p)
        k *= g
    z = np.concatenate(zs)
    p = np.concatenate(ps)
    # align the time: the lead of the digital filter (LS slope of the phase difference over the
    # band where the weighting is at least a tenth of its peak) rounded to whole samples
    from scipy import signal as _sig

    wgrid = np.linspace(1e-4, 2.0 * math.pi / 3.0, 2000)
    _, hd = _sig.freqz_zpk(z, p, k, worN=wgrid)
    ha = weighting_response(w.name, wgrid * fs / (2.0 * math.pi))
    sel = np.abs(ha) >= 0.1 * np.abs(ha).max()
    ph = np.unwrap(np.angle(hd / ha))
    ph -= 2.0 * math.pi * np.round(ph[sel][0] / (2.0 * math.pi))
    wt = np.abs(ha[sel]) ** 2
    lead = float(np.sum(wt * ph[sel] * wgrid[sel]) / np.sum(wt * wgrid[sel] ** 2))
    delay = max(0, round(lead))
    return z, p, k, delay


def _check_band(w: Weighting, fs: float) -> None:
    nyq = fs / 2.0
    lo, hi = w.band
    if hi > nyq:
        raise InputError(
            f"fs: {fs:g} Hz: the {w.name} band {lo:g}-{hi:g} Hz is outside the sampled range "
            f"0-{nyq:g} Hz (pass check_band=False to weight anyway)")


@lru_cache(maxsize=1)
def _design_tag() -> str:
    """Hash of what the designed sections depend on: this module's source, scipy, numpy."""
    import scipy  # the package only (its submodules load lazily)

    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(f"scipy {scipy.__version__} numpy {np.__version__}".encode())
    return h.hexdigest()[:16]


def _stored_name(name: str, fs: float) -> str:
    return f"weightings/{name}-{fs!r}-{_design_tag()}.json"


def _stored_sos(name: str, fs: float) -> np.ndarray | None:
    """The sections of an earlier design from the cache folder, or None."""
    from truckdyn._jitcache import stored_json

    try:
        sos = np.array(stored_json(_stored_name(name, fs)), dtype=float)
    except (ValueError, TypeError):  # not a table
        return None
    if sos.ndim != 2 or sos.shape[1] != 6 or not np.all(np.isfinite(sos)):
        return None
    return sos


def _store_sos(name: str, fs: float, sos: np.ndarray) -> None:
    """Keep designed sections in the cache folder (atomically; no cache is no error)."""
    from truckdyn._jitcache import store_json

    store_json(_stored_name(name, fs), sos.tolist())


@lru_cache(maxsize=64)
def _sos_cached(name: str, fs: float) -> np.ndarray:
    sos = _stored_sos(name, fs)
    if sos is None:
        sos = _design_sos(name, fs)
        _store_sos(name, fs, sos)
    sos.setflags(write=False)
    return sos


def _design_sos(name: str, fs: float) -> np.ndarray:
    from scipy import signal as _sig

    z, p, k, delay = _design_zpk(name, fs)
    sos = _sig.zpk2sos(z, p, k)
    # a pure delay of ``delay`` samples as extra sections z^-1 or z^-2 (zpk2sos would cancel
    # poles at the origin against padded zeros)
    rows = [sos]
    while delay > 0:
        step = min(delay, 2)
        row = np.zeros((1, 6))
        row[0, step] = 1.0
        row[0, 3] = 1.0
        rows.append(row)
        delay -= step
    return np.concatenate(rows, axis=0)


def weighting_sos(name: str, fs: float, *, check_band: bool = True) -> np.ndarray:
    """Digital filter of weighting ``name`` at sample rate ``fs`` (Hz) as second-order sections.

    For :func:`scipy.signal.sosfilt`. Magnitude within 1 % of :func:`weighting` from 0 to fs/3;
    time offset against the analog filter within half a sample (see the module docstring for the
    design). With ``check_band`` the weighting's ISO band (e.g. 0.5-80 Hz) must lie below fs/2.
    """
    w = get_weighting(name)
    fs = positive(fs, "fs", "Hz")
    if check_band:
        _check_band(w, fs)
    if fs <= 6.0 * w.f1:
        raise InputError(f"fs: {fs:g} Hz is too low for {w.name} (band-limit {w.f1:g} Hz)")
    return np.array(_sos_cached(w.name, fs))


def apply_weighting(signal: Any, fs: float, name: str = "Wk", *, check_band: bool = True,
                    ) -> np.ndarray:
    """Frequency-weighted signal: ``signal`` (along its last axis, sampled at ``fs`` Hz) through
    the digital filter of weighting ``name`` (:func:`weighting_sos`), from rest (zero state).

    Units are those of ``signal`` (m/s^2 in, weighted m/s^2 out). The start carries the transient
    of the band-limiting high-pass (time constant 0.56 s, 2.8 s for Wf: a step decays below 1e-4
    of its peak in about 5 s, 31 s for Wf); metrics can skip it.
    """
    fs = positive(fs, "fs", "Hz")
    x = array_nd(signal, "signal", min_len=2)
    sos = weighting_sos(name, fs, check_band=check_band)
    return sosfilt(sos, x)


@njit(cache=True)
def _sosfilt_rows(sos: np.ndarray, x: np.ndarray) -> np.ndarray:  # pragma: no cover (compiled)
    n_rows, n = x.shape
    n_sec = sos.shape[0]
    y = np.empty_like(x)
    zi = np.zeros((n_sec, 2))
    for r in range(n_rows):
        zi[:, :] = 0.0
        for i in range(n):
            x_cur = x[r, i]
            for s in range(n_sec):
                x_new = sos[s, 0] * x_cur + zi[s, 0]
                zi[s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[s, 1]
                zi[s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
                x_cur = x_new
            y[r, i] = x_cur
    return y


def sosfilt(sos: Any, x: Any) -> np.ndarray:
    """``x`` (along its last axis) through second-order sections ``sos`` (rows ``b0 b1 b2 1 a1
    a2``), from rest: the direct form II transposed recursion of ``scipy.signal.sosfilt``
    (same operations in the same order), compiled so that no scipy.signal import is needed."""
    s_ = np.ascontiguousarray(sos, dtype=float)
    if s_.ndim != 2 or s_.shape[1] != 6 or not np.all(s_[:, 3] == 1.0):
        raise InputError("sos: expected rows b0 b1 b2 1 a1 a2 (a0 = 1)")
    xa = np.asarray(x, dtype=float)
    flat = np.ascontiguousarray(xa.reshape(-1, xa.shape[-1]))
    return _sosfilt_rows(s_, flat).reshape(xa.shape)


def weighted_rms_from_psd(f: Any, psd: Any, name: str | None = None,
                          band: tuple[float, float] | None = None) -> float:
    """RMS from a one-sided PSD: ``sqrt(int_band |W(f)|^2 G(f) df)`` (trapezoid rule).

    ``f`` in Hz (strictly increasing), ``psd`` in unit^2/Hz (e.g. (m/s^2)^2/Hz); ``name`` a
    weighting or None for none; ``band`` (Hz) defaults to the whole of ``f`` and must lie inside
    it. ISO 2631-1 clause 6.4.1 in the continuous limit.
    """
    fa = signal_1d(f, "f", min_len=2)
    g = signal_1d(psd, "psd", min_len=2)
    if g.shape != fa.shape:
        raise InputError(f"psd: length {g.size} differs from f's {fa.size}")
    if np.any(np.diff(fa) <= 0.0):
        raise InputError("f: frequencies must be strictly increasing")
    if fa[0] < 0.0:
        raise InputError("f: frequencies must be >= 0 Hz")
    if np.any(g < 0.0):
        raise InputError(f"psd: negative value at index {int(np.argmax(g < 0.0))}")
    lo, hi = (float(fa[0]), float(fa[-1])) if band is None else (float(band[0]), float(band[1]))
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise InputError(f"band: {lo:g}-{hi:g} Hz is not an increasing pair")
    if lo < fa[0] or hi > fa[-1]:
        raise InputError(f"band {lo:g}-{hi:g} Hz outside the sampled range "
                         f"{fa[0]:g}-{fa[-1]:g} Hz")
    integrand = g if name is None else g * np.asarray(weighting(name, fa)) ** 2
    inner = (fa > lo) & (fa < hi)
    x = np.concatenate([[lo], fa[inner], [hi]])
    y = np.concatenate([[np.interp(lo, fa, integrand)], integrand[inner],
                        [np.interp(hi, fa, integrand)]])
    from scipy.integrate import trapezoid

    return float(math.sqrt(max(trapezoid(y, x), 0.0)))


__all__ = [
    "WEIGHTINGS",
    "Weighting",
    "analog_sections",
    "apply_weighting",
    "get_weighting",
    "sosfilt",
    "weighted_rms_from_psd",
    "weighting",
    "weighting_response",
    "weighting_sos",
]
