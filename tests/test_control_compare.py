"""``truckdyn control compare``: a controlled vehicle against its passive self, same road.

Oracles: runs made here through the API on the road the command's options describe (the same
class, seed and length), their :func:`~truckdyn.solve.summary.run_metrics`; and a zero-gain
controller, whose run is the passive one bit for bit (so both columns are equal).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from truckdyn.road.for_run import road_for_model
from truckdyn.solve.simulate import simulate
from truckdyn.solve.summary import run_metrics

from .helpers_cli import run
from .test_control import QT, quarter
from .test_control_errors import write

SEMI = {"law": "skyhook", "mode": "on-off", "dampers": ["front"], "gain": "3e4 N s/m",
        "limits": {"c_min": "1.5 kN s/m", "c_max": "40 kN s/m"}}
ARGS = ["--road", "D", "--speed", "72 km/h", "--duration", "8 s", "--dt", "1 ms", "--seed", "4"]


def test_compare_matches_runs_made_through_the_api(tmp_path: Path, capsys: Any) -> None:
    p = write(tmp_path, [SEMI])
    code, out, err = run(capsys, "control", "compare", str(p), *ARGS, "--json")
    assert code == 0, err
    got = json.loads(out)
    assert [r["label"] for r in got["runs"]] == ["passive", "controlled"]
    ctl_model = quarter([SEMI])
    prof = road_for_model(ctl_model, "D", 20.0 * 8.0, 4)
    for row, model in zip(got["runs"], (quarter(None), ctl_model), strict=True):
        ds = simulate(model, prof, 20.0, duration=8.0, dt=1e-3, output_dt=4e-3, seed=4)
        m = run_metrics(ds)
        assert row["aw_cg_m_s2"] == pytest.approx(m["ride"]["cg"]["aw_m_s2"], rel=1e-12)
        assert row["accel_rms_cg_m_s2"] == pytest.approx(m["body"]["accel_rms_m_s2"], rel=1e-12)
        ax = row["axles"]["front"]
        assert ax["dlc"] == pytest.approx(m["axles"]["front"]["dlc"], rel=1e-12)
        assert ax["suspension_deflection_rms_m"] == pytest.approx(
            m["axles"]["front"]["suspension_deflection_rms_m"], rel=1e-12)
        ctl = m.get("control", {}).get("front.damper0", {})
        assert row["energy_dissipated_J"] == pytest.approx(
            ctl.get("energy_dissipated_J", 0.0), rel=1e-12)
        assert row["energy_supplied_J"] == 0.0  # a semi-active damper never supplies energy
    pas, ctl = got["runs"]
    assert ctl["energy_dissipated_J"] > 0.0
    assert ctl["accel_rms_cg_m_s2"] < pas["accel_rms_cg_m_s2"]  # skyhook: a calmer body


def test_a_zero_gain_gives_two_equal_columns_and_a_report(tmp_path: Path, capsys: Any) -> None:
    p = write(tmp_path, [{"law": "skyhook", "dampers": ["front"], "gain": 0}])
    rep = tmp_path / "cmp.html"
    code, out, err = run(capsys, "control", "compare", str(p), *ARGS, "--json", "--report",
                         str(rep))
    assert code == 0, err
    pas, ctl = json.loads(out)["runs"]
    for key in ("aw_cg_m_s2", "accel_rms_cg_m_s2", "axles"):
        assert pas[key] == ctl[key]
    html = rep.read_text()
    assert "Passive and controlled" in html and "Suspension control" in html
    code, out, err = run(capsys, "control", "compare", str(p), *ARGS)  # the table
    assert code == 0 and "passive" in out and "controlled" in out and "DLC front" in out


@pytest.mark.parametrize("args, text", [
    (["VEHICLE"], "no [[control]] entry: nothing to compare"),
    (["CONTROLLED", "--report", "x.txt"], "--report"),
    (["CONTROLLED", "--duration", "-1 s"], "--duration"),
])
def test_bad_input_one_line_exit_2(tmp_path: Path, capsys: Any, args: list[str], text: str
                                   ) -> None:
    ctl = write(tmp_path, [SEMI], name="ctl.toml")
    names = {"VEHICLE": str(QT), "CONTROLLED": str(ctl)}
    code, _out, err = run(capsys, "control", "compare", *[names.get(a, a) for a in args])
    assert code == 2 and "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and text in lines[0], err
