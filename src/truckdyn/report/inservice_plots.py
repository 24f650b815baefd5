"""Plots of the in-service identification: measured against identified responses.

:func:`plot_transmissibility` shows, per response signal, the magnitude of the measured
transmissibility from the reference (H1 estimate, the fitted lines as dots with their random
error), the nominal model's and the identified model's; :func:`plot_road_reconstruction` shows
measured against fitted signals (the model's response to the reconstructed road) over a window
and the reconstructed profile with its ISO 8608 PSD (:mod:`truckdyn.report.road_plots`).
Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

#: seconds of signal shown by the road plot
WINDOW = 10.0


def plot_transmissibility(result: Any) -> Figure:
    """One panel per (response, reference) pair of a
    :class:`~truckdyn.identify.inservice.VehicleIdentification`: ``|T(f)|`` measured (dots:
    fitted lines, grey: lines below the coherence threshold, bars: one standard error),
    nominal model (dashed) and identified model (line)."""
    est = result.estimate
    nrsp, nref = len(est.responses), len(est.references)
    npan = nrsp * nref
    ncol = 2 if npan > 1 else 1
    nrow = math.ceil(npan / ncol)
    fig = Figure(figsize=(5.0 * ncol, 2.8 * nrow + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for k in range(npan):
        i, j = divmod(k, nref)
        ax = axes[k]
        m = est.mask[:, i]
        mag = np.abs(est.T[:, i, j])
        err = np.sqrt(est.var[:, i, j])
        ax.errorbar(est.f[m], mag[m], yerr=err[m], fmt=".", ms=3, lw=0.5, color="C0",
                    label="measured (H1)")
        if (~m).any():
            ax.plot(est.f[~m], mag[~m], ".", ms=3, color="0.7", label="low coherence")
        ax.plot(est.f, np.abs(result.T_nominal[:, i, j]), "--", color="C1", lw=1.0,
                label="nominal")
        ax.plot(est.f, np.abs(result.T_fit[:, i, j]), "-", color="C3", lw=1.2,
                label="identified")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{est.responses[i]} / {est.references[j]}", fontsize=9)
        ax.set_xlabel("frequency f [Hz]")
        ax.set_ylabel("|T|")
        ax.grid(True, which="both", alpha=0.2)
        if k == 0:
            ax.legend(fontsize=7)
    for ax in axes[npan:]:
        ax.set_visible(False)
    fig.suptitle(f"{result.vehicle}: transmissibilities at {result.speed * 3.6:.0f} km/h")
    return fig


def plot_road_reconstruction(rec: Any, truth: Any = None) -> Figure:
    """Measured against fitted signals over the middle :data:`WINDOW` s, the reconstructed
    profile (and ``truth``, a :class:`~truckdyn.road.RoadProfile`, when known) and its PSD."""
    from truckdyn.road.analysis import road_psd
    from truckdyn.road.iso8608 import CLASS_GD, CLASSES, N0

    names = list(rec.measured)[:3]
    fig = Figure(figsize=(9.0, 2.2 * len(names) + 5.0), layout="constrained")
    axes = fig.subplots(len(names) + 2, 1)
    t = rec.time
    mid = 0.5 * (t[0] + t[-1])
    win = (t >= mid - WINDOW / 2) & (t <= mid + WINDOW / 2)
    for ax, n in zip(axes, names, strict=False):
        ax.plot(t[win], rec.measured[n][win], lw=0.7, color="0.4", label="measured")
        ax.plot(t[win], rec.fitted[n][win], lw=0.8, color="C3", label="fitted")
        ax.set_ylabel(n, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[len(names) - 1].set_xlabel("time t [s]")
    p = rec.profile
    axp, axs = axes[-2], axes[-1]
    step = max(1, p.n // 20000)
    for tr in range(p.n_tracks):
        axp.plot(p.x[::step], 1e3 * p.z[tr, ::step], lw=0.6, label=f"reconstructed {tr}")
        if truth is not None:
            zt = np.interp(p.x, truth.x, truth.z[min(tr, truth.n_tracks - 1)])
            axp.plot(p.x[::step], 1e3 * zt[::step], lw=0.6, color="0.5", label=f"truth {tr}")
    axp.set_xlabel("distance x [m]")
    axp.set_ylabel("elevation [mm]")
    axp.legend(fontsize=7, loc="upper right")
    axp.grid(True, alpha=0.3)
    lo, hi = rec.resolved_band
    for tr in range(p.n_tracks):
        try:
            nn, g = road_psd(p, tr)
        except Exception:  # too short for the Welch segments: no PSD panel line
            continue
        sel = g > 0
        axs.loglog(nn[sel], g[sel], lw=0.7, label=f"reconstructed {tr}")
    ng = np.geomspace(max(lo, 1e-3), hi, 30)
    for c in CLASSES:
        axs.loglog(ng, CLASS_GD[c] * (ng / N0) ** -2.0, color="0.8", lw=0.6)
    axs.loglog(ng, rec.gd_n0 * (ng / N0) ** -2.0, "k--", lw=1.0,
               label=f"estimated Gd(n0) = {rec.gd_n0:.3g} m³ (class {rec.road_class})")
    axs.axvspan(lo, hi, color="0.93", zorder=0)
    axs.set_xlabel("spatial frequency n [cycles/m]")
    axs.set_ylabel("Gd(n) [m³]")
    axs.legend(fontsize=7, loc="lower left")
    axs.grid(True, which="both", alpha=0.2)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Save a figure of this module (format from the suffix), atomically."""
    from truckdyn.report.figures import save

    return save(fig, path, dpi=110)


__all__ = ["plot_road_reconstruction", "plot_transmissibility", "save_figure"]
