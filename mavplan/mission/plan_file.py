"""QGroundControl ``.plan`` files (JSON): format and parse, strings in and out.

What QGroundControl's loader (``PlanMasterController::loadFromFile``,
``MissionController::_loadJsonMissionFileV2``, ``MissionItem::load``) and MAVSDK's
``MissionImport::parse_json`` require, and so what :func:`format_plan` writes:

* top level: ``fileType`` "Plan", ``version`` 1, ``groundStation``, and all of ``mission``,
  ``geoFence`` and ``rallyPoints`` (QGC refuses a plan without them; MAVSDK fails the whole
  import when ``geoFence`` or ``rallyPoints`` is missing), even when empty; they carry the
  mission's :class:`~mavplan.mission.airspace.Airspace` (fences and rally points, as
  QGroundControl's ``GeoFenceController`` and ``RallyPointController`` write them);
* ``mission``: ``version`` 2, ``firmwareType`` (``MAV_AUTOPILOT``), ``vehicleType``
  (``MAV_TYPE``), ``cruiseSpeed``, ``hoverSpeed``, ``plannedHomePosition`` [lat, lon, alt
  AMSL] and ``items``;
* each item a ``SimpleItem`` with ``autoContinue`` (bool), ``command``, ``doJumpId``
  (1-based: QGC numbers home 0), ``frame`` and ``params`` of exactly 7 numbers
  (param1-4, latitude, longitude, altitude) where ``null`` stands for NaN.

A plan QGroundControl made may also hold ``ComplexItem`` entries: :func:`parse_plan` reads a
survey's or a corridor scan's generated items, which QGroundControl stores in the file
(``TransectStyleComplexItem.Items``) and uploads in their place, and refuses, naming it, any
complex item that stores only parameters (a structure scan, a landing pattern).

The home position is not one of the items, for either autopilot: QGC keeps it in
``plannedHomePosition`` and MAVSDK inserts it as seq 0 itself when the vehicle is ArduPilot.
Keys are sorted and indented as QGroundControl writes them, so the same mission always gives
the same bytes.
"""

from __future__ import annotations

import json
import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.airspace import format_geofence_json, parse_geofence_json
from mavplan.mission.commands import mission_command_problem
from mavplan.mission.items import (
    GLOBAL_FILE_FRAMES,
    HomePosition,
    Mission,
    MissionItem,
    deg_to_e7,
)
from mavplan.mission.json_reader import JsonReader
from mavplan.validation import (
    ALTITUDE_RANGE_M,
    INT32_MAX,
    MAX_SPEED_M_S,
    MIN_SPEED_M_S,
    UINT16_MAX,
    Problem,
    float32,
    fmt,
    json_nesting_ok,
    json_number_hooks,
    json_type_name,
    number,
    whole_between,
)

#: Frames a mission file may use (file numbering; the ``_INT`` twins are accepted on parse).
SUPPORTED_FILE_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_MISSION,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
GROUND_STATION = "mavplan"
_PLAN_VERSION = 1
_MISSION_VERSION = 2
#: Largest .plan text, in characters (65,535 items take about 25 MB as QGC indents them).
MAX_PLAN_CHARS = 64 * 1024 * 1024
#: Deepest JSON nesting accepted (a plan needs 6; geofence polygons 7).
MAX_PLAN_NESTING = 32
#: Items in one mission: MISSION_COUNT is a uint16.
MAX_MISSION_ITEMS = UINT16_MAX


def frame_name(frame: int) -> str:
    """The ``MAV_FRAME`` name of a frame number, for error messages.

    >>> frame_name(3)
    'MAV_FRAME_GLOBAL_RELATIVE_ALT'
    """
    entry = mavlink.enums["MAV_FRAME"].get(frame)
    return entry.name if entry is not None else f"unknown frame {frame}"


