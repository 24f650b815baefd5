"""CLI commands ``truckdyn rig air-spring`` and ``truckdyn fit air-spring``.

Thin layers over :mod:`truckdyn.rig.air_spring` and
:func:`truckdyn.identify.air_spring.fit_air_spring`. Results go to stdout (a table, or with
``--json`` exactly one JSON object); progress lines and warnings go to stderr. Bad input raises
:class:`~truckdyn.errors.InputError`, which :mod:`truckdyn.cli` prints as one line with exit
status 2; a fit that does not converge prints its result, then an error line, and exits with
status 2 (``--out`` is then not written).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from truckdyn.cli.app import fit_app, rig_app
from truckdyn.errors import InputError
from truckdyn.units import parse_list, plain, to_si


def _err(text: str) -> None:
    print(text, file=sys.stderr)


def load_air_spring(path: Path | None) -> object:
    """The air spring of a TOML file (``model = "air"`` + parameters, or a ``[spring]`` table),
    or the representative truck rear-axle spring when ``path`` is ``None``."""
    from truckdyn.components.air_spring import DEFAULT_AIR_SPRING, AirSpring
    from truckdyn.components.registry import component_from_toml

    if path is None:
        return DEFAULT_AIR_SPRING
    sp = component_from_toml(path, "spring")
    if not isinstance(sp, AirSpring):
        raise InputError(f"{path}: model: expected an air spring (model = \"air\"), got "
                         f"{getattr(sp, 'model', type(sp).__name__)!r}")
    return sp


def parse_fixed(items: list[str] | None) -> dict[str, float]:
    """``KEY=VALUE`` pairs (``volume=20l``, ``pressure=6bar``) in the parameter's SI unit."""
    from truckdyn.components import registry

    spec = registry.get("spring", "air")
    out: dict[str, float] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key or not value.strip():
            raise InputError(f"--fix: expected KEY=VALUE, got {item!r}")
        try:
            unit = spec.param(key).unit
        except KeyError:
            known = ", ".join(p.name for p in spec.params)
            raise InputError(f"--fix: {key}: not a parameter of the air spring (known: "
                             f"{known})") from None
        out[key] = to_si(value.strip(), unit, f"--fix {key}")
    return out


@rig_app.command("air-spring")
def rig_air_spring(
    model_file: Path | None = typer.Argument(
        None, help="Air-spring TOML (model = \"air\" + parameters, e.g. from 'fit air-spring "
        "--out'); default: a representative truck rear-axle air spring."),
    out: Path = typer.Option(..., "--out", help="Output CSV: test, time, displacement "
                             "(extension from ride height), force (tension positive), pressure "
                             "(gauge), frequency, amplitude."),
    freqs: str = typer.Option("0.2,0.5,1,2,5", "--freqs",
                              help="Sine frequencies, e.g. 0.5Hz,2Hz. " + plain("Hz")),
    amps: str = typer.Option("10mm,25mm", "--amps",
                             help="Sine amplitudes about ride height. " + plain("m")),
    cycles: int = typer.Option(4, "--cycles", help="Periods per sine test."),
    fs: str | None = typer.Option(None, "--fs", help="Sample rate (default: 100 samples per "
                                  "period, at least 50 Hz). " + plain("Hz")),
    stroke: str | None = typer.Option(None, "--stroke", help="Add a slow triangular stroke of "
                                      "this amplitude (e.g. 50mm). " + plain("m")),
    stroke_speed: str = typer.Option("5 mm/s", "--stroke-speed",
                                     help="Speed of the stroke. " + plain("m/s")),
    noise: float = typer.Option(0.0, "--noise", help="Noise on force and pressure, fraction of "
                                "each channel's standard deviation in the test (e.g. 0.01)."),
    seed: int | None = typer.Option(None, "--seed", help="Random seed of the noise."),
    pressure: bool = typer.Option(True, "--pressure/--no-pressure",
                                  help="Record the bellows pressure."),
) -> None:
    """Synthetic air-spring bench tests (sine matrix about ride height, optional slow stroke).

    Example: truckdyn rig air-spring --freqs 0.5,2 --amps 10mm,25mm --out air.csv
    """
    from truckdyn.cli.console import check_number
    from truckdyn.files import check_output_file
    from truckdyn.rig.air_spring import air_spring_tests, write_air_spring_csv

    check_output_file(out, "--out")
    check_number(noise, "--noise", minimum=0.0)
    check_number(cycles, "--cycles", minimum=1)
    spring = load_air_spring(model_file)
    f_list = parse_list(freqs, "Hz", "--freqs")
    a_list = parse_list(amps, "m", "--amps")
    for f in f_list:
        if not f > 0.0:
            raise InputError(f"--freqs: frequency {f:g} Hz must be > 0")
    for a in a_list:
        if not a > 0.0:
            raise InputError(f"--amps: amplitude {a:g} m must be > 0")
    data = air_spring_tests(
        spring, f_list, a_list, cycles=cycles,  # type: ignore[arg-type]
        fs=None if fs is None else to_si(fs, "Hz", "--fs", positive=True),
        stroke=None if stroke is None else to_si(stroke, "m", "--stroke", positive=True),
        stroke_speed=to_si(stroke_speed, "m/s", "--stroke-speed", positive=True), noise=noise,
        seed=seed,
        pressure=pressure)
    write_air_spring_csv(data, out)
    n = sum(t.n for t in data)
    _err(f"wrote {out}: {len(data)} tests, {n} samples; air spring carrying "
         f"{spring.ride_load / 1e3:.4g} kN at {spring.ride_pressure / 1e5:.4g} bar gauge"  # type: ignore
         " at ride height")


