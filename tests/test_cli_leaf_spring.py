"""``truckdyn rig leaf-spring`` and ``truckdyn fit leaf-spring``: outputs, JSON, files, errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from truckdyn.cli import main
from truckdyn.components.springs import DEFAULT_LEAF_SPRING, spring_from_toml
from truckdyn.identify.leaf_spring import FANCHER_PARAMS
from truckdyn.rig.leaf_spring import LeafSpringTest

ROOT = Path(__file__).resolve().parents[1]


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    cap = capsys.readouterr()
    return int(exc.value.code or 0), cap.out, cap.err


@pytest.fixture(scope="module")
def noisy_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ls") / "test.csv"
    from truckdyn.rig.leaf_spring import stepwise_test

    stepwise_test(DEFAULT_LEAF_SPRING, cycles=2, noise=0.02, seed=11).write_csv(path)
    return path


def test_rig_writes_the_test_csv(capsys, tmp_path) -> None:
    out = tmp_path / "step.csv"
    code, stdout, stderr = run(capsys, "rig", "leaf-spring", "--out", str(out), "--steps", "4",
                               "--max-load", "60 kN", "--noise", "0.02", "--seed", "3")
    assert code == 0 and stdout == ""
    assert "wrote" in stderr and "stepwise" in stderr
    data = LeafSpringTest.read_csv(out)
    assert len(data) > 500
    assert max(data.force) == pytest.approx(60e3, rel=0.1)
    assert out.read_text().splitlines()[0] == "time [s],deflection [m],force [N]"


def test_rig_with_a_model_file_sine_and_preload_plot(capsys, tmp_path) -> None:
    model = tmp_path / "spring.toml"
    model.write_text('model = "fancher"\nk_upper = "800 N/mm"\nf_upper = "4 kN"\n'
                     'k_lower = "700 N/mm"\nf_lower = "-3 kN"\nbeta = "5 mm"\n')
    out = tmp_path / "sine.csv"
    code, _, stderr = run(capsys, "rig", "leaf-spring", str(model), "--test", "sine",
                          "--amps", "4mm,8mm", "--mean", "40 mm", "--out", str(out))
    assert code == 0, stderr
    data = LeafSpringTest.read_csv(out)
    assert max(data.deflection) == pytest.approx(0.048)
    png = tmp_path / "pre.png"
    code, _, stderr = run(capsys, "rig", "leaf-spring", "--test", "preload", "--amplitude",
                          "1.5 mm", "--cycles", "4", "--out", str(tmp_path / "pre.csv"),
                          "--plot", str(png))
    assert code == 0, stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fit_json_is_one_object_and_params_file_is_a_spring(capsys, tmp_path,
                                                            noisy_csv) -> None:
    params = tmp_path / "params.toml"
    png = tmp_path / "fit.png"
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(noisy_csv), "--model",
                               "fancher", "--json", "--out", str(params), "--plot", str(png))
    assert code == 0, stderr
    doc = json.loads(stdout)  # the whole of stdout is one JSON object
    assert doc["model"] == "fancher"
    assert set(doc["params"]) == set(FANCHER_PARAMS) == set(doc["stderr"])
    assert doc["nrmse"] < 0.03 and doc["success"] is True
    for k in FANCHER_PARAMS:
        assert doc["params"][k] == pytest.approx(getattr(DEFAULT_LEAF_SPRING, k), rel=0.05)
    spring = spring_from_toml(params)
    assert spring.params() == pytest.approx(doc["params"], rel=1e-12)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_fit_linear_table_output(capsys, noisy_csv) -> None:
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(noisy_csv), "--model",
                               "linear")
    assert code == 0
    assert "linear leaf-spring fit" in stdout and "k" in stdout
    assert "warning: a linear spring has no hysteresis" in stderr


def test_fit_that_does_not_converge_exits_2(capsys, tmp_path, noisy_csv) -> None:
    params = tmp_path / "params.toml"
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(noisy_csv), "--json",
                               "--max-nfev", "1", "--out", str(params))
    assert code == 2
    assert json.loads(stdout)["success"] is False
    assert "did not converge" in stderr
    assert not params.exists()


@pytest.mark.parametrize("args, words", [
    (["fit", "leaf-spring", "{bad}"], ["bad.csv", "column 'force'", "row 3"]),
    (["fit", "leaf-spring", "{missing}"], ["nope.csv", "not found"]),
    (["fit", "leaf-spring", "{bad}", "--model", "cubic"], ["--model", "cubic", "fancher"]),
    (["rig", "leaf-spring", "{model}", "--out", "{out}"], ["m.toml: beta", "missing"]),
    (["rig", "leaf-spring", "--test", "random", "--out", "{out}"], ["--test", "random"]),
    (["rig", "leaf-spring", "--max-load", "70 mm", "--out", "{out}"], ["--max-load", "N"]),
    (["fit", "leaf-spring", "{bad}", "--deadband", "wide"], ["--deadband", "wide"]),
    (["rig", "leaf-spring", "--deflection-noise", "-1mm", "--out", "{out}"],
     ["--deflection-noise"]),
])
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, args, words) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time [s],deflection [mm],force [kN]\n0,0,0\n1,1,1\n2,2,two\n")
    model = tmp_path / "m.toml"
    model.write_text('model = "fancher"\nk_upper = 1e6\nf_upper = 0\nk_lower = 1e6\n'
                     'f_lower = 0\n')
    subs = {"{bad}": str(bad), "{missing}": str(tmp_path / "nope.csv"), "{model}": str(model),
            "{out}": str(tmp_path / "o.csv")}
    code, stdout, stderr = run(capsys, *[subs.get(a, a) for a in args])
    assert code == 2
    assert stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), stderr
    for w in words:
        assert w in lines[0]


def test_bad_csv_end_to_end_has_no_traceback(tmp_path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time [s],deflection [m]\n0,0\n1,0.01\n")
    r = subprocess.run([sys.executable, "-m", "truckdyn", "fit", "leaf-spring", str(bad),
                        "--json"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 2
    assert r.stdout == ""
    assert "Traceback" not in r.stderr
    assert r.stderr.strip() == f"error: {bad}: missing column 'force' [N]"


def test_fit_with_a_deadband(capsys, tmp_path) -> None:
    noisy = tmp_path / "dn.csv"
    code, _, _ = run(capsys, "rig", "leaf-spring", "--noise", "0.02", "--deflection-noise",
                     "0.03mm", "--seed", "2", "--out", str(noisy))
    assert code == 0
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(noisy), "--json")
    assert code == 0 and "deflection noise" in stderr  # warned
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(noisy), "--json",
                               "--deadband", "auto")
    doc = json.loads(stdout)
    assert code == 0 and doc["warnings"] == []
    assert doc["deadband"][0] == pytest.approx(1.8e-4, rel=0.15)
    for k in FANCHER_PARAMS:
        assert doc["params"][k] == pytest.approx(getattr(DEFAULT_LEAF_SPRING, k), rel=0.05)


def test_fit_cross_validate_stepwise_against_sine(capsys, tmp_path) -> None:
    from truckdyn.rig.leaf_spring import sine_cycles_test, stepwise_test

    step, sine = tmp_path / "stepwise.csv", tmp_path / "sine.csv"
    stepwise_test(DEFAULT_LEAF_SPRING, noise=0.005, seed=1).write_csv(step)
    sine_cycles_test(DEFAULT_LEAF_SPRING, noise=0.005, seed=2).write_csv(sine)
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(step), str(sine), "--json",
                               "--cross-validate")
    assert code == 0, stderr
    doc = json.loads(stdout)
    cv = doc["cross_validation"]
    assert cv["best"] == "fancher" and len(cv["rows"]) == 4
    assert doc["identifiability"]["parameters"]["k_upper"]["identifiable"] is True
    code, stdout, _ = run(capsys, "fit", "leaf-spring", str(step), str(sine),
                          "--cross-validate")
    assert code == 0 and "model-form check (leaf spring)" in stdout


def test_fit_of_a_linear_spring_shows_the_limit_in_json_table_and_file(capsys,
                                                                         tmp_path) -> None:
    from truckdyn.components.springs import LinearSpring
    from truckdyn.rig.leaf_spring import stepwise_test

    csv = stepwise_test(LinearSpring(6.0e5), noise=0.01, seed=2).write_csv(tmp_path / "l.csv")
    params = tmp_path / "fit.toml"
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(csv), "--json", "--out",
                               str(params))
    assert code == 0, stderr
    doc = json.loads(stdout)
    band = doc["identifiability"]["parameters"]["band_low"]
    assert band["identifiable"] is False and "frictionless spring" in band["reason"]
    assert "linear spring" in doc["limit"]
    assert spring_from_toml(params) == LinearSpring(doc["params"]["k_upper"])
    assert "frictionless" in stderr  # the fall-back is said as a warning
    code, stdout, stderr = run(capsys, "fit", "leaf-spring", str(csv))
    assert code == 0
    assert "limit model: linear spring" in stdout and "band_low" in stdout