def item_x_value(item: MissionItem) -> float:
    """param5 as files write it: degrees for global frames, the raw integer otherwise.

    ``MISSION_ITEM_INT`` carries x as an integer: 1e-7 degrees in a global frame, the param
    itself in ``MAV_FRAME_MISSION`` (MAVSDK's importer applies no scaling there either).
    """
    return item.lat_deg if item.is_global else float(item.lat_e7)


def item_y_value(item: MissionItem) -> float:
    """param6 as files write it (see :func:`item_x_value`)."""
    return item.lon_deg if item.is_global else float(item.lon_e7)


def check_item_writable(item: MissionItem, where: str) -> None:
    """Refuse an item no file can hold; ``ValueError`` names ``where`` and the problem."""
    if item.frame not in SUPPORTED_FILE_FRAMES:
        raise ValueError(f"{where}: frame {item.frame} ({frame_name(item.frame)}) is not supported")
    if not 0 <= item.command <= 65535:
        raise ValueError(f"{where}: command {item.command} is not a MAV_CMD number (0-65535)")
    for i, value in enumerate(item.params):
        if math.isinf(value):
            raise ValueError(f"{where}: param{i + 1} is {value}, which no mission file can hold")
        problem = param_problem(value)
        if problem:
            raise ValueError(f"{where}: param{i + 1} {problem}")
    # What the readers refuse is never written either (a DO_CHANGE_SPEED above the sane limit).
    bad_param = command_param_problem(item.command, item.params)
    if bad_param is not None:
        raise ValueError(f"{where}: param{bad_param[0] + 1}: {bad_param[1]}")
    if item.is_global and not (abs(item.lat_e7) <= 90 * 10**7 and abs(item.lon_e7) <= 180 * 10**7):
        raise ValueError(
            f"{where}: latitude/longitude {item.lat_e7}/{item.lon_e7} (1e-7 degrees) are "
            "outside [-90, 90] / [-180, 180] degrees"
        )
    if not math.isfinite(item.alt_m) and item.is_global:
        raise ValueError(f"{where}: altitude is {item.alt_m}; a position needs a finite altitude")
    if math.isinf(item.alt_m):
        raise ValueError(f"{where}: param7 is {item.alt_m}, which no mission file can hold")
    problem = altitude_problem(item.alt_m) if item.is_global else param_problem(item.alt_m)
    if problem:
        raise ValueError(f"{where}: param7 {problem}")


def command_param_problem(command: int, params: tuple[float, ...]) -> tuple[int, str] | None:
    """A param that is a physical quantity out of its sane range: ``(index, why)`` or ``None``.

    >>> command_param_problem(178, (1.0, 1e30, -1.0, 0.0))
    (1, 'DO_CHANGE_SPEED speed 1e+30 m/s is above 100 m/s')
    """
    if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        speed = params[1]
        if math.isfinite(speed) and speed > MAX_SPEED_M_S:
            return 1, f"DO_CHANGE_SPEED speed {fmt(speed)} m/s is above {fmt(MAX_SPEED_M_S)} m/s"
    return None


def check_home_writable(alt_amsl_m: float, lat_e7: int = 0, lon_e7: int = 0) -> None:
    """Refuse a home position no file can hold (``ValueError``)."""
    if not (abs(lat_e7) <= 90 * 10**7 and abs(lon_e7) <= 180 * 10**7):
        raise ValueError(
            f"home latitude/longitude {lat_e7}/{lon_e7} (1e-7 degrees) are outside "
            "[-90, 90] / [-180, 180] degrees"
        )
    if not math.isfinite(alt_amsl_m):
        raise ValueError(f"home altitude must be finite, not {alt_amsl_m}")
    problem = altitude_problem(alt_amsl_m)
    if problem:
        raise ValueError(f"home {problem}")


