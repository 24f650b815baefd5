"""Studies over a structure: a bridge every scenario crosses, structure parameters as paths.

Oracles: a direct ``simulate`` over the same structure (the study pipeline must give the same
numbers), beam theory for the crawling vehicle's mid-span deflection (``P L^3 / 48 EI``, varying
``structure.E`` scales it as ``1/E``), and the checks of bad input.
"""

from __future__ import annotations

import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from truckdyn.errors import InputError
from truckdyn.study import Store, load_study, run_study
from truckdyn.study.executors import LocalExecutor

L, I, MB = 25.0, 1.3901, 18358.0


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def bridge_file(tmp_path: Path) -> Path:
    return write(tmp_path, f"""
    [structure]
    name = "span"
    type = "beam"
    start = "0 m"
    length = "{L} m"
    E = "3.5e10 Pa"
    I = "{I} m^4"
    mass_per_length = "{MB} kg/m"
    damping_ratio = 0.03
    supports = ["0 m", "{L} m"]
    elements = 30
    max_frequency = "60 Hz"
    """, "span.toml")


CRAWL = """
[study]
name = "crawl"
vehicle = "sprung.toml"
structure = "span.toml"
road_class = "flat"
speed = "2 m/s"
dt = "2 ms"
output_dt = "20 ms"
metrics = ["structure.*"]

[grid]
"structure.E" = ["3.5e10 Pa", "7e10 Pa"]
"""

SPRUNG = """
name = "sprung mass"
[body]
mass = 5750
[[axles]]
name = "wheel"
x = 0
mass = 0
suspension = "rigid"
tire = { model = "point", k = 1.595e6, c = 5e4 }
"""


def test_structure_parameters_vary_the_static_deflection(tmp_path: Path) -> None:
    bridge_file(tmp_path)
    write(tmp_path, SPRUNG, "sprung.toml")
    spec = load_study(write(tmp_path, CRAWL))
    assert spec.count() == 2
    assert "structure.daf" in spec.metrics and "structure.max_displacement_m" in spec.metrics
    run_study(spec, tmp_path / "store", executor=LocalExecutor(1))
    df = Store(tmp_path / "store").read()
    assert (df["status"] == "ok").all(), df["error"].tolist()
    df = df.sort_values("param.structure.E")
    g = 9.80665
    for e, w in zip(df["param.structure.E"], df["structure.max_displacement_m"], strict=True):
        assert w == pytest.approx(5750 * g * L**3 / (48 * e * I), rel=2e-2)
    assert np.allclose(df["structure.daf"], 1.0, atol=0.02)  # crawling: no amplification
    # the run ends when the wheel has left the span (the crossing), at 2 m/s
    assert (df["duration_s"] * 2.0 > L).all()


def test_a_row_equals_a_direct_run_over_the_structure(tmp_path: Path) -> None:
    from truckdyn.road.generate import generate_profile
    from truckdyn.solve.simulate import crossing, simulate
    from truckdyn.structure import load_structure
    from truckdyn.study.spec import road_length
    from truckdyn.study.vehicles import build_model
    from truckdyn.study.worker import flatten_metrics

    bridge_file(tmp_path)
    spec = load_study(write(tmp_path, """
    [study]
    name = "daf"
    vehicle = "two-axle-planar"
    structure = "span.toml"
    road_class = "C"
    dt = "2 ms"
    seeds = [3]

    [grid]
    speed = ["60 km/h", "90 km/h"]
    "structure.damping_ratio" = [0.01, 0.03]
    """))
    run_study(spec, tmp_path / "store", executor=LocalExecutor(2))
    df = Store(tmp_path / "store").read().set_index("scenario_id")
    assert (df["status"] == "ok").all(), df["error"].tolist()
    sc = list(spec.scenarios())[-1]
    model = build_model(spec.vehicles[sc["vehicle"]], {})
    raw = tomllib.loads((tmp_path / "span.toml").read_text())
    raw["structure"]["damping_ratio"] = sc["overrides"]["structure.damping_ratio"]
    st = load_structure(raw)
    x0, dist = crossing(model, [st])
    offs = [c.offset for c in model.contacts]
    prof = generate_profile(road_class="C", seed=3, length=road_length(dist, offs, 0.05))
    prof = prof.shifted(x0 - (max(offs) - min(offs)))
    ds = simulate(model, prof, sc["speed"], distance=dist, dt=2e-3, check_dt=False, seed=3,
                  structure=st, start=x0)
    want = flatten_metrics(ds, spec.metrics)
    got = df.loc[sc["id"]]
    assert want["structure.daf"] > 0.9
    for k, v in want.items():
        assert got[k] == v, k
    # a structure parameter is a column like a vehicle parameter
    assert got["param.structure.damping_ratio"] == sc["overrides"]["structure.damping_ratio"]


@pytest.mark.parametrize("text, match", [
    ('structure = "span.toml"\nroad_class = "C"\n[grid]\n"structure.EE" = [1.0]',
     "EE"),
    ('road_class = "flat"\nduration = "1 s"\n[grid]\nspeed = ["1 m/s"]', "structure"),
    ('road_class = "C"\nduration = "1 s"\n[grid]\n"structure.E" = ["1 Pa"]',
     "needs a study.structure"),
    ('structure = "span.toml"\nroad_class = "C"\n[grid]\n"structure.E" = ["-1 Pa"]',
     "structure.E"),
    ('structure = "nowhere.toml"\nroad_class = "C"\n[grid]\nspeed = ["1 m/s"]', "nowhere"),
    ('road_class = "C"\nstart = "-10 m"\nduration = "1 s"\n[grid]\nspeed = ["1 m/s"]',
     "study.start"),
])
def test_bad_structure_input_names_the_field(tmp_path: Path, text: str, match: str) -> None:
    bridge_file(tmp_path)
    head = '[study]\nname = "x"\nvehicle = "quarter-truck"\nspeed = "10 m/s"\n'
    if "speed = [" in text:
        head = head.replace('speed = "10 m/s"\n', "")
    p = write(tmp_path, head + text.replace("[grid]", "\n[grid]"))
    with pytest.raises(InputError, match=match):
        load_study(p)


def test_a_smooth_road_is_run_once_whatever_the_seeds(tmp_path: Path) -> None:
    bridge_file(tmp_path)
    spec = load_study(write(tmp_path, """
    [study]
    name = "seeds"
    vehicle = "quarter-truck"
    structure = "span.toml"
    seeds = [1, 2, 3]
    [grid]
    speed = ["40 km/h", "60 km/h"]
    road_class = ["flat", "C"]
    """))
    scs = list(spec.scenarios())
    assert spec.count() == len(scs) == 2 * (1 + 3)
    assert len({s["id"] for s in scs}) == len(scs)
    assert {s["seed"] for s in scs if s["road_class"] == "flat"} == {1}


def test_the_bridge_example_study_is_valid() -> None:
    from truckdyn.study.spec import load_study as load

    root = Path(__file__).resolve().parents[1]
    spec = load(root / "src/truckdyn/examples/bridge_daf.toml")
    assert spec.structure is not None and "structure.daf" in spec.metrics
    assert spec.count() == 8 * (1 + 3 + 3) * 2
