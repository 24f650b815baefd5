"""Plots of damper tests and fits, like Yang, Chen & Li (2015), Figs. 2.4-2.9 and 2.11.

* :func:`plot_loops`: force-displacement and force-velocity loops, grouped by frequency (at one
  amplitude, Figs. 2.4 and 2.6) or by amplitude (at one frequency, Figs. 2.5 and 2.7), measured
  (dots) against a model (lines);
* :func:`plot_fit_overview`: the four groupings on one page;
* :func:`plot_random`: the random-excitation loops (Figs. 2.8-2.9);
* :func:`plot_damping_function`: ``C(v)`` of the Besinger law for several ``alpha`` (Fig. 2.11).

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state, no display
needed); save them with ``fig.savefig(path)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from truckdyn.rig.damper import simulate_damper
from truckdyn.rig.damper_data import DamperTest, DamperTestData


def _model_force(model: Any, test: DamperTest) -> np.ndarray:
    """The model's force along the test's path (warm-started over one period for a sine); an
    MR damper at the test's coil current."""
    if hasattr(model, "command") and math.isfinite(test.current):
        from truckdyn.rig.damper import at_current

        model = at_current(model, test.current)
    if test.is_sine and test.cycles >= 1.5 and getattr(model, "n_states", 0):
        n1 = int(np.searchsorted(test.time, test.time[0] + 1.0 / test.frequency))
        t = np.concatenate([test.time[:n1], test.time + test.time[n1] - test.time[0]])
        x = np.concatenate([test.displacement[:n1], test.displacement])
        v = np.concatenate([test.velocity[:n1], test.velocity])
        return simulate_damper(model, t, x, v)[n1:]
    return simulate_damper(model, test.time, test.displacement, test.velocity)


def matrix_tests(data: DamperTestData) -> list[DamperTest]:
    """The sine tests of the test matrix: every sine test but the QC/T 545 indicator test
    (its 100 mm stroke would otherwise be the matrix's largest amplitude and hide the others);
    the QC/T test alone when there is nothing else."""
    sines = data.sine_tests()
    matrix = [t for t in sines if not t.name.lower().startswith("qct545")]
    return matrix or sines


def _pick(data: DamperTestData, group: str, value: float | None) -> tuple[list[DamperTest], str]:
    sines = matrix_tests(data)
    if not sines:
        return [], ""
    if group == "frequency":
        amps = sorted({t.amplitude for t in sines})
        a = amps[-1] if value is None else min(amps, key=lambda q: abs(q - value))
        sel = sorted((t for t in sines if t.amplitude == a), key=lambda t: t.frequency)
        return sel, f"amplitude {a * 1e3:g} mm"
    freqs = sorted({t.frequency for t in sines})
    f = freqs[-1] if value is None else min(freqs, key=lambda q: abs(q - value))
    sel = sorted((t for t in sines if t.frequency == f), key=lambda t: t.amplitude)
    return sel, f"frequency {f:g} Hz"


def _draw(ax_x: Any, ax_v: Any, tests: Sequence[DamperTest], model: Any, group: str) -> None:
    from matplotlib import colormaps

    colors = colormaps["viridis"](np.linspace(0.0, 0.85, max(len(tests), 1)))
    for tst, col in zip(tests, colors, strict=False):
        lab = f"{tst.frequency:g} Hz" if group == "frequency" else f"{tst.amplitude * 1e3:g} mm"
        ax_x.plot(tst.displacement * 1e3, tst.force * 1e-3, ".", ms=1.5, color=col, alpha=0.5)
        ax_v.plot(tst.velocity, tst.force * 1e-3, ".", ms=1.5, color=col, alpha=0.5)
        if model is not None:
            fm = _model_force(model, tst)
            ax_x.plot(tst.displacement * 1e3, fm * 1e-3, "-", lw=1.0, color=col, label=lab)
            ax_v.plot(tst.velocity, fm * 1e-3, "-", lw=1.0, color=col, label=lab)
        else:
            ax_x.plot([], [], "o", color=col, label=lab)
    ax_x.set_xlabel("displacement [mm]")
    ax_v.set_xlabel("velocity [m/s]")
    for ax in (ax_x, ax_v):
        ax.set_ylabel("force [kN] (tension +)")
        ax.grid(True, lw=0.3)
        ax.axhline(0.0, color="k", lw=0.4)
    ax_x.legend(fontsize=7, loc="upper left")


def plot_loops(data: DamperTestData, model: Any = None, *, group: str = "frequency",
               value: float | None = None, title: str | None = None) -> Figure:
    """F-x and F-v loops of the sine tests grouped by ``"frequency"`` (at the amplitude nearest
    ``value``, default the largest) or by ``"amplitude"``; measured dots, model lines."""
    tests, sub = _pick(data, group, value)
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_x, ax_v = fig.subplots(1, 2)
    _draw(ax_x, ax_v, tests, model, group)
    what = "measured (dots)" + (" vs model (lines)" if model is not None else "")
    fig.suptitle(title or f"Damper loops by {group}, {sub}: {what}", fontsize=10)
    return fig


