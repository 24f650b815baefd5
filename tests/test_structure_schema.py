"""The [structure] description: the contract's keys, units, and one-line errors naming the key."""

from __future__ import annotations

import tomllib

import pytest

from truckdyn.errors import InputError
from truckdyn.structure import check_overlaps, load_description, load_structure
from truckdyn.structure.schema import parse_structure

CONTRACT = """
[structure]
type = "beam"                   # "beam" | "plate"
theory = "euler-bernoulli"      # | "timoshenko" (then shear_area, G)
start = "0 m"                   # along the road: where the structure begins
length = "25 m"
E = "3.5e10 Pa"
I = "1.3901 m^4"
mass_per_length = "18358 kg/m"
damping_ratio = 0.0             # every mode; or rayleigh = { ... }
supports = ["0 m", "25 m"]      # pinned, from the start; [] when a foundation carries it
elements = 60
max_frequency = "500 Hz"        # modes kept (or modes = N)
[structure.foundation]          # optional
type = "kelvin"                 # "winkler" | "kelvin" | "pasternak" | "nonlinear"
k = "5e7 N/m^2"
c = "1e5 N s/m^2"
"""

BRIDGE = {"type": "beam", "length": "25 m", "E": "3.5e10 Pa", "I": "1.3901 m^4",
          "mass_per_length": "18358 kg/m", "supports": ["0 m", "25 m"]}
LAYERS = [{"thickness": "0.1 m", "E": "5 GPa", "nu": 0.35, "density": "2300 kg/m^3"},
          {"thickness": "0.25 m", "E": "30 GPa", "nu": 0.15, "density": "2400 kg/m^3"}]
PLATE = {"type": "plate", "length": "5 m", "width": "3.75 m", "layers": LAYERS,
         "max_frequency": "200 Hz"}


def test_contract_keys_parse_to_si(tmp_path):
    p = tmp_path / "bridge.toml"
    p.write_text(CONTRACT)
    d = load_description(p)
    assert (d.type, d.beam_theory, d.start, d.length) == ("beam", "euler-bernoulli", 0.0, 25.0)
    assert (d.E, d.I, d.mass_per_length) == (3.5e10, 1.3901, 18358.0)
    assert [s.at for s in d.supports] == [0.0, 25.0]
    assert all(s.type == "pinned" for s in d.supports)
    assert d.elements == 60 and d.max_frequency == 500.0 and d.damping_ratio == 0.0
    f = d.foundation_values()
    assert f["k"] == pytest.approx(5e7) and f["c"] == pytest.approx(1e5)
    # the same from the parsed dict, with or without the [structure] level
    raw = tomllib.loads(CONTRACT)
    assert parse_structure(raw) == d == parse_structure(raw["structure"])


def test_units_are_converted():
    d = parse_structure({**BRIDGE, "length": "82 ft", "E": "35 GPa", "I": "1.3901e12 mm^4",
                         "mass_per_length": "18.358 t/m", "supports": ["0 m", "82 ft"]})
    assert d.length == pytest.approx(82 * 0.3048)
    assert d.E == pytest.approx(3.5e10) and d.I == pytest.approx(1.3901)
    assert d.mass_per_length == pytest.approx(18358.0)


def _err(**kw) -> str:
    with pytest.raises(InputError) as ei:
        parse_structure({"structure": {**BRIDGE, **kw}}, "bridge.toml")
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("bridge.toml: ")
    return msg


