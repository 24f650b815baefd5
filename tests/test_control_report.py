"""Control metrics and report sections: energy from the recorded power, the passive and
controlled comparison, the Pareto front, a run report of a controlled vehicle (and its file
round trip)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from truckdyn.control.metrics import control_metrics
from truckdyn.report.control_plots import comparison_section, control_section, pareto_front
from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.summary import run_metrics

from .test_control import quarter

SEMI = {"c_min": "1.5 kN s/m", "c_max": "40 kN s/m"}


def runs() -> dict[str, object]:
    road = generate_profile("D", length=300.0, seed=8)
    cases = {"passive": None,
             "semi-active skyhook": [{"law": "skyhook", "mode": "on-off", "dampers": ["front"],
                                      "gain": "3e4 N s/m", "limits": SEMI}],
             "ideal skyhook": [{"law": "skyhook", "dampers": ["front"], "gain": "3e4 N s/m"}]}
    return {k: simulate(quarter(c), road, 20.0, duration=12.0, dt=1e-3, output_dt=1e-3)
            for k, c in cases.items()}


def test_energy_metrics_from_the_recorded_power() -> None:
    r = runs()
    semi, ideal = r["semi-active skyhook"], r["ideal skyhook"]
    m = run_metrics(semi)["control"]["front.damper0"]
    skip = run_metrics(semi)["skip_s"]
    keep = semi.time.values >= skip
    # the variable damper's power is c v^2 with c the recorded command (no lag)
    v = semi.velocity.values @ quarter([{"law": "skyhook", "mode": "on-off",
                                         "dampers": ["front"], "gain": 1.0, "limits": SEMI}]
                                       ).row_matrix()[1]
    c = semi.control_command.values[:, 0]
    assert np.isclose(m["energy_dissipated_J"], np.sum((c * v * v)[keep]) * 1e-3, rtol=1e-9)
    assert m["energy_supplied_J"] == 0.0
    assert run_metrics(r["passive"]).get("control") is None
    mi = control_metrics(ideal, skip)["front.damper0"]
    assert mi["energy_supplied_J"] > 0.0  # an actuator supplies energy at times
    # skyhook lowers the body's acceleration on this road
    assert run_metrics(ideal)["body"]["accel_rms_m_s2"] < \
        run_metrics(r["passive"])["body"]["accel_rms_m_s2"]


def test_report_sections(tmp_path: Path) -> None:
    from truckdyn.report.html import build_report
    from truckdyn.solve.export import load_run, save_run

    r = runs()
    h = control_section(r["semi-active skyhook"])
    assert "Suspension control" in h and "skyhook" in h and "<img" in h
    assert control_section(r["passive"]) == ""
    c = comparison_section(list(r.items()))
    for label in r:
        assert label in c
    assert "DLC front" in c
    # a controlled run through a file and the run report
    p = tmp_path / "semi.nc"
    save_run(r["semi-active skyhook"], p)
    back = load_run(p)
    assert np.array_equal(back.control_power.values, r["semi-active skyhook"].control_power.values)
    out = tmp_path / "semi.html"
    build_report(p, out)
    assert "Suspension control" in out.read_text()


def test_pareto_front() -> None:
    x = np.array([1.0, 2.0, 3.0, 2.5, 1.5, 3.0])
    y = np.array([5.0, 3.0, 1.0, 3.5, 5.0, 2.0])
    # (1, 5) beats (1.5, 5); (2, 3) beats (2.5, 3.5); (3, 1) beats (3, 2)
    assert sorted(pareto_front(x, y).tolist()) == [0, 1, 2]
