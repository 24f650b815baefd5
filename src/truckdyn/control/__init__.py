"""Semi-active and active suspension control: controllers inside the compiled engine.

A vehicle file's ``[[control]]`` entries (:mod:`truckdyn.control.schema`) put a controller
between sensors and the suspension dampers they name. :func:`truckdyn.control.build.
attach_controls` turns each into **actuators**: a controlled element
(:mod:`truckdyn.components.controlled`: a variable damper in place of the passive damper, or a
force actuator in parallel with it) and the law's **feedback rows**, so that the desired force
(N, tension positive in the element frame) is

    F_d = g_q . q + g_v . q' + g_a . q''

with ``q`` the vehicle's coordinates (from static equilibrium). Every law registered in
:mod:`truckdyn.control.laws` (skyhook, groundhook, hybrid, acceleration-driven damping, LQR)
builds these rows from the sensors a real system has (the damper's relative velocity, the body's
velocity or acceleration at the damper's mount) or, for LQR, from the linear state space. The
engine (:mod:`truckdyn.control.kernels`) evaluates them without Python: continuous controllers
at every Runge-Kutta stage, sampled ones at their own rate with a zero-order hold, optionally
through a first-order sensor filter and a delay, and maps ``F_d`` to the device's command
(a damping coefficient within ``[c_min, c_max]``, or a force within ``+-f_max``). Theory and
sources: ``docs/theory/control.md``.
"""
