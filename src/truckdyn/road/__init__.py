"""Roads: ISO 8608 random profiles, two tracks, events, measured profiles, roughness and IRI.

- :func:`generate_profile` (IFFT, harmonic superposition or time-domain filtered noise; one or two
  tracks with a coherence model) returns a :class:`RoadProfile`.
- :class:`RoadProfile`: immutable elevation on a uniform grid; ``elevation``, ``slope``,
  ``contact_inputs`` (what contact points of a moving vehicle see), ``smoothed``, ``to_csv``,
  ``with_events``.
- Events: :func:`half_sine_bump`, :func:`cosine_bump`, :func:`pothole`, :func:`step`,
  :func:`ramp`, :func:`speed_hump`, :func:`flat_profile`.
- Files: :func:`read_profile` (CSV, OpenCRG ASCII, LTPP-style exports), :func:`read_profile_csv`,
  :func:`write_profile_csv`.
- Analysis: :func:`road_psd`, :func:`fit_gd`, :func:`iso_class`, :func:`rms`, :func:`iri`
  (ASTM E1926), :func:`analyze_profile`.

See docs/theory/roads.md for the equations and sources.

The names are imported from their modules on first use (:pep:`562`), so that a command that only
generates a road does not import the analysis, the file readers or the event shapes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from truckdyn._lazy import lazy_names

# imported at once: the function ``iri`` has the name of its module, which the import system
# would otherwise bind on this package (as the module) when any code imports truckdyn.road.iri
from truckdyn.road.iri import IRIResult, expected_iri, golden_car_gain, iri

_MODULES: dict[str, tuple[str, ...]] = {
    "analysis": ("analyze_profile", "band_average", "fit_gd", "fractional_octave_bands", "rms",
                 "road_psd"),
    "coherence": ("isotropic_coherency", "parametric_coherence"),
    "events": ("Event", "cosine_bump", "flat_profile", "half_sine_bump", "pothole", "ramp",
               "speed_hump", "step"),
    "generate": ("filtered_noise_psd", "filtered_noise_variance", "generate_profile"),
    "io": ("read_profile", "read_profile_csv", "write_profile_csv"),
    "iso8608": ("CLASSES", "CLASS_GD", "DEFAULT_BAND", "ISO_BAND", "N0", "band_variance",
                "class_bounds", "class_gd", "iso_class", "iso_psd"),
    "profile": ("RoadProfile",),
}

if TYPE_CHECKING:
    from truckdyn.road.analysis import (
        analyze_profile,
        band_average,
        fit_gd,
        fractional_octave_bands,
        rms,
        road_psd,
    )
    from truckdyn.road.coherence import isotropic_coherency, parametric_coherence
    from truckdyn.road.events import (
        Event,
        cosine_bump,
        flat_profile,
        half_sine_bump,
        pothole,
        ramp,
        speed_hump,
        step,
    )
    from truckdyn.road.generate import (
        filtered_noise_psd,
        filtered_noise_variance,
        generate_profile,
    )
    from truckdyn.road.io import read_profile, read_profile_csv, write_profile_csv
    from truckdyn.road.iso8608 import (
        CLASS_GD,
        CLASSES,
        DEFAULT_BAND,
        ISO_BAND,
        N0,
        band_variance,
        class_bounds,
        class_gd,
        iso_class,
        iso_psd,
    )
    from truckdyn.road.profile import RoadProfile


__all__ = [
    "CLASSES",
    "CLASS_GD",
    "DEFAULT_BAND",
    "ISO_BAND",
    "N0",
    "Event",
    "IRIResult",
    "RoadProfile",
    "analyze_profile",
    "band_average",
    "band_variance",
    "class_bounds",
    "class_gd",
    "cosine_bump",
    "expected_iri",
    "filtered_noise_psd",
    "filtered_noise_variance",
    "fit_gd",
    "flat_profile",
    "fractional_octave_bands",
    "generate_profile",
    "golden_car_gain",
    "half_sine_bump",
    "iri",
    "iso_class",
    "iso_psd",
    "isotropic_coherency",
    "parametric_coherence",
    "pothole",
    "ramp",
    "read_profile",
    "read_profile_csv",
    "rms",
    "road_psd",
    "speed_hump",
    "step",
    "write_profile_csv",
]

__getattr__, __dir__ = lazy_names("truckdyn.road", globals(), _MODULES, __all__)
