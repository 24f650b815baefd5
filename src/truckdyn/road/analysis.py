"""Roughness analysis of a profile: displacement PSD, ISO 8608 fit and class, RMS, IRI.

- :func:`road_psd`: one-sided displacement PSD in spatial frequency (m^3 vs cycles/m) by Welch's
  method (:func:`scipy.signal.welch`, Hann window, 50 % overlap, linear detrend per segment).
- :func:`fit_gd`: ISO 8608 fit. The Welch PSD is averaged over 1/3-octave bands (centres
  ``n0 2^(j/3)``, clipped to the band [n1, n2]) and the model ``Gd(n0) (n/n0)^-w``, averaged over
  the same frequency bins (so the band width causes no bias), is fitted to the band averages
  ``P_b``, each band weighing the same (every part of the wavelength range counts alike, as for
  ISO 8608's fitted line in log-log axes). The fit maximises the equal-weight gamma (Whittle)
  likelihood ``-sum_b [P_b / (G M_b(w)) + log(G M_b(w))]``: for a given w the scale is
  ``G = mean_b(P_b / M_b(w))``, unbiased, whereas a least-squares line through ``log P_b`` is
  biased low where a band holds few estimates (E[log X] < log E[X]: about -0.58 in log for a
  single periodogram bin). With ``fit_waviness`` the best w is found by a bounded 1-D search.
- :func:`analyze_profile`: everything the CLI's ``road analyze --json`` prints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.road.io import detrend_z
from truckdyn.road.iri import iri
from truckdyn.road.iso8608 import DEFAULT_BAND, N0, check_band, iso_class
from truckdyn.road.profile import TRACK_NAMES, RoadProfile

MIN_CYCLES = 2.0
"""A profile must hold at least this many periods of the longest analysed wavelength 1/n1."""


def _segment_samples(profile: RoadProfile, segment_length: float | None,
                     n1: float | None) -> int:
    if segment_length is not None:
        if not (segment_length > 2 * profile.dx):
            raise InputError(f"PSD segment length {segment_length!r} m is too short")
        return min(profile.n, round(segment_length / profile.dx))
    # default: segments of about 10/n1 (resolution n1/10), at least 1/8 of the profile
    lmin = 10.0 / (n1 if n1 is not None else DEFAULT_BAND[0])
    target = max(lmin, profile.length / 8.0)
    return min(profile.n, round(target / profile.dx))


def road_psd(profile: RoadProfile, track: int = 0, segment_length: float | None = None,
             n1: float | None = None, overlap: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Welch estimate of the one-sided displacement PSD of one track: ``(n, Gd)``.

    ``n`` in cycles/m, ``Gd`` in m^3. ``segment_length`` (m) sets the resolution 1/length; by
    default it is about 10/n1 (n1 = 0.011 cycles/m unless given) but not less than 1/8 of the
    profile, and at most the whole profile.
    """
    from scipy.signal import welch  # here, not at import: scipy.signal is ~40 MB resident

    t = profile._check_track(track)
    nper = _segment_samples(profile, segment_length, n1)
    n, g = welch(profile.z[t], fs=1.0 / profile.dx, window="hann", nperseg=nper,
                 noverlap=int(overlap * nper), detrend="linear", scaling="density")
    return n, g


def fractional_octave_bands(band: Sequence[float], fraction: int = 3,
                            n0: float = N0) -> np.ndarray:
    """Edges ``(m, 2)`` of the 1/``fraction``-octave bands whose centres ``n0 2^(j/fraction)``
    lie in ``band``, clipped to it (cycles/m)."""
    n1, n2 = band
    j0 = math.ceil(fraction * math.log2(n1 / n0) - 1e-9)
    j1 = math.floor(fraction * math.log2(n2 / n0) + 1e-9)
    c = n0 * 2.0 ** (np.arange(j0, j1 + 1) / fraction)
    lo = np.maximum(c * 2.0 ** (-0.5 / fraction), n1)
    hi = np.minimum(c * 2.0 ** (0.5 / fraction), n2)
    return np.column_stack([lo, hi])


