"""Quick start: what a command's start-up imports (timings live in benchmarks/, not here).

``truckdyn --help`` must not pay for the numerical stack: building the command tree imports
typer and truckdyn's command modules only; numpy, pint, scipy, xarray, pandas, numba and
matplotlib are imported by the commands that use them, when they run. ``truckdyn simulate
--json`` keeps its run as a :class:`~truckdyn.solve.record.RunRecord` (no xarray, pandas or
dask) and filters with the compiled weighting filter (no scipy.signal, which imports most of
scipy).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

HEAVY = ("numpy", "pint", "scipy", "xarray", "pandas", "numba", "matplotlib", "pydantic")


def test_the_command_tree_imports_no_numerical_library() -> None:
    code = ("import sys, truckdyn.cli; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"importing truckdyn.cli imported {out}"


def test_a_plain_number_converts_without_pint() -> None:
    code = ("import sys; from truckdyn.units import to_si; v = to_si(2.5, 'm', 'x'); "
            "print(v, 'pint' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["2.5", "False"]


# --- import sets of the command paths (structural, not timed: figures in bench_start.py) -------

LAZY = ("scipy.signal", "scipy.optimize", "scipy.stats", "xarray", "pandas", "matplotlib",
        "dask")


def _modules_after(code: str, names: tuple[str, ...]) -> list[str]:
    full = code + f"\nprint(','.join(m for m in {names!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", full], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()
    return [m for m in out[-1].split(",") if m] if out else []


def test_building_the_command_tree_imports_no_scientific_stack() -> None:
    code = ("import sys, typer.main, truckdyn.cli\n"
            "typer.main.get_command(truckdyn.cli.app)  # every group and command, as --help")
    assert _modules_after(code, HEAVY + LAZY) == []


def test_help_imports_no_scientific_stack() -> None:
    code = ("import sys, contextlib, io\n"
            "from truckdyn.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
            "    main(['--help'])")
    assert _modules_after(code, HEAVY + LAZY) == []


def test_simulate_json_imports_neither_xarray_nor_scipy_signal_nor_plotting() -> None:
    code = ("import sys, contextlib, io, json\n"
            "from truckdyn.cli import main\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):\n"
            "    main(['simulate', 'two-axle-planar-seat', '--duration', '8s', '--json'])\n"
            "assert json.loads(buf.getvalue())['metrics']['body']['seat_aw_m_s2'] > 0\n")
    assert _modules_after(code, ("matplotlib", "dask", "xarray", "pandas", "scipy.signal",
                                 "scipy.stats", "truckdyn.report")) == []


def test_pint_is_imported_without_dask_and_converts_the_same(tmp_path) -> None:
    code = ("import sys\n"
            "from truckdyn.units import to_si\n"
            "print(repr(to_si('60 km/h', 'm/s')), repr(to_si('2.5 t', 'kg')), "
            "'dask' in sys.modules)\n"
            "import dask.base  # still importable afterwards\n"
            "print('dask' in sys.modules)")
    env = {**os.environ, "TRUCKDYN_CACHE_DIR": str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env=env).stdout.split() for _ in range(2)]
    assert runs[0] == runs[1]
    assert not (tmp_path / "pint").exists()  # no pickle of pint's definitions is kept
    assert runs[0] == [repr(60 / 3.6), repr(2500.0), "False", "True"]


# --- the lazy packages: every public name still there ----------------------------------------


def test_road_and_structure_packages_give_every_public_name() -> None:
    import importlib

    import truckdyn.road as road
    import truckdyn.structure as structure

    for pkg in (road, structure):
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            assert getattr(obj, "__name__", name) == name or not callable(obj), (pkg, name)
            assert name in dir(pkg)
    importlib.import_module("truckdyn.road.analysis")  # imports truckdyn.road.iri itself
    from truckdyn.road import iri

    assert callable(iri) and iri.__module__ == "truckdyn.road.iri"  # the function, not the module
    import pytest

    with pytest.raises(AttributeError):
        road.not_a_name  # noqa: B018


def test_the_engine_imports_no_structure_builder_or_road_analysis() -> None:
    code = "import sys, truckdyn.solve.simulate, truckdyn.road.for_run"
    assert _modules_after(code, ("truckdyn.structure.beam", "truckdyn.structure.plate",
                                 "truckdyn.structure.schema", "truckdyn.road.analysis",
                                 "scipy.linalg", "xarray")) == []


# --- the run record is the dataset without xarray ----------------------------------------------


def test_run_record_holds_what_the_dataset_holds_and_gives_the_same_metrics() -> None:
    from truckdyn.road.for_run import road_for_model
    from truckdyn.solve.record import RunRecord
    from truckdyn.solve.simulate import simulate
    from truckdyn.solve.summary import run_metrics
    from truckdyn.vehicle.library import load_vehicle

    for name in ("two-axle-planar-seat", "truck-trailer-planar", "two-axle-spatial"):
        model = load_vehicle(name)
        road = road_for_model(model, "C", 15.0 * 6.0, 3)
        ds = simulate(model, road, 15.0, duration=6.0, dt=0.002, seed=3)
        rec = simulate(model, road, 15.0, duration=6.0, dt=0.002, seed=3, as_record=True)
        assert isinstance(rec, RunRecord)
        assert rec.to_dataset().identical(ds), name
        assert set(rec) == set(ds.data_vars) and set(rec.coords) == set(ds.coords)
        for v in ds.variables:
            assert np.array_equal(np.asarray(rec[v].values), np.asarray(ds[v].values)), (name, v)
        assert json.dumps(run_metrics(rec)) == json.dumps(run_metrics(ds)), name


def test_datasets_of_a_vehicle_share_its_label_indexes() -> None:
    # the indexes of the labelled dimensions are built once per vehicle: the same as xarray's
    # default ones, shared by every run's dataset, and the time index is each run's own
    import xarray as xr

    from truckdyn.road.for_run import road_for_model
    from truckdyn.solve.simulate import simulate
    from truckdyn.vehicle.library import load_vehicle

    model = load_vehicle("two-axle-spatial")
    road = road_for_model(model, "C", 15.0 * 4.0, 3)
    a = simulate(model, road, 15.0, duration=2.0, dt=0.002)
    b = simulate(model, road, 15.0, duration=4.0, dt=0.002)
    rec = simulate(model, road, 15.0, duration=2.0, dt=0.002, as_record=True)
    plain = xr.Dataset(data_vars={k: v.as_tuple() for k, v in rec.data_vars.items()},
                       coords={k: v.as_tuple() for k, v in rec.coords.items()},
                       attrs=rec.attrs)
    assert a.identical(plain)
    for dim in ("dof", "element", "contact", "tire"):
        assert a.indexes[dim].equals(plain.indexes[dim]), dim
        assert a.indexes[dim].dtype == plain.indexes[dim].dtype, dim
        assert a.xindexes[dim] is b.xindexes[dim], dim
    assert a.sizes["time"] != b.sizes["time"] and a.xindexes["time"] is not b.xindexes["time"]
    tyre = str(a.tire.values[1])
    assert float(a.tire_force.sel(tire=tyre).isel(time=0)) == float(a.tire_force[0, 1])
