"""The engine's results stay what they were: runs of the built-in trucks against reference runs
stored before the engine was restructured (``tests/data/engine_reference.npz``, produced by the
engine of commit a6590d4 on a seeded class C road: 6 s at 60 km/h, outputs every 40 ms).

The same RK4 on the same model gives the same numbers; only the order of floating-point sums
changed (padded rows of ``G`` and of ``M^-1 G^T`` instead of dense products), which moves the
last digits: agreement to 1e-12 of each channel's largest value.

One exception, with its reason: the road under a tyre is linear between profile points, so its
rate jumps at each point. When a tyre's position at a stage time falls exactly on a profile point
(the unladen trucks: the CG at the axles' reference, the offsets and the travel per half step
are round multiples of the 5 cm grid), the last-digit difference decides which side's slope the
tyre's damper sees, a jump of some newtons that the run then carries. Those runs are compared
by their RMS difference (within 1e-2 of each channel's standard deviation: the physics is the
same, the kink sampled from the other side). The bound was 1e-3 until the kernels' fast-math
flags lost 'arcp' (reciprocals, so that a lane of a batch divides as its single run does): the
road's index is now an exact division of the position by the grid step, which puts such a tyre
on the same side of the profile point at every on-grid stage, where the reciprocal's rounding
had put it on either (measured: up to 0.6 % of a tyre force's standard deviation).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.vehicle import load_vehicle

DATA = Path(__file__).parent / "data"
META = json.loads((DATA / "engine_reference.json").read_text())


@pytest.mark.parametrize("name", list(META))
def test_engine_reproduces_the_stored_reference(name: str) -> None:
    ref = np.load(DATA / "engine_reference.npz")
    m = META[name]
    road = generate_profile(road_class="C", length=400.0, n_tracks=2, track_width=2.0, seed=7)
    ds = simulate(load_vehicle(name), road, speed=60 / 3.6, duration=6.0, dt=m["dt"],
                  output_dt=0.04)
    assert list(map(str, ds["dof"].values)) == m["dofs"]
    got = {"displacement": ds["displacement"].values,
           "tire_force": ds["tire_force"].sel(tire=m["tires"]).values,
           "force": ds["force"].sel(element=m["elements"]).values}
    pos = ds["position"].values[:, None] + np.array(
        [c.offset for c in load_vehicle(name).contacts])[None, :]
    on_grid = bool(np.any(np.abs(pos / 0.05 - np.round(pos / 0.05)) < 1e-6))
    for var, a in got.items():
        b = ref[f"{name}/{var}"]
        assert a.shape == b.shape
        if on_grid:
            rms = np.sqrt(np.mean((a - b) ** 2, axis=0))
            assert np.all(rms <= 1e-2 * (b.std(axis=0) + 1e-12)), (var, rms / b.std(axis=0))
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max(),
                                       err_msg=var)
