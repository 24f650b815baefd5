"""``truckdyn rig air-spring`` and ``truckdyn fit air-spring``: files, JSON, errors, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.helpers_cli import run
from truckdyn.components import registry
from truckdyn.components.air_spring import DEFAULT_AIR_SPRING
from truckdyn.rig.air_spring import read_air_spring_csv


@pytest.fixture(scope="module")
def rig_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from truckdyn.rig.air_spring import air_spring_tests, write_air_spring_csv

    path = tmp_path_factory.mktemp("air") / "bag.csv"
    data = air_spring_tests(DEFAULT_AIR_SPRING, (0.5, 2.0, 5.0), (0.01, 0.03), cycles=3,
                            stroke=0.05, noise=0.01, seed=1)
    write_air_spring_csv(data, path)
    return path


def test_rig_writes_the_test_matrix(capsys, tmp_path) -> None:
    out = tmp_path / "rig.csv"
    code, stdout, stderr = run(capsys, "rig", "air-spring", "--out", str(out), "--freqs",
                               "0.5,2", "--amps", "10mm", "--stroke", "40mm", "--noise",
                               "0.01", "--seed", "2")
    assert code == 0, stderr
    assert stdout == "" and f"wrote {out}: 3 tests" in stderr
    data = read_air_spring_csv(out)
    assert [t.frequency for t in data] == [0.5, 2.0, 0.0]
    assert data.has_pressure
    code, _, stderr = run(capsys, "rig", "air-spring", "--out", str(out), "--no-pressure",
                          "--freqs", "1", "--amps", "5mm")
    assert code == 0 and not read_air_spring_csv(out).has_pressure


def test_fit_json_and_component_file(capsys, tmp_path, rig_csv) -> None:
    out = tmp_path / "fitted.toml"
    code, stdout, stderr = run(capsys, "fit", "air-spring", str(rig_csv), "--json", "--out",
                               str(out))
    assert code == 0, stderr
    doc = json.loads(stdout)  # exactly one JSON object
    assert doc["model"] == "air" and doc["success"]
    assert doc["params"]["area"] == pytest.approx(DEFAULT_AIR_SPRING.area, rel=1e-3)
    assert set(doc["stderr"]) == {"area", "area_gradient", "volume", "pressure",
                                  "polytropic_index"}
    sp = registry.component_from_toml(out, "spring")
    assert sp.model == "air" and sp.volume == pytest.approx(DEFAULT_AIR_SPRING.volume, rel=0.02)
    # the rig reads the fitted file back as its model
    again = tmp_path / "again.csv"
    code, _, stderr = run(capsys, "rig", "air-spring", str(out), "--out", str(again),
                          "--freqs", "1", "--amps", "5mm")
    assert code == 0, stderr


def test_fit_table_and_fixed_values(capsys, rig_csv) -> None:
    code, stdout, stderr = run(capsys, "fit", "air-spring", str(rig_csv), "--fix",
                               "volume=20l", "--fix", "pressure=6.2bar")
    assert code == 0, stderr
    assert "polytropic_index" in stdout and "fixed" in stdout


@pytest.mark.parametrize("args, message", [
    (["--reservoir", "tank"], "error: --reservoir: unknown connection 'tank'"),
    (["--fix", "colour=3"], "error: --fix: colour: not a parameter of the air spring"),
    (["--fix", "volume"], "error: --fix: expected KEY=VALUE"),
    (["--fix", "volume=3 kg"], "error: --fix volume: "),
])
def test_fit_bad_options(capsys, rig_csv, args, message) -> None:
    code, _, stderr = run(capsys, "fit", "air-spring", str(rig_csv), *args)
    assert code == 2
    assert stderr.startswith(message) and len(stderr.strip().splitlines()) == 1


def test_pressure_below_atmospheric_is_one_line_naming_file_and_key(capsys, tmp_path) -> None:
    model = tmp_path / "bag.toml"
    model.write_text('model = "air"\narea = "450 cm**2"\nvolume = "20 l"\n'
                     'pressure = "-0.4 bar"\n')
    code, stdout, stderr = run(capsys, "rig", "air-spring", str(model), "--out",
                               str(tmp_path / "x.csv"))
    assert code == 2 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"error: {model}: pressure: ")
    assert "below" in lines[0] or "above atmospheric" in lines[0]
    model.write_text('model = "air"\narea = "450 cm**2"\nvolume = "20 l"\nload = "-3 kN"\n')
    code, _, stderr = run(capsys, "rig", "air-spring", str(model), "--out",
                          str(tmp_path / "x.csv"))
    assert code == 2 and stderr.startswith(f"error: {model}: load: ")
    # a measured gauge pressure below atmospheric in a test file
    csv = tmp_path / "bad.csv"
    rows = ["test,time [s],displacement [m],force [N],pressure [bar]"]
    rows += [f"a,{0.01 * i},{0.001 * i},-3000,{-0.2 if i == 7 else 0.6}" for i in range(30)]
    csv.write_text("\n".join(rows) + "\n")
    code, _, stderr = run(capsys, "fit", "air-spring", str(csv))
    assert code == 2
    assert stderr.strip() == (f"error: {csv}, test 'a', column 'pressure', row 8: gauge pressure "
                              "-20000 Pa is below atmospheric")


def test_rig_rejects_a_non_air_model(capsys, tmp_path) -> None:
    model = tmp_path / "leaf.toml"
    model.write_text('model = "linear"\nk = 3e5\n')
    code, _, stderr = run(capsys, "rig", "air-spring", str(model), "--out",
                          str(tmp_path / "x.csv"))
    assert code == 2 and "expected an air spring" in stderr


def test_fit_of_a_reservoir_to_a_closed_spring_shows_the_fall_back(capsys, tmp_path,
                                                                   rig_csv) -> None:
    out = tmp_path / "fitted.toml"
    code, stdout, stderr = run(capsys, "fit", "air-spring", str(rig_csv), "--reservoir",
                               "orifice", "--json", "--out", str(out))
    assert code == 0, stderr
    doc = json.loads(stdout)
    flag = doc["identifiability"]["parameters"]["orifice_diameter"]
    assert flag["identifiable"] is False and "data consistent with" in flag["reason"]
    assert doc["reservoir"] == "none" and doc["requested_reservoir"] == "orifice"
    assert "falls back to the closed spring" in doc["limit"]
    sp = registry.component_from_toml(out, "spring")
    assert sp.model == "air" and not sp.has_reservoir
    assert "warning: reservoir 'orifice' not needed" in stderr
