"""Plots of a run over structures (bridges, pavements).

* :func:`plot_structure_response`: the mid-span deflection of every span against the first
  axle's road position, dynamic (the run) over quasi-static (the same vehicle crawling: its
  static tyre loads at the same positions, ``structure_quasi_static_midspan``), whose largest
  ratio is the dynamic amplification factor; the envelope of the deflection along the structure
  (the least and the largest deflection every station saw) with the deflected shape at the
  moment of the largest deflection; the deflection over position and time (a map); and the
  deflection under each tyre (what the wheels rode on) against time.
* :func:`plot_daf_vs_speed`: the DAF of a study's runs against speed, one line per vehicle and
  road class.

Deflections are upward positive (m, drawn in mm). Figures are built on
:class:`matplotlib.figure.Figure` directly (no pyplot state).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.figure import Figure


def _structure_names(ds: xr.Dataset) -> list[str]:
    names: list[str] = []
    for s in ds["station_structure"].values:
        if str(s) not in names:
            names.append(str(s))
    return names


def plot_structure_response(ds: xr.Dataset) -> Figure:
    """Mid-span deflections against position, the deflection envelope along the structures and
    the deflection under the tyres (a run with ``structure_displacement``)."""
    if "structure_displacement" not in ds:
        raise ValueError("the run has no structure outputs (structure_displacement)")
    t = np.asarray(ds["time"].values, dtype=float)
    pos = np.asarray(ds["position"].values, dtype=float)[: t.size]
    x = np.asarray(ds["station"].values, dtype=float)
    w = 1e3 * np.asarray(ds["structure_displacement"].values, dtype=float)
    mids = np.asarray(ds["span_station"].values, dtype=int)
    spans = [str(s) for s in ds["span"].values]
    qs = 1e3 * np.asarray(ds["structure_quasi_static_midspan"].values, dtype=float)
    has_contact = "structure_deflection_at_contact" in ds
    n_ax = 4 if has_contact else 3
    fig = Figure(figsize=(9.0, 3.0 * n_ax), layout="constrained")
    axs = fig.subplots(n_ax, 1)
    ax = axs[0]
    for k, (m, name) in enumerate(zip(mids, spans, strict=True)):
        c = f"C{k % 10}"
        ax.plot(pos, w[:, m], color=c, lw=1.2, label=f"{name} at x = {x[m]:.4g} m: run")
        ax.plot(pos, qs[:, k], color=c, lw=1.0, ls="--", label=f"{name}: crawling (static loads)")
    ax.set_xlabel("first axle's road position [m]")
    ax.set_ylabel("mid-span deflection [mm]")
    ax.set_title("Mid-span deflection: the run against the crawling vehicle (DAF = ratio of "
                 "the minima)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")

    ax = axs[1]
    k_min = int(np.unravel_index(np.argmin(w), w.shape)[0])
    for name in _structure_names(ds):
        sel = np.asarray(ds["station_structure"].values) == name
        xs = x[sel]
        ax.fill_between(xs, w[:, sel].min(axis=0), w[:, sel].max(axis=0), color="0.8",
                        label=f"{name}: envelope" if name else "envelope")
        ax.plot(xs, w[k_min, sel], color="C3", lw=1.2,
                label=f"{name}: shape at t = {t[k_min]:.3g} s (largest deflection)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("station along the road [m]")
    ax.set_ylabel("deflection [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")

    ax = axs[2]  # over position and time: where and when the structure moved
    lim = float(np.abs(w).max()) or 1.0
    mesh = ax.pcolormesh(x, t, w, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest",
                         rasterized=True)
    fig.colorbar(mesh, ax=ax, label="deflection [mm]")
    ax.set_xlabel("station along the road [m]")
    ax.set_ylabel("time [s]")
    ax.set_title("Deflection over position and time", fontsize=9)

    if has_contact:
        ax = axs[3]
        wc = 1e3 * np.asarray(ds["structure_deflection_at_contact"].values, dtype=float)
        for j, c in enumerate(ds["contact"].values):
            ax.plot(t, wc[:, j], lw=1.0, label=str(c).removesuffix(".contact"))
        ax.set_xlabel("time [s]")
        ax.set_ylabel("deflection under the tyre [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower left", ncol=2)
    return fig


def plot_daf_vs_speed(df: pd.DataFrame) -> Figure:
    """The DAF (column ``structure.daf``) of a study's runs against speed (``speed_m_s``), one
    line per vehicle and road class (the mean over seeds, with the range as a band)."""
    if "structure.daf" not in df or not df["structure.daf"].notna().any():
        raise ValueError("no structure.daf values in the table")
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.subplots()
    sub = df[df["structure.daf"].notna()]
    keys = [k for k in ("vehicle", "road_class") if k in sub]
    groups = sub.groupby(keys, sort=True) if keys else [((), sub)]
    for i, (key, g) in enumerate(groups):
        s = g.groupby("speed_m_s")["structure.daf"].agg(["mean", "min", "max"]).sort_index()
        kmh = 3.6 * s.index.to_numpy(dtype=float)
        label = ", ".join(str(v) for v in (key if isinstance(key, tuple) else (key,)))
        ax.plot(kmh, s["mean"], marker="o", color=f"C{i % 10}", label=label or "DAF")
        if (s["max"] > s["min"]).any():
            ax.fill_between(kmh, s["min"], s["max"], color=f"C{i % 10}", alpha=0.2)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel("speed [km/h]")
    ax.set_ylabel("DAF (mid-span)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


__all__ = ["plot_daf_vs_speed", "plot_structure_response"]
