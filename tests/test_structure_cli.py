"""``truckdyn structure``: modes as JSON and plots, the shipped examples, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.helpers_cli import run
from tests.structure_oracles import ss_omega, tan_tanh_roots
from truckdyn.structure import load_structure
from truckdyn.structure.library import example_names, example_path

EXAMPLES = ["bridge-25m", "bridge-two-span", "pavement-strip-kelvin", "plate-two-layer"]


def test_examples_are_shipped_with_sources():
    assert example_names() == sorted(EXAMPLES)
    for name in EXAMPLES:
        m = load_structure(name)
        assert m.description.name == name
        assert len(m.description.sources) >= 2
        assert example_path(name).is_file()


def test_example_frequencies():
    EI, m, L = 3.5e10 * 1.3901, 18358.0, 25.0
    b = load_structure("bridge-25m")
    np.testing.assert_allclose(b.omega, ss_omega(np.arange(1, 5), L, EI, m), rtol=1e-5)
    assert b.frequencies_hz[0] == pytest.approx(4.0915, abs=1e-4)
    t = load_structure("bridge-two-span")
    lam = np.sort(np.concatenate([np.pi * np.arange(1, 5), tan_tanh_roots(4)]))
    np.testing.assert_allclose(t.omega, (lam / L) ** 2 * np.sqrt(EI / m), rtol=1e-4)
    s = load_structure("pavement-strip-kelvin")
    assert "strain" in s.recovery and s.frequencies_hz[0] == pytest.approx(
        np.sqrt(5e7 / 480.0) / (2 * np.pi), rel=1e-6)     # rigid modes on the springs
    p = load_structure("plate-two-layer")
    assert p.m_index[0] == 1 and p.n_index[0] == 1 and "strain" in p.recovery


def test_modes_json(capsys):
    code, out, err = run(capsys, "structure", "modes", "bridge-25m", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["type"] == "beam" and res["n_modes"] == 4
    assert res["frequencies_hz"][0] == pytest.approx(4.0915, abs=1e-4)
    assert 12.5 in res["stations_m"] and res["midspans_m"] == [12.5]
    shapes = np.array(res["mode_shapes"]["shapes"])
    assert shapes.shape == (4, len(res["stations_m"]))
    x = np.array(res["mode_shapes"]["stations_m"])
    np.testing.assert_allclose(shapes[0], np.sqrt(2 / (18358.0 * 25)) * np.sin(np.pi * x / 25),
                               atol=1e-9)
    assert res["damping_ratios"] == pytest.approx([0.03] * 4)
    assert 0 < res["max_stable_rk4_step_s"] < 1


def test_modes_text_plot_and_convergence(capsys, tmp_path):
    png = tmp_path / "modes.png"
    code, out, err = run(capsys, "structure", "modes", "bridge-two-span", "--plot", str(png),
                         "--convergence")
    assert code == 0, err
    assert "modes needed    5" in out and "elements needed" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, err = run(capsys, "structure", "modes", "plate-two-layer", "--json")
    res = json.loads(out)
    assert res["mode_indices"][0] == [1, 1] and res["mode_shapes"]["station_y_m"] == 0.0
    code, out, err = run(capsys, "structure", "examples", "--json")
    assert [r["name"] for r in json.loads(out)["structures"]] == sorted(EXAMPLES)


def test_errors_are_one_line(capsys, tmp_path):
    code, _, err = run(capsys, "structure", "modes", str(tmp_path / "nope.toml"))
    assert code == 2 and err.count("\n") == 1 and "nope.toml: file not found" in err
    code, _, err = run(capsys, "structure", "modes", "no-such-bridge")
    assert code == 2 and "unknown structure 'no-such-bridge'" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[structure]\nlength = "25 m"\nE = 3.5e10\nI = 1.39\n'
                   'mass_per_length = 18358\nsupports = ["0 m", "30 m"]\n')
    code, _, err = run(capsys, "structure", "modes", str(bad))
    assert code == 2 and err.count("\n") == 1
    assert "bad.toml: structure.supports[1]: at 30 m is outside the structure" in err


def test_user_guide_example_is_valid():
    """The [structure] example and the Python lines of the user guide's section run."""
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "user-guide.md").read_text()
    sec = text[text.index("## Structures"):]
    sec = sec[: sec.index("\n## ", 5)]
    blocks = sec.split("```")
    toml_block = next(b for b in blocks if b.startswith("toml"))[4:]
    import tomllib

    m = load_structure(tomllib.loads(toml_block))
    assert m.description.foundation.type == "kelvin" and 6.25 in m.stations
    py = next(b for b in blocks if b.startswith("python"))[6:]
    ns: dict = {}
    exec(compile(py, "user-guide", "exec"), ns)
    w = ns["run"].displacement[:, ns["bridge"].midspan_stations[0]]
    assert -w.min() > 1e5 * 25**3 / (48 * 3.5e10 * 1.3901)


def test_simulate_over_a_bridge_and_its_report(capsys, tmp_path):
    """``simulate --structure`` (flat road, the crossing by default) saves the structure's
    response; its metrics are those of the saved run; the report has the structure section."""
    from truckdyn.solve.export import load_run
    from truckdyn.solve.summary import run_metrics

    nc = tmp_path / "run.nc"
    code, out, err = run(capsys, "simulate", "two-axle-planar", "--structure", "bridge-25m",
                         "--speed", "80 km/h", "--dt", "2 ms", "--out", str(nc), "--json")
    assert code == 0, err
    m = json.loads(out)["metrics"]["structure"]
    ds = load_run(nc)
    again = run_metrics(ds)["structure"]
    assert m["daf"] == pytest.approx(again["daf"], rel=1e-12)
    assert 0.9 < m["daf"] < 2.0
    # the run ended with the last axle 5 m past the bridge, on a flat road
    assert ds.attrs["road"].count("flat") and ds["position"].values[-1] > 25.0 + 5.0
    html = tmp_path / "r.html"
    code, _out, err = run(capsys, "report", str(nc), "--out", str(html))
    assert code == 0, err
    text = html.read_text()
    assert "<h2>Structures</h2>" in text and "dynamic amplification factor" in text
    assert text.count("<img") >= 3  # the structure figure and the run plots
    png = tmp_path / "s.png"
    code, out, err = run(capsys, "structure", "plot", str(nc), "--out", str(png))
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a run without a structure: one line, exit 2
    plain = tmp_path / "plain.nc"
    code, _out, err = run(capsys, "simulate", "quarter-truck", "--duration", "1s", "--out",
                          str(plain))
    assert code == 0, err
    code, _out, err = run(capsys, "structure", "plot", str(plain), "--out", str(png))
    assert code == 2 and "not a run over a structure" in err and len(err.strip().splitlines()) == 1