def check_mission_writable(mission: Mission, as_what: str) -> None:
    """Refuse (``ValueError``) a fence or rally mission, or a home no file can hold, before a
    file is written ``as_what`` (``as .plan items``, ``to a .waypoints file``)."""
    if mission.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
        raise ValueError(
            f"only flight missions (mission_type {mavlink.MAV_MISSION_TYPE_MISSION}) can be written "
            f"{as_what}, not mission_type {mission.mission_type}"
        )
    home = mission.home
    check_home_writable(home.alt_amsl_m, home.lat_e7, home.lon_e7)


def param_problem(value: float) -> str | None:
    """Why a param (NaN allowed) cannot travel in MAVLink's float32, or ``None``."""
    try:
        float32(value)
    except Problem as p:
        return p.problem
    return None


def altitude_problem(alt_m: float) -> str | None:
    """Why a position's altitude is not one a multirotor flies, or ``None``."""
    lo, hi = ALTITUDE_RANGE_M
    if not lo <= alt_m <= hi:
        return f"altitude {fmt(alt_m)} m is outside [{fmt(lo)}, {fmt(hi)}] m"
    return param_problem(alt_m)  # z travels as a float32 too


def _param_json(value: float) -> float | None:
    return None if math.isnan(value) else value


def _item_json(item: MissionItem, index: int) -> dict[str, Any]:
    check_item_writable(item, f"item {index}")
    return {
        "autoContinue": bool(item.autocontinue),
        "command": int(item.command),
        "doJumpId": index + 1,
        "frame": int(item.frame),
        "params": [
            *(_param_json(p) for p in item.params),
            item_x_value(item),
            item_y_value(item),
            _param_json(item.alt_m),
        ],
        "type": "SimpleItem",
    }


def format_plan(mission: Mission) -> str:
    """The QGroundControl ``.plan`` text of a mission.

    Args:
        mission: a mission (``mission_type`` must be ``MAV_MISSION_TYPE_MISSION``).

    Returns:
        The JSON text, newline-terminated; the same mission always gives the same text.

    Raises:
        ValueError: an item no file can hold (infinite param, unsupported frame), or a
            fence/rally mission.
    """
    check_mission_writable(mission, "as .plan items")
    home = mission.home
    geo_fence, rally_points = format_geofence_json(mission.airspace)
    document = {
        "fileType": "Plan",
        "geoFence": geo_fence,
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": float(mission.cruise_speed_m_s),
            "firmwareType": int(mission.autopilot),
            "hoverSpeed": float(mission.hover_speed_m_s),
            "items": [_item_json(item, i) for i, item in enumerate(mission.items)],
            "plannedHomePosition": [home.lat_deg, home.lon_deg, float(home.alt_amsl_m)],
            "vehicleType": int(mission.vehicle_type),
            "version": _MISSION_VERSION,
        },
        "rallyPoints": rally_points,
        "version": _PLAN_VERSION,
    }
    return json.dumps(document, indent=4, sort_keys=True, allow_nan=False) + "\n"


# ----------------------------------------------------------------------------- parsing