@fit_app.command("air-spring")
def fit_air_spring_cmd(
    data_files: list[Path] = typer.Argument(
        ..., help="Air-spring test CSV(s) (as written by 'rig air-spring'); several are fitted "
        "together."),
    reservoir: str = typer.Option("none", "--reservoir",
                                  help="Reservoir connection to identify: none | orifice | "
                                  "pipe | orifice+pipe."),
    fix: list[str] | None = typer.Option(
        None, "--fix", help="Hold a parameter at a value, KEY=VALUE with units (e.g. "
        "pressure=6.2bar, pipe_length=1.5m); repeatable."),
    skip: str = typer.Option("0 s", "--skip", help="Time at the start of each record left out "
                             "of the fit (records that do not start at rest). " + plain("s")),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    out: Path | None = typer.Option(None, "--out", help="Write the fitted spring (TOML, a "
                                    "component table a vehicle can include)."),
    max_nfev: int | None = typer.Option(None, "--max-nfev",
                                        help="Most model evaluations per pass."),
) -> None:
    """Identify an air spring (area, gradient, volume, charge, index, reservoir) from rig data.

    Example: truckdyn fit air-spring air.csv --reservoir none --out air_spring.toml
    """
    from truckdyn.files import check_output_file
    from truckdyn.identify.air_spring import RESERVOIRS, fit_air_spring, write_fit_toml
    from truckdyn.rig.air_spring import read_air_spring_csv

    if reservoir not in RESERVOIRS:
        raise InputError(f"--reservoir: unknown connection {reservoir!r} (known: "
                         f"{', '.join(RESERVOIRS)})")
    if max_nfev is not None and max_nfev < 1:
        raise InputError(f"--max-nfev: must be at least 1, got {max_nfev}")
    if out is not None:
        check_output_file(out, "--out")
    fixed = parse_fixed(fix)
    data = [read_air_spring_csv(p) for p in data_files]
    res = fit_air_spring(data, reservoir=reservoir, fixed=fixed,
                         skip=to_si(skip, "s", "--skip", nonnegative=True), max_nfev=max_nfev)
    if as_json:
        print(json.dumps(res.to_json(), indent=2))
    else:
        _print_table(res)
    for w in res.warnings:
        _err(f"warning: {w}")
    names = ", ".join(str(p) for p in data_files)
    if out is not None:
        if res.success:
            write_fit_toml(res, out, source=names)
            _err(f"wrote {out}")
        else:
            _err(f"not writing {out}: the fit did not converge")
    if not res.success:
        _err(f"error: {names}: {res.message}")
        raise typer.Exit(code=2)


def _print_table(res: object) -> None:
    from rich.table import Table

    from truckdyn.cli.console import console

    con = console()
    limit = res.extra.get("limit")  # type: ignore[attr-defined]
    tab = Table(title=f"air-spring fit, force NRMSE {res.nrmse:.2%} "  # type: ignore
                "(SI; pressures gauge)", caption=f"limit model: {limit}" if limit else None)
    tab.add_column("parameter")
    tab.add_column("value", justify="right")
    tab.add_column("std. error", justify="right")
    tab.add_column("identifiable")
    fitted = set(res.extra.get("fitted", []))  # type: ignore[attr-defined]
    ident = res.identifiability  # type: ignore[attr-defined]
    flags = ident.flags if ident is not None else {}
    for k, v in res.params.items():  # type: ignore[attr-defined]
        se = f"{res.stderr[k]:.3g}" if k in fitted else "fixed"  # type: ignore[attr-defined]
        f = flags.get(k)
        tab.add_row(k, f"{v:.6g}", se,
                    "" if f is None else "yes" if f.identifiable else f"no: {f.reason}")
    con.print(tab)
    tt = Table(title="per test")
    tt.add_column("test")
    tt.add_column("samples", justify="right")
    tt.add_column("force NRMSE", justify="right")
    tt.add_column("pressure NRMSE", justify="right")
    for t in res.tests:  # type: ignore[attr-defined]
        pn = f"{t['pressure_nrmse']:.2%}" if "pressure_nrmse" in t else "-"
        tt.add_row(str(t["name"]), str(t["n"]), f"{t.get('nrmse', float('nan')):.2%}", pn)
    con.print(tt)
