"""Groundhook control: a damper from the axle to the ground, against dynamic tyre loads.

The desired force on the axle is ``-c_g z_a'`` (``z_a'`` the axle's vertical velocity at the
damper's lower end); the damper pushes the axle with ``+F`` (tension positive), so
``F_d = -c_g z_a'`` (Valasek, Novak, Sika & Vaculin, "Extended ground-hook: new concept of
semi-active control of truck's suspension", Vehicle System Dynamics 27 (1997) 289-303).
"""

from __future__ import annotations

from truckdyn.control.laws import Feedback, LawContext, LawSpec, register


def build(ctx: LawContext) -> list[Feedback]:
    c = ctx.gain()
    return [Feedback(ctx.zeros(), -c * s.axle, ctx.zeros()) for s in ctx.sensors]


register(LawSpec("groundhook", build, linear=True, gain_unit="N*s/m",
                 doc="F_d = -c_g z_a' (Valasek et al. 1997)"))