class _Reader(JsonReader):
    """Typed look-ups into the parsed JSON that raise MissionFileError with the key path.

    The checks of single values are :mod:`mavplan.validation`'s, shared with the scenario
    and ``.waypoints`` readers.
    """

    def get(self, obj: dict, key: str, path: str, *, required: bool = True) -> Any:
        if key not in obj:
            if required:
                raise self.fail(path, "is missing")
            return None
        return obj[key]

    def object(self, obj: dict, key: str, path: str) -> dict:
        return self.typed(self.get(obj, key, path), dict, "an object", path)

    def array(self, obj: dict, key: str, path: str) -> list:
        return self.typed(self.get(obj, key, path), list, "an array", path)

    def number(self, value: Any, path: str) -> float:
        self.is_number(value, path)
        try:
            return number(value)
        except Problem as p:
            raise self.fail(path, p.problem) from None

    def param(self, value: Any, path: str) -> float:
        """param1-4 (and param7 off a position): a float32 number, ``null`` for NaN."""
        if value is None:
            return math.nan
        x = self.number(value, path)
        problem = param_problem(x)
        if problem:
            raise self.fail(path, problem)
        return x

    def altitude(self, value: Any, path: str) -> float:
        x = self.number(value, path)
        problem = altitude_problem(x)
        if problem:
            raise self.fail(path, problem)
        return x

    def integer(self, value: Any, path: str, *, lo: int, hi: int) -> int:
        self.is_number(value, path)
        try:
            return whole_between(value, lo, hi)
        except Problem as p:
            raise self.fail(path, p.problem) from None

    def version(self, obj: dict, path: str, expected: int) -> None:
        value = self.get(obj, "version", path)
        if isinstance(value, bool) or value != expected:
            shown = (
                json.dumps(value) if not isinstance(value, dict | list) else json_type_name(value)
            )
            raise self.fail(path, f"is {shown[:40]}; only version {expected} is supported")

    def latitude_e7(self, value: Any, path: str) -> int:
        lat = self.number(value, path)
        if not -90.0 <= lat <= 90.0:
            raise self.fail(path, f"latitude {fmt(lat)} is outside [-90, 90]")
        return deg_to_e7(lat)

    def longitude_e7(self, value: Any, path: str) -> int:
        lon = self.number(value, path)
        if not -180.0 <= lon <= 180.0:
            raise self.fail(path, f"longitude {fmt(lon)} is outside [-180, 180]")
        return deg_to_e7(lon)


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (QGroundControl writes null for NaN)")


#: The complex items whose generated mission items QGroundControl stores in the file, in
#: ``TransectStyleComplexItem.Items`` (QGroundControl's ``TransectStyleComplexItem::save``):
#: a survey and a corridor scan. A structure scan or a landing pattern stores only its
#: parameters, from which QGroundControl generates the items when it loads the plan.
TRANSECT_COMPLEX_ITEMS = frozenset({"survey", "CorridorScan"})


def _parse_items(r: _Reader, value: Any, path: str) -> list[MissionItem]:
    """A ``SimpleItem`` as one item; a survey or corridor scan ``ComplexItem`` as the simple
    items QGroundControl generated and stored inside it (what it uploads for it)."""
    if isinstance(value, dict) and value.get("type") == "ComplexItem":
        kind = value.get("complexItemType")
        shown = json.dumps(kind) if isinstance(kind, str) else json_type_name(kind)
        if kind not in TRANSECT_COMPLEX_ITEMS:
            raise r.fail(
                f"{path}.complexItemType",
                f"a {shown} ComplexItem stores only its parameters, not the mission items "
                "QGroundControl generates from them; mavplan reads SimpleItems and the items "
                "stored in survey and corridor scan ComplexItems (upload the plan from "
                "QGroundControl, then mavplan download it)",
            )
        transect = value.get("TransectStyleComplexItem")
        stored = transect.get("Items") if isinstance(transect, dict) else None
        if not isinstance(stored, list) or not stored:
            raise r.fail(
                f"{path}.TransectStyleComplexItem.Items",
                f"this {shown} ComplexItem holds no generated items (QGroundControl stores "
                "them there when it saves a plan); open and save it in QGroundControl",
            )
        inner = f"{path}.TransectStyleComplexItem.Items"
        return [_parse_item(r, item, f"{inner}[{k}]") for k, item in enumerate(stored)]
    return [_parse_item(r, value, path)]


