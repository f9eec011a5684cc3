"""Mission items on the wire: checks before sending, ``MISSION_ITEM_INT`` both ways, result names.

Nothing is sent before :func:`validate_items` accepted every item: a value a MAVLink field
cannot carry (a param or altitude beyond float32, a latitude beyond int32 1e-7 degrees, an
infinite number) is refused up front, never discovered half-way through an upload. What a
vehicle sends back is checked by :func:`received_item_problem` before anyone uses it.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import f32
from mavplan.errors import InputError
from mavplan.mission.items import FILE_FRAME_OF, GLOBAL_FILE_FRAMES, MissionItem

#: Commands that belong in a geofence / rally "mission" (MAV_CMD_NAV_FENCE_*, NAV_RALLY_POINT).
_FENCE_COMMANDS = frozenset(range(5000, 5005))
_RALLY_COMMANDS = frozenset({5100})
#: MAV_FRAME numbers a mission item may carry (file numbering; MissionItem normalises _INT).
_KNOWN_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_MISSION,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    }
)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_FLOAT32_MAX = 3.4028234663852886e38


class MissionType(enum.IntEnum):
    """``MAV_MISSION_TYPE``: the three plans a vehicle stores separately."""

    MISSION = mavlink.MAV_MISSION_TYPE_MISSION
    FENCE = mavlink.MAV_MISSION_TYPE_FENCE
    RALLY = mavlink.MAV_MISSION_TYPE_RALLY


def result_name(result: int) -> str:
    """The ``MAV_MISSION_RESULT`` name of ``result`` (``MAV_MISSION_NO_SPACE`` for 4).

    >>> result_name(4)
    'MAV_MISSION_NO_SPACE'
    >>> result_name(200)
    'MAV_MISSION_RESULT 200 (unknown)'
    """
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    if entry is None or entry.name.endswith("ENUM_END"):
        return f"MAV_MISSION_RESULT {result} (unknown)"
    return entry.name


def item_to_message(
    item: MissionItem,
    seq: int,
    *,
    target_system: int,
    target_component: int,
    mission_type: int,
    current: bool = False,
    frame: int | None = None,
) -> mavlink.MAVLink_mission_item_int_message:
    """``item`` as the ``MISSION_ITEM_INT`` that carries it (``_INT`` frame, lat/lon in 1e-7 deg).

    ``frame``: the frame number to send instead (``Dialect.link_frame``: PX4 rally points).
    """
    return mavlink.MAVLink_mission_item_int_message(
        target_system,
        target_component,
        seq,
        item.link_frame if frame is None else frame,
        item.command,
        1 if current else 0,
        1 if item.autocontinue else 0,
        *item.params,
        item.lat_e7,
        item.lon_e7,
        item.alt_m,
        mission_type,
    )


def float32_decimal(value: float) -> float:
    """The shortest decimal that is the same float32: what a float32 field really says.

    Params and altitudes travel as float32, so 584.09 arrives as 584.0900268554688; written
    to a file that way it reads as noise. The shortest decimal with the same float32 value
    is what the sender meant (and what QGroundControl writes).

    >>> float32_decimal(584.0900268554688)
    584.09
    """
    return float(str(np.float32(value)))


def item_from_message(msg) -> MissionItem:
    """A ``MISSION_ITEM_INT`` (or legacy float ``MISSION_ITEM``) as a :class:`MissionItem`."""
    if msg.get_type() == "MISSION_ITEM":
        frame = msg.frame
        global_frame = frame in (
            mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        )
        x = int(round(msg.x * 1e7)) if global_frame else int(msg.x)
        y = int(round(msg.y * 1e7)) if global_frame else int(msg.y)
    else:
        x, y = msg.x, msg.y
    return MissionItem(
        command=msg.command,
        frame=msg.frame,
        params=tuple(float32_decimal(p) for p in (msg.param1, msg.param2, msg.param3, msg.param4)),
        lat_e7=x,
        lon_e7=y,
        alt_m=float32_decimal(msg.z),
        autocontinue=bool(msg.autocontinue),
    )


def validate_items(items: Sequence[MissionItem], mission_type: int) -> None:
    """Check the items before anything is sent; seq is the index, so they are contiguous.

    Args:
        items: the link items, seq 0 first (ArduPilot's home included).
        mission_type: the ``MAV_MISSION_TYPE`` they will travel as.

    Raises:
        InputError: naming the first bad item (``seq 3``) and what is wrong with it: more
            items than MISSION_COUNT can carry, a command of another mission type, an
            unknown frame, a latitude/longitude out of range, a non-finite altitude.
    """
    try:
        mtype = MissionType(mission_type)
    except ValueError:
        raise InputError(
            "mission", "mission_type", f"unknown MAV_MISSION_TYPE {mission_type}"
        ) from None
    if len(items) > 0xFFFF:
        raise InputError("mission", "", f"{len(items)} items; MISSION_COUNT carries at most 65535")
    for seq, item in enumerate(items):
        where = f"seq {seq}"
        if not isinstance(item, MissionItem):
            raise InputError("mission", where, f"expected a MissionItem, not {type(item).__name__}")
        cmd = item.command
        if mtype is MissionType.FENCE and cmd not in _FENCE_COMMANDS:
            raise InputError("mission", where, f"command {cmd} is not a geofence item (5000-5004)")
        if mtype is MissionType.RALLY and cmd not in _RALLY_COMMANDS:
            raise InputError("mission", where, f"command {cmd} is not a rally point (5100)")
        if mtype is MissionType.MISSION and (cmd in _FENCE_COMMANDS or cmd in _RALLY_COMMANDS):
            raise InputError(
                "mission", where, f"command {cmd} is a fence/rally item in a flight mission"
            )
        if not 0 <= cmd <= 0xFFFF:
            raise InputError("mission", where, f"command {cmd} does not fit MAV_CMD (uint16)")
        if item.frame not in _KNOWN_FRAMES:
            raise InputError("mission", where, f"frame {item.frame} is not a mission frame")
        for name, value in (("lat_e7", item.lat_e7), ("lon_e7", item.lon_e7)):
            if not _INT32_MIN <= value <= _INT32_MAX:
                raise InputError("mission", where, f"{name}={value} does not fit int32")
        if item.is_global:
            if abs(item.lat_e7) > 900_000_000:
                raise InputError(
                    "mission", where, f"latitude {item.lat_deg} deg is outside [-90, 90]"
                )
            if abs(item.lon_e7) > 1_800_000_000:
                raise InputError(
                    "mission", where, f"longitude {item.lon_deg} deg is outside [-180, 180]"
                )
        if not _fits_float32(item.alt_m):
            raise InputError(
                "mission", where, f"altitude {item.alt_m} m is not a finite float32 (param7)"
            )
        for i, param in enumerate(item.params):
            # NaN is MAVLink's "unset" (PX4's free yaw); anything else must be a float32.
            if not (math.isnan(param) or _fits_float32(param)):
                raise InputError(
                    "mission",
                    where,
                    f"param{i + 1} {param} does not fit a MAVLink float32 field "
                    f"(finite, |x| <= {_FLOAT32_MAX:.4g})",
                )


def _fits_float32(value: float) -> bool:
    """Finite, and finite once rounded to float32 (what the field carries)."""
    return math.isfinite(value) and math.isfinite(f32(value))


def received_item_problem(msg) -> str | None:
    """What is impossible about a ``MISSION_ITEM(_INT)`` a vehicle sent, or None.

    A mission item that a file cannot hold or a vehicle cannot fly (latitude beyond +-90
    degrees, an infinite or NaN altitude, an infinite param, an unknown frame) is no mission:
    it is reported with the values received, and nothing is written.

    >>> class Msg:
    ...     frame, x, y, z, param1, param2, param3, param4 = 6, 2**31 - 1, 0, 10.0, 0, 0, 0, 0
    ...     seq = 3
    ...     def get_type(self): return "MISSION_ITEM_INT"
    >>> received_item_problem(Msg())
    'seq 3: latitude 2147483647 (1e-7 deg) is outside [-90, 90] degrees'
    """
    frame = msg.frame
    where = f"seq {msg.seq}"
    file_frame = FILE_FRAME_OF.get(frame)
    if file_frame is None or file_frame not in _KNOWN_FRAMES:
        return f"{where}: frame {frame} is not a mission frame"
    if not all(math.isfinite(v) for v in (msg.x, msg.y)):
        return f"{where}: position {msg.x}, {msg.y} is not finite"
    if file_frame in GLOBAL_FILE_FRAMES:
        scale = 1 if msg.get_type() == "MISSION_ITEM_INT" else 1e7
        lat_e7, lon_e7 = msg.x * scale, msg.y * scale
        if abs(lat_e7) > 900_000_000:
            return f"{where}: latitude {msg.x} ({_unit(scale)}) is outside [-90, 90] degrees"
        if abs(lon_e7) > 1_800_000_000:
            return f"{where}: longitude {msg.y} ({_unit(scale)}) is outside [-180, 180] degrees"
    if not math.isfinite(msg.z):
        return f"{where}: altitude {msg.z} is not finite"
    for i, value in enumerate((msg.param1, msg.param2, msg.param3, msg.param4)):
        if math.isinf(value):
            return f"{where}: param{i + 1} is {value}"
    return None


def _unit(scale: float) -> str:
    return "1e-7 deg" if scale == 1 else "deg"


__all__ = [
    "MissionType",
    "float32_decimal",
    "item_from_message",
    "item_to_message",
    "received_item_problem",
    "result_name",
    "validate_items",
]
