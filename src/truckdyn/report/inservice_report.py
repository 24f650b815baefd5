"""HTML report sections of the in-service identification (built on :mod:`truckdyn.report.html`).

:func:`identification_section` (the parameters with standard errors and identifiability, the
fit's figures and the transmissibility plot) and :func:`road_section` (level, class, resolved
band, IRI per track, the plot of measured against fitted signals and the profile) return HTML
that :func:`truckdyn.report.html.html_page` / :func:`write_report` put on a page; ``truckdyn
identify vehicle|road --report`` writes one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from truckdyn.report.html import escape, figure_html, table_html, write_page


def identification_section(res: Any, heading: str = "h2") -> str:
    """The section of a :class:`~truckdyn.identify.inservice.VehicleIdentification`."""
    from truckdyn.report.inservice_plots import plot_transmissibility

    d = res.to_dict()
    rows = []
    for p in res.parameters:
        rows.append([p.name, p.unit, p.nominal, p.value,
                     "-" if p.std is None else f"{p.std:.3g} ({100 * p.std / p.value:.2g} %)",
                     "yes" if p.identifiable else f"no: {p.reason}"])
    h = escape(heading)
    info = (f"<p>Vehicle {escape(res.vehicle)} at {res.speed * 3.6:.1f} km/h; references "
            f"{escape(', '.join(d['references']))}; responses "
            f"{escape(', '.join(d['responses']))}; {d['n_lines']} lines "
            f"{d['band_hz'][0]:.2f}-{d['band_hz'][1]:.2f} Hz; chi2/dof "
            f"{d['chi2_per_dof']:.3g} (above 1: the linear model misses part of the data, and "
            "the standard errors are widened by it).</p>")
    table = table_html(["parameter", "unit", "nominal", "identified", "std. error",
                        "identifiable"], rows, numeric_from=2,
                       caption="Linear-equivalent suspension parameters")
    fig = figure_html(plot_transmissibility(res), "Measured (H1) against nominal and "
                      "identified transmissibilities")
    return f"<{h}>Suspension parameters from in-service data</{h}>\n{info}\n{table}\n{fig}"


def road_section(rec: Any, truth: Any = None, heading: str = "h2") -> str:
    """The section of a :class:`~truckdyn.identify.road_profile.RoadReconstruction`."""
    from truckdyn.report.inservice_plots import plot_road_reconstruction

    d = rec.to_dict()
    h = escape(heading)
    lo, hi = d["resolved_band_cycles_per_m"]
    info = (f"<p>{d['length_m']:.0f} m at {rec.speed * 3.6:.1f} km/h; estimated Gd(n0) = "
            f"{rec.gd_n0:.3g} m³ (ISO 8608 class {escape(rec.road_class)}); the data resolve "
            f"{lo:.3g}-{hi:.3g} cycles/m (wavelengths {1 / hi:.3g}-{1 / lo:.3g} m); posterior "
            f"standard deviation {1e3 * rec.posterior_std:.3g} mm.</p>")
    rows = [[t["track"], t["iri_m_per_km"] if t["iri_m_per_km"] is not None else "-",
             1e3 * t["rms_m"]] for t in d["tracks"]]
    table = table_html(["track", "IRI [m/km]", "RMS [mm]"], rows, numeric_from=1)
    fig = figure_html(plot_road_reconstruction(rec, truth), "Measured against fitted signals, "
                      "the reconstructed profile and its PSD")
    return f"<{h}>Road under the wheels</{h}>\n{info}\n{table}\n{fig}"


def write_report(out: str | os.PathLike[str], title: str, *sections: str) -> Path:
    """Write the sections as one self-contained HTML page (atomically)."""
    return write_page(out, title, "\n".join(sections))


__all__ = ["identification_section", "road_section", "write_report"]
