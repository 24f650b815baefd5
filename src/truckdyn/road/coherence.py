"""Coherence between the left and right wheel tracks of a road.

Conventions. For two tracks with the same PSD ``G(n)`` and cross-spectral density ``G_LR(n)``,
truckdyn calls the real ratio ``rho(n) = G_LR(n) / G(n)`` the *coherency* (a correlation
coefficient per frequency, in [0, 1]) and ``gamma^2(n) = |G_LR|^2 / (G_LL G_RR) = rho^2`` the
(magnitude-squared) *coherence*, the quantity :func:`scipy.signal.coherence` estimates.
Generation mixes two independent realisations ``A``, ``B`` of the same PSD frequency by frequency,
``R = rho A + sqrt(1 - rho^2) B``, which keeps ``G_RR = G`` and gives ``G_LR = rho G``.

Models:

- ``"independent"`` (rho = 0), ``"identical"`` (rho = 1), a number ``rho`` in [0, 1] (a constant
  correlation coefficient between the tracks at every wavelength).
- ``"isotropic"``: the homogeneous, isotropic surface of Dodds & Robson (C. J. Dodds, J. D. Robson,
  "The description of road surface roughness", J. Sound Vib. 31(2), 175-183, 1973; developed in
  K. M. A. Kamash, J. D. Robson, "The application of isotropy in road surface modelling", J. Sound
  Vib. 57(1), 89-100, 1978). A track PSD ``~ n^-w`` implies a radial 2-D PSD ``~ kappa^-(w+1)``;
  integrating it across the road gives (derived in docs/theory/roads.md, checked by quadrature in
  the tests)

      rho(n) = 2 / Gamma(w/2) * (b/2)^(w/2) K_{w/2}(b),   b = 2 pi n B,

  with B the track width and K the modified Bessel function of the second kind; for w = 2,
  ``rho = b K_1(b)``. Measured roads are often less coherent than isotropy predicts at short
  wavelengths (K. Bogsjö, "Coherence of road roughness in left and right wheel-path", Vehicle
  System Dynamics 46 (suppl. 1), 599-609, 2008), so use it as a reference model.
- ``"parametric"``: the empirical fit ``gamma^2(Omega) = [1 + (Omega B^a / Omega_p)^w]^-p`` with
  ``Omega = 2 pi n`` (rad/m), used e.g. by Project Chrono's ``RandomSurfaceTerrain``, which cites
  K. Löhe, Th. Zehelein, "Modellierung und Parametrierung stochastischer Fahrbahnunebenheiten mit
  Hub-, Wank-, Nick- und Verspannanteil" (2005) and M. Mitschke, H. Wallentowitz, *Dynamik der
  Kraftfahrzeuge* (Springer 2014). The class presets below are the values tabulated there for
  classes A-E (Omega_p in rad/m, p; a = 1). Confidence: the functional form is well attested; I
  could not check the presets against the original papers, nor whether the fit was made to the
  magnitude-squared coherence (assumed here, as measured coherence usually is) or to its root.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from truckdyn.errors import InputError

Coherency = Callable[[np.ndarray], np.ndarray]

PARAMETRIC_PRESETS: dict[str, tuple[float, float]] = {
    "A": (8.5, 3.5),
    "B": (5.3, 2.2),
    "C": (3.0, 1.3),
    "D": (1.6, 0.8),
    "E": (0.8, 0.5),
}
"""(Omega_p [rad/m], p) of the parametric coherence per ISO class, as tabulated by Project Chrono
(after Löhe & Zehelein 2005); a = 1. Not verified against the original source."""

NAMES = ("independent", "identical", "isotropic", "parametric")


def isotropic_coherency(n: np.ndarray, track_width: float, waviness: float = 2.0) -> np.ndarray:
    """Coherency rho(n) of two parallel tracks ``track_width`` apart on an isotropic surface.

    ``rho = 2/Gamma(w/2) (b/2)^(w/2) K_{w/2}(b)``, ``b = 2 pi n B`` (Dodds & Robson 1973 isotropy;
    closed form derived in docs/theory/roads.md). Equals 1 at n = 0 and decays with n B.
    """
    from scipy.special import kv  # here: planar roads need no scipy.special

    n = np.asarray(n, dtype=float)
    nu = 0.5 * waviness
    b = 2.0 * math.pi * np.abs(n) * track_width
    out = np.ones_like(b)
    pos = b > 0
    bp = b[pos]
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        val = 2.0 / math.gamma(nu) * (0.5 * bp) ** nu * kv(nu, bp)
    out[pos] = np.nan_to_num(val, nan=0.0, posinf=0.0)
    return np.clip(out, 0.0, 1.0)


def parametric_coherence(n: np.ndarray, track_width: float, omega_p: float, p: float,
                         waviness: float = 2.0, a: float = 1.0) -> np.ndarray:
    """Magnitude-squared coherence ``[1 + (Omega B^a / Omega_p)^w]^-p``, ``Omega = 2 pi n``.

    Empirical form after Löhe & Zehelein (2005) as used in Project Chrono (see module docstring).
    """
    om = 2.0 * math.pi * np.abs(np.asarray(n, dtype=float))
    return (1.0 + (om * track_width**a / omega_p) ** waviness) ** (-p)


def resolve_coherency(spec: str | float | Coherency | None, track_width: float | None,
                      waviness: float = 2.0, road_class: str | None = None
                      ) -> tuple[Coherency, str]:
    """Turn a coherence specification into a coherency function rho(n) and a label for metadata.

    ``spec`` is one of :data:`NAMES`, a number in [0, 1] (constant correlation), a callable
    rho(n), or None (isotropic). ``"parametric"`` needs an ISO class A-E for its preset; its
    magnitude-squared coherence is converted to the coherency by a square root.
    """
    if spec is None:
        spec = "isotropic"
    if callable(spec):
        fn = spec

        def user(n: np.ndarray) -> np.ndarray:
            r = np.asarray(fn(np.asarray(n, dtype=float)), dtype=float)
            if np.any(~np.isfinite(r)) or np.any(r < 0.0) or np.any(r > 1.0):
                raise InputError("coherence: the coherency function must return values in [0, 1]")
            return np.broadcast_to(r, np.shape(n)).astype(float)

        return user, "callable"
    if isinstance(spec, bool):
        raise InputError(f"coherence: {spec!r} is not a coherence model")
    if isinstance(spec, int | float):
        rho = float(spec)
        if not (0.0 <= rho <= 1.0):
            raise InputError(f"coherence: constant correlation {rho:g} must be in [0, 1]")
        return (lambda n: np.full(np.shape(n), rho)), f"constant {rho:g}"
    text = str(spec).strip().lower()
    try:
        return resolve_coherency(float(text), track_width, waviness, road_class)
    except ValueError:
        pass
    if text == "independent":
        return (lambda n: np.zeros(np.shape(n))), "independent"
    if text == "identical":
        return (lambda n: np.ones(np.shape(n))), "identical"
    if text in ("isotropic", "parametric"):
        if track_width is None or not (track_width > 0.0):
            raise InputError(f"coherence '{text}': needs a positive track_width (m)")
        if text == "isotropic":
            return (lambda n: isotropic_coherency(n, track_width, waviness)), "isotropic"
        key = (road_class or "").upper()
        if key not in PARAMETRIC_PRESETS:
            raise InputError("coherence 'parametric': presets exist for classes A-E only "
                             f"(got class {road_class!r})")
        om_p, p = PARAMETRIC_PRESETS[key]
        return (lambda n: np.sqrt(parametric_coherence(n, track_width, om_p, p, waviness)),
                f"parametric (class {key})")
    raise InputError(f"coherence: unknown model {spec!r} (expected one of "
                     f"{', '.join(NAMES)} or a number in [0, 1])")
