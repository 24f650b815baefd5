"""The damper CLI end to end (subprocess): rig -> fit --json -> params.toml, bad input, demo."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from truckdyn.components.dampers import BesingerDamper, damper_from_toml


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "truckdyn", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_rig_fit_json_and_params_toml(tmp_path: Path) -> None:
    r = _run("rig", "damper", "--freqs", "1,2.5", "--amps", "10mm,20mm", "--random",
             "--noise", "0.01", "--seed", "3", "--out", "rig.csv", "--plot", "loops.png",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "rig.csv").exists() and (tmp_path / "loops.png").stat().st_size > 1000
    r = _run("fit", "damper", "rig.csv", "--model", "besinger", "--json", "--out",
             "params.toml", "--plot", "fit.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)  # exactly one JSON object on stdout
    assert {"model", "params", "stderr", "nrmse", "tests"} <= set(doc)
    assert doc["model"] == "besinger"
    assert set(doc["params"]) == {"Cc", "Ce", "Cb", "vlim", "alpha", "k1", "k2"}
    assert len(doc["tests"]) == 5 and doc["nrmse"] < 0.03
    assert set(doc["baselines"]) == {"linear", "bilinear"}
    assert doc["identifiability"]["parameters"]["k1"]["identifiable"] is True
    dmp = damper_from_toml(tmp_path / "params.toml")
    assert isinstance(dmp, BesingerDamper)
    assert dmp.Ce == pytest.approx(doc["params"]["Ce"])
    # the fitted file drives the rig again
    r = _run("rig", "damper", "params.toml", "--freqs", "1", "--amps", "5mm", "--qct545",
             "--no-velocity", "--out", "again.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "velocity" not in (tmp_path / "again.csv").read_text().splitlines()[0]
    r = _run("fit", "damper", "again.csv", "--model", "linear", cwd=tmp_path)
    assert r.returncode == 0 and "linear fit" in r.stdout


@pytest.mark.parametrize("args,text", [
    (["fit", "damper", "missing.csv"], "missing.csv: file not found"),
    (["fit", "damper", "bad.csv"], "bad.csv, column 'force', row 2: not a number"),
    (["fit", "damper", "good.csv", "--model", "spline"], "unknown damper model 'spline'"),
    (["rig", "damper", "--amps", "5,10", "--out", "x.csv"], "--amps: amplitude 5 m"),
    (["rig", "damper", "model.toml", "--out", "x.csv"], "model.toml: Cc: missing"),
    (["rig", "damper", "nomodel.toml", "--out", "x.csv"], "nomodel.toml: file not found"),
])
def test_bad_input_one_line_exit_2(tmp_path: Path, args: list[str], text: str) -> None:
    (tmp_path / "bad.csv").write_text("test,time [s],displacement [m],force [N]\n"
                                      + "a,0,0.001,1\na,0.01,0.002,oops\n" * 15)
    (tmp_path / "good.csv").write_text("test,time [s],displacement [m],force [N]\n"
                                       + "".join(f"a,{i * 0.01},{0.01 * (i % 7)},{i}\n"
                                                 for i in range(40)))
    (tmp_path / "model.toml").write_text('model = "besinger"\nCe = 1.0\n')
    r = _run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and text in lines[0], r.stderr
    assert r.stdout == ""


def test_demo_writes_its_files(tmp_path: Path) -> None:
    # the reduced grid: the full demo is timed in BENCHMARKS.md, tests/test_demo.py checks it
    r = _run("demo", "--quick", "--out", "d", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["d"]  # nothing outside --out
    assert "[1/6] dampers" in r.stderr and "demo finished" in r.stderr  # progress on stderr
    assert "Files written in d" in r.stdout and "report.html" in r.stdout
    out = tmp_path / "d"
    for name in ("damper_rig.csv", "damper_besinger.toml", "damper_bilinear.toml",
                 "damper_linear.toml", "damper_fits.json", "damper_loops_by_frequency.png",
                 "damper_loops_by_amplitude.png", "damper_random.png", "damper_C_of_v.png"):
        assert (out / name).stat().st_size > 100, name
    fits = json.loads((out / "damper_fits.json").read_text())
    assert fits["besinger"]["nrmse"] < fits["bilinear"]["nrmse"] < fits["linear"]["nrmse"]
    assert "Besinger" in r.stdout


def test_fit_of_table_damper_data_reports_k1_not_identifiable(tmp_path: Path) -> None:
    (tmp_path / "table.toml").write_text(
        'model = "table"\nvelocities = [-0.6, -0.3, -0.1, -0.03, 0.03, 0.1, 0.3, 0.6]\n'
        "forces = [-2700.0, -1900.0, -1000.0, -450.0, 1200.0, 3000.0, 6000.0, 8000.0]\n")
    r = _run("rig", "damper", "table.toml", "--freqs", "1,2.5", "--amps", "10mm,20mm",
             "--noise", "0.01", "--seed", "2", "--out", "rig.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _run("fit", "damper", "rig.csv", "--json", "--out", "fit.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    k1 = json.loads(r.stdout)["identifiability"]["parameters"]["k1"]
    assert k1["identifiable"] is False and "rigid series spring" in k1["reason"]
    assert damper_from_toml(tmp_path / "fit.toml").model == "table"  # the limit model
    r = _run("fit", "damper", "rig.csv", cwd=tmp_path)
    assert r.returncode == 0 and "identifiable" in r.stdout and "no: data" in r.stdout


def test_fit_cross_validate_reports_every_model_both_ways(tmp_path: Path) -> None:
    r = _run("rig", "damper", "--freqs", "1,2.5", "--amps", "10mm,20mm", "--random",
             "--noise", "0.01", "--seed", "3", "--out", "rig.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _run("fit", "damper", "rig.csv", "--cross-validate", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    cv = json.loads(r.stdout)["cross_validation"]
    assert len(cv["rows"]) == 6 and cv["best"] == "besinger"  # Besinger-made data
    r = _run("fit", "damper", "rig.csv", "--cross-validate", "--quiet", cwd=tmp_path)
    assert r.returncode == 0 and "model-form check" in r.stdout
    (tmp_path / "sines.csv").write_text(
        "\n".join(line for line in (tmp_path / "rig.csv").read_text().splitlines()
                  if "random" not in line) + "\n")
    r = _run("fit", "damper", "sines.csv", "--cross-validate", cwd=tmp_path)
    assert r.returncode == 2 and "cross-validation needs sine tests and at least one" \
        in r.stderr


def test_mr_rig_fit_out_toml_round_trip(tmp_path: Path) -> None:
    from truckdyn.components.controlled import MRBingham

    (tmp_path / "mr.toml").write_text('model = "mr-bingham"\nc0 = "2 kN*s/m"\nfy = "300 N"\n'
                                      'c0_i = 4000.0\nfy_i = 2500.0\ni_max = "2 A"\n')
    r = _run("rig", "damper", "mr.toml", "--currents", "0,1A,2000mA", "--freqs", "1,2",
             "--amps", "10mm,20mm", "--noise", "0.01", "--seed", "5", "--out", "rig.csv",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "current [A]" in (tmp_path / "rig.csv").read_text().splitlines()[0]
    r = _run("fit", "damper", "rig.csv", "--model", "mr-bingham", "--json", "--out",
             "fit.toml", "--plot", "fit.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["model"] == "mr-bingham" and len(doc["tests"]) == 12
    flags = doc["identifiability"]["parameters"]
    assert all(flags[k]["identifiable"] is True for k in ("c0", "fy", "c0_i", "fy_i", "v0"))
    assert (tmp_path / "fit.png").stat().st_size > 1000
    el = damper_from_toml(tmp_path / "fit.toml")
    assert isinstance(el, MRBingham)
    p = doc["params"]
    for v in (-0.3, -0.004, 0.002, 0.25):
        for i in (0.0, 0.7, 2.0):
            want = ((p["c0"] + p["c0_i"] * i) * v
                    + (p["fy"] + p["fy_i"] * i) * float(np.tanh(v / p["v0"])))
            assert float(el.force_at(v, i)) == pytest.approx(want, rel=1e-12)
    # the truth the rig used is recovered (1 % noise: well within 1 %)
    assert p["c0_i"] == pytest.approx(4000.0, rel=0.01) and p["fy"] == pytest.approx(300.0,
                                                                                    rel=0.01)
    # a table on stdout, with the current of each test
    r = _run("fit", "damper", "rig.csv", "--model", "mr-bingham", "--quiet", cwd=tmp_path)
    assert r.returncode == 0 and "mr-bingham fit" in r.stdout and "current (A)" in r.stdout


def test_mr_fit_files_per_current_and_bad_input(tmp_path: Path) -> None:
    from truckdyn.components.controlled import MRBingham
    from truckdyn.rig import current_matrix_test, write_damper_csv

    d = current_matrix_test(MRBingham(c0=2e3, fy=300.0, c0_i=4e3, fy_i=2500.0), (0.0, 2.0),
                            (1.0,), (0.01,), noise=0.01, seed=2)
    for t in d:
        write_damper_csv([dataclasses.replace(t, current=math.nan)],
                         tmp_path / f"i{t.current:g}.csv")
    r = _run("fit", "damper", "i0.csv", "i2.csv", "--current", "0,2A", "--model",
             "mr-bingham", "--json", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["currents"] == [0.0, 2.0]
    for args, text in (
            (["i0.csv", "i2.csv", "--model", "mr-bingham"],
             "i0.csv, column 'current': missing"),
            (["i0.csv", "i2.csv", "--current", "1", "--model", "mr-bingham"],
             "--current: 1 value(s) for 2 file(s)"),
            (["i0.csv", "--current", "1", "--model", "mr-bouc-wen"],
             "all tests at 1 A"),
            (["i0.csv", "i2.csv", "--current", "0,-1", "--model", "mr-bingham"],
             "--current"),
            (["i0.csv", "i2.csv", "--current", "0,2", "--model", "mr-bingham",
              "--cross-validate"], "--cross-validate")):
        r = _run("fit", "damper", *args, cwd=tmp_path)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not
                 ln.startswith("stage")]
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert text in lines[-1], r.stderr
