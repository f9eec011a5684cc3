"""Parameter files of a mission's vehicle requirements (contract section 10): QGroundControl's
``.params`` and Mission Planner / MAVProxy's ``.param``, holding only the parameters the
mission depends on, each at the value ``upload --set-params`` writes (``set_to``).

* ``.params`` (QGroundControl, ``ParameterManager::writeParametersToStream`` in
  ``src/FactSystem/ParameterManager.cc``): a ``#`` comment header as QGroundControl writes it,
  then one tab-separated line per parameter: vehicle id, component id, name, value,
  ``MAV_PARAM_TYPE``. The type is the one the firmware gives the parameter (the dialect's
  parameter table): QGroundControl skips a line whose type differs from the vehicle's. Floats
  are written with 18 decimals as QGroundControl does, integers as integers.
* ``.param`` (Mission Planner ``ParamFile.cs`` ``SaveParamFile``; pymavlink's
  ``MAVParmDict.load`` reads it too): ``NAME,VALUE`` a line, sorted by name, ``#`` comments.

A file sets a whole value: a ``bits set`` requirement is written with the bits OR'ed into the
firmware's default (``FENCE_TYPE`` 7 stays 7; ``--set-params`` ORs them into the vehicle's own
value instead). A requirement on "any of" a family of parameters (a gripper output,
``SERVOn_FUNCTION 28``) is the vehicle's wiring: a comment only.
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, dialect_for
from mavplan.mission.requirements import VehicleRequirement

__all__ = ["format_mp_param", "format_qgc_params", "param_value_text"]

_FLOAT_TYPES = frozenset({mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_REAL64})
#: QGroundControl's "Stack" line per autopilot.
_STACK = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", mavlink.MAV_AUTOPILOT_PX4: "PX4 Pro"}


def param_value_text(value: float, param_type: int) -> str:
    """A value as QGroundControl writes it: 18 decimals for a float, an integer otherwise.

    >>> param_value_text(1000, 9), param_value_text(1500.0, 6)
    ('1000.000000000000000000', '1500')
    """
    if param_type in _FLOAT_TYPES:
        return f"{float(value):.18f}"
    return str(int(round(value)))


def _short_value(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def _rows(requirements: Sequence[VehicleRequirement], dialect: Dialect):
    """(writable rows (requirement, param_type, value), comment lines)."""
    rows, notes = [], []
    for req in requirements:
        spec = dialect.parameter(req.param)
        if req.any_of:
            notes.append(
                f"{req.param} {req.required_text()}: one of {req.any_of[0]}..{req.any_of[-1]} "
                f"(the vehicle's wiring, not set here): {req.why}"
            )
        elif spec is None:
            notes.append(f"{req.param} {req.required_text()} (type unknown, not set): {req.why}")
        else:
            # A bitmask gets the bits OR'ed into the firmware's default (FENCE_TYPE 7 stays 7,
            # MIS_OPTIONS 0 becomes 4): a file sets the whole value.
            value = req.value_to_set(spec.default) if req.need == "bits set" else req.set_to
            rows.append((req, spec.param_type, value))
    return rows, notes


def _requirement_comment(req: VehicleRequirement) -> str:
    extra = " (written with the firmware's default bits)" if req.need == "bits set" else ""
    reboot = " (takes effect after a reboot)" if req.reboot else ""
    return f"{req.param} {req.required_text()}{extra}{reboot}: {req.why}"


def format_qgc_params(
    requirements: Sequence[VehicleRequirement],
    autopilot: int | str | Dialect,
    *,
    mission_name: str,
    vehicle_id: int = 1,
    component_id: int = 1,
) -> str:
    """The QGroundControl ``.params`` text (see the module)."""
    dialect = dialect_for(autopilot)
    rows, notes = _rows(requirements, dialect)
    lines = [
        f"# Onboard parameters for Vehicle {vehicle_id}",
        "#",
        f"# Stack: {_STACK.get(dialect.mav_autopilot, dialect.name)}",
        "# Vehicle: Multi-Rotor",
        f"# Version: the parameters the mission {mission_name} depends on (written by mavplan)",
        "# Git Revision: ",
        "#",
        *(f"# {_requirement_comment(req)}" for req, _, _ in rows),
        *(f"# {note}" for note in notes),
        "#",
        "# Vehicle-Id Component-Id Name Value Type",
    ]
    for req, param_type, value in sorted(rows, key=lambda row: row[0].param):
        text = param_value_text(value, param_type)
        lines.append(f"{vehicle_id}\t{component_id}\t{req.param}\t{text}\t{param_type}")
    return "\n".join(lines) + "\n"


def format_mp_param(
    requirements: Sequence[VehicleRequirement],
    autopilot: int | str | Dialect,
    *,
    mission_name: str,
) -> str:
    """The Mission Planner / MAVProxy ``.param`` text (see the module)."""
    dialect = dialect_for(autopilot)
    rows, notes = _rows(requirements, dialect)
    lines = [
        f"# the parameters the mission {mission_name} depends on (written by mavplan)",
        *(f"# {_requirement_comment(req)}" for req, _, _ in rows),
        *(f"# {note}" for note in notes),
    ]
    for req, _, value in sorted(rows, key=lambda row: row[0].param):
        lines.append(f"{req.param},{_short_value(value)}")
    return "\n".join(lines) + "\n"
