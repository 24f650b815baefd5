"""Random road profiles with an ISO 8608 spectrum: three methods, one or two tracks.

Target: the one-sided displacement PSD ``Gd(n) = Gd(n0) (n/n0)^-w`` (ISO 8608:2016, see
:mod:`truckdyn.road.iso8608`) on the band [n1, n2] (cycles/m). All methods are reproducible from
``seed`` (``numpy.random.default_rng``); the left track of a two-track profile is the one-track
profile of the same seed.

``"ifft"`` (default). On the grid ``n_k = k / (N dx)`` of an ``N``-point FFT, each bin gets the
exact power of the PSD over the part of its width ``[n_k - dn/2, n_k + dn/2]`` inside the band,
``P_k``, as a cosine of amplitude ``sqrt(2 P_k)`` and uniform random phase (Hermitian spectrum,
one inverse real FFT). The variance is then *exactly* ``sum P_k = int_{n1}^{n2} Gd dn``
(Parseval) when ``N`` equals the number of points; otherwise ``N`` is the next fast FFT length
(and at least ``2/(n1 dx)`` so that the longest wavelength exists) and the profile is its first
part. The profile is periodic with period ``N dx``.

``"harmonic"``. Superposition ``z(x) = sum_i A_i cos(2 pi n_i x + phi_i)`` of harmonics whose
frequencies are drawn uniformly inside logarithmically spaced bins (``harmonics_per_octave`` per
octave; not periodic, same relative resolution at all wavelengths) with
``A_i^2 / 2 = int_bin Gd dn`` exactly. The sum is evaluated by a compiled kernel that rotates one
unit phasor per harmonic from point to point (re-seeded exactly every 1024 points), O(n * m).

``"filtered_noise"``. First-order shaping filter in the time domain at speed ``u``:

    q'(t) = -2 pi n00 u q(t) + 2 pi n0 sqrt(Gd(n0) u) w(t),

with ``w`` white noise of *one-sided* PSD 1 (autocorrelation delta(tau)/2). Its stationary spatial
PSD is ``Gd(n0) n0^2 / (n^2 + n00^2)`` (the ISO w = 2 line with a low-frequency cut-off n00,
default n1, and no upper cut-off below the Nyquist frequency) and its variance is
``(pi/2) Gd(n0) n0^2 / n00``, *not* the band formula. The SDE is discretised exactly at
``dt = dx/u``: ``q_{k+1} = a q_k + e_k``, ``a = exp(-2 pi n00 u dt)``,
``Var e = (2 pi n0)^2 Gd u (1 - a^2) / (4 * 2 pi n00 u)``, started from the stationary law. (A
naive Euler step that samples w as N(0, 1/dt), i.e. unit two-sided intensity, doubles the
variance; the exact step has no such trap and makes the spatial statistics independent of u.)

Two tracks, with the coherency ``rho(n)`` of :mod:`truckdyn.road.coherence` (cross-spectrum
``rho G``, each track keeping the PSD G):

- ``"ifft"`` and ``"harmonic"`` (deterministic amplitudes): the right track has the left's
  amplitudes and phases plus independent random phase differences ``delta`` with
  ``E[cos delta] = rho`` (:func:`phase_differences`), so each track's PSD is exact in every
  realisation. (Mixing complex amplitudes linearly, as below, would keep the PSD only in
  expectation, with scatter of order ``rho sqrt(1 - rho^2)`` per harmonic.)
- ``"filtered_noise"`` (a Gaussian process): two independent realisations ``A``, ``B`` are mixed,
  ``right = rho A + sqrt(1 - rho^2) B``: in the time domain for a constant ``rho``, frequency by
  frequency through an FFT of the two realisations (circular) for a frequency-dependent one.
"""

from __future__ import annotations

import math
import threading
from typing import Literal

import numpy as np
from numba import njit, prange

from truckdyn.errors import InputError
from truckdyn.road.coherence import Coherency, resolve_coherency
from truckdyn.road.iso8608 import (
    DEFAULT_BAND,
    N0,
    check_band,
    class_gd,
    iso_class,
    psd_integral,
)
from truckdyn.road.profile import RoadProfile

Method = Literal["harmonic", "ifft", "filtered_noise"]
METHODS = ("harmonic", "ifft", "filtered_noise")

_CHUNK = 1024


