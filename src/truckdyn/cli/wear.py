"""CLI: ``truckdyn wear run``, ``truckdyn wear summarize`` and ``truckdyn wear compare``."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import typer

from truckdyn.cli.app import GROUPS

wear_app = typer.Typer(help="Road damage over a road's life: traffic, damage, a changing road.",
                       no_args_is_help=True)
GROUPS.setdefault("wear", wear_app)


def _warn_line(message, category, filename, lineno, file=None, line=None):
    import sys

    print(f"warning: {message}", file=sys.stderr)


def _run(traffic: Path, road: str | None, years: float | None, store: Path,
         passes: int | None, workers: int | None, scheduler: str | None, cluster: str | None,
         chunk_size: int | None, progress: bool | None):
    from truckdyn.cli.console import check_number
    from truckdyn.study.executors import make_executor
    from truckdyn.wear.life import prepare, run_wear
    from truckdyn.wear.traffic import load_traffic

    check_number(years, "--years", positive=True)
    ex = make_executor(scheduler, cluster, workers)
    if hasattr(ex, "prepare"):
        ex.prepare()
    warnings.showwarning = _warn_line
    tr = load_traffic(traffic)
    setup = prepare(tr, road, years, passes)
    return run_wear(setup, store, executor=ex, chunk_size=chunk_size, progress=progress)


def _warn_outside(s: dict) -> None:
    import sys

    n = s.get("fatigue_points_outside_calibration", 0)
    if n:
        print(f"warning: Asphalt Institute fatigue: {n} load applications (pass, wheel, road "
              "point) with a tensile strain above the calibrated 1000 microstrain: the fatigue "
              "damage there is an extrapolation", file=sys.stderr)


def _text(s: dict) -> str:
    lines = [f"{s['traffic']}: {s['passes']} passes ({s['passes_failed']} failed) of "
             f"{s['passes_planned']}, {s['traffic_vehicles']:.4g} vehicles, "
             f"{s['esal'] / 1e6:.4g} million ESAL (static loads: {s['esal_static'] / 1e6:.4g})",
             "  years   IRI (m/km)   rut (mm)   fatigue damage max"]
    for y, i, r, f in zip(s["years"], s["iri_m_per_km"], s["rut_depth_mm"],
                          s["fatigue_damage_max"], strict=True):
        lines.append(f"  {y:5.2f}   {i:10.3f}   {r:8.2f}   {f:.4g}")
    w = s["stress_factor"]["4"]
    if all(v["max"] is not None for v in w.values()):
        lines.append("  stress factor n=4: " + ", ".join(
            f"{k} mean {v['mean']:.3f} p95 {v['p95']:.3f} max {v['max']:.3f} at "
            f"{v['x_max_m']:.1f} m" for k, v in w.items()))
    if not s["finished"]:
        lines.append("  not finished: run the same command again to resume")
    return "\n".join(lines)


@wear_app.command("run")
def run_cmd(
    traffic: Path = typer.Argument(..., help="The traffic file (TOML)."),
    store: Path = typer.Option(..., "--store", help="Result directory (created if absent)."),
    road: str = typer.Option(None, "--road", help="Profile CSV, 'flat', or an ISO 8608 class "
                             "with options ('C', 'B:seed=3'); default the file's \\[road] or C."),
    years: float = typer.Option(None, "--years", help="Years of traffic (default: the file's)."),
    passes: int = typer.Option(None, "--passes", min=1,
                               help="Simulated passes per profile update (default: file's)."),
    workers: int = typer.Option(None, "--workers", help="Worker processes (default: all cores)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler tcp://HOST:PORT."),
    cluster: str = typer.Option(None, "--cluster", help="'local': a Dask LocalCluster."),
    chunk_size: int = typer.Option(None, "--chunk-size", min=1,
                                   help="Passes per task, at most (default: automatic, the "
                                   "passes of a type and payload together)."),
    progress: bool = typer.Option(None, "--progress/--no-progress",
                                  help="Progress lines on stderr (default: on terminals)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
) -> None:
    """Run (or resume) a road's life under a traffic: passes, damage, profile updates."""
    from truckdyn.wear.summarize import summarize

    _run(traffic, road, years, store, passes, workers, scheduler, cluster, chunk_size, progress)
    s = summarize(store)
    _warn_outside(s)
    print(json.dumps(s) if json_out else _text(s))


