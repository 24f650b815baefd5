"""CLI: ``truckdyn identify vehicle`` and ``truckdyn identify road`` on twin-experiment data
(see tests/test_inservice.py: a changed vehicle simulated on a class C road, stated noise)."""

from __future__ import annotations

import json

import pytest

from tests.helpers_cli import run
from tests.test_inservice import CHANGES, N_SIGMA, _twin
from truckdyn.identify.measurements import write_measurements
from truckdyn.solve.export import save_run

VEHICLE = "two-axle-planar-linear"


@pytest.fixture(scope="module")
def csv_data(tmp_path_factory):
    _, truth, tv, _, meas = _twin(VEHICLE, duration=60.0)
    p = tmp_path_factory.mktemp("identify") / "measured.csv"
    write_measurements(p, meas, truth)
    return p, tv


def test_identify_vehicle_csv(capsys, csv_data, tmp_path):
    path, tv = csv_data
    out, plot = tmp_path / "fit.json", tmp_path / "fit.png"
    html = tmp_path / "fit.html"
    code, stdout, err = run(capsys, "identify", "vehicle", VEHICLE, str(path), "--json",
                            "--out", str(out), "--plot", str(plot), "--report", str(html))
    assert code == 0, err
    page = html.read_text(encoding="utf-8")
    assert "Suspension parameters" in page and "data:image/png;base64," in page
    assert "k:rear" in page
    d = json.loads(stdout)
    assert json.loads(out.read_text()) == d
    assert plot.stat().st_size > 10_000
    for p in d["parameters"]:
        assert p["identifiable"] is True
        assert abs(p["value"] - tv[p["name"]]) < N_SIGMA * p["std"]
    assert {p["name"] for p in d["parameters"]} == set(CHANGES)
    # the table form
    code, stdout, _ = run(capsys, "identify", "vehicle", VEHICLE, str(path))
    assert code == 0 and "k:front" in stdout and "chi2/dof" in stdout


def test_identify_road_with_identified_parameters(capsys, csv_data, tmp_path):
    path, _ = csv_data
    fit = tmp_path / "fit.json"
    assert run(capsys, "identify", "vehicle", VEHICLE, str(path), "--out", str(fit))[0] == 0
    prof, plot = tmp_path / "road.csv", tmp_path / "road.png"
    code, stdout, err = run(capsys, "identify", "road", VEHICLE, str(path), "--identified",
                            str(fit), "--noise", "accel:over_front=0.05m/s^2", "--out",
                            str(prof), "--plot", str(plot), "--json", "--report",
                            str(tmp_path / "road.html"))
    assert code == 0, err
    page = (tmp_path / "road.html").read_text(encoding="utf-8")
    assert "Road under the wheels" in page and "class C" in page
    d = json.loads(stdout)
    assert d["iso_class"] == "C"
    assert d["noise"]["accel:over_front"] == pytest.approx(0.05)
    from truckdyn.road import read_profile

    assert read_profile(prof).n > 1000
    assert plot.stat().st_size > 10_000


def test_identify_from_run_netcdf(capsys, tmp_path):
    from truckdyn.road.for_run import road_for_model
    from truckdyn.solve.simulate import simulate
    from truckdyn.vehicle.library import load_vehicle

    m = load_vehicle("quarter-truck")
    ds = simulate(m, road_for_model(m, "C", 800.0, 2), 16.0, duration=40.0, dt=1e-3)
    nc = tmp_path / "run.nc"
    save_run(ds, nc)
    code, stdout, err = run(capsys, "identify", "vehicle", "quarter-truck", str(nc), "--tires",
                            "--segment", "4s", "--json")
    assert code == 0, err
    d = json.loads(stdout)
    by = {p["name"]: p for p in d["parameters"]}
    assert by["k_tire:front"]["identifiable"] is False
    assert "do not depend" in by["k_tire:front"]["reason"]
    code, stdout, err = run(capsys, "identify", "road", "quarter-truck", str(nc), "--json")
    assert code == 0, err


@pytest.mark.parametrize("args, words", [
    (["vehicle", VEHICLE, "missing.csv"], "not found"),
    (["vehicle", VEHICLE, "{csv}", "--band", "1,2,3"], "--band"),
    (["vehicle", VEHICLE, "{csv}", "--parameters", "k:middle"], "k:middle"),
    (["vehicle", VEHICLE, "{csv}", "--out", "x.txt"], "--out"),
    (["vehicle", VEHICLE, "{csv}", "--columns", "accel:cg"], "--columns"),
    (["road", VEHICLE, "{csv}", "--noise", "accel:cg"], "--noise"),
    (["road", VEHICLE, "{csv}", "--noise", "accel:cg=0.1"], "not a measured signal"),
    (["road", VEHICLE, "{csv}", "--identified", "{csv}"], "--identified"),
    (["road", VEHICLE, "{csv}", "--gd", "-1"], "--gd"),
])
def test_bad_input_one_line_exit_2(capsys, csv_data, args, words):
    path, _ = csv_data
    argv = ["identify"] + [a.replace("{csv}", str(path)) for a in args]
    code, _, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and words in lines[0], err


def test_help_states_units_and_example(capsys):
    import re

    for cmd in (["identify", "vehicle"], ["identify", "road"]):
        code, out, _ = run(capsys, *cmd, "--help")
        assert code == 0
        text = " ".join(re.sub(r"[│╭╮╰╯─]", " ", out).split())
        tail = text.split(" --speed ", 1)[1][:400]
        assert "plain number is in m/s" in tail
        assert "Example:" in text


def test_output_into_a_folder_refused_before_work(capsys, csv_data, tmp_path):
    path, _ = csv_data
    folder = tmp_path / "a_folder"
    folder.mkdir()
    for cmd, opt in ((["identify", "vehicle"], "--out"), (["identify", "road"], "--out"),
                     (["identify", "road"], "--report")):
        code, _, err = run(capsys, *cmd, VEHICLE, str(path), opt, str(folder))
        assert code == 2 and opt in err and "folder" in err and len(err.strip().splitlines()) == 1
    assert list(folder.iterdir()) == []
