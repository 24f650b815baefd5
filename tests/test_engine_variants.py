"""The engine's variant without structure and controller code gives the same bits.

:func:`truckdyn.solve.engine.integrate` passes ``None`` for the structures (and their modal
step) of a run without any, and for the controllers of a passive vehicle, so that numba prunes
their code at compile time. The oracle is the engine's full variant: the same compiled
function called with the (empty) structure and controller data, the code every run took
before. Every output must be the same bits, for both schemes and for vehicles with each kind
of element state (leaf springs, Besinger dampers, air springs).
"""

from __future__ import annotations

import numpy as np
import pytest
from numba.core import types

from truckdyn.road.generate import generate_profile
from truckdyn.solve import engine
from truckdyn.solve.simulate import VehicleRun, _prepare
from truckdyn.vehicle import load_vehicle

OUTPUTS = ("q", "qd", "qdd", "x", "f", "r", "s", "eta", "etad", "cmd", "pw", "status")


def _outputs(pr) -> engine.Outputs:
    return engine.make_outputs(pr.nrec, pr.n, pr.ne, pr.nc, int(pr.sd.omega.shape[0]),
                               pr.output_dtype, int(pr.ctl.el.shape[0]))


@pytest.mark.parametrize("name", ["quarter-truck", "two-axle-planar-seat",
                                  "five-axle-artic-spatial"])
@pytest.mark.parametrize("scheme", ["rk4", "exponential"])
def test_the_plain_variant_equals_the_full_one(name: str, scheme: str) -> None:
    m = load_vehicle(name)
    spatial = m.mode == "spatial"
    road = generate_profile(road_class="C", length=300.0, n_tracks=2 if spatial else 1,
                            track_width=2.0 if spatial else None, seed=4)
    dt = 4e-3 if scheme == "rk4" else 8e-3
    pr = _prepare([VehicleRun(m, 60 / 3.6)], road, 4.0, None, dt, 8e-3, False, "float64",
                  None, scheme)
    assert pr.sd.omega.shape[0] == 0 and pr.ctl.el.shape[0] == 0
    args = (pr.nstate, pr.s_init, pr.dt, pr.nsteps, pr.rec_every, np.zeros(pr.n),
            np.zeros(pr.n))
    plain = _outputs(pr)
    engine.integrate(pr.vm, pr.ctl, pr.rd, pr.sd, pr.ms, pr.xs, *args, plain)
    full = _outputs(pr)
    xs = pr.xs if pr.xs.on != 0 else None
    engine._integrate(pr.vm, pr.ctl, pr.rd, pr.sd, pr.ms, xs, *args, full)
    assert plain.status[0] == engine.OK
    assert np.abs(plain.f).max() > 0  # the run moved: the comparison below is not of zeros
    for key in OUTPUTS:
        a, b = getattr(plain, key), getattr(full, key)
        assert a.shape == b.shape and np.array_equal(a, b), key
    # the two calls ran two compiled variants: the plain one's structure and controller
    # arguments typed None, the full one's not
    kinds = {(sig[1] == types.none, sig[3] == types.none, sig[4] == types.none)
             for sig in engine._integrate.signatures}
    assert (True, True, True) in kinds and (False, False, False) in kinds
