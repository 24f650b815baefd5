"""Road profile under the wheels reconstructed from signals measured on the vehicle.

Method (theory and sources: ``docs/theory/inservice.md``). At the constant speed ``u`` the
measured signals are ``y(t) = h * z(t) + n(t)``: the track elevations ``z_t`` at the body CG
position ``X(t)`` filtered by the vehicle's track responses (:func:`truckdyn.solve.frequency.
frequency_response`, the axle delays and the tyres' enveloping included) plus sensor noise.
In the frequency domain, line by line of the record's DFT, ``Y = H Z + N``. With the Gaussian
priors ``Z ~ CN(0, P)``, ``P = G_z I`` (``G_z(f) = G_d(f/u)/u``, the ISO 8608 power law
``G_d(n) = G_d(n0) (n/n0)^-w`` of each track from the ISO band's lower end ``n1 = 0.011``
cycles/m up, rolling off as ``n^2`` below it: longer waves are grade, not roughness, and no
vehicle sensor resolves them; tracks taken independent) and white noise ``N ~
CN(0, R)``, ``R = diag(S_n)``, the posterior mean and covariance of every line are the
Wiener / Tikhonov regularised inverse (Wiener 1949; Tikhonov & Arsenin 1977; Hansen,
*Discrete Inverse Problems*, 2010, ch. 4):

    Z^ = P H^H (H P H^H + R)^-1 Y,       Sigma = P - P H^H (H P H^H + R)^-1 H P,

the regularisation being the ratio of the noise PSD to the road PSD (no free parameter). The
road level ``G_d(n0)`` is estimated from the data by expectation-maximisation of the marginal
likelihood over the *resolved* lines (``Sigma_tt < RESOLVED * P_tt``: the data, not the prior,
determine the road there; Dempster, Laird & Rubin 1977): ``G_d(n0) <- mean((|Z^|^2 +
Sigma) / shape)`` over the resolved lines within the ISO 8608 classification band
(``truckdyn.road.iso8608.DEFAULT_BAND``), from class C, a few iterations. Outside the resolved
band (the longest wavelengths, which a vehicle's accelerations and deflections do not see,
and the shortest, filtered by the tyres) the estimate shrinks to zero: the reconstructed
profile is band-limited and ``resolved_band`` says to what.

The record is detrended, tapered at its ends (:data:`TAPER` s, Tukey) and zero-padded before the
DFT so that the circular deconvolution does not wrap the end onto the start; the first and last
``TAPER`` s of the profile are less reliable. Sensor noise: the stated RMS of each signal
(white over the sampled band, ``S_n = 2 sigma^2 dt``), or by default
:data:`DEFAULT_NOISE_FRACTION` of the signal's RMS.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.identify.measurements import Measurements
from truckdyn.road.iso8608 import DEFAULT_BAND as ISO_FIT_BAND
from truckdyn.road.iso8608 import N0, class_gd, iso_class
from truckdyn.road.profile import RoadProfile
from truckdyn.solve.statespace import frequency_model, linear_system
from truckdyn.vehicle.model import VehicleModel

#: noise RMS assumed for a signal whose noise is not stated, as a fraction of its RMS
DEFAULT_NOISE_FRACTION = 0.02
#: a line is resolved when its posterior variance is below this fraction of the prior's
RESOLVED = 0.1
#: taper (and zero padding) at each end of the record, s
TAPER = 2.0
#: expectation-maximisation iterations of the road level
EM_ITERATIONS = 6


@dataclass(frozen=True)
class RoadReconstruction:
    """Result of :func:`reconstruct_road`: the ``profile`` (track elevations at the body CG
    positions), the estimated ``gd_n0`` (m^3) and its ISO class, the ``resolved_band``
    (cycles/m) and its temporal equivalent (Hz), the posterior standard deviation of the
    profile within the resolved band (m), the noise RMS used per signal, the fitted signals
    (``fitted``, the model's response to the reconstructed road) and the length of the tapered
    ends (``taper``, m; :meth:`trimmed` leaves them out, and the IRI of :meth:`to_dict` is that
    of the trimmed profile)."""

    profile: RoadProfile
    gd_n0: float
    road_class: str
    resolved_band: tuple[float, float]
    resolved_band_hz: tuple[float, float]
    posterior_std: float
    noise: dict[str, float]
    speed: float
    time: np.ndarray
    measured: dict[str, np.ndarray]
    fitted: dict[str, np.ndarray]
    seconds: float
    notes: list[str] = field(default_factory=list)
    taper: float = 0.0

    def trimmed(self) -> RoadProfile:
        """The profile without the tapered ends (``taper`` m at each end; the whole profile
        when that would leave less than half of it)."""
        p = self.profile
        k = round(self.taper / p.dx)
        if k <= 0 or 2 * k > p.n // 2:
            return p
        return p.replace(z=p.z[:, k:p.n - k], x0=p.x0 + k * p.dx)

    def to_dict(self) -> dict[str, Any]:
        from truckdyn.road.iri import iri

        tp = self.trimmed()
        tracks = []
        for t in range(tp.n_tracks):
            try:
                val: float | None = float(iri(tp, track=t, segment=None).overall)
            except InputError:
                val = None
            tracks.append({"track": t, "iri_m_per_km": val, "rms_m": float(np.std(tp.z[t]))})
        return {"speed_m_s": self.speed, "length_m": float(self.profile.length),
                "x0_m": float(self.profile.x0), "dx_m": float(self.profile.dx),
                "iri_from_m": float(tp.x0), "iri_to_m": float(tp.x_end),
                "gd_n0_m3": self.gd_n0, "iso_class": self.road_class,
                "resolved_band_cycles_per_m": list(self.resolved_band),
                "resolved_band_hz": list(self.resolved_band_hz),
                "posterior_std_m": self.posterior_std, "noise": self.noise, "tracks": tracks,
                "seconds": self.seconds, "notes": self.notes}


def _noise_levels(meas: Measurements, noise: Mapping[str, float] | None) -> dict[str, float]:
    out = {}
    stated = {**meas.noise, **dict(noise or {})}
    for n, v in meas.signals.items():
        if n in stated:
            sv = float(stated[n])
            if not (math.isfinite(sv) and sv > 0.0):
                raise InputError(f"noise of {n!r}: {stated[n]!r} must be a positive RMS")
            out[n] = sv
        else:
            out[n] = DEFAULT_NOISE_FRACTION * float(np.std(v))
            if not out[n] > 0.0:
                raise InputError(f"signal {n!r} is constant: nothing to reconstruct from")
    return out


def _largest_run(mask: np.ndarray) -> tuple[int, int]:
    """First and last index of the longest run of True in ``mask`` (-1, -1 if none)."""
    best, start, bi = 0, -1, (-1, -1)
    for i, v in enumerate(np.append(mask, False)):
        if v and start < 0:
            start = i
        elif not v and start >= 0:
            if i - start > best:
                best, bi = i - start, (start, i - 1)
            start = -1
    return bi


def reconstruct_road(model: VehicleModel, meas: Measurements, waviness: float = 2.0,
                     gd_n0: float | None = None, noise: Mapping[str, float] | None = None
                     ) -> RoadReconstruction:
    """Reconstruct the road tracks under ``model`` from ``meas`` (module docstring).

    ``gd_n0`` (m^3) fixes the road level of the prior instead of estimating it; ``noise``
    states sensor noise RMS per signal (SI), overriding ``meas.noise``.
    """
    from scipy.fft import irfft, next_fast_len, rfft, rfftfreq

    from truckdyn.solve.frequency import frequency_response, track_names

    t0 = time.perf_counter()
    lin, notes = frequency_model(model, linearize=True)
    s = linear_system(lin)
    names = meas.names
    nt = len(track_names(s))
    if len(names) < nt:
        raise InputError(f"vehicle '{model.name}': {nt} road tracks need at least {nt} measured "
                         f"signals, got {len(names)}")
    sig = _noise_levels(meas, noise)
    dt = meas.dt
    u = meas.speed
    n = meas.time.size
    ntap = min(n // 4, max(1, round(TAPER / dt)))
    win = np.ones(n)
    ramp = 0.5 * (1.0 - np.cos(np.pi * (np.arange(ntap) + 0.5) / ntap))
    win[:ntap] = ramp
    win[n - ntap:] = ramp[::-1]
    y = np.stack([meas.signals[k] - np.mean(meas.signals[k]) for k in names]) * win
    nfft = next_fast_len(n + 2 * ntap + math.ceil(_delay_span(s) / u / dt))
    yf = rfft(y, n=nfft, axis=-1).T  # (nf, m)
    f = rfftfreq(nfft, dt)
    h = np.zeros((f.size, len(names), nt), dtype=complex)
    h[1:] = frequency_response(s, f[1:], speed=u, outputs=names, inputs="tracks").values
    rn = np.array([2.0 * sig[k] ** 2 * dt for k in names])  # one-sided white noise PSD
    shape = prior_shape(f / u, waviness) / u  # G_z / G_d(n0), temporal
    hh = np.conj(np.swapaxes(h, 1, 2))  # (nf, nt, m)
    level = class_gd("C") if gd_n0 is None else float(gd_n0)
    iters = EM_ITERATIONS if gd_n0 is None else 1
    resolved = np.zeros(f.size, dtype=bool)
    for _ in range(iters):
        p = level * shape
        a = p[:, None, None] * (h @ hh) + np.diag(rn)[None]  # (nf, m, m)
        gain = p[:, None, None] * np.linalg.solve(a, h).conj().swapaxes(1, 2)  # P H^H A^-1
        zf = np.einsum("ftm,fm->ft", gain, yf)
        post = p[:, None] - np.real(np.einsum("ftm,fmt->ft", gain, h)) * p[:, None]
        resolved = np.all(post < RESOLVED * np.maximum(p[:, None], 1e-300), axis=1)
        resolved[0] = False
        i0, i1 = _largest_run(resolved)
        if i0 < 0:
            raise InputError("no frequency line where the measurements resolve the road (noise "
                             "too large for the signals?)")
        if gd_n0 is not None:
            break
        # EM update of the level over the resolved lines; |Z|^2 of a DFT line has the
        # expectation nfft * fs * G / 2 (one-sided G)
        sc = n * float(np.mean(win ** 2)) / (2.0 * dt)
        band = resolved & (f >= ISO_FIT_BAND[0] * u) & (f <= ISO_FIT_BAND[1] * u)
        if not band.any():
            raise InputError("the resolved band does not overlap the ISO 8608 band "
                             f"{ISO_FIT_BAND[0]:g}-{ISO_FIT_BAND[1]:g} cycles/m: give the road "
                             "level (gd_n0)")
        e2 = (np.abs(zf[band]) ** 2 / sc + post[band]) / shape[band, None]
        level = float(np.mean(e2))
    i0, i1 = _largest_run(resolved)
    z = irfft(zf.T, n=nfft, axis=-1)[:, :n]
    fitted_f = np.einsum("fmt,ft->fm", h, zf)
    fitted = irfft(fitted_f.T, n=nfft, axis=-1)[:, :n]
    x = meas.cg_position()
    xs = x[0] + u * (meas.time - meas.time[0])
    prof = RoadProfile(x0=float(xs[0]), dx=float(u * dt), z=z,
                       track_width=s.track_width if nt == 2 else None,
                       meta={"source": f"reconstructed from {meas.source or 'measurements'}",
                             "method": "Wiener regularised deconvolution"})
    band_hz = (float(f[i0]), float(f[i1]))
    df = f[1] - f[0]
    post_var = float(np.sum(np.mean(post[i0:i1 + 1], axis=1)) * df)
    return RoadReconstruction(
        profile=prof, gd_n0=level, road_class=iso_class(level),
        resolved_band=(band_hz[0] / u, band_hz[1] / u), resolved_band_hz=band_hz,
        posterior_std=math.sqrt(max(post_var, 0.0)), noise=sig, speed=u,
        time=meas.time, measured={k: meas.signals[k] - np.mean(meas.signals[k]) for k in names},
        fitted={k: fitted[i] for i, k in enumerate(names)},
        seconds=time.perf_counter() - t0, notes=notes, taper=ntap * dt * u)


def prior_shape(n: np.ndarray, waviness: float = 2.0) -> np.ndarray:
    """``G_d(n) / G_d(n0)`` of the prior: ``(n/n0)^-w`` from the ISO band's lower end ``n1``
    up, ``(n1/n0)^-w (n/n1)^2`` below it (wavelengths beyond ``1/n1`` are grade, not roughness);
    0 at ``n = 0``."""
    n = np.asarray(n, dtype=float)
    n1 = ISO_FIT_BAND[0]
    out = np.zeros(n.shape)
    pos = n > 0
    np_ = n[pos]
    out[pos] = np.where(np_ >= n1, (np.maximum(np_, n1) / N0) ** (-float(waviness)),
                        (n1 / N0) ** (-float(waviness)) * (np_ / n1) ** 2)
    return out


def _delay_span(s: Any) -> float:
    offs = [c.offset for c in s.contacts]
    return float(max(offs) - min(offs)) if offs else 0.0


__all__ = ["DEFAULT_NOISE_FRACTION", "RESOLVED", "RoadReconstruction", "prior_shape",
           "reconstruct_road"]