@njit(cache=True, parallel=True, fastmath=True)
def _harmonic_kernel(freq: np.ndarray, cr: np.ndarray, ci: np.ndarray, x0: float, dx: float,
                     out: np.ndarray) -> None:  # pragma: no cover - compiled
    """out[t, k] = sum_i Re((cr[t,i] + 1j ci[t,i]) exp(2j pi freq[i] (x0 + k dx)))."""
    ntr = cr.shape[0]
    m = freq.shape[0]
    n = out.shape[1]
    nchunk = (n + _CHUNK - 1) // _CHUNK
    two_pi = 2.0 * math.pi
    for c in prange(nchunk):
        k0 = c * _CHUNK
        k1 = min(n, k0 + _CHUNK)
        ur = np.empty(m)
        ui = np.empty(m)
        rr = np.empty(m)
        ri = np.empty(m)
        xs = x0 + k0 * dx
        for i in range(m):
            cyc = freq[i] * xs
            ph = two_pi * (cyc - math.floor(cyc))
            ur[i] = math.cos(ph)
            ui[i] = math.sin(ph)
            rot = two_pi * freq[i] * dx
            rr[i] = math.cos(rot)
            ri[i] = math.sin(rot)
        for k in range(k0, k1):
            for t in range(ntr):
                s = 0.0
                for i in range(m):
                    s += cr[t, i] * ur[i] - ci[t, i] * ui[i]
                out[t, k] = s
            for i in range(m):
                a = ur[i] * rr[i] - ui[i] * ri[i]
                ui[i] = ur[i] * ri[i] + ui[i] * rr[i]
                ur[i] = a
    return


