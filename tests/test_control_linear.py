"""Linearising a controlled vehicle: controllers are kept, made linear or refused, never dropped.

Oracles: the closed loop of the quarter truck with a skyhook force ``-c_sky z_s'`` on the body
and its reaction on the axle, written out by hand from the two equations of motion

    m_s z_s'' + (c_p + c_sky) z_s' - c_p z_u' + k (z_s - z_u) = 0,
    m_u z_u'' - (c_p + c_sky) z_s' + c_p z_u' - k z_s + (k + k_t) z_u = k_t r,

(its eigenvalues) and its closed-form transmissibility (:func:`tests.test_control.
skyhook_closed_form`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from truckdyn.errors import InputError
from truckdyn.solve.frequency import frequency_response
from truckdyn.solve.modal import modes
from truckdyn.solve.statespace import frequency_model, linear_system
from truckdyn.vehicle.model import linearized

from .helpers_cli import run
from .test_control import CP, KT, MS, MU, K, quarter, skyhook_closed_form
from .test_control_errors import write

C_SKY = 3e4
SKY = {"law": "skyhook", "dampers": ["front"], "gain": C_SKY}


def hand_eigenvalues(c_sky: float) -> np.ndarray:
    m = np.diag([MS, MU])
    k = np.array([[K, -K], [-K, K + KT]])
    c = np.array([[CP + c_sky, -CP], [-CP - c_sky, CP]])
    a = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    lam = np.linalg.eigvals(a)
    return np.sort_complex(lam[lam.imag >= 0])


def model_eigenvalues(model: Any) -> np.ndarray:
    return np.sort_complex(np.array([md.eigenvalue for md in modes(linear_system(model))]))


def test_the_linear_controller_stays_in_the_linear_equivalent() -> None:
    m = quarter([SKY])
    lin = linearized(m)
    assert len(lin.controls) == 1 and lin.controls[0].linear
    assert np.allclose(model_eigenvalues(lin), hand_eigenvalues(C_SKY), rtol=1e-10)
    assert not np.allclose(model_eigenvalues(lin), hand_eigenvalues(0.0), rtol=1e-3)


def test_a_sampled_controller_as_continuous_only_when_asked() -> None:
    m = quarter([{**SKY, "sample_rate": "1 kHz"}])
    with pytest.raises(InputError, match=r"control\[0\] on front\.damper0 is sampled at 1000 "
                       r"Hz: its continuous-time equivalent is not assumed"):
        frequency_model(m, linearize=True)
    with pytest.raises(InputError, match="continuous-time equivalent is not assumed"):
        linearized(m)  # the library's -linear path neither drops it
    lin, notes = frequency_model(m, sampled_as_continuous=True)
    assert any("sampled at 1000 Hz, analysed as its continuous-time controller" in n
               for n in notes)
    assert np.allclose(model_eigenvalues(lin), hand_eigenvalues(C_SKY), rtol=1e-10)
    assert m.controls[0].sample_rate == 1000.0  # the model itself is unchanged
    d = quarter([{**SKY, "sample_rate": "1 kHz", "delay": "2 ms"}])
    with pytest.raises(InputError, match="no sensor filter or delay"):
        frequency_model(d, sampled_as_continuous=True)


def test_a_force_limited_actuator_linearises_to_the_ideal_one() -> None:
    """Small signals about the static state (zero force) stay inside the limit: the
    transmissibility is the ideal skyhook's closed form."""
    m = quarter([{**SKY, "limits": {"f_max": "5 kN"}}])
    with pytest.raises(InputError, match=r"front\.damper0\.actuator is a controlled actuator"):
        frequency_model(m)
    lin, notes = frequency_model(m, linearize=True)
    assert any("force limit +-5000 N inactive" in n for n in notes)
    f = np.linspace(0.2, 20.0, 200)
    h = frequency_response(lin, f, outputs=["displacement:z"], inputs="contacts")
    assert np.allclose(h.values[:, 0, 0], skyhook_closed_form(f, C_SKY), rtol=1e-9, atol=0.0)


@pytest.mark.parametrize("entry, text", [
    ({**SKY, "limits": {"c_min": 1e3, "c_max": 3e4}},
     "has no linear equivalent (a semi-active variable damper: its command is set by the sign "
     "of F_d v_r and clipped to [1000, 30000] N s/m)"),
    ({**SKY, "limits": {"f_max": 5e3, "bandwidth": "10 Hz"}},
     "a force actuator with a 15.9 ms lag"),
    ({"law": "add", "dampers": ["front"], "gain": "4000 kg", "sample_rate": "500 Hz"},
     "law 'add' is not linear"),
])
def test_controllers_without_linear_equivalent_are_refused(entry: dict[str, Any], text: str
                                                            ) -> None:
    m = quarter([entry])
    for call in (lambda: frequency_model(m, linearize=True), lambda: linearized(m)):
        with pytest.raises(InputError) as exc:
            call()
        msg = str(exc.value)
        assert "\n" not in msg and "control[0] on front.damper0" in msg and text in msg, msg


def test_response_cli(tmp_path: Path, capsys: Any) -> None:
    import json

    p = write(tmp_path, [{**SKY, "sample_rate": "1 kHz"}])
    code, _out, err = run(capsys, "response", str(p), "--json")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--sampled-as-continuous" in err
    code, out, err = run(capsys, "response", str(p), "--json", "--sampled-as-continuous")
    assert code == 0, err
    got = json.loads(out)
    hz = sorted(md["frequency_hz"] for md in got["modes"])
    want = sorted(abs(x) / (2 * np.pi) for x in hand_eigenvalues(C_SKY))
    assert np.allclose(hz, want, rtol=1e-9)
    p = write(tmp_path, [{**SKY, "limits": {"c_min": 1e3, "c_max": 3e4}}])
    code, _out, err = run(capsys, "response", str(p), "--linear")
    assert code == 2 and "Traceback" not in err
    assert "control[0] on front.damper0 has no linear equivalent" in err
