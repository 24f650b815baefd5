"""Imports every command module so that its commands register on the shared apps."""

from truckdyn.cli import (  # noqa: F401
    air_spring,
    control,
    damper,
    demo,
    identify,
    leaf_spring,
    report,
    response,
    road,
    structure,
    study,
    vehicle,
    wear,
)