def _parse_item(r: _Reader, value: Any, path: str) -> MissionItem:
    if not isinstance(value, dict):
        raise r.fail(path, f"must be an object, not {json_type_name(value)}")
    item_type = r.get(value, "type", f"{path}.type")
    if item_type != "SimpleItem":
        raise r.fail(
            f"{path}.type",
            f'must be "SimpleItem" (or a survey or corridor scan "ComplexItem"), not '
            f"{json.dumps(item_type)}",
        )
    command = r.integer(
        r.get(value, "command", f"{path}.command"), f"{path}.command", lo=0, hi=UINT16_MAX
    )
    problem = mission_command_problem(command)
    if problem:
        raise r.fail(f"{path}.command", problem)
    frame = r.integer(r.get(value, "frame", f"{path}.frame"), f"{path}.frame", lo=0, hi=255)
    if frame not in SUPPORTED_FILE_FRAMES:
        raise r.fail(
            f"{path}.frame",
            f"frame {frame} ({frame_name(frame)}) is not supported; expected a global frame "
            "(0, 3, 10 or their _INT twins) or 2 (MAV_FRAME_MISSION)",
        )
    auto = r.get(value, "autoContinue", f"{path}.autoContinue")
    if not isinstance(auto, bool):
        raise r.fail(f"{path}.autoContinue", f"must be true or false, not {json_type_name(auto)}")
    if "doJumpId" in value:
        r.integer(value["doJumpId"], f"{path}.doJumpId", lo=0, hi=UINT16_MAX + 1)
    params = r.array(value, "params", f"{path}.params")
    if len(params) != 7:
        raise r.fail(
            f"{path}.params",
            f"has {len(params)} values; a SimpleItem has exactly 7 (param1-4, latitude, longitude, altitude)",
        )

    def param(i: int) -> float:
        return r.param(params[i], f"{path}.params[{i}]")

    is_global = frame in GLOBAL_FILE_FRAMES or frame in {
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
    if is_global:
        lat_e7 = r.latitude_e7(params[4], f"{path}.params[4]")
        lon_e7 = r.longitude_e7(params[5], f"{path}.params[5]")
        alt_m = r.altitude(params[6], f"{path}.params[6]")
    else:
        raw = []
        for i in (4, 5):
            x = 0.0 if params[i] is None else r.number(params[i], f"{path}.params[{i}]")
            if x != int(x) or abs(x) > INT32_MAX:
                raise r.fail(
                    f"{path}.params[{i}]",
                    f"is {fmt(x)}; in {frame_name(frame)} it travels as a 32-bit integer, so it "
                    "must be a whole number",
                )
            raw.append(int(x))
        lat_e7, lon_e7 = raw
        alt_m = param(6)
    command_params = (param(0), param(1), param(2), param(3))
    bad_param = command_param_problem(command, command_params)
    if bad_param:
        raise r.fail(f"{path}.params[{bad_param[0]}]", bad_param[1])
    return MissionItem(
        command=command,
        frame=frame,
        params=command_params,
        lat_e7=lat_e7,
        lon_e7=lon_e7,
        alt_m=alt_m,
        autocontinue=auto,
    )


def parse_plan(text: str, source: str) -> Mission:
    """Read a QGroundControl ``.plan`` text into a :class:`Mission`.

    Args:
        text: the file's content.
        source: where it came from (a path or ``<string>``), for error messages.

    Returns:
        The mission: items in file order (home not among them), home from
        ``plannedHomePosition``, autopilot from ``firmwareType``, vehicle from ``vehicleType``
        (``MAV_TYPE_GENERIC`` when absent), speeds from ``cruiseSpeed``/``hoverSpeed``.

    Raises:
        MissionFileError: the text is not a plan QGroundControl and MAVSDK would load; the
            message names the key path (``mission.items[3].params``) and what is wrong.
    """
    r = _Reader(str(source))
    if not text.strip():
        raise r.fail("", "the file is empty")
    if len(text) > MAX_PLAN_CHARS:
        raise r.fail("", f"is {len(text):,} characters long; a plan has at most {MAX_PLAN_CHARS:,}")
    if not json_nesting_ok(text, MAX_PLAN_NESTING):
        raise r.fail("", f"not valid JSON for a plan: nested more than {MAX_PLAN_NESTING} deep")
    try:
        document = json.loads(text, parse_constant=_refuse_constant, **json_number_hooks(text))
    except json.JSONDecodeError as exc:
        raise r.fail(
            f"line {exc.lineno} column {exc.colno}", f"not valid JSON: {exc.msg}"
        ) from None
    except (ValueError, RecursionError) as exc:
        raise r.fail("", f"not valid JSON: {exc}") from None
    if not isinstance(document, dict):
        raise r.fail("", f"the top level must be an object, not {json_type_name(document)}")
    file_type = r.get(document, "fileType", "fileType")
    if file_type != "Plan":
        raise r.fail("fileType", f'is {json.dumps(file_type)}; a plan file has "Plan"')
    r.version(document, "version", _PLAN_VERSION)
    ground_station = r.get(document, "groundStation", "groundStation")
    if not isinstance(ground_station, str):
        raise r.fail("groundStation", f"must be a string, not {json_type_name(ground_station)}")
    mission_json = r.object(document, "mission", "mission")
    r.version(mission_json, "mission.version", _MISSION_VERSION)
    # Both are required (QGroundControl refuses a plan without them), even when empty.
    airspace = parse_geofence_json(
        r.get(document, "geoFence", "geoFence"),
        r.get(document, "rallyPoints", "rallyPoints"),
        str(source),
    )

    autopilot = r.integer(
        r.get(mission_json, "firmwareType", "mission.firmwareType"),
        "mission.firmwareType",
        lo=0,
        hi=255,
    )
    vehicle_type = mavlink.MAV_TYPE_GENERIC
    if "vehicleType" in mission_json:
        vehicle_type = r.integer(mission_json["vehicleType"], "mission.vehicleType", lo=0, hi=255)
    speeds: dict[str, Any] = {}
    for key, attr in (("cruiseSpeed", "cruise_speed_m_s"), ("hoverSpeed", "hover_speed_m_s")):
        if key in mission_json:
            speed = r.number(mission_json[key], f"mission.{key}")
            if not MIN_SPEED_M_S <= speed <= MAX_SPEED_M_S:
                raise r.fail(
                    f"mission.{key}",
                    f"must be a speed from {fmt(MIN_SPEED_M_S)} to {fmt(MAX_SPEED_M_S)} m/s, "
                    f"not {fmt(speed)}",
                )
            speeds[attr] = speed

    home_json = r.array(mission_json, "plannedHomePosition", "mission.plannedHomePosition")
    if len(home_json) != 3:
        raise r.fail(
            "mission.plannedHomePosition",
            f"has {len(home_json)} values; expected [latitude, longitude, altitude AMSL]",
        )
    home = HomePosition(
        lat_e7=r.latitude_e7(home_json[0], "mission.plannedHomePosition[0]"),
        lon_e7=r.longitude_e7(home_json[1], "mission.plannedHomePosition[1]"),
        alt_amsl_m=r.altitude(home_json[2], "mission.plannedHomePosition[2]"),
    )
    items_json = r.array(mission_json, "items", "mission.items")
    if len(items_json) > MAX_MISSION_ITEMS:
        raise r.fail(
            "mission.items",
            f"has {len(items_json):,} items; a mission has at most {MAX_MISSION_ITEMS:,} "
            "(MISSION_COUNT is 16 bits)",
        )
    items = tuple(
        item
        for i, value in enumerate(items_json)
        for item in _parse_items(r, value, f"mission.items[{i}]")
    )
    if len(items) > MAX_MISSION_ITEMS:
        raise r.fail(
            "mission.items",
            f"holds {len(items):,} items with those of its ComplexItems; a mission has at most "
            f"{MAX_MISSION_ITEMS:,} (MISSION_COUNT is 16 bits)",
        )
    return Mission(
        items=items,
        home=home,
        autopilot=autopilot,
        vehicle_type=vehicle_type,
        airspace=airspace,
        **speeds,
    )