def plot_fit_overview(data: DamperTestData, model: Any = None, *,
                      title: str | None = None) -> Figure:
    """Figs. 2.4-2.7 on one page: loops by frequency (top) and by amplitude (bottom)."""
    fig = Figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(2, 2)
    for row, group in enumerate(("frequency", "amplitude")):
        tests, sub = _pick(data, group, None)
        _draw(axes[row, 0], axes[row, 1], tests, model, group)
        axes[row, 0].set_title(f"by {group} ({sub})", fontsize=9)
    name = getattr(model, "model", "")
    fig.suptitle(title or f"Damper tests (dots) and fitted {name} model (lines)", fontsize=10)
    return fig


def plot_tests(data: DamperTestData, model: Any = None, title: str | None = None) -> Figure:
    """Force-displacement and force-velocity points of every test, labelled by test name: for
    files without frequency and amplitude columns (measured data of other programs)."""
    from matplotlib import colormaps

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_x, ax_v = fig.subplots(1, 2)
    tests = list(data)
    colors = colormaps["viridis"](np.linspace(0.0, 0.85, max(len(tests), 1)))
    for tst, col in zip(tests, colors, strict=False):
        ax_x.plot(tst.displacement * 1e3, tst.force * 1e-3, ".", ms=1.5, color=col, alpha=0.5,
                  label=tst.name)
        ax_v.plot(tst.velocity, tst.force * 1e-3, ".", ms=1.5, color=col, alpha=0.5)
        if model is not None:
            fm = _model_force(model, tst)
            ax_x.plot(tst.displacement * 1e3, fm * 1e-3, "-", lw=0.8, color=col)
            ax_v.plot(tst.velocity, fm * 1e-3, "-", lw=0.8, color=col)
    ax_x.set_xlabel("displacement [mm]")
    ax_v.set_xlabel("velocity [m/s]")
    for ax in (ax_x, ax_v):
        ax.set_ylabel("force [kN] (tension +)")
        ax.grid(True, lw=0.3)
    ax_x.legend(fontsize=7, markerscale=6)
    name = getattr(model, "model", "")
    fig.suptitle(title or (f"Damper tests (dots) and fitted {name} model (lines)" if model
                           is not None else "Damper tests"), fontsize=10)
    return fig


def plot_random(test: DamperTest, model: Any = None, title: str | None = None) -> Figure:
    """Force-velocity ("banana") and force-displacement ("hamburger") points of a random test."""
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_v, ax_x = fig.subplots(1, 2)
    ax_v.plot(test.velocity, test.force * 1e-3, ".", ms=1.5, alpha=0.5, label="measured")
    ax_x.plot(test.displacement * 1e3, test.force * 1e-3, ".", ms=1.5, alpha=0.5,
              label="measured")
    if model is not None:
        fm = _model_force(model, test)
        ax_v.plot(test.velocity, fm * 1e-3, ".", ms=1.0, alpha=0.5, label="model")
        ax_x.plot(test.displacement * 1e3, fm * 1e-3, ".", ms=1.0, alpha=0.5, label="model")
    ax_v.set_xlabel("velocity [m/s]")
    ax_x.set_xlabel("displacement [mm]")
    for ax in (ax_v, ax_x):
        ax.set_ylabel("force [kN] (tension +)")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, markerscale=6)
    fig.suptitle(title or f"Random excitation test '{test.name}'", fontsize=10)
    return fig


def plot_damping_function(Cc: float, Ce: float, alphas: Sequence[float] = (0.005, 0.01, 0.03,
                                                                           0.1),
                          v_max: float = 0.3, title: str | None = None) -> Figure:
    """The damping function ``C(v)`` of eq. 2.4 for several ``alpha`` (Fig. 2.11)."""
    from truckdyn.components.dampers import BesingerDamper

    v = np.linspace(-v_max, v_max, 801)
    fig = Figure(figsize=(6, 4.2), layout="constrained")
    ax = fig.subplots()
    for a in alphas:
        d = BesingerDamper(Cc=Cc, Ce=Ce, Cb=Ce, vlim=10.0 * v_max, alpha=a, k1=1.0)
        ax.plot(v, d.damping_function(v) * 1e-3, label=f"alpha = {a:g} m/s")
    ax.set_xlabel("velocity [m/s]")
    ax.set_ylabel("C(v) [kN s/m]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or f"Damping function C(v), Cc = {Cc:.4g}, Ce = {Ce:.4g} N s/m",
                 fontsize=10)
    return fig
