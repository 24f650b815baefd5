"""The controllers' outputs in a run's dataset.

``control_command`` (time, actuator): the command each controller wrote (a damping coefficient
in N s/m for a semi-active damper, a force in N for an actuator; the element follows it after
its lag, within its limits); ``control_power`` (time, actuator): the power the controlled
element absorbs, ``P = F v`` (W; ``F`` its force, tension positive, ``v`` its extension rate):
positive when it dissipates, negative when it supplies energy (only an actuator can). The
attribute ``control`` lists the actuators (law, device, limits, timing) as JSON. The actuator
coordinate is the controlled damper's name; ``actuator_element`` the element that acts (the
damper itself, or ``<damper>.actuator`` in parallel with it).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from truckdyn.vehicle.model import VehicleModel

Extra = tuple[dict[str, Any], dict[str, Any], dict[str, Any]]


def control_extra(model: VehicleModel, cmd: np.ndarray, pw: np.ndarray,
                  extra: Extra | None = None) -> Extra:
    """The control variables, coordinates and attributes (added to ``extra``, if given)."""
    acts = model.controls
    data: dict[str, Any] = {
        "control_command": (("time", "actuator"), np.asarray(cmd), {
            "units": "N s/m (variable damper), A (MR damper) or N (actuator)",
            "long_name": "controller command"}),
        "control_power": (("time", "actuator"), np.asarray(pw), {
            "units": "W", "long_name": "power absorbed by the controlled element (F v; "
            "negative: supplied)"}),
    }
    coords: dict[str, Any] = {
        "actuator": ("actuator", [a.name for a in acts]),
        "actuator_element": ("actuator", [model.elements[a.element].name for a in acts]),
        "actuator_device": ("actuator", [a.device for a in acts]),
    }
    attrs = {"control": json.dumps([a.summary() for a in acts], default=float)}
    if extra is not None:
        data = {**extra[0], **data}
        coords = {**extra[1], **coords}
        attrs = {**extra[2], **attrs}
    return data, coords, attrs