def _mix(a: np.ndarray, b: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Linear mixing of two independent realisations: the PSD is kept in expectation."""
    return rho * a + np.sqrt(np.clip(1.0 - rho * rho, 0.0, 1.0)) * b


def phase_differences(rho: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random phase differences delta (rad) with E[cos delta] = rho, E[sin delta] = 0.

    delta ~ N(0, s^2) with exp(-s^2/2) = rho (a wrapped normal); uniform where rho <= 1e-9.
    Giving the right track the left's phases plus delta keeps every amplitude (the PSD of each
    track is exact, not only in expectation) and gives the coherency E[cos delta] = rho.
    """
    return _phases(*_phase_spread(rho), rng)


def _phase_spread(rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The coherency clipped to [0, 1] and the wrapped normal's spread ``s`` of
    :func:`phase_differences` (no random draws: a road's coherency is the same for every seed)."""
    rho = np.clip(np.asarray(rho, dtype=float), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        s = np.sqrt(-2.0 * np.log(np.maximum(rho, 1e-300)))
    return rho, s


def _phases(rho: np.ndarray, s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The random draws of :func:`phase_differences` for its :func:`_phase_spread`."""
    g = rng.standard_normal(rho.shape)
    u = rng.random(rho.shape) * 2.0 * math.pi
    return np.where(rho > 1e-9, s * g, u)


def harmonic_components(gd_n0: float, waviness: float, band: tuple[float, float],
                        rng: np.random.Generator, per_octave: int = 128
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frequencies (cycles/m), amplitudes (m) and phases (rad) of the harmonic method.

    Log-spaced bins over the band, ``per_octave`` per octave, one harmonic per bin at a uniform
    random frequency inside it, amplitude ``sqrt(2 int_bin Gd dn)``, uniform random phase.
    """
    n1, n2 = band
    if per_octave < 1:
        raise InputError(f"harmonics_per_octave = {per_octave!r} must be at least 1")
    m = max(1, math.ceil(per_octave * math.log2(n2 / n1)))
    edges = n1 * (n2 / n1) ** (np.arange(m + 1) / m)
    amp = np.sqrt(2.0 * psd_integral(edges[:-1], edges[1:], gd_n0, waviness))
    freq = edges[:-1] + rng.random(m) * np.diff(edges)
    phase = rng.random(m) * 2.0 * math.pi
    return freq, amp, phase


def _harmonic(n: int, dx: float, gd: float, w: float, band: tuple[float, float],
              rng: np.random.Generator, n_tracks: int, rho_fn: Coherency | None,
              per_octave: int) -> tuple[np.ndarray, dict]:
    freq, amp, ph_a = harmonic_components(gd, w, band, rng, per_octave)
    ca = amp * np.exp(1j * ph_a)
    cs = [ca]
    if n_tracks == 2:
        cs.append(ca * np.exp(1j * phase_differences(rho_fn(freq), rng)))
    c = np.vstack(cs)
    out = np.empty((n_tracks, n))
    _harmonic_kernel(freq, np.ascontiguousarray(c.real), np.ascontiguousarray(c.imag), 0.0, dx,
                     out)
    return out, {"n_harmonics": int(freq.size), "harmonics_per_octave": per_octave}


def ifft_amplitudes(n_fft: int, dx: float, gd: float, w: float, band: tuple[float, float]
                    ) -> np.ndarray:
    """Cosine amplitude (m) of each rFFT bin k = 0..n_fft//2 for the IFFT method.

    Bin k gets ``sqrt(2 P_k)`` with ``P_k`` the exact PSD integral over
    ``[(k - 1/2) dn, (k + 1/2) dn] & [n1, n2]``, ``dn = 1/(n_fft dx)``; the mean (k = 0) and the
    Nyquist bin (even n_fft) get none.
    """
    n1, n2 = band
    dn = 1.0 / (n_fft * dx)
    k = np.arange(n_fft // 2 + 1, dtype=float)
    lo = np.clip((k - 0.5) * dn, n1, n2)
    hi = np.clip((k + 0.5) * dn, n1, n2)
    p = np.zeros_like(k)
    ok = hi > lo
    p[ok] = psd_integral(lo[ok], hi[ok], gd, w)
    p[0] = 0.0
    if n_fft % 2 == 0:
        p[-1] = 0.0
    return np.sqrt(2.0 * p)


def smooth_length(n: int) -> int:
    """The smallest ``2^a 3^b 5^c >= n``: a length the FFT splits into small factors only."""
    best = 1 << max(0, (int(n) - 1).bit_length())  # a power of two is always a candidate
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


#: the coherencies of the last two-track roads generated by :func:`_ifft` (clipped, and their
#: phases' spread), by coherence model and grid: the same for every seed, so that a study's
#: roads of one class and length compute theirs once; at most ``SPREAD_CACHE`` of them, of at
#: most ``SPREAD_BINS`` frequency bins each (2 MiB an array: 32 MiB in all)
_SPREADS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
SPREAD_CACHE = 8
SPREAD_BINS = 1 << 18
_SPREADS_LOCK = threading.Lock()  # a Dask worker runs tasks in threads


def _ifft(n: int, dx: float, gd: float, w: float, band: tuple[float, float],
          rng: np.random.Generator, n_tracks: int, rho_fn: Coherency | None,
          rho_key: tuple | None = None) -> tuple[np.ndarray, dict]:
    """The spectral (inverse FFT) method; ``rho_key``: what the coherency ``rho_fn`` is made
    of (None for a user's callable), with which its values on the grid are cached."""
    n1 = band[0]
    n_fft = smooth_length(max(n, math.ceil(2.0 / (n1 * dx))))
    amp = ifft_amplitudes(n_fft, dx, gd, w, band)
    m = amp.size
    # the phases drawn for every bin (the random stream), their exponentials only where the
    # spectrum has power (the band is a fraction of the bins; elsewhere the product is zero)
    live = np.flatnonzero(amp > 0.0)
    phase = rng.random(m)
    xa = np.zeros(m, dtype=complex)
    xa[live] = 0.5 * n_fft * amp[live] * np.exp(2j * math.pi * phase[live])
    specs = [xa]
    if n_tracks == 2:
        key = None if rho_key is None or m > SPREAD_BINS else (*rho_key, n_fft, dx, gd, w,
                                                                 *band)
        with _SPREADS_LOCK:
            spread = _SPREADS.get(key) if key is not None else None
        if spread is None:
            # the coherency where the spectrum has power only (the band is a fraction of the
            # bins; the phases of the others multiply zero): the same random draws, the same
            # road
            rho = np.ones(m)
            rho[live] = rho_fn(live / (n_fft * dx))
            spread = _phase_spread(rho)
            for a in spread:
                a.flags.writeable = False
            if key is not None:
                with _SPREADS_LOCK:
                    while len(_SPREADS) >= SPREAD_CACHE:
                        _SPREADS.pop(next(iter(_SPREADS)))
                    _SPREADS[key] = spread
        xb = np.zeros(m, dtype=complex)
        xb[live] = xa[live] * np.exp(1j * _phases(*spread, rng)[live])
        specs.append(xb)
    z = np.fft.irfft(np.vstack(specs), n=n_fft, axis=1)[:, :n]
    return np.ascontiguousarray(z), {"n_fft": int(n_fft)}


def filtered_noise_variance(gd_n0: float, n00: float, n0: float = N0) -> float:
    """Stationary variance (m^2) of the first-order filtered-noise road: (pi/2) Gd n0^2 / n00."""
    return 0.5 * math.pi * gd_n0 * n0 * n0 / n00


def filtered_noise_psd(n: np.ndarray, gd_n0: float, n00: float, dx: float | None = None,
                       n0: float = N0) -> np.ndarray:
    """One-sided spatial PSD (m^3) of the filtered-noise road at ``n`` (cycles/m).

    Without ``dx``: the continuous ``Gd n0^2 / (n^2 + n00^2)``. With ``dx``: the exact PSD of the
    sampled AR(1) sequence, ``2 dx Var(e) / |1 - a exp(-2 pi i n dx)|^2`` (aliasing included).
    """
    n = np.asarray(n, dtype=float)
    if dx is None:
        return gd_n0 * n0 * n0 / (n * n + n00 * n00)
    a = math.exp(-2.0 * math.pi * n00 * dx)
    var_e = filtered_noise_variance(gd_n0, n00, n0) * (1.0 - a * a)
    return 2.0 * dx * var_e / np.abs(1.0 - a * np.exp(-2j * math.pi * n * dx)) ** 2


def _filtered_noise(n: int, dx: float, gd: float, w: float, n00: float, speed: float,
                    rng: np.random.Generator, n_tracks: int, rho_fn: Coherency | None,
                    rho_label: str) -> tuple[np.ndarray, dict]:
    from scipy.signal import lfilter  # here, not at import: scipy.signal is ~40 MB resident

    if abs(w - 2.0) > 1e-12:
        raise InputError(f"method 'filtered_noise': the first-order filter has waviness 2 only "
                         f"(got {w:g}); use 'ifft' or 'harmonic'")
    u = float(speed)
    dt = dx / u
    alpha = 2.0 * math.pi * n00 * u                 # 1/s
    beta = 2.0 * math.pi * N0 * math.sqrt(gd * u)   # m / s^(1/2) per unit one-sided noise PSD
    a = math.exp(-alpha * dt)
    # exact step: w of one-sided PSD W0 = 1 drives a Brownian motion of variance (W0/2) t
    var_e = beta * beta * 0.5 * (1.0 - a * a) / (2.0 * alpha)
    var_q = beta * beta * 0.5 / (2.0 * alpha)
    out = np.empty((n_tracks, n))
    for t in range(n_tracks):
        q_prev = rng.standard_normal() * math.sqrt(var_q)
        xi = rng.standard_normal(n)
        out[t] = lfilter([math.sqrt(var_e)], [1.0, -a], xi, zi=[a * q_prev])[0]
    if n_tracks == 2:
        if rho_label.startswith("constant") or rho_label in ("independent", "identical"):
            rho = float(rho_fn(np.zeros(1))[0])
            out[1] = _mix(out[0], out[1], rho)
        else:
            fa = np.fft.rfft(out[0])
            fb = np.fft.rfft(out[1])
            rho = rho_fn(np.fft.rfftfreq(n, dx))
            out[1] = np.fft.irfft(_mix(fa, fb, rho), n=n)
    return out, {"n00": n00, "speed": u, "time_step": dt}


def check_road_memory(length: float, dx: float, n_tracks: int, what: str, hint: str) -> None:
    """The memory a generated road needs, checked before anything is allocated: the profile
    rows and the complex spectra of the IFFT, about 6 doubles per point and track
    (:func:`truckdyn.memory.check_memory`)."""
    from truckdyn.memory import check_memory

    check_memory(6 * 8 * (length / dx + 1) * max(int(n_tracks), 1), what, hint)


def generate_profile(road_class: str | None = "C", gd_n0: float | None = None,
                     waviness: float = 2.0, length: float = 1000.0, dx: float = 0.05,
                     band: tuple[float, float] = DEFAULT_BAND, method: Method = "ifft",
                     n_tracks: int = 1, track_width: float | None = None,
                     coherence: str | float | Coherency | None = None, seed: int | None = None,
                     speed: float | None = None, *, n00: float | None = None,
                     harmonics_per_octave: int = 128) -> RoadProfile:
    """Generate a random road profile with the ISO 8608 spectrum (see the module docstring).

    Parameters
    ----------
    road_class:
        ISO class ``"A"`` ... ``"H"`` (its geometric-mean Gd(n0); class C = 256e-6 m^3).
    gd_n0:
        Gd(n0) in m^3; when given it replaces ``road_class`` (the class is then derived).
    waviness:
        Exponent w of the PSD (2 for ISO classes).
    length, dx:
        Length (m) and spacing (m): ``round(length/dx) + 1`` points from x = 0.
    band:
        Spatial band (n1, n2), cycles/m; n2 at most the Nyquist frequency 1/(2 dx).
    method:
        ``"ifft"``, ``"harmonic"`` or ``"filtered_noise"``.
    n_tracks, track_width, coherence:
        One or two tracks; the lateral distance between them (m); the coherence model
        (``"independent"``, ``"identical"``, a constant correlation in [0, 1], ``"isotropic"``
        (default), ``"parametric"``, or a callable coherency rho(n)).
    seed:
        Seed of the random generator; when None a seed is drawn and recorded in ``meta``.
    speed:
        Vehicle speed (m/s) of the time-domain filtered-noise method (default 20 m/s; with the
        exact discretisation the spatial profile does not depend on it).
    n00:
        Low-frequency cut-off of the filtered noise, cycles/m (default n1).
    harmonics_per_octave:
        Density of the harmonic method.
    """
    from truckdyn.units import to_si

    length = to_si(length, "m", "length", finite=True)
    dx = to_si(dx, "m", "dx", finite=True)
    if track_width is not None:
        track_width = to_si(track_width, "m", "track_width")
    if speed is not None:
        speed = to_si(speed, "m/s", "speed")
    if isinstance(gd_n0, str):
        gd_n0 = to_si(gd_n0, "m^3", "gd_n0")
    if gd_n0 is not None:
        gd = float(gd_n0)
        if not (math.isfinite(gd) and gd > 0.0):
            raise InputError(f"gd_n0 = {gd_n0!r}: must be a positive number (m^3)")
        cls = iso_class(gd)
    elif road_class is not None:
        gd = class_gd(road_class)
        cls = road_class.strip().upper()
    else:
        raise InputError("generate_profile: give a road class (A-H) or gd_n0 (m^3)")
    w = float(waviness)
    if not (math.isfinite(w) and 0.0 < w < 10.0):
        raise InputError(f"waviness = {waviness!r}: must be a number between 0 and 10")
    if not (math.isfinite(dx) and dx > 0.0):
        raise InputError(f"dx = {dx!r}: the spacing must be a positive length (m)")
    if not (math.isfinite(length) and length >= dx):
        raise InputError(f"length = {length!r}: must be at least the spacing dx = {dx:g} m")
    if method not in METHODS:
        raise InputError(f"method {method!r}: unknown (expected one of {', '.join(METHODS)})")
    check_road_memory(length, dx, n_tracks if n_tracks in (1, 2) else 1,
                      f"length = {length:g} m at dx = {dx:g} m",
                      "generate a shorter road or a coarser spacing")
    # the filtered noise has no upper cut-off (its spectrum runs to the Nyquist frequency)
    n1, n2 = check_band(band, dx=None if method == "filtered_noise" else dx, what="band")
    if n_tracks not in (1, 2):
        raise InputError(f"n_tracks = {n_tracks!r}: must be 1 or 2")
    if n_tracks == 2:
        if track_width is None:
            raise InputError("track_width: two tracks need the lateral distance between them (m)")
        if not (math.isfinite(track_width) and track_width > 0.0):
            raise InputError(f"track_width = {track_width!r}: must be a positive length (m)")
        rho_fn, rho_label = resolve_coherency(coherence, track_width, w, cls)
    else:
        rho_fn, rho_label = None, None
        track_width = None
    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError) as exc:
        raise InputError(f"seed = {seed!r}: must be a non-negative integer") from exc
    n = round(length / dx) + 1
    meta: dict = {"class": cls, "gd_n0": gd, "waviness": w, "band": [n1, n2], "method": method,
                  "seed": seed, "n_tracks": n_tracks}
    if method == "ifft":
        rho_key = None if n_tracks != 2 or callable(coherence) else (
            rho_label, repr(coherence), track_width, w, cls)
        z, extra = _ifft(n, dx, gd, w, (n1, n2), rng, n_tracks, rho_fn, rho_key)
    elif method == "harmonic":
        z, extra = _harmonic(n, dx, gd, w, (n1, n2), rng, n_tracks, rho_fn,
                             int(harmonics_per_octave))
    else:
        cut = n1 if n00 is None else float(n00)
        if not (math.isfinite(cut) and cut > 0.0):
            raise InputError(f"n00 = {n00!r}: must be a positive spatial frequency (cycles/m)")
        u = 20.0 if speed is None else float(speed)
        if not (math.isfinite(u) and u > 0.0):
            raise InputError(f"speed = {speed!r}: must be a positive speed (m/s)")
        z, extra = _filtered_noise(n, dx, gd, w, cut, u, rng, n_tracks, rho_fn, rho_label or "")
        meta["band"] = [cut, 0.5 / dx]
    meta.update(extra)
    if n_tracks == 2:
        meta["coherence"] = rho_label
    return RoadProfile(x0=0.0, dx=dx, z=z, track_width=track_width, meta=meta)
