"""Acceleration-driven damping (ADD).

Savaresi, Silani & Bittanti ("Acceleration-driven-damper (ADD): an optimal control algorithm
for comfort-oriented semiactive suspensions", J. Dyn. Sys., Meas., Control 127 (2005) 218-229)
show that the damping that minimises the body's acceleration switches to ``c_max`` when
``z_b'' v_r > 0`` (body acceleration and extension rate of the same sign) and to ``c_min``
otherwise. Here ``F_d = g z_b''`` (``g`` in kg = N s^2/m, the entry's ``gain``): on-off it is
exactly Savaresi's switching rule, continuous it asks the damper for ``g z_b''`` where it can.
The acceleration is a sensor of a sampled controller (``sample_rate`` required): it reads the
last acceleration the engine evaluated, as a real controller reads its accelerometer just
before it updates the command.
"""

from __future__ import annotations

from truckdyn.control.laws import Feedback, LawContext, LawSpec, register
from truckdyn.errors import InputError


def build(ctx: LawContext) -> list[Feedback]:
    if ctx.entry.sample_rate is None:
        raise InputError(f"{ctx.where}.sample_rate: law 'add' reads the body acceleration: "
                         "give the controller's sample rate")
    g = ctx.gain()
    return [Feedback(ctx.zeros(), ctx.zeros(), g * s.mount) for s in ctx.sensors]


register(LawSpec("add", build, linear=False, gain_unit="kg",
                 doc="F_d = g z_b''; on-off: c_max iff z_b'' v_r > 0 (Savaresi et al. 2005)"))
