"""Linear-quadratic regulator (LQR) for active suspensions, from truckdyn's linear state space.

The (linearised) passive vehicle ``x' = A x + B_u u + B_w w`` with ``x = [q, q']``
(:func:`truckdyn.solve.statespace.state_space`) and one force ``u_a`` per actuator (element
frame, tension positive: ``q'' += -M^-1 g_a u_a``, ``g_a`` the damper's row) minimises

    J = E[ sum_i w_i y_i^2 + rho sum_a u_a^2 ],    y = C_y x + E_y u

over the outputs ``y_i`` named in ``weights`` (any output of
:func:`truckdyn.solve.statespace.output_names`: ``accel:cg``, ``deflection:<damper>``,
``tire_force:<tyre>`` ...; an acceleration depends on ``u`` directly, ``E_y = Y_a M^-1 B``)
with ``rho`` the entry's ``force_weight``. With ``Q = C_y^T W C_y``, ``N = C_y^T W E_y``,
``R = E_y^T W E_y + rho I`` the optimal state feedback is ``u = -K x``, ``K = R^-1 (B_u^T P +
N^T)`` with ``P`` the stabilising solution of the algebraic Riccati equation ``A^T P + P A - (P
B_u + N) R^-1 (B_u^T P + N^T) + Q = 0`` (Anderson & Moore, *Optimal Control: Linear Quadratic
Methods*, 1990, ch. 2-3; for vehicle suspensions Hrovat, "Survey of advanced suspension
developments and related optimal control applications", Automatica 33 (1997) 1781-1817). The
road is the disturbance ``w`` and does not enter ``K``; every state is taken as measured (no
estimator). A nonlinear passive vehicle is linearised first (describing functions,
:func:`truckdyn.solve.statespace.frequency_model`).
"""

from __future__ import annotations

import math

import numpy as np

from truckdyn.control.laws import Feedback, LawContext, LawSpec, register
from truckdyn.errors import InputError


def design(ctx: LawContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(K, A, B_u)`` of the entry (``u = -K x``, ``x = [q, q']``)."""
    from scipy.linalg import solve_continuous_are

    from truckdyn.solve.statespace import frequency_model, linear_system, output_matrices

    e = ctx.entry
    w = ctx.where
    if ctx.entry.gain is not None:
        raise InputError(f"{w}.gain: law 'lqr' has weights and force_weight, not a gain")
    if not e.weights:
        raise InputError(f"{w}.weights: law 'lqr' needs the weights of its outputs "
                         "(e.g. weights = {{ 'accel:cg' = 1.0 }})")
    if e.force_weight is None:
        raise InputError(f"{w}.force_weight: law 'lqr' needs the weight of the actuator "
                         "forces (1/N^2)")
    for name, val in e.weights.items():
        if not (math.isfinite(val) and val >= 0):
            raise InputError(f"{w}.weights.{name}: must be finite and >= 0, got {val!r}")
    lin, _ = frequency_model(ctx.model, linearize=True)
    s = linear_system(lin)
    n = s.n_dof
    try:
        om = output_matrices(s, list(e.weights))
    except InputError as exc:
        raise InputError(f"{w}.weights: {exc}") from None
    minv = np.linalg.inv(s.M)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ s.K
    a[n:, n:] = -minv @ s.C
    gu = np.array([sn.rel for sn in ctx.sensors]).T  # (n, na)
    bu = np.vstack([np.zeros_like(gu), -minv @ gu])
    cy = np.hstack([om.Yq + om.Ya @ a[n:, :n], om.Yv + om.Ya @ a[n:, n:]])
    ey = om.Ya @ bu[n:]
    wm = np.diag(np.array(list(e.weights.values()), dtype=float))
    q = cy.T @ wm @ cy
    nn = cy.T @ wm @ ey
    r = ey.T @ wm @ ey + float(e.force_weight) * np.eye(gu.shape[1])
    try:
        p = solve_continuous_are(a, bu, q, r, s=nn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(f"{w}.weights: no stabilising LQR solution ({exc})") from None
    k = np.linalg.solve(r, bu.T @ p + nn.T)
    return k, a, bu


def build(ctx: LawContext) -> list[Feedback]:
    k, _, _ = design(ctx)
    n = ctx.model.n_dof
    return [Feedback(-k[i, :n], -k[i, n:], ctx.zeros()) for i in range(len(ctx.sensors))]


register(LawSpec("lqr", build, linear=True, gain_unit="",
                 doc="u = -K x from the Riccati equation (Anderson & Moore 1990)"))
