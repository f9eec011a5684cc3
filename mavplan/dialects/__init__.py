"""Autopilot dialects: the one place that knows how PX4, ArduPilot and a generic MAVLink
vehicle differ (``docs/design.md``, "Dialects").

Look a dialect up once, from the ``MAV_AUTOPILOT`` number a HEARTBEAT or a file carries or from
a scenario's name, with :func:`dialect_for`, and ask it. Adding an autopilot is one module (a
:class:`Dialect` subclass) and one :func:`register_dialect` call here.

>>> dialect_for("ardupilot").home_in_mission
True
>>> dialect_for(12).name, dialect_for(99).name
('px4', 'generic')
"""

from __future__ import annotations

from mavplan.dialects.ardupilot import ARDUPILOT
from mavplan.dialects.base import (
    PARAM_TYPE_LIMITS,
    AirspaceRules,
    Dialect,
    FlightDefaults,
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
DIALECTS: dict[str, Dialect] = {}
#: Every dialect by MAV_AUTOPILOT number (unknown numbers are :data:`GENERIC`) and by name.
BY_NUMBER: dict[int, Dialect] = {}
BY_NAME: dict[str, Dialect] = {}


def register_dialect(dialect: Dialect, *, nameable: bool = True) -> Dialect:
    """Make ``dialect`` known by its name and ``MAV_AUTOPILOT`` number (and, when
    ``nameable``, to scenarios and the command line); returns it.

    Raises:
        ValueError: another dialect has its name or number.
    """
    for held in (BY_NAME.get(dialect.name), BY_NUMBER.get(dialect.mav_autopilot)):
        if held is not None and held is not dialect:
            raise ValueError(f"{held!r} has the name or number of {dialect!r}")
    BY_NAME[dialect.name] = dialect
    BY_NUMBER[dialect.mav_autopilot] = dialect
    if nameable:
        DIALECTS[dialect.name] = dialect
    return dialect


def unregister_dialect(dialect: Dialect) -> None:
    """Forget a dialect :func:`register_dialect` made known (tests of a made-up autopilot)."""
    if BY_NUMBER.get(dialect.mav_autopilot) is dialect:
        del BY_NUMBER[dialect.mav_autopilot]
    for table in (BY_NAME, DIALECTS):
        if table.get(dialect.name) is dialect:
            del table[dialect.name]


register_dialect(PX4)
register_dialect(ARDUPILOT)
register_dialect(GENERIC, nameable=False)


def named_dialect(number: int) -> Dialect | None:
    """The dialect a scenario can name whose ``MAV_AUTOPILOT`` is ``number``, else None (a
    generic or unknown autopilot).

    >>> named_dialect(3).name, named_dialect(0)
    ('ardupilot', None)
    """
    dialect = BY_NUMBER.get(number)
    return dialect if dialect is not None and DIALECTS.get(dialect.name) is dialect else None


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
    "AirspaceRules",
    "BY_NAME",
    "BY_NUMBER",
    "DIALECTS",
    "GENERIC",
    "PARAM_TYPE_LIMITS",
    "PX4",
    "Dialect",
    "FlightDefaults",
    "ParamSpec",
    "StoredItem",
    "VehicleTimers",
    "WireItem",
    "decode_param_value",
    "dialect_for",
    "encode_param_value",
    "f32",
    "param_value_problem",
    "named_dialect",
    "register_dialect",
    "unregister_dialect",
]