@pytest.mark.parametrize(("kw", "key", "words"), [
    ({"supports": ["0 m", "30 m"]}, "structure.supports[1]", "outside the structure"),
    ({"supports": ["-1 m", "25 m"]}, "structure.supports[0]", "outside"),
    ({"supports": []}, "structure.supports", "mechanism"),
    ({"supports": ["12 m"]}, "structure.supports", "mechanism"),
    ({"supports": ["0 m", "0 m"]}, "structure.supports[1]", "same place"),
    ({"E": "0 Pa"}, "structure.E", "positive"),
    ({"E": "-3.5e10 Pa"}, "structure.E", "positive"),
    ({"I": 0}, "structure.I", "positive"),
    ({"mass_per_length": "-1 kg/m"}, "structure.mass_per_length", "positive"),
    ({"length": "0 m"}, "structure.length", "positive"),
    ({"length": "-25 m"}, "structure.length", "positive"),
    ({"E": "3 m"}, "structure.E", "expected Pa"),
    ({"E": "lots"}, "structure.E", "cannot read"),
    ({"foundation": {"type": "winkler", "k": "0 N/m^2"}}, "structure.foundation.k",
     "positive"),
    ({"foundation": {"type": "kelvin", "k": "5e7 N/m^2", "c": "-1 N*s/m^2"}},
     "structure.foundation.c", "positive"),
    ({"foundation": {"type": "kelvin", "k": "5e7 N/m^2"}}, "structure.foundation.c",
     "required"),
    ({"foundation": {"type": "winkler", "k": 5e7, "c": 1e5}}, "structure.foundation.c",
     "kelvin"),
    ({"foundation": {"type": "nonlinear", "k": 5e7}}, "structure.foundation.k3", "required"),
    ({"foundation": {"type": "nonlinear", "k": 5e7, "k3": -1e9}}, "structure.foundation.k3",
     "positive"),
    ({"foundation": {"type": "pasternak", "k": 5e7, "k_shear": "0 N"}},
     "structure.foundation.k_shear", "positive"),
    ({"foundation": {"type": "plastic", "k": 5e7}}, "structure.foundation.type", ""),
    ({"supports": ["0 m", {"at": "25 m", "type": "elastic"}]}, "structure.supports[1]",
     "stiffness k"),
    ({"supports": ["0 m", {"at": "25 m", "type": "elastic", "k": "-1e9 N/m"}]},
     "structure.supports[1].k", "positive"),
    ({"supports": ["0 m", {"at": "25 m", "type": "pinned", "k": "1e9 N/m"}]},
     "structure.supports[1]", "elastic"),
    ({"max_frequency": "100 Hz", "modes": 4}, "structure.modes", "not both"),
    ({"damping_ratio": 0.02, "rayleigh": {"alpha": 0.1}}, "structure.rayleigh", "not both"),
    ({"damping_ratio": 1.5}, "structure.damping_ratio", "[0, 1)"),
    ({"rayleigh": {"frequencies": ["2 Hz"], "ratios": [0.02]}}, "structure.rayleigh", "two"),
    ({"rayleigh": {"alpha": 0.1, "ratios": [0.02, 0.02]}}, "structure.rayleigh", "not both"),
    ({"theory": "timoshenko"}, "structure.G", "timoshenko"),
    ({"theory": "timoshenko", "G": "14 GPa", "shear_area": "5 m^2"}, "structure.area",
     "rotary"),
    ({"G": "14 GPa"}, "structure.G", "timoshenko"),
    ({"layers": LAYERS}, "structure.E", "not both"),
    ({"modes_x": 3}, "structure.modes_x", "plate"),
    ({"stations": ["30 m"]}, "structure.stations[0]", "outside"),
    ({"elements": 0}, "structure.elements", ""),
    ({"colour": "red"}, "structure.colour", ""),
])
def test_bad_input_names_the_key(kw, key, words):
    msg = _err(**kw)
    assert f"bridge.toml: {key}" in msg, msg
    assert words in msg, msg


def test_bad_plate_input():
    def err(**kw):
        with pytest.raises(InputError) as ei:
            parse_structure({**PLATE, **kw})
        return str(ei.value)
    assert err(supports=["0 m"]).startswith("structure.supports:")
    assert err(width=None).startswith("structure.width")
    assert err(layers=None).startswith("structure.layers")
    assert err(layers=[]).startswith("structure.layers")
    assert err(modes_x=3).startswith("structure.modes_x")
    assert err(E=3e10).startswith("structure.E")
    assert err(theory="timoshenko").startswith("structure.theory")
    assert err(foundation={"type": "nonlinear", "k": 5e7, "k3": 1e12}).startswith(
        "structure.foundation.type")
    assert err(station_y="3 m").startswith("structure.station_y")
    bad_nu = [{**LAYERS[0], "nu": 0.5}]
    assert err(layers=bad_nu).startswith("structure.layers[0].nu")
    bad_t = [{**LAYERS[0], "thickness": "0 m"}]
    assert err(layers=bad_t).startswith("structure.layers[0].thickness")


def test_foundation_carries_a_beam_without_supports():
    d = parse_structure({**BRIDGE, "supports": [], "foundation": {"type": "winkler",
                                                                   "k": "5e7 N/m^2"}})
    assert d.supports == []
    # one fixed support alone is no mechanism (a cantilever)
    parse_structure({**BRIDGE, "supports": [{"at": 0, "type": "fixed"}]})
    # neither is one elastic bearing with a rotational spring
    parse_structure({**BRIDGE, "supports": [{"at": 0, "type": "elastic", "k": 1e9,
                                             "k_rot": 1e9}]})


