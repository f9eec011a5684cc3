"""What a terrain-frame mission needs from the vehicle (contract sections 10 and 12).

``mission.altitude_frame: terrain`` writes heights above the ground
(``MAV_FRAME_GLOBAL_TERRAIN_ALT``); the autopilot then follows the ground with its own terrain
data, which it does only with its terrain parameter set (ArduPilot ``TERRAIN_ENABLE 1``: the
dialect's ``terrain_parameter``). The ``parammission`` aggregation appends
:func:`terrain_requirements` to a mission's requirements.
"""

from __future__ import annotations

from mavplan.dialects import dialect_for
from mavplan.dialects.base import TERRAIN_FRAMES
from mavplan.mission.requirements import VehicleRequirement

__all__ = ["terrain_requirements", "uses_terrain_frame"]


def uses_terrain_frame(items) -> bool:
    """Whether any item is in a terrain frame (either numbering)."""
    return any(getattr(item, "frame", None) in TERRAIN_FRAMES for item in items)


def terrain_requirements(autopilot, items) -> tuple[VehicleRequirement, ...]:
    """The requirement a mission whose ``items`` use a terrain frame puts on the vehicle of
    ``autopilot`` (a name, number or dialect); () when none does, or the autopilot has no
    such parameter."""
    if not uses_terrain_frame(items):
        return ()
    parameter = dialect_for(autopilot).terrain_parameter
    if parameter is None:
        return ()
    name, value = parameter
    return (
        VehicleRequirement(
            name,
            "equals",
            value,
            value,
            "mission.altitude_frame: terrain (heights above the ground: the autopilot "
            "follows its terrain data)",
        ),
    )
