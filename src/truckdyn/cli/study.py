"""CLI: ``truckdyn study run`` and ``truckdyn study summarize``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from truckdyn.cli.app import study_app


@study_app.command("run")
def run_cmd(
    study: Path = typer.Argument(None, help="The study description (TOML); or --example."),
    example: str = typer.Option(None, "--example",
                                help="Run a study shipped with truckdyn by name, e.g. "
                                     "speed_class_load (truckdyn study examples lists them)."),
    store: Path = typer.Option(..., "--store", help="Result directory (created if absent)."),
    workers: int = typer.Option(None, "--workers",
                                help="Worker processes of the local pool or of --cluster local "
                                     "(default: all cores)."),
    scheduler: str = typer.Option(None, "--scheduler",
                                  help="Run on an existing Dask cluster: tcp://HOST:PORT."),
    cluster: str = typer.Option(None, "--cluster",
                                help="'local': start a Dask LocalCluster on 127.0.0.1."),
    retry_failed: bool = typer.Option(False, "--retry-failed",
                                      help="Run the scenarios that failed before again."),
    chunk_size: int = typer.Option(None, "--chunk-size", min=1,
                                   help="Scenarios per task, at most (default: automatic, "
                                   "at most 32, each case's scenarios together)."),
    progress: bool = typer.Option(None, "--progress/--no-progress",
                                  help="Progress bar on stderr (default: on terminals)."),
    duration: str = typer.Option(None, "--duration",
                                 help="Replace the study's run duration, for a quick trial "
                                      "(another study then: use another --store). "
                                      "A plain number is in s."),
    dry_run: bool = typer.Option(False, "--dry-run",
                                 help="Check the study and the store, count, run nothing."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
) -> None:
    """Run a study's scenarios that are not yet in the store (resumable).

    Example: truckdyn study run --example speed_class_load --store out/scl
    """
    from truckdyn.errors import InputError
    from truckdyn.files import check_output_dir
    from truckdyn.study.executors import make_executor
    from truckdyn.study.run import run_study
    from truckdyn.study.spec import load_study
    from truckdyn.study.store import Store

    if (study is None) == (example is None):
        raise InputError("give a study file or --example NAME, not both" if study is not None
                         else "give a study file or --example NAME")
    if example is not None:
        from truckdyn.examples import example_path

        study = example_path(example)
    check_output_dir(store, "--store", create=False)
    ex = make_executor(scheduler, cluster, workers)  # checks the options before any work
    if not dry_run and hasattr(ex, "prepare"):
        ex.prepare()  # the local workers' fork server loads truckdyn while the study is checked
    spec = load_study(study, overrides=None if duration is None else {"duration": duration})
    if dry_run:
        st = Store(store)
        st.check_compatible(spec)
        status = st.status_by_id() if st.manifest() is not None else {}
        have = sum(1 for sc in spec.scenarios() if sc["id"] in status)
        out = {"study": spec.name, "scenarios": spec.count(), "in_store": have,
               "to_run": spec.count() - have, "metrics": spec.metrics,
               "parameters": spec.parameters, "fingerprint": spec.fingerprint}
        print(json.dumps(out) if json_out else "\n".join(f"{k}: {v}" for k, v in out.items()))
        return
    from truckdyn.entry import graceful_interrupts

    with graceful_interrupts():  # Ctrl-C: finish what is held, then say how to resume
        summary = run_study(spec, store, executor=ex, retry_failed=retry_failed,
                            chunk_size=chunk_size, progress=progress)
    if json_out:
        print(json.dumps(summary.to_dict()))
    else:
        print(summary.text())
    if summary.interrupted:
        sys.exit(130)
    if summary.failed and not summary.done:
        print(f"error: all {summary.failed} scenarios run failed (their rows hold the errors: "
              f"truckdyn study summarize {store})", file=sys.stderr)
        sys.exit(1)


@study_app.command("summarize")
def summarize_cmd(
    store: Path = typer.Argument(..., help="A study's result directory."),
    plot: bool = typer.Option(False, "--plot", help="Write PNG plots too."),
    out: Path = typer.Option(None, "--out",
                             help="Directory of the CSV tables and plots (default DIR/summary)."),
    metric: list[str] = typer.Option(None, "--metric",
                                     help="Metric name or glob pattern (repeatable)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Tables of the metrics against the varied inputs and a sensitivity ranking.

    Example: truckdyn study summarize out/scl --plot
    """
    from truckdyn.study.summarize import plot_summary, summarize_store, write_tables

    summary, ok = summarize_store(store, metric or None)
    out_dir = out if out is not None else Path(store) / "summary"
    files = write_tables(summary, out_dir)
    if plot:
        files += plot_summary(summary, ok, out_dir / "plots")
    if json_out:
        d = summary.to_dict()
        d["files"] = [str(f) for f in files]
        print(json.dumps(d))
        return
    _print_summary(summary)
    print(f"tables{' and plots' if plot else ''} in {out_dir}", file=sys.stderr)


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _print_summary(summary) -> None:  # summary: a StudySummary
    from rich.table import Table

    from truckdyn.cli.console import console

    con = console()
    con.print(f"study '{summary.study}': {summary.n_ok} successful scenarios, "
              f"{summary.n_failed} failed, {summary.replicates} road seed(s) per combination; "
              f"store {summary.store}")
    for e, n in summary.errors:
        con.print(f"  failure x{n}: {e}")
    for name, t in summary.tables.items():
        tab = Table(title=f"mean by {name}" + (" (quantile bins)" if name in summary.binned
                                               else ""), title_justify="left")
        tab.add_column("metric")
        for lv in t.index:
            label = f"{float(lv) * 3.6:.4g} km/h" if name == "speed" and name not in \
                summary.binned else _fmt(lv)
            tab.add_column(label, justify="right")
        tab.add_row("count", *[str(int(c)) for c in t["count"]])
        for m in summary.metrics:
            tab.add_row(m, *[_fmt(float(v)) for v in t[m]])
        con.print(tab)
    s = summary.sensitivity
    if s is not None and not s.empty:
        tab = Table(title="sensitivity: inputs by |SRRC| (standardized rank regression "
                          "coefficient; Spearman rho in brackets)", title_justify="left")
        tab.add_column("metric")
        tab.add_column("ranking")
        tab.add_column("R^2 (ranks)", justify="right")
        for m in summary.metrics:
            d = s[s["metric"] == m].sort_values("rank")
            if d.empty:
                continue
            rank = "\n".join(f"{r.input} {r.srrc:+.2f} ({r.spearman:+.2f})"
                             for r in d.itertuples())
            tab.add_row(m, rank, _fmt(float(d["r2"].iloc[0])))
        con.print(tab)
    if summary.categorical:
        con.print("categorical inputs (tables only): " + ", ".join(summary.categorical))


@study_app.command("examples")
def examples_cmd() -> None:
    """List the example studies shipped with truckdyn (run one with --example NAME)."""
    from truckdyn.examples import example_names, example_path
    from truckdyn.study.spec import load_study

    for name in example_names():
        spec = load_study(example_path(name))
        print(f"{name}: {spec.count()} scenarios; {spec.description or spec.name}")


@study_app.command("show-example")
def show_example_cmd(name: str = typer.Argument(..., help="Name of a shipped example.")) -> None:
    """Print a shipped example study (to copy and edit: ... > my_study.toml)."""
    from truckdyn.examples import example_path
    from truckdyn.files import read_text

    print(read_text(example_path(name)), end="")