@wear_app.command("summarize")
def summarize_cmd(
    store: Path = typer.Argument(..., help="A wear store."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    plot: bool = typer.Option(False, "--plot", help="Write curves.png and maps.png."),
    out: Path = typer.Option(None, "--out", help="Folder of the plots (default STORE/plots)."),
    report: Path = typer.Option(None, "--report", help="Write an HTML report section here."),
) -> None:
    """Summarize a wear store: IRI and rut depth over the life, ESALs, maps along the road."""
    from truckdyn.wear.summarize import summarize

    s = summarize(store)
    if plot:
        from truckdyn.wear.plots import save_plots

        s["plots"] = [str(p) for p in save_plots(store, out)]
    if report is not None:
        from truckdyn.wear.report import write_report

        s["report"] = str(write_report({store.name: store}, report))
    print(json.dumps(s) if json_out else _text(s))


@wear_app.command("compare")
def compare_cmd(
    a: Path = typer.Argument(..., help="First traffic file (TOML) or wear store."),
    b: Path = typer.Argument(..., help="Second traffic file (TOML) or wear store."),
    store: Path = typer.Option(None, "--store", help="Folder of the two stores when A and B are "
                               "traffic files (DIR/<name of A>, DIR/<name of B>)."),
    road: str = typer.Option(None, "--road", help="The road of both runs (see wear run)."),
    years: float = typer.Option(None, "--years", help="Years of traffic."),
    passes: int = typer.Option(None, "--passes", min=1, help="Passes per profile update."),
    workers: int = typer.Option(None, "--workers", help="Worker processes."),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler tcp://HOST:PORT."),
    cluster: str = typer.Option(None, "--cluster", help="'local': a Dask LocalCluster."),
    plot: bool = typer.Option(False, "--plot", help="Write the curves of both and their maps."),
    report: Path = typer.Option(None, "--report", help="Write an HTML report of both here."),
    progress: bool = typer.Option(None, "--progress/--no-progress", help="Progress lines."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Compare two traffic mixes on the same road (runs them first when given traffic files)."""
    from truckdyn.errors import InputError
    from truckdyn.wear.summarize import compare

    stores = []
    from truckdyn.wear.traffic import example_path

    for src in (a, b):
        if src.suffix.lower() == ".toml":
            src = example_path(src)
            if store is None:
                raise InputError("--store: needed to run traffic files (the folder of both "
                                 "stores)")
            dest = store / src.stem
            _run(src, road, years, dest, passes, workers, scheduler, cluster, None, progress)
            stores.append(dest)
        else:
            stores.append(src)
    if stores[0].resolve() == stores[1].resolve():
        raise InputError(f"{a}, {b}: the same store twice; give two traffic files of "
                         "different names or two stores")
    res = compare(stores[0], stores[1])
    if plot:
        from truckdyn.wear.plots import save_plots

        res["plots"] = [str(p) for p in save_plots(stores[0], (store or stores[0]) / "plots",
                                                   {stores[1].name: stores[1]})]
    if report is not None:
        from truckdyn.wear.report import write_report

        res["report"] = str(write_report({s.name: s for s in stores}, report))
    if json_out:
        print(json.dumps(res))
    else:
        print(_text(res["a"]))
        print(_text(res["b"]))
        print("b / a: " + ", ".join(f"{k} {v:.3f}" if v is not None else f"{k} -"
                                    for k, v in res["ratio_b_over_a"].items()))
