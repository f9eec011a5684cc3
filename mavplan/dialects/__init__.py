"""Autopilot dialects: the one place that knows how PX4, ArduPilot and a generic MAVLink
vehicle differ (``docs/design.md``, "Dialects").

Look a dialect up once, from the ``MAV_AUTOPILOT`` number a HEARTBEAT or a file carries or from
a scenario's name, with :func:`dialect_for`, and ask it.

>>> dialect_for("ardupilot").home_in_mission
True
>>> dialect_for(12).name, dialect_for(99).name
('px4', 'generic')
"""

from __future__ import annotations

from mavplan.dialects.ardupilot import ARDUPILOT
from mavplan.dialects.base import (
    PARAM_TYPE_LIMITS,
    Dialect,
    ParamSpec,
    StoredItem,
    VehicleTimers,
    WireItem,
    decode_param_value,
    encode_param_value,
    f32,
    param_value_problem,
)
from mavplan.dialects.generic import GENERIC
from mavplan.dialects.px4 import PX4

#: The dialects a scenario or the command line can name.
DIALECTS: dict[str, Dialect] = {d.name: d for d in (PX4, ARDUPILOT)}
#: Every dialect by MAV_AUTOPILOT number (unknown numbers are :data:`GENERIC`) and by name.
BY_NUMBER: dict[int, Dialect] = {d.mav_autopilot: d for d in (PX4, ARDUPILOT, GENERIC)}
BY_NAME: dict[str, Dialect] = {d.name: d for d in BY_NUMBER.values()}


def dialect_for(key: int | str | Dialect) -> Dialect:
    """The dialect of a ``MAV_AUTOPILOT`` number (unknown: generic) or of a name.

    Raises:
        KeyError: an unknown name (the message lists the choices).
    """
    if isinstance(key, Dialect):
        return key
    if isinstance(key, str):
        try:
            return BY_NAME[key]
        except KeyError:
            raise KeyError(
                f"unknown autopilot {key!r}; expected one of {sorted(BY_NAME)}"
            ) from None
    return BY_NUMBER.get(int(key), GENERIC)


__all__ = [
    "ARDUPILOT",
    "BY_NAME",
    "BY_NUMBER",
    "DIALECTS",
    "GENERIC",
    "PARAM_TYPE_LIMITS",
    "PX4",
    "Dialect",
    "ParamSpec",
    "StoredItem",
    "VehicleTimers",
    "WireItem",
    "decode_param_value",
    "dialect_for",
    "encode_param_value",
    "f32",
    "param_value_problem",
]