def band_average(n: np.ndarray, values: np.ndarray, edges: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Mean of ``values`` over the bins ``lo <= n < hi`` of each band; returns (means, counts).

    Bands without bins get NaN and count 0.
    """
    n = np.asarray(n)
    means = np.full(len(edges), np.nan)
    counts = np.zeros(len(edges), dtype=int)
    for j, (lo, hi) in enumerate(edges):
        sel = (n >= lo) & (n < hi)
        counts[j] = int(sel.sum())
        if counts[j]:
            means[j] = float(np.mean(values[sel]))
    return means, counts


def _fit(n: np.ndarray, g: np.ndarray, band: tuple[float, float], fit_waviness: bool,
         waviness: float) -> tuple[float, float, int]:
    edges = fractional_octave_bands(band, 3)
    sel_b = []
    for lo, hi in edges:
        sel = (n >= lo) & (n < hi)
        if sel.sum() >= 1:
            sel_b.append(sel)
    need = 3 if fit_waviness else 2
    if len(sel_b) < need:
        raise InputError(f"fit: only {len(sel_b)} third-octave bands of the band "
                         f"[{band[0]:g}, {band[1]:g}] cycles/m hold PSD estimates (need {need}); "
                         "use a longer profile or a wider band")
    if np.any([np.any(g[s] <= 0) for s in sel_b]):
        raise InputError("fit: the PSD is zero in the band (a flat profile has no class)")
    p = np.array([float(np.mean(g[s])) for s in sel_b])
    lnn = [np.log(n[s] / N0) for s in sel_b]

    def model(w: float) -> np.ndarray:  # band mean of (n/n0)^-w over the same bins
        return np.array([float(np.mean(np.exp(-w * ln))) for ln in lnn])

    def g0(w: float) -> float:  # maximum-likelihood scale for a given w
        return float(np.mean(p / model(w)))

    if fit_waviness:
        from scipy.optimize import minimize_scalar

        def nll(w: float) -> float:  # equal-weight gamma (Whittle) likelihood, up to constants
            return len(p) * math.log(g0(w)) + float(np.sum(np.log(model(w))))

        res = minimize_scalar(nll, bounds=(0.2, 8.0), method="bounded",
                              options={"xatol": 1e-6})
        w = float(res.x)
    else:
        w = float(waviness)
    return g0(w), w, len(sel_b)


def fit_gd(profile: RoadProfile, band: Sequence[float] = DEFAULT_BAND,
           fit_waviness: bool = False, waviness: float = 2.0, track: int | None = None,
           segment_length: float | None = None) -> tuple[float, float]:
    """Fit ``Gd(n0)`` (m^3) and, when asked, the waviness ``w`` of a profile over ``band``.

    ``track=None`` fits the mean PSD of all tracks. With ``fit_waviness=False`` the waviness is
    held at ``waviness`` (2, the ISO classification). Returns ``(gd_n0, w)``.
    """
    b = check_band(band, dx=profile.dx, length=profile.length, what="band",
                   min_cycles=MIN_CYCLES)
    tracks = range(profile.n_tracks) if track is None else [profile._check_track(track)]
    gs = []
    for t in tracks:
        n, g = road_psd(profile, t, segment_length=segment_length, n1=b[0])
        gs.append(g)
    gd, w, _ = _fit(n, np.mean(gs, axis=0), b, fit_waviness, waviness)
    return gd, w


def rms(profile: RoadProfile, track: int | None = None, detrend: str = "linear") -> float:
    """RMS elevation (m) after removing a least-squares line (``detrend="linear"``), the mean,
    or nothing; ``track=None`` pools all tracks."""
    z = detrend_z(profile.x, np.asarray(profile.z), detrend)
    if track is not None:
        z = z[profile._check_track(track)][None, :]
    return float(np.sqrt(np.mean(z * z)))


def analyze_profile(profile: RoadProfile, band: Sequence[float] = DEFAULT_BAND,
                    segment: float | None = 100.0, segment_length: float | None = None
                    ) -> dict[str, Any]:
    """Roughness summary of a profile, the dict ``truckdyn road analyze --json`` prints.

    Keys: ``length_m``, ``dx_m``, ``n_tracks``, ``band``, ``rms_m`` (linearly detrended),
    ``gd_n0_m3`` (fit with w = 2, ISO 8608 classification), ``class`` (from ``gd_n0_m3``),
    ``waviness`` and ``gd_n0_fit_m3`` (the fit with free w), ``iri_m_per_km`` (ASTM E1926) and
    ``segments`` (``start_m``, ``end_m``, ``iri_m_per_km``). With two tracks the top-level values
    pool both (PSD averaged, RMS pooled, IRI the mean of the two tracks, i.e. the mean roughness
    index) and ``tracks`` holds the same keys for ``left`` and ``right``, and each segment also
    has ``iri_left_m_per_km`` and ``iri_right_m_per_km``.
    """
    b = check_band(band, dx=profile.dx, length=profile.length, what="band",
                   min_cycles=MIN_CYCLES)
    per_track = []
    psds = []
    iris = []
    for t in range(profile.n_tracks):
        n, g = road_psd(profile, t, segment_length=segment_length, n1=b[0])
        psds.append(g)
        gd2, _, _ = _fit(n, g, b, False, 2.0)
        gdw, w, _ = _fit(n, g, b, True, 2.0)
        r = iri(profile, t, segment)
        iris.append(r)
        per_track.append({"track": TRACK_NAMES[t], "rms_m": rms(profile, t),
                          "gd_n0_m3": gd2, "class": iso_class(gd2), "waviness": w,
                          "gd_n0_fit_m3": gdw, "iri_m_per_km": r.overall,
                          "segments": r.table()})
    if profile.n_tracks == 1:
        out = {"length_m": profile.length, "dx_m": profile.dx, "n_tracks": 1,
               "band": list(b), **{k: v for k, v in per_track[0].items() if k != "track"}}
    else:
        gm = np.mean(psds, axis=0)
        gd2, _, _ = _fit(n, gm, b, False, 2.0)
        gdw, w, _ = _fit(n, gm, b, True, 2.0)
        segs = []
        for a, bb in zip(iris[0].table(), iris[1].table(), strict=True):
            segs.append({"start_m": a["start_m"], "end_m": a["end_m"],
                         "iri_m_per_km": 0.5 * (a["iri_m_per_km"] + bb["iri_m_per_km"]),
                         "iri_left_m_per_km": a["iri_m_per_km"],
                         "iri_right_m_per_km": bb["iri_m_per_km"]})
        out = {"length_m": profile.length, "dx_m": profile.dx, "n_tracks": 2,
               "track_width_m": profile.track_width, "band": list(b), "rms_m": rms(profile),
               "gd_n0_m3": gd2, "class": iso_class(gd2), "waviness": w, "gd_n0_fit_m3": gdw,
               "iri_m_per_km": 0.5 * (iris[0].overall + iris[1].overall), "segments": segs,
               "tracks": per_track}
    if "source" in profile.meta:
        out["source"] = profile.meta["source"]
    return out
