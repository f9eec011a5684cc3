"""What every autopilot dialect answers, and the wire types its read-back model works on.

A dialect is the one place that knows how an autopilot differs from the MAVLink mission
protocol as written (https://mavlink.io/en/services/mission.html). The builder, the read-back
comparison, the transfer machines, the client and the simulated vehicle all ask a
:class:`Dialect`; none of them branches on the autopilot number. ``docs/design.md`` lists the
questions and says how to add a dialect.

The read-back model (:meth:`Dialect.store`) takes an item as it travels (:class:`WireItem`)
and returns what the autopilot stores and so sends back on a download (:class:`StoredItem`),
or the ``MAV_MISSION_RESULT`` it refuses the item with. The simulated vehicle's store and the
comparison after an upload both use it, so what the simulator does and what the comparison
expects cannot drift apart.

Float32 arithmetic is done where the autopilots use C ``float``: :func:`f32` rounds a double
to the nearest single, and a product or quotient of two singles computed in double then
rounded once more is the single-precision result (53 >= 2 * 24 + 2 bits).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, ClassVar, NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects.flight import FlightRules
from mavplan.mission.requirements import MissionFeatures, VehicleRequirement

if TYPE_CHECKING:
    from mavplan.dialects.returns import ReturnModel

M = mavlink
MISSION = M.MAV_MISSION_TYPE_MISSION
FENCE = M.MAV_MISSION_TYPE_FENCE
RALLY = M.MAV_MISSION_TYPE_RALLY

FENCE_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_FENCE_RETURN_POINT,
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
RALLY_COMMANDS = frozenset({M.MAV_CMD_NAV_RALLY_POINT})

ABSOLUTE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT})
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
TERRAIN_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_GLOBAL_FLOAT_FRAMES = frozenset(
    {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT}
)


def f32(value: float) -> float:
    """``value`` rounded to the nearest IEEE single (beyond its range: +-inf, as a C cast).

    >>> f32(0.1)
    0.10000000149011612
    >>> f32(1e39)
    inf
    """
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def u16(value: float) -> int:
    """C's float -> ``uint16_t`` as the autopilots compile it: truncate; NaN, negatives -> 0.

    >>> u16(2.9), u16(-1.0), u16(1e9)
    (2, 0, 65535)
    """
    if math.isnan(value) or value <= 0.0:
        return 0
    return int(min(value, 0xFFFF))


def u8(value: float) -> int:
    """C's float -> ``uint8_t``: truncate, clamped; NaN and negatives -> 0."""
    if math.isnan(value) or value <= 0.0:
        return 0
    return int(min(value, 0xFF))


def i8(value: float) -> int:
    """C's float -> ``int8_t``: truncate, clamped; NaN -> 0."""
    if math.isnan(value):
        return 0
    return int(max(-128.0, min(127.0, value)))


def i16(value: float) -> int:
    """C's float -> ``int16_t``: truncate, clamped; NaN -> 0."""
    if math.isnan(value):
        return 0
    return int(max(-32768.0, min(32767.0, value)))


