"""International Roughness Index by the Golden Car (ASTM E1926, Sayers 1995).

Sources: ASTM E1926-08, *Standard Practice for Computing International Roughness Index of Roads
from Longitudinal Profile Measurements*; M. W. Sayers, "On the calculation of International
Roughness Index from longitudinal road profile", Transportation Research Record 1501, 1995.

The reference quarter car, per unit sprung mass: ``k1 = kt/ms = 653 s^-2``,
``k2 = ks/ms = 63.3 s^-2``, ``c = cs/ms = 6.0 s^-1``, ``mu = mu/ms = 0.15``, run at
``V = 80 km/h``. With the states ``Z = (zs, zs', zu, zu')`` and the road input y,

    zs'' = -k2 (zs - zu) - c (zs' - zu')
    mu zu'' = k2 (zs - zu) + c (zs' - zu') - k1 (zu - y).

The procedure (E1926 section 8, as in Sayers' reference code): smooth the profile by a 250 mm
moving average, ``k = max(1, round(0.25 / dx))`` samples, which amounts to using the slopes
``s_i = (y_{i+k} - y_i) / (k dx)`` as input (the model is linear, so slopes in give
x-derivatives of the states out, and the IRI becomes insensitive to grade); initialise
``Z1 = Z3 = (y(11 m) - y(0)) / 11``, ``Z2 = Z4 = 0``; step ``Z <- ST Z + PR s_i`` with the exact
state-transition matrix ``ST = expm(A dt)`` and ``PR = A^-1 (ST - I) B`` at ``dt = dx / V``
(the input held constant over each interval), and accumulate ``RS_i = |Z3 - Z1|``, the rectified
suspension stroke rate divided by V. IRI = mean(RS) (m/m), reported as m/km (x 1000). The
recursion is a compiled loop (numba); the matrices are computed once per spacing.

Per-segment values (default 100 m) are means of RS over the intervals whose centre falls in each
segment, with the filter running continuously through the whole profile (one initialisation at
the start); the last segment may be shorter and is reported with its true end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from truckdyn.errors import InputError
from truckdyn.road.profile import RoadProfile

K1 = 653.0
"""kt/ms of the Golden Car, s^-2."""
K2 = 63.3
"""ks/ms, s^-2."""
C = 6.0
"""cs/ms, s^-1."""
MU = 0.15
"""mu/ms, unsprung over sprung mass."""
SPEED = 80.0 / 3.6
"""Simulation speed, m/s (80 km/h)."""
BASE = 0.25
"""Moving-average base length, m."""
INIT_LENGTH = 11.0
"""Length used to initialise the filter, m (0.5 s at 80 km/h)."""


def golden_car_matrices() -> tuple[np.ndarray, np.ndarray]:
    """Continuous state matrix A (4x4) and input vector B (4) of the Golden Car."""
    a = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-K2, -C, K2, C],
                  [0.0, 0.0, 0.0, 1.0],
                  [K2 / MU, C / MU, -(K1 + K2) / MU, -C / MU]])
    b = np.array([0.0, 0.0, 0.0, K1 / MU])
    return a, b


def transition_matrices(dx: float) -> tuple[np.ndarray, np.ndarray]:
    """``ST = expm(A dt)`` and ``PR = A^-1 (ST - I) B`` for the spacing ``dx`` (m), dt = dx/V.

    Both come from one exponential of the augmented matrix [[A, B], [0, 0]] dt (exact for an
    input held constant over the step).
    """
    a, b = golden_car_matrices()
    dt = dx / SPEED
    m = np.zeros((5, 5))
    m[:4, :4] = a
    m[:4, 4] = b
    from scipy.linalg import expm  # here: an import of the road package needs no scipy.linalg

    e = expm(m * dt)
    return np.ascontiguousarray(e[:4, :4]), np.ascontiguousarray(e[:4, 4])


@njit(cache=True)
def _golden_car(st: np.ndarray, pr: np.ndarray, slope: np.ndarray, z0: np.ndarray,
                rs: np.ndarray) -> None:  # pragma: no cover - compiled
    z1, z2, z3, z4 = z0[0], z0[1], z0[2], z0[3]
    for i in range(slope.shape[0]):
        s = slope[i]
        a1 = st[0, 0] * z1 + st[0, 1] * z2 + st[0, 2] * z3 + st[0, 3] * z4 + pr[0] * s
        a2 = st[1, 0] * z1 + st[1, 1] * z2 + st[1, 2] * z3 + st[1, 3] * z4 + pr[1] * s
        a3 = st[2, 0] * z1 + st[2, 1] * z2 + st[2, 2] * z3 + st[2, 3] * z4 + pr[2] * s
        a4 = st[3, 0] * z1 + st[3, 1] * z2 + st[3, 2] * z3 + st[3, 3] * z4 + pr[3] * s
        z1, z2, z3, z4 = a1, a2, a3, a4
        rs[i] = abs(z3 - z1)


@dataclass(frozen=True)
class IRIResult:
    """IRI of one track: ``overall`` (m/km) and per-segment values.

    ``segment_start``, ``segment_end`` (m) and ``segments`` (m/km) are arrays of equal length;
    ``rectified_slope`` is RS_i (m/m) at the interval centres ``x_rs`` (m).
    """

    overall: float
    segment_length: float
    segment_start: np.ndarray
    segment_end: np.ndarray
    segments: np.ndarray
    track: int = 0
    x_rs: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    rectified_slope: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)

    @property
    def iri_m_per_km(self) -> float:
        """Same as ``overall``."""
        return self.overall

    def table(self) -> list[dict[str, float]]:
        """Segments as a list of ``{"start_m", "end_m", "iri_m_per_km"}`` dicts."""
        return [{"start_m": float(a), "end_m": float(b), "iri_m_per_km": float(v)}
                for a, b, v in zip(self.segment_start, self.segment_end, self.segments,
                                   strict=True)]


def iri(profile: RoadProfile, track: int = 0, segment: float | None = 100.0) -> IRIResult:
    """IRI (ASTM E1926 Golden Car) of one track of ``profile``, overall and per segment.

    ``segment`` is the reporting length (m); None gives one segment over the whole profile.
    Raises :class:`InputError` when the profile is shorter than the 11 m initialisation plus the
    250 mm base.
    """
    t = profile._check_track(track)
    dx = profile.dx
    k = max(1, math.floor(BASE / dx + 0.5))  # Fortran NINT, as in Sayers (1995)
    n = profile.n
    i_init = round(INIT_LENGTH / dx)
    if profile.length < INIT_LENGTH + k * dx - 1e-9 or i_init > n - 1 or n - k < 1:
        raise InputError(f"IRI: a profile of {profile.length:g} m is too short; ASTM E1926 needs "
                         f"at least {INIT_LENGTH:g} m for the initialisation plus the "
                         f"{BASE * 1000:g} mm base")
    if segment is not None and not (segment > dx):
        raise InputError(f"IRI: segment length {segment!r} m must be longer than the spacing "
                         f"{dx:g} m")
    y = profile.z[t]
    slope = (y[k:] - y[:-k]) / (k * dx)
    z0 = np.zeros(4)
    z0[0] = z0[2] = (y[i_init] - y[0]) / (i_init * dx)
    st, pr = transition_matrices(dx)
    rs = np.empty(slope.size)
    _golden_car(st, pr, np.ascontiguousarray(slope), z0, rs)
    overall = 1000.0 * float(rs.mean())
    xc = profile.x0 + (np.arange(slope.size) + 0.5 * k) * dx
    seg = profile.length + dx if segment is None else float(segment)
    idx = np.floor((xc - profile.x0) / seg).astype(np.int64)
    cnt = np.bincount(idx)
    tot = np.bincount(idx, weights=rs)
    keep = cnt > 0
    starts = profile.x0 + seg * np.arange(cnt.size)
    ends = np.minimum(starts + seg, profile.x_end)
    vals = 1000.0 * tot[keep] / cnt[keep]
    return IRIResult(overall=overall, segment_length=seg, segment_start=starts[keep],
                     segment_end=ends[keep], segments=vals, track=t, x_rs=xc,
                     rectified_slope=rs)


def golden_car_gain(n: np.ndarray, base: float | None = BASE, dx: float | None = None
                    ) -> np.ndarray:
    """Amplitude of the rectified-slope signal RS per unit elevation amplitude (1/m) at
    spatial frequency ``n`` (cycles/m): ``|2 pi n H_stroke(2 pi n V)|`` times the moving-average
    gain ``|sinc(n b)|`` (``b = k dx`` with ``dx``, else ``base``) and, with ``dx``, the
    hold-over-a-step gain ``|sinc(n dx)|``.

    From the Golden Car equations (module docstring): with ``s = i omega``,
    ``(s^2 + c s + k2) Zs = (c s + k2) Zu`` and the stroke ``Zs - Zu = -s^2 Zu / (s^2 + c s + k2)``.
    A sinusoid of amplitude Y and wavelength 1/n then gives IRI = 1000 (2/pi) Y gain(n) m/km.
    """
    n = np.asarray(n, dtype=float)
    s = 2j * math.pi * n * SPEED
    p = s * s + C * s + K2
    q = C * s + K2
    # mu s^2 Zu + (c s + k2)(Zu - Zs) + k1 Zu = k1 Y, with Zs = q/p Zu
    zu = K1 / (MU * s * s + q * (1.0 - q / p) + K1)
    stroke = -s * s / p * zu
    g = np.abs(2.0 * math.pi * n * stroke)
    if dx is not None:
        kb = max(1, math.floor(BASE / dx + 0.5)) * dx
        g = g * np.abs(np.sinc(n * kb)) * np.abs(np.sinc(n * dx))
    elif base is not None:
        g = g * np.abs(np.sinc(n * base))
    return g


def expected_iri(gd_n0: float, waviness: float = 2.0, band: tuple[float, float] = (0.011, 2.83),
                 dx: float | None = None, n_points: int = 4000) -> float:
    """Expected IRI (m/km) of a Gaussian profile with the ISO PSD over ``band``.

    RS is a rectified Gaussian signal, so E[RS] = sqrt(2/pi) sigma_RS with
    ``sigma_RS^2 = int gain(n)^2 Gd(n) dn`` (:func:`golden_car_gain`), integrated on a
    logarithmic grid.
    """
    n1, n2 = band
    n = np.geomspace(n1, n2, n_points)
    gd = gd_n0 * (n / 0.1) ** (-waviness)
    f = golden_car_gain(n, dx=dx) ** 2 * gd * n  # integrand in d(ln n)
    var = float(np.trapezoid(f, np.log(n)))
    return 1000.0 * math.sqrt(2.0 / math.pi) * math.sqrt(var)