def test_overlapping_structures():
    a = parse_structure({**BRIDGE, "start": "0 m"})
    b = parse_structure({**BRIDGE, "start": "25 m"})           # touching: fine
    c = parse_structure({**BRIDGE, "start": "20 m"})
    check_overlaps([a, b])
    with pytest.raises(InputError, match=r"structures\[2\].start: 20 .. 45 m overlaps "
                                         r"structures\[0\]"):
        check_overlaps([a, b, c])
    # plates side by side (disjoint lanes) share the road; a plate on a beam does not
    p1 = parse_structure({**PLATE, "start": "100 m", "y_center": "-1.875 m"})
    p2 = parse_structure({**PLATE, "start": "100 m", "y_center": "1.875 m"})
    check_overlaps([p1, p2])
    with pytest.raises(InputError, match="overlaps"):
        check_overlaps([p1, parse_structure({**PLATE, "start": "102 m", "y_center": "0 m"})])
    with pytest.raises(InputError, match="overlaps"):
        check_overlaps([parse_structure({**BRIDGE, "start": "90 m"}), p1])


def test_file_errors(tmp_path):
    with pytest.raises(InputError, match=r"missing\.toml: file not found"):
        load_structure(tmp_path / "missing.toml")
    p = tmp_path / "broken.toml"
    p.write_text("[structure\nlength = 3")
    with pytest.raises(InputError, match=r"broken\.toml: not valid TOML"):
        load_structure(p)
    p.write_text("[bridge]\nlength = 3")
    with pytest.raises(InputError,
                       match=r"broken\.toml: expected a \[structure\] table, found 'bridge'"):
        load_structure(p)


def test_too_many_modes_for_the_mesh_and_no_mode_below_the_cutoff():
    with pytest.raises(InputError, match=r"structure.modes: 500 modes asked, the mesh has only"):
        load_structure({**BRIDGE, "elements": 10, "modes": 500})
    with pytest.raises(InputError, match=r"structure.max_frequency: no mode below 1 Hz \(the "
                                         r"lowest is 4.09"):
        load_structure({**BRIDGE, "max_frequency": "1 Hz"})


def test_shared_structure_is_built_once_per_content(tmp_path):
    """A named or filed structure is solved once per validated content: the same description
    (by name, by path, by dict) is the same model; a changed file is a new one, whose modes
    are those :func:`load_structure` solves for it."""
    import numpy as np

    from truckdyn.structure import SHARED_CACHE, shared_structure

    path = tmp_path / "bridge.toml"
    path.write_text(CONTRACT)
    a = shared_structure(path)
    assert shared_structure(path) is a
    assert shared_structure(tomllib.loads(CONTRACT)) is a  # the same content from a dict
    np.testing.assert_array_equal(a.omega, load_structure(path).omega)
    path.write_text(CONTRACT.replace('length = "25 m"', 'length = "30 m"')
                    .replace('"25 m"]', '"30 m"]'))
    b = shared_structure(path)
    assert b is not a
    assert b.length == 30.0
    np.testing.assert_array_equal(b.omega, load_structure(path).omega)
    # bounded: after SHARED_CACHE other descriptions the first is built again
    for i in range(SHARED_CACHE):
        shared_structure({"structure": {**BRIDGE, "length": f"{20 + i} m",
                                        "supports": ["0 m", f"{20 + i} m"], "modes": 2}})
    assert shared_structure(path) is not b


def test_a_run_on_a_named_structure_equals_one_on_its_own_model():
    """simulate's shared structure gives the run a structure built from scratch gives."""
    import numpy as np

    from truckdyn.solve.simulate import crossing, simulate
    from truckdyn.vehicle import load_vehicle

    model = load_vehicle("quarter-truck")
    own = load_structure("bridge-25m")
    start, dist = crossing(model, [own])
    kw = {"distance": dist, "start": start, "dt": "2 ms"}
    ref = simulate(model, None, "60 km/h", structure=own, **kw)
    for _ in range(2):  # the second run takes the shared model
        ds = simulate(model, None, "60 km/h", structure="bridge-25m", **kw)
        np.testing.assert_array_equal(ds["structure_displacement"].values,
                                      ref["structure_displacement"].values)
        np.testing.assert_array_equal(ds["tire_force"].values, ref["tire_force"].values)