class WireItem(NamedTuple):
    """A ``MISSION_ITEM_INT`` or ``MISSION_ITEM`` as it travels, fields as on the wire.

    Attributes:
        seq: sequence number.
        frame: ``MAV_FRAME`` as sent (either numbering).
        command: ``MAV_CMD``.
        current: the ``current`` flag.
        autocontinue: the ``autocontinue`` flag.
        params: param1..param4 as float32 values.
        x: latitude in 1e-7 deg (INT message) or in degrees (float message); param5 otherwise.
        y: longitude, as ``x``.
        z: altitude in metres (param7), a float32 value.
        mission_type: ``MAV_MISSION_TYPE``.
        is_int: True for ``MISSION_ITEM_INT``.
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, ...]
    x: float
    y: float
    z: float
    mission_type: int
    is_int: bool

    @classmethod
    def from_message(cls, msg) -> WireItem:
        """From a pymavlink ``MISSION_ITEM_INT`` or ``MISSION_ITEM`` message."""
        return cls(
            seq=msg.seq,
            frame=msg.frame,
            command=msg.command,
            current=msg.current,
            autocontinue=msg.autocontinue,
            params=(msg.param1, msg.param2, msg.param3, msg.param4),
            x=msg.x,
            y=msg.y,
            z=msg.z,
            mission_type=getattr(msg, "mission_type", MISSION),
            is_int=msg.get_type() == "MISSION_ITEM_INT",
        )

    @classmethod
    def of_item(
        cls, item, seq: int, mission_type: int = MISSION, frame: int | None = None
    ) -> WireItem:
        """A mission item (``mavplan.mission.items.MissionItem``) as ``MISSION_ITEM_INT``
        carries it: the ``_INT`` frame (or ``frame``), lat/lon in 1e-7 deg, float32 params
        and altitude."""
        return cls(
            seq=seq,
            frame=item.link_frame if frame is None else frame,
            command=item.command,
            current=int(seq == 0),
            autocontinue=int(item.autocontinue),
            params=tuple(f32(p) for p in item.params),
            x=item.lat_e7,
            y=item.lon_e7,
            z=f32(item.alt_m),
            mission_type=mission_type,
            is_int=True,
        )


class ParamSpec(NamedTuple):
    """One autopilot parameter: how the parameter protocol carries it and what it does.

    One row of a dialect's parameter table (``Dialect.parameters``; the tables are
    :mod:`mavplan.dialects.ardupilot_params` and :mod:`mavplan.dialects.px4_params`), written
    as ArduPilot's ``@Param`` blocks and PX4's ``module.yaml`` are: the facts beside their
    source, so that messages, docs and the simulated vehicle's defaults derive from it.

    Attributes:
        name: the parameter id (at most 16 characters).
        default: the multicopter default as the SITL builds of ``docs/design.md`` report it
            (ArduCopter 4.7.0-dev started from ArduPilot's ``copter.parm``, PX4 v1.15.4 SIH
            airframe 10040), in the parameter's own units.
        param_type: ``MAV_PARAM_TYPE`` the vehicle reports it with (``PARAM_VALUE.param_type``;
            a QGroundControl ``.params`` line of another type is skipped on load).
        units: the units of its value (``cm``, ``m/s``, ``bitmask``, ``enum``...).
        reboot: it takes effect only after the vehicle reboots.
        does: what it does to a mission, in one line.
        source: where it is declared and used in the autopilot's tree (``file:line``).
        note: where the SITL's value differs from the firmware's own default, or the vehicle
            hides the parameter (empty: nothing to add).
    """

    name: str
    default: float
    param_type: int
    units: str = ""
    reboot: bool = False
    does: str = ""
    source: str = ""
    note: str = ""


#: Integer MAV_PARAM_TYPEs and their struct formats (little endian, as MAVLink packs them).
_INT_PARAM_FORMATS = {
    M.MAV_PARAM_TYPE_UINT8: "<B",
    M.MAV_PARAM_TYPE_INT8: "<b",
    M.MAV_PARAM_TYPE_UINT16: "<H",
    M.MAV_PARAM_TYPE_INT16: "<h",
    M.MAV_PARAM_TYPE_UINT32: "<I",
    M.MAV_PARAM_TYPE_INT32: "<i",
}


#: The values each integer MAV_PARAM_TYPE holds, inclusive.
PARAM_TYPE_LIMITS: dict[int, tuple[int, int]] = {
    M.MAV_PARAM_TYPE_UINT8: (0, 0xFF),
    M.MAV_PARAM_TYPE_INT8: (-128, 127),
    M.MAV_PARAM_TYPE_UINT16: (0, 0xFFFF),
    M.MAV_PARAM_TYPE_INT16: (-32768, 32767),
    M.MAV_PARAM_TYPE_UINT32: (0, 0xFFFFFFFF),
    M.MAV_PARAM_TYPE_INT32: (-(2**31), 2**31 - 1),
}
_FLOAT32_MAX = 3.4028234663852886e38


def param_value_problem(spec: ParamSpec, value: float) -> str | None:
    """Why ``value`` cannot be written to the parameter ``spec``, or None.

    An integer type takes a whole number it can hold; a float a finite float32.

    >>> param_value_problem(ParamSpec("FENCE_TYPE", 7, M.MAV_PARAM_TYPE_INT8), 300)
    'FENCE_TYPE is an integer in [-128, 127], not 300'
    >>> param_value_problem(ParamSpec("FENCE_TYPE", 7, M.MAV_PARAM_TYPE_INT8), 15) is None
    True
    """
    value = float(value)
    if not math.isfinite(value):
        return f"{spec.name} must be a finite number, not {value}"
    limits = PARAM_TYPE_LIMITS.get(spec.param_type)
    if limits is not None:
        if value != int(value) or not limits[0] <= value <= limits[1]:
            shown = int(value) if value == int(value) else value
            return f"{spec.name} is an integer in [{limits[0]}, {limits[1]}], not {shown}"
    elif abs(value) > _FLOAT32_MAX:
        return f"{spec.name} {value:g} does not fit a float32"
    return None


def encode_param_value(value: float, param_type: int, *, bytewise: bool) -> float:
    """The ``param_value`` float field that carries ``value`` of ``param_type``.

    C cast (ArduPilot, ``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST``): the value as a float.
    Bytewise (PX4, ``..._PARAM_ENCODE_BYTEWISE``): an integer's bytes copied into the field's
    low bytes (the rest zero), read as a float; a float as itself.

    >>> encode_param_value(2, M.MAV_PARAM_TYPE_INT32, bytewise=False)
    2.0
    >>> encode_param_value(2, M.MAV_PARAM_TYPE_INT32, bytewise=True)  # 0x00000002 as a float
    2.802596928649634e-45
    """
    fmt = _INT_PARAM_FORMATS.get(param_type)
    if not bytewise or fmt is None:
        return f32(float(value))
    raw = struct.pack(fmt, int(value)).ljust(4, b"\0")
    return struct.unpack("<f", raw)[0]


def decode_param_value(raw: float, param_type: int, *, bytewise: bool) -> float:
    """The value a ``param_value`` field carries (the inverse of :func:`encode_param_value`).

    >>> decode_param_value(2.802596928649634e-45, M.MAV_PARAM_TYPE_INT32, bytewise=True)
    2.0
    """
    fmt = _INT_PARAM_FORMATS.get(param_type)
    if not bytewise or fmt is None:
        return float(raw)
    data = struct.pack("<f", raw)[: struct.calcsize(fmt)]
    return float(struct.unpack(fmt, data)[0])


class StoredItem(NamedTuple):
    """What an autopilot stores for one item and sends back on a download.

    The fields are :class:`~mavplan.mission.items.MissionItem`'s, in its order (file frame
    numbering, lat/lon in 1e-7 deg), so ``MissionItem(*stored)`` builds one.
    """

    command: int
    frame: int
    params: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    lat_e7: int = 0
    lon_e7: int = 0
    alt_m: float = 0.0
    autocontinue: bool = True


@dataclass(frozen=True)
class VehicleTimers:
    """The vehicle's own mission-protocol timers (what the simulated vehicle uses by default).

    Attributes:
        request_timeout_s: re-send a pending item request after this long.
        transfer_timeout_s: abandon a transfer after this long without a message.
    """

    request_timeout_s: float
    transfer_timeout_s: float


@dataclass(frozen=True)
class FlightDefaults:
    """The autopilot's default vertical speeds and accelerations in missions (what the flight
    estimate, :mod:`mavplan.estimate`, assumes the vehicle flies).

    Attributes:
        name: the dialect's name.
        climb_m_s: largest climb rate on a leg.
        descent_m_s: largest descent rate on a leg (and of a landing above the slow zone).
        takeoff_m_s: climb rate of NAV_TAKEOFF.
        land_m_s: final descent rate of a landing.
        land_slow_top_m, land_slow_bottom_m: heights above the ground between which the
            landing's descent rate ramps linearly from ``descent_m_s`` to ``land_m_s``
            (equal: a step).
        horizontal_accel_m_s2: horizontal acceleration limit (also in corners).
        vertical_accel_m_s2: vertical acceleration limit.
        rtl_altitude_m: the return altitude above home of RETURN_TO_LAUNCH.
    """

    name: str
    climb_m_s: float
    descent_m_s: float
    takeoff_m_s: float
    land_m_s: float
    land_slow_top_m: float
    land_slow_bottom_m: float
    horizontal_accel_m_s2: float
    vertical_accel_m_s2: float
    rtl_altitude_m: float


@dataclass(frozen=True)
class AirspaceRules:
    """What one autopilot takes for fences and rally points (``docs/airspace.md``).

    Attributes:
        name: the dialect whose rules they are (``px4`` or ``ardupilot``; a generic vehicle
            gets PX4's: the items as QGroundControl and MAVSDK send them).
        max_polygon_vertices: the vertex count field's range (ArduPilot keeps it in a uint8).
        rally_frames: the frames a rally item may travel in.
        rally_alt_whole_m: ArduPilot stores a rally altitude as int16 metres (truncating), so
            mavplan sends it rounded to the nearest metre and the read-back is exact.
        typical_max_fence_items: storage of a usual build (the dialect's ``capacity``); the
            vehicle decides (MISSION_ACK NO_SPACE) and
            :func:`~mavplan.mission.airspace.capacity_warnings` only warns.
        typical_max_rally_points: likewise for rally points.
        rally_alt_is_destination: the rally item's altitude is where the return ends (PX4:
            it lands there and returns ``RTL_RETURN_ALT`` above it); else it is the least
            altitude to return at (ArduPilot).
        fence_storage_bytes: the fence storage of a usual build in bytes, when the fence must
            also fit it (ArduCopter on a 16 KB board); None when only the item count counts.
    """

    name: str
    max_polygon_vertices: int
    rally_frames: frozenset[int]
    rally_alt_whole_m: bool
    typical_max_fence_items: int
    typical_max_rally_points: int
    rally_alt_is_destination: bool = False
    fence_storage_bytes: int | None = None


class Dialect:
    """One autopilot's answers. Subclasses set the class attributes and override the methods
    whose answer differs; one instance of each is registered in :mod:`mavplan.dialects`.

    Attributes:
        name: ``px4``, ``ardupilot``, ``generic`` (the scenario's ``vehicle.autopilot``).
        display_name: how a person is told the autopilot's name (``PX4``, ``ArduPilot``).
        mav_autopilot: the ``MAV_AUTOPILOT`` number its HEARTBEAT carries (QGC's
            ``firmwareType``).
        home_in_mission: home is mission seq 0 (uploaded first, read back as the vehicle's
            own home).
        atomic_upload: a failed upload leaves the old mission in place (else the vehicle
            overwrites it item by item, so a failure leaves a mix).
        flies_spline_waypoints: accepts ``MAV_CMD_NAV_SPLINE_WAYPOINT`` (82).
        default_mission_speed_m_s: the speed it flies missions at unless told; the builder
            adds a ``DO_CHANGE_SPEED`` when the profile's cruise speed differs.
        waypoint_yaw_param: honours a waypoint's param4 yaw (else ``CONDITION_YAW`` is needed).
        rtl_altitude_m: the altitude above home it climbs to (if lower) before flying straight
            home on return to launch, by default (ArduCopter ``RTL_ALT`` 1500 cm, PX4
            ``RTL_RETURN_ALT`` 30 m for multicopters); None when unknown. ``mission.rtl_altitude`` stands for
            the vehicle's own value.
        return_model: how its RTL / Return mode flies home from anywhere
            (:mod:`mavplan.dialects.returns`); None when unknown (no return is checked).
        unset_yaw_deg: what param4 says when the yaw is left to the autopilot.
        invalid_sequence_is_fatal: a ``MAV_MISSION_INVALID_SEQUENCE`` ACK ends an upload
            (ArduPilot keeps its upload open and re-requests).
        error_ack_may_be_busy: a ``MAV_MISSION_ERROR`` ACK may mean "busy" (answer to a
            late duplicate COUNT, or to a COUNT while serving our previous download).
        restarts_after_abort: a transfer it aborted with ``MAV_MISSION_ERROR`` after it began
            can safely be started again (it is idle, and the old mission stays).
        download_may_stall: it may stop answering a download without an ACK (its abort ACK
            lost), so a silent download is ended early and started again.
        capacity: items it holds per ``MAV_MISSION_TYPE``.
        timers: its own protocol timers.
        requests_with_int: asks for items with ``MISSION_REQUEST_INT`` (else the legacy
            ``MISSION_REQUEST``).
        param_bytewise: integer parameters travel bytewise in ``PARAM_VALUE`` /
            ``PARAM_SET`` (PX4), else as a C cast to float (ArduPilot).
        parameters: the autopilot's parameters a mission depends on, name -> row (its
            table module, ``docs/design.md`` "Parameters"); empty when unknown.
        fence_parameters: the parameters that decide whether the vehicle acts on an
            uploaded fence, with their defaults (``docs/airspace.md``).
        flight_defaults: its default vertical speeds and accelerations
            (:class:`FlightDefaults`), for the flight estimate; None when not known (a
            generic vehicle: no scenario names it).
        airspace: what it takes for fences and rally points (:class:`AirspaceRules`).
            uploaded fence, rows of ``parameters`` (``docs/airspace.md``).
        landing_approach_hold_s: the hold written at a landing's approach point.
        takeoff_after_landing: a NAV_TAKEOFF may follow a NAV_LAND within one mission (else
            a mission with a landing stop must be split at its landings).
        payload_wait_s: how long the mission waits at every DO_GRIPPER, seconds.
        change_speed_types: the DO_CHANGE_SPEED speed types (param1) its missions honour,
            from ``SPEED_TYPE_GROUNDSPEED`` 1, ``_CLIMB_SPEED`` 2, ``_DESCENT_SPEED`` 3.
        mission_climb_m_s, mission_descent_m_s: the vertical speeds it flies missions at by
            default (what the estimate assumes; written when it takes climb/descent types).
        stop_yaw_before_leaving: at a stop with a heading, the builder writes the turn so that
            it ends at the stop before the next leg (ArduCopter, whose CONDITION_YAW after a
            waypoint runs as the next leg starts); else the waypoint's param4 does it.
        flight_rules: how it flies a mission (the simulated vehicle's flight model).
    """

    name: ClassVar[str]
    display_name: ClassVar[str]
    mav_autopilot: ClassVar[int]
    home_in_mission: ClassVar[bool] = False
    atomic_upload: ClassVar[bool] = True
    flies_spline_waypoints: ClassVar[bool] = True
    default_mission_speed_m_s: ClassVar[float] = 5.0
    waypoint_yaw_param: ClassVar[bool] = True
    rtl_altitude_m: ClassVar[float | None] = None
    return_model: ClassVar[ReturnModel | None] = None
    unset_yaw_deg: ClassVar[float] = math.nan
    invalid_sequence_is_fatal: ClassVar[bool] = True
    error_ack_may_be_busy: ClassVar[bool] = True
    restarts_after_abort: ClassVar[bool] = False
    download_may_stall: ClassVar[bool] = False
    capacity: ClassVar[dict[int, int]] = {MISSION: 2000, FENCE: 64, RALLY: 8}
    timers: ClassVar[VehicleTimers] = VehicleTimers(0.25, 5.0)
    requests_with_int: ClassVar[bool] = True
    param_bytewise: ClassVar[bool] = False
    parameters: ClassVar[Mapping[str, ParamSpec]] = MappingProxyType({})
    fence_parameters: ClassVar[tuple[ParamSpec, ...]] = ()
    flight_defaults: ClassVar[FlightDefaults | None] = None
    airspace: ClassVar[AirspaceRules]
    #: Seconds to hold at a landing's approach point before NAV_LAND (param1 of that
    #: waypoint): an autopilot that starts the descent the moment it accepts the waypoint,
    #: still moving, drifts off the column (PX4); 0 where the landing itself stops first.
    landing_approach_hold_s: ClassVar[float] = 0.0

    def link_frame(self, item, mission_type: int) -> int:
        """The frame number ``item`` (a ``MissionItem``) travels with in ``MISSION_ITEM_INT``:
        the ``_INT`` frame (contract: positions travel with the ``_INT`` frames)."""
        return int(item.link_frame)
    takeoff_after_landing: ClassVar[bool] = True
    payload_wait_s: ClassVar[float] = 0.0
    change_speed_types: ClassVar[tuple[int, ...]] = (M.SPEED_TYPE_GROUNDSPEED,)
    mission_climb_m_s: ClassVar[float] = 3.0
    mission_descent_m_s: ClassVar[float] = 1.5
    stop_yaw_before_leaving: ClassVar[bool] = False

    def speed_change(self, params) -> tuple[str, float] | None:
        """What a DO_CHANGE_SPEED with ``params`` changes on this autopilot: ``("horizontal" |
        "climb" | "descent", m/s)``, or None (no change: a speed of 0 or less, -1 "unchanged").
        A speed type the autopilot does not take as such (PX4 reads every type's param2 as
        the cruise speed) is horizontal.

        >>> from mavplan.dialects import ARDUPILOT, PX4
        >>> ARDUPILOT.speed_change((2.0, 2.5, -1.0, 0.0)), PX4.speed_change((2.0, 2.5, -1.0, 0.0))
        (('climb', 2.5), ('horizontal', 2.5))
        """
        speed_type, speed = params[0], params[1]
        if not (math.isfinite(speed) and speed > 0):
            return None
        kinds = {M.SPEED_TYPE_CLIMB_SPEED: "climb", M.SPEED_TYPE_DESCENT_SPEED: "descent"}
        kind = kinds.get(int(speed_type)) if math.isfinite(speed_type) else None
        if kind is None or int(speed_type) not in self.change_speed_types:
            kind = "horizontal"
        return kind, float(speed)

    def flies_command(self, command: int) -> bool:
        """Whether a mission holding ``command`` is flown (PX4 rejects a whole mission with a
        command outside its list; ArduCopter skips an unknown one). The builder never writes
        one it does not fly."""
        return True

    # -- the vehicle's parameters a mission depends on (contract section 10) ---------------
    def requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        """Every parameter requirement of a mission's ``features`` (not merged: see
        :func:`mavplan.mission.requirements.merge_requirements`)."""
        out: list[VehicleRequirement] = []
        for why in features.land_and_continue:
            out += self.land_and_continue_requirements(why, features.ground_wait_s)
        for why in features.releases:
            out += self.release_requirements(why)
        for why in features.returns:
            out += self.return_requirements(features.return_alt_m, why)
        if features.rally is not None:
            out += self.rally_requirements(features.rally)
        if features.fence is not None:
            out += self.fence_requirements(features)
        if features.cruise_m_s is not None:
            out += self.speed_requirements(features)
        if features.terrain is not None:
            out += self.terrain_requirements(features.terrain)
        return out

    def land_and_continue_requirements(
        self, why: str, ground_wait_s: float
    ) -> list[VehicleRequirement]:
        """What makes it take off again after a mid-mission landing."""
        return []

    def release_requirements(self, why: str) -> list[VehicleRequirement]:
        """What makes a DO_GRIPPER release open a gripper."""
        return []

    def return_requirements(self, return_alt_m: float | None, why: str) -> list[VehicleRequirement]:
        """What makes its return fly as mavplan modelled it (``return_alt_m`` above the
        destination; None: not known, only the return's type)."""
        return []

    def rally_requirements(self, why: str) -> list[VehicleRequirement]:
        """What makes it choose among rally points as mavplan modelled it."""
        return []

    def fence_requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        """What makes it act on the uploaded fence, and no fence of its own cut the route."""
        return []

    def speed_requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        """What makes it fly the speeds the estimate used."""
        return []

    def terrain_requirements(self, why: str) -> list[VehicleRequirement]:
        """What makes it fly items in the terrain frame."""
        return []
    #: How it flies a mission (``mavplan.dialects.flight``), for the simulated vehicle;
    #: None: the simulated vehicle of this dialect does not fly.
    flight_rules: ClassVar[FlightRules | None] = None

    def upload_is_atomic(self, mission_type: int) -> bool:
        """A failed upload of ``mission_type`` leaves the previous items in place."""
        return self.atomic_upload

    # -- parameters ------------------------------------------------------------------------
    def encode_param(self, value: float, param_type: int) -> float:
        """``value`` as this autopilot's ``PARAM_SET`` / ``PARAM_VALUE`` carries it."""
        return encode_param_value(value, param_type, bytewise=self.param_bytewise)

    def decode_param(self, raw: float, param_type: int) -> float:
        """The value in a ``PARAM_VALUE`` of this autopilot."""
        return decode_param_value(raw, param_type, bytewise=self.param_bytewise)

    def parameter(self, name: str) -> ParamSpec | None:
        """The row of ``name`` in this autopilot's parameter table, or None."""
        return self.parameters.get(name)

    def fence_problems(self, values: dict[str, float]) -> list[str]:
        """Why the vehicle will not act on an uploaded fence, given ``fence_parameters``'
        values (one sentence each; empty: it will)."""
        return []

    def fence_enable_values(self, values: dict[str, float]) -> dict[str, float]:
        """The parameters to set (name -> value) so that it acts on an uploaded fence."""
        return {}

    def validate_fence(self, items) -> str | None:
        """What the vehicle says when a whole fence (stored items, seq order) is refused at
        the end of its upload, or None when it takes it."""
        return None

    # -- the read-back model -------------------------------------------------------------
    def store(self, item: WireItem) -> tuple[int, StoredItem | None]:
        """What the autopilot does with one received item.

        Returns:
            ``(MAV_MISSION_ACCEPTED, what it sends back)``, or ``(an error result, None)``.
            The base answer: float32 params and altitude kept as sent, the file frame.
        """
        if item.is_int or item.frame not in _GLOBAL_FLOAT_FRAMES:
            lat_e7, lon_e7 = int(item.x), int(item.y)
        else:
            lat_e7, lon_e7 = round(item.x * 1e7), round(item.y * 1e7)
        return M.MAV_MISSION_ACCEPTED, StoredItem(
            item.command,
            _file_frame(item.frame),
            tuple(f32(p) for p in item.params),
            lat_e7,
            lon_e7,
            f32(item.z),
            bool(item.autocontinue),
        )

    def home_item(self, lat_e7: int, lon_e7: int, alt_amsl_m: float) -> StoredItem:
        """Home as the seq-0 item a download returns (meaningful when ``home_in_mission``)."""
        return StoredItem(
            M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, (0.0,) * 4, lat_e7, lon_e7, alt_amsl_m
        )

    def readback_alt_tolerance_m(self) -> float:
        """How far a real vehicle's read-back altitude may be from the model's (0: exact)."""
        return 0.0

    def expected_readback(self, sent, mission_type: int = MISSION) -> list[StoredItem | None]:
        """What a download should return after ``sent`` (link items, seq = index) was stored.

        None where the model has no answer: the vehicle's own home at seq 0, or an item the
        model says the autopilot would have refused (it cannot be on the vehicle).
        """
        out: list[StoredItem | None] = []
        for seq, item in enumerate(sent):
            if self.home_in_mission and seq == 0 and mission_type == MISSION:
                out.append(None)
                continue
            wire = WireItem.of_item(item, seq, mission_type, self.link_frame(item, mission_type))
            result, stored = self.store(wire)
            out.append(stored if result == M.MAV_MISSION_ACCEPTED else None)
        return out

    # -- flight modes --------------------------------------------------------------------
    def in_mission(self, mav_type: int, custom_mode: int) -> bool:
        """Whether a HEARTBEAT's custom mode (custom mode flag set) is "flying the mission"."""
        return False

    def heartbeat_mode(self, *, armed: bool, flying_mission: bool) -> tuple[int, int]:
        """(base_mode, custom_mode) a vehicle of this autopilot reports (the simulator's)."""
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if flying_mission:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        return base | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0), 0

    # -- what a person is told -----------------------------------------------------------
    def after_cancelled_upload(self) -> str:
        """What the vehicle holds after an upload cancelled (or failed) before its end."""
        if self.atomic_upload:
            return f"{self.name} keeps its previous mission"
        return f"{self.name} may hold part of the new mission"

    def __repr__(self) -> str:
        return f"<dialect {self.name} (MAV_AUTOPILOT {self.mav_autopilot})>"


def _file_frame(frame: int) -> int:
    """The non-``_INT`` frame number (file numbering)."""
    return {
        M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    }.get(frame, frame)


def round_up(value: float, step: float) -> float:
    """``value`` rounded up to a multiple of ``step`` (what ``--set-params`` writes for an
    ``at least`` bound: a round number with room above it).

    >>> round_up(812.4, 10), round_up(820, 10)
    (820.0, 820.0)
    """
    return float(math.ceil(value / step - 1e-9) * step)
