"""Bad ``[[control]]`` input: one-line InputErrors naming the file and key, before any run."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from truckdyn.errors import InputError
from truckdyn.vehicle import load_vehicle

from .helpers_cli import run
from .test_control import QT

SEMI = {"c_min": 1e3, "c_max": 3e4}


def write(tmp_path: Path, control: list[dict[str, Any]], name: str = "qt.toml") -> Path:
    """The quarter truck with ``control`` as a TOML file."""
    text = QT.read_text()
    lines = []
    for entry in control:
        lines.append("[[control]]")
        for key, val in entry.items():
            if isinstance(val, dict):
                inner = ", ".join(f"{_toml(k2)} = {_toml(v2)}" for k2, v2 in val.items())
                lines.append(f"{key} = {{ {inner} }}")
            else:
                lines.append(f"{key} = {_toml(val)}")

    p = tmp_path / name
    p.write_text(text + "\n" + "\n".join(lines) + "\n")
    tomllib.loads(p.read_text())  # valid TOML
    return p


def _toml(v: Any) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v)) if isinstance(v, float) else str(v)


def error_of(tmp_path: Path, control: list[dict[str, Any]]) -> str:
    with pytest.raises(InputError) as exc:
        load_vehicle(write(tmp_path, control))
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(str(tmp_path / "qt.toml")) or "qt.toml" in msg
    return msg


SKY = {"law": "skyhook", "dampers": ["front"], "gain": "2e4 N s/m"}


@pytest.mark.parametrize("entry, key, text", [
    ({**SKY, "dampers": ["rear"]}, "control[0].dampers[0]", "unknown damper 'rear'"),
    ({**SKY, "dampers": ["front.spring0"]}, "control[0].dampers[0]", "not a suspension damper"),
    ({**SKY, "dampers": ["front", "front.damper0"]}, "control[0].dampers[1]", "named twice"),
    ({**SKY, "law": "skyhigh"}, "control[0]", "law: unknown 'skyhigh'"),
    ({**SKY, "gain": "-5e4 N s/m"}, "control[0].gain", "closed loop is unstable"),
    ({**SKY, "gain": "2e4 N"}, "control[0].gain", ""),
    ({"law": "skyhook", "dampers": ["front"]}, "control[0].gain", "required"),
    ({**SKY, "mode": "on-off"}, "control[0]", "on-off switches a semi-active damper"),
    ({**SKY, "filter": "10 Hz"}, "control[0]", "need a sample_rate"),
    ({**SKY, "limits": {"c_min": 1e3}}, "control[0].limits", "both c_min and c_max"),
    ({**SKY, "limits": {"c_min": 1e3, "c_max": 3e4, "f_max": 5e3}}, "control[0].limits",
     "do not go together"),
    ({**SKY, "limits": {"c_min": 3e4, "c_max": 1e3}}, "control[0].limits", "c_max"),
    ({"law": "add", "dampers": ["front"], "gain": "4000 kg", "limits": SEMI},
     "control[0].sample_rate", "acceleration"),
    ({"law": "lqr", "dampers": ["front"], "force_weight": 1e-8}, "control[0].weights",
     "needs the weights"),
    ({"law": "lqr", "dampers": ["front"], "force_weight": 1e-8, "weights": {"accel:roof": 1.0}},
     "control[0].weights", "unknown"),
    ({"law": "lqr", "dampers": ["front"], "weights": {"accel:cg": 1.0}},
     "control[0].force_weight", "needs the weight"),
    # skyhook stiffens the body's damping to 250 1/s: stable in continuous time, not when
    # sampled at 40 Hz (c T / m_s = 6 > 2)
    ({**SKY, "gain": "1e6 N s/m", "sample_rate": "40 Hz"}, "control[0].gain",
     "sampled closed loop is unstable"),
    # ideal groundhook pushes the body with the axle's velocity: unstable at a high gain
    ({"law": "groundhook", "dampers": ["front"], "gain": "1e6 N s/m"}, "control[0].gain",
     "closed loop is unstable"),
])
def test_bad_control_entries(tmp_path: Path, entry: dict[str, Any], key: str, text: str
                             ) -> None:
    msg = error_of(tmp_path, [entry])
    assert key in msg and text in msg, msg


def test_a_damper_controlled_twice(tmp_path: Path) -> None:
    msg = error_of(tmp_path, [SKY, {**SKY, "law": "groundhook"}])
    assert "control[1].dampers" in msg and "already controlled by control[0]" in msg


def test_sample_rate_above_the_time_step(tmp_path: Path) -> None:
    from truckdyn.road.generate import generate_profile
    from truckdyn.solve.simulate import simulate

    m = load_vehicle(write(tmp_path, [{**SKY, "sample_rate": "2 kHz"}]))
    road = generate_profile("C", length=100.0, seed=1)
    with pytest.raises(InputError, match=r"control\[0\]\.sample_rate: 2000 Hz is above the "
                       r"rate of the time step \(dt = 0\.001 s"):
        simulate(m, road, 20.0, duration=1.0, dt=1e-3)
    with pytest.raises(InputError, match=r"control\[0\]\.sample_rate: .* not a whole number"):
        simulate(m, road, 20.0, duration=1.0, dt=3e-4)
    m = load_vehicle(write(tmp_path, [{**SKY, "sample_rate": "1 kHz", "delay": "1.5 ms"}]))
    with pytest.raises(InputError, match=r"control\[0\]\.delay: .* whole number of samples"):
        simulate(m, road, 20.0, duration=1.0, dt=1e-3)


def test_the_cli_prints_one_line_and_exits_2(tmp_path: Path, capsys: Any) -> None:
    p = write(tmp_path, [{**SKY, "dampers": ["middle"]}])
    code, _out, err = run(capsys, "simulate", str(p), "--duration", "1s")
    assert code == 2
    assert "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "control[0].dampers[0]: unknown damper 'middle'" in lines[0]


def test_several_controllers_are_checked_together() -> None:
    """Two entries on different axles: each loop and both together are checked (stable
    here: skyhook and a mild groundhook; both linear, so the vehicle stays linear)."""
    from truckdyn.vehicle.assemble import assemble, parse_config
    from truckdyn.vehicle.library import load_config

    raw, base_dir, _ = load_config("three-axle-balanced-planar")
    raw["control"] = [{"law": "skyhook", "dampers": ["front"], "gain": "2e4 N s/m"},
                      {"law": "groundhook", "dampers": ["middle", "rear"],
                       "gain": "3e3 N s/m"}]
    m = assemble(parse_config(raw), base_dir)
    assert len(m.controls) == 3
    raw["control"][1]["gain"] = "-4e4 N s/m"
    with pytest.raises(InputError, match=r"control\[1\]\.gain: the closed loop is unstable"):
        assemble(parse_config(raw), base_dir)
