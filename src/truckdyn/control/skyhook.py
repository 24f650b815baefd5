"""Skyhook control: a damper to the inertial "sky" on the body.

The desired force on the body at the mount is ``-c_sky z_b'`` (``z_b'`` the body's vertical
velocity at the damper's mount), so in the element frame ``F_d = c_sky z_b'`` (Karnopp, Crosby
& Harwood, "Vibration control using semi-active force generators", J. Eng. Ind. 96 (1974)
619-626). With an ideal actuator this is the linear skyhook; a semi-active damper follows it
where it can (``F_d v_r > 0``), clipped (continuous) or switching between ``c_max`` and ``c_min``
(on-off).
"""

from __future__ import annotations

from truckdyn.control.laws import Feedback, LawContext, LawSpec, register


def build(ctx: LawContext) -> list[Feedback]:
    c = ctx.gain()
    return [Feedback(ctx.zeros(), c * s.mount, ctx.zeros()) for s in ctx.sensors]


register(LawSpec("skyhook", build, linear=True, gain_unit="N*s/m",
                 doc="F_d = c_sky z_b' (Karnopp, Crosby & Harwood 1974)"))
