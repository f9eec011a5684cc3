"""Airspace as data: geofence polygons and circles, a breach return point, rally points.

What the vehicle is told about the zones the planner avoided (``docs/airspace.md`` says what
each autopilot does with it, and why these choices):

* :class:`Airspace` holds :class:`FencePolygon` / :class:`FenceCircle` zones (inclusion or
  exclusion), an optional :class:`FenceReturnPoint` and :class:`RallyPoint` s, in WGS84
  degrees on the 1e-7 degree grid that ``MISSION_ITEM_INT`` carries, so the values, the
  ``.plan`` file and the items on the vehicle are the same numbers (the values live in
  :mod:`mavplan.mission.fence`, which the mission model imports; this module re-exports them).
* :func:`airspace_items` / :func:`airspace_from_items`: the fence and rally mission items
  (``MAV_MISSION_TYPE_FENCE`` / ``_RALLY``) as QGroundControl's ``GeoFenceManager`` and
  MAVSDK's importer send them, per dialect, and back.
* :func:`format_geofence_json` / :func:`parse_geofence_json`: the ``.plan`` file's
  ``geoFence`` and ``rallyPoints`` objects exactly as QGroundControl writes them, and a reader
  whose errors name the file and the key path (``geoFence.polygons[1].polygon[3]``).
* :func:`inclusion_polygon_for_bounds`, :func:`exclusion_zone_polygon`,
  :func:`exclusion_zone_circle` (local metres, pure) and :func:`fence_polygon_from_local`,
  :func:`fence_circle_from_local`, :func:`rally_point_from_local` (through a
  :class:`~mavplan.geodesy.LocalFrame`): the fence of a scene (:mod:`mavplan.mission.scene_fence`).
* :func:`fence_violations`: the legs of a path a fence would stop
  (:mod:`mavplan.mission.fence_violations`).

Every name of those two modules is importable from here too.

Local coordinates are the scenario's: metres, x east, y north, z up (``docs/scenario-format.md``).
Polygons are written clockwise seen from above, as QGroundControl's plan-file documentation
asks; the autopilots' inside tests do not depend on the winding.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from mavplan.dialects import AirspaceRules, Dialect, dialect_for
from mavplan.errors import InputError
from mavplan.mission.fence import (
    CMD_FENCE_CIRCLE_EXCLUSION,
    CMD_FENCE_CIRCLE_INCLUSION,
    CMD_FENCE_POLYGON_EXCLUSION,
    CMD_FENCE_POLYGON_INCLUSION,
    CMD_FENCE_RETURN_POINT,
    CMD_RALLY_POINT,
    FRAME_AMSL,
    FRAME_RELATIVE,
    FRAME_TERRAIN,
    MAX_RADIUS_M,
    RALLY_FRAMES,
    Airspace,
    FenceCircle,
    FencePolygon,
    FenceReturnPoint,
    RallyPoint,
    clockwise,
    polygon_problem,
)
from mavplan.mission.fence_violations import METRES_PER_DEGREE, FenceViolation, fence_violations
from mavplan.mission.items import MissionItem, deg_to_e7
from mavplan.mission.json_reader import JsonReader
from mavplan.mission.scene_fence import (
    edge_error_m,
    exclusion_zone_circle,
    exclusion_zone_polygon,
    fence_circle_from_local,
    fence_polygon_from_local,
    inclusion_polygon_for_bounds,
    rally_point_from_local,
)
from mavplan.validation import json_type_name

if TYPE_CHECKING:  # only for annotations: this module imports neither pyproj nor geodesy
    pass

#: Versions of the .plan objects (QGroundControl GeoFenceController, QGCFencePolygon,
#: QGCFenceCircle, RallyPointController). Rally version 3 (QGC master: points with a frame)
#: is read; version 2 is written because MAVSDK and QGroundControl 4.x read only that.
GEOFENCE_VERSION = 2
FENCE_POLYGON_VERSION = 1
FENCE_CIRCLE_VERSION = 1
RALLY_VERSION_WRITTEN = 2
RALLY_VERSIONS_READ = (2, 3)


# ------------------------------------------------------------------------ dialects -> items


def airspace_rules(dialect: str | Dialect) -> AirspaceRules:
    """The fence and rally rules of a dialect (or of its name; they live in the dialect:
    :attr:`mavplan.dialects.Dialect.airspace`); ``KeyError`` names the choices."""
    return dialect_for(dialect).airspace


def _fence_item(
    command: int, frame: int, param1: float, lat_deg: float, lon_deg: float, alt_m: float = 0.0
) -> MissionItem:
    # autocontinue False and params 2-4 zero: as QGC and MAVSDK send them, and as both
    # autopilots return them (their reply packets are zero-filled).
    return MissionItem(
        command=command,
        frame=frame,
        params=(float(param1), 0.0, 0.0, 0.0),
        lat_e7=deg_to_e7(lat_deg),
        lon_e7=deg_to_e7(lon_deg),
        alt_m=float(alt_m),
        autocontinue=False,
    )


def rally_item_alt_m(point: RallyPoint, dialect_name: str | Dialect) -> float:
    """The altitude a rally item carries for the dialect (ArduPilot: whole metres, int16).

    >>> rally_item_alt_m(RallyPoint(47.0, 8.0, 30.6), "ardupilot")
    31.0
    >>> rally_item_alt_m(RallyPoint(47.0, 8.0, 30.6), "px4")
    30.6
    """
    rules = airspace_rules(dialect_name)
    if not rules.rally_alt_whole_m:
        return point.alt_m
    alt = float(math.floor(point.alt_m + 0.5))
    if not -32768.0 <= alt <= 32767.0:
        raise ValueError(
            f"rally point altitude {point.alt_m} m does not fit ArduPilot's int16 metres"
        )
    return alt


def airspace_items(
    airspace: Airspace, dialect_name: str | Dialect
) -> tuple[tuple[MissionItem, ...], tuple[MissionItem, ...]]:
    """The fence and rally mission items of an airspace, as the autopilot takes them.

    Order and content follow QGroundControl's ``GeoFenceManager::sendToVehicle`` (and
    MAVSDK's ``import_qgroundcontrol_mission``, item for item): every polygon's vertices in
    order, each ``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION`` (5001) or ``_EXCLUSION`` (5002)
    with param1 = the polygon's vertex count; then each circle, ``..._CIRCLE_INCLUSION``
    (5003) or ``_EXCLUSION`` (5004) with param1 = radius; then the return point (5000,
    relative altitude) if any. Fence items travel in ``MAV_FRAME_GLOBAL`` with altitude 0
    (fences are 2-D, both autopilots ignore it), params 2-4 = 0 (PX4 ignores param2, the
    "inclusion group", and returns 0), autocontinue 0. Rally points are
    ``MAV_CMD_NAV_RALLY_POINT`` (5100) in the point's frame, params 0, autocontinue 0.

    The two dialects get the same items except that ArduPilot's rally altitude is rounded to
    whole metres (it keeps int16 metres). The caller puts them in a
    :class:`~mavplan.mission.items.Mission` with ``mission_type`` FENCE or RALLY to upload
    them (no home item: ArduPilot's seq 0 home is for the flight mission only).

    Args:
        airspace: the zones and points.
        dialect_name: a dialect or its name (``px4``, ``ardupilot``; a generic vehicle
            gets PX4's rules).

    Returns:
        ``(fence_items, rally_items)``; either may be empty.

    Raises:
        KeyError: an unknown dialect.
        ValueError: something the dialect cannot hold: a polygon of more vertices than its
            count field, a rally frame it refuses (ArduPilot: relative only; PX4: no
            terrain frame), a rally altitude outside ArduPilot's int16 metres.
    """
    rules = airspace_rules(dialect_name)
    fence: list[MissionItem] = []
    for i, polygon in enumerate(airspace.polygons):
        count = len(polygon.vertices_lat_lon_deg)
        if count > rules.max_polygon_vertices:
            raise ValueError(
                f"polygon {i} has {count} vertices; {rules.name} holds at most "
                f"{rules.max_polygon_vertices} in one polygon"
            )
        fence.extend(
            _fence_item(polygon.command, FRAME_AMSL, count, lat, lon)
            for lat, lon in polygon.vertices_lat_lon_deg
        )
    for circle in airspace.circles:
        lat, lon = circle.center_lat_lon_deg
        fence.append(_fence_item(circle.command, FRAME_AMSL, circle.radius_m, lat, lon))
    if airspace.breach_return is not None:
        ret = airspace.breach_return
        fence.append(
            _fence_item(
                CMD_FENCE_RETURN_POINT, FRAME_RELATIVE, 0.0, ret.lat_deg, ret.lon_deg, ret.alt_m
            )
        )
    rally: list[MissionItem] = []
    for i, point in enumerate(airspace.rally_points):
        if point.frame not in rules.rally_frames:
            raise ValueError(
                f"rally point {i} is in frame {point.frame}; {rules.name} takes rally points in "
                f"frame{'s' if len(rules.rally_frames) > 1 else ''} {sorted(rules.rally_frames)}"
            )
        rally.append(
            MissionItem(
                command=CMD_RALLY_POINT,
                frame=point.frame,
                params=(0.0, 0.0, 0.0, 0.0),
                lat_e7=deg_to_e7(point.lat_deg),
                lon_e7=deg_to_e7(point.lon_deg),
                alt_m=rally_item_alt_m(point, dialect_name),
                autocontinue=False,
            )
        )
    return tuple(fence), tuple(rally)


def ardupilot_fence_bytes(airspace: Airspace) -> int:
    """Bytes ArduPilot's fence storage needs (AC_PolyFence_loader::fence_storage_space_required
    plus the end marker): a 4-byte header, per polygon 1 type + 1 count + 8 per vertex, per
    circle 1 + 8 + 4, the return point 1 + 8, and 1 end-of-storage byte.

    >>> ardupilot_fence_bytes(Airspace(circles=(FenceCircle((47.0, 8.0), 10.0, False),)))
    18
    """
    total = 4 + 1
    total += sum(2 + 8 * len(p.vertices_lat_lon_deg) for p in airspace.polygons)
    total += 13 * len(airspace.circles)
    total += 9 if airspace.breach_return is not None else 0
    return total


def capacity_warnings(airspace: Airspace, dialect_name: str | Dialect) -> list[str]:
    """Warnings when the airspace is larger than a usual build of the autopilot stores.

    Only a warning: storage depends on the board (the vehicle's MISSION_ACK NO_SPACE, or
    ArduPilot's ERROR with "Fence exceeds storage size", is the answer that counts).
    """
    rules = airspace_rules(dialect_name)
    fence, rally = airspace_items(airspace, dialect_name)
    out = []
    if len(fence) > rules.typical_max_fence_items:
        out.append(
            f"{len(fence)} fence items; a usual {rules.name} build stores "
            f"{rules.typical_max_fence_items} (the vehicle may answer NO_SPACE)"
        )
    if rules.fence_storage_bytes is not None:
        need = ardupilot_fence_bytes(airspace)
        if fence and need > rules.fence_storage_bytes:
            out.append(
                f"the fence needs {need} bytes of storage; an ArduCopter on a 16 KB board has "
                f"{rules.fence_storage_bytes} (the upload may be refused)"
            )
    if len(rally) > rules.typical_max_rally_points:
        out.append(
            f"{len(rally)} rally points; a usual {rules.name} build stores "
            f"{rules.typical_max_rally_points} (the vehicle may answer NO_SPACE)"
        )
    return out


# ------------------------------------------------------------------------ items -> airspace

_POLYGON_COMMANDS = {CMD_FENCE_POLYGON_INCLUSION: True, CMD_FENCE_POLYGON_EXCLUSION: False}
_CIRCLE_COMMANDS = {CMD_FENCE_CIRCLE_INCLUSION: True, CMD_FENCE_CIRCLE_EXCLUSION: False}


def airspace_from_items(
    fence_items: Iterable[MissionItem],
    rally_items: Iterable[MissionItem] = (),
    *,
    source: str = "vehicle",
) -> Airspace:
    """The airspace a list of fence and rally items describes (a download, a file's items).

    Polygon vertices are grouped as QGroundControl's ``GeoFenceManager`` loader groups them:
    consecutive vertex items of one command whose param1 (the vertex count) agrees, a
    polygon complete when that many have come. Unlike QGC, a polygon left incomplete at the
    end is refused rather than dropped.

    Args:
        fence_items: ``MAV_MISSION_TYPE_FENCE`` items, seq order.
        rally_items: ``MAV_MISSION_TYPE_RALLY`` items, seq order.
        source: names the origin in errors (``vehicle``, a file path).

    Returns:
        The :class:`Airspace` (rally altitudes as the items carry them).

    Raises:
        InputError: key path ``fence seq N`` / ``rally seq N`` and the problem: a vertex count
            that is not a whole number >= 3 or that changes inside a polygon, a polygon
            whose type changes before it is complete or is left incomplete, a second return
            point, an unsupported command or frame, a shape that is not valid (crossing
            edges, radius <= 0, ...).
    """
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    breach_return: FenceReturnPoint | None = None
    pending: list[tuple[float, float]] = []
    pending_command = 0
    pending_count = 0
    pending_start = 0

    def fail(where: str, problem: str) -> InputError:
        return InputError(source, where, problem)

    seq = -1
    for seq, item in enumerate(fence_items):
        where = f"fence seq {seq}"
        if not isinstance(item, MissionItem):
            raise fail(where, f"expected a MissionItem, not {type(item).__name__}")
        command = item.command
        if command in _POLYGON_COMMANDS:
            count_param = item.params[0]
            if not (
                math.isfinite(count_param) and count_param == int(count_param) and count_param >= 3
            ):
                raise fail(
                    where,
                    f"param1 (vertex count) is {count_param}; a polygon needs a whole number of at least 3",
                )
            count = int(count_param)
            if not pending:
                pending_command, pending_count, pending_start = command, count, seq
            elif command != pending_command:
                raise fail(
                    where,
                    f"command {command} inside the polygon of {pending_count} vertices that "
                    f"started at seq {pending_start} with command {pending_command}, after "
                    f"{len(pending)} of them",
                )
            elif count != pending_count:
                raise fail(
                    where,
                    f"vertex count {count} inside the polygon that started at seq "
                    f"{pending_start} with vertex count {pending_count}",
                )
            pending.append((item.lat_deg, item.lon_deg))
            if len(pending) == pending_count:
                try:
                    polygons.append(FencePolygon(tuple(pending), _POLYGON_COMMANDS[command]))
                except ValueError as exc:
                    raise fail(f"fence seq {pending_start}-{seq}", str(exc)) from None
                pending = []
            continue
        if pending:
            raise fail(
                where,
                f"command {command} before the polygon that started at seq {pending_start} is "
                f"complete ({len(pending)} of {pending_count} vertices)",
            )
        try:
            if command in _CIRCLE_COMMANDS:
                circles.append(
                    FenceCircle(
                        (item.lat_deg, item.lon_deg), item.params[0], _CIRCLE_COMMANDS[command]
                    )
                )
            elif command == CMD_FENCE_RETURN_POINT:
                if breach_return is not None:
                    raise fail(where, "a second fence return point (only one is allowed)")
                breach_return = FenceReturnPoint(item.lat_deg, item.lon_deg, item.alt_m)
            else:
                raise fail(
                    where, f"command {command} is not a fence item this reader knows (5000-5004)"
                )
        except ValueError as exc:
            raise fail(where, str(exc)) from None
    if pending:
        raise fail(
            f"fence seq {pending_start}",
            f"the polygon of {pending_count} vertices has only {len(pending)} (the items end at seq {seq})",
        )
    rally: list[RallyPoint] = []
    for seq, item in enumerate(rally_items):
        where = f"rally seq {seq}"
        if not isinstance(item, MissionItem):
            raise fail(where, f"expected a MissionItem, not {type(item).__name__}")
        if item.command != CMD_RALLY_POINT:
            raise fail(where, f"command {item.command} is not a rally point (5100)")
        try:
            rally.append(RallyPoint(item.lat_deg, item.lon_deg, item.alt_m, item.frame))
        except ValueError as exc:
            raise fail(where, str(exc)) from None
    return Airspace(tuple(polygons), tuple(circles), tuple(rally), breach_return)


# ------------------------------------------------------------------------------- .plan JSON


def format_geofence_json(airspace: Airspace) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``.plan`` file's ``geoFence`` and ``rallyPoints`` objects, as QGroundControl writes them.

    ``geoFence``: ``{"circles": [{"circle": {"center": [lat, lon], "radius": r},
    "inclusion": b, "version": 1}, ...], "polygons": [{"inclusion": b, "polygon": [[lat,
    lon], ...], "version": 1}, ...], "version": 2}`` plus ``"breachReturn": [lat, lon, alt]``
    when there is a return point (``GeoFenceController::save``, ``QGCFencePolygon``,
    ``QGCFenceCircle``, ``QGCMapCircle::saveToJson``). ``rallyPoints``: ``{"points": [[lat,
    lon, alt], ...], "version": 2}`` (``RallyPointController::save``; relative to home).

    Wiring into a plan: ``document["geoFence"], document["rallyPoints"] =
    format_geofence_json(airspace)`` before ``json.dumps(..., sort_keys=True)``.

    Raises:
        ValueError: a rally point not relative to home (version 2 cannot say otherwise, and
            MAVSDK and QGroundControl 4.x read no other version).
    """
    polygons = [
        {
            "inclusion": polygon.inclusion,
            "polygon": [[lat, lon] for lat, lon in polygon.vertices_lat_lon_deg],
            "version": FENCE_POLYGON_VERSION,
        }
        for polygon in airspace.polygons
    ]
    circles = [
        {
            "circle": {
                "center": [circle.center_lat_lon_deg[0], circle.center_lat_lon_deg[1]],
                "radius": circle.radius_m,
            },
            "inclusion": circle.inclusion,
            "version": FENCE_CIRCLE_VERSION,
        }
        for circle in airspace.circles
    ]
    geo_fence: dict[str, Any] = {}
    if airspace.breach_return is not None:
        ret = airspace.breach_return
        geo_fence["breachReturn"] = [ret.lat_deg, ret.lon_deg, ret.alt_m]
    geo_fence |= {"circles": circles, "polygons": polygons, "version": GEOFENCE_VERSION}
    points = []
    for i, point in enumerate(airspace.rally_points):
        if point.frame != FRAME_RELATIVE:
            raise ValueError(
                f"rally point {i} is in frame {point.frame}; a .plan (rallyPoints version 2) holds "
                "rally points relative to home only"
            )
        points.append([point.lat_deg, point.lon_deg, point.alt_m])
    return geo_fence, {"points": points, "version": RALLY_VERSION_WRITTEN}


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 24 else f"{text[:21]}..."


class _Reader(JsonReader):
    """The look-ups of the fence and rally sections (:class:`JsonReader`'s, on values)."""

    def obj(self, value: Any, path: str) -> dict:
        return self.typed(value, dict, "an object", path)

    def member(self, obj: dict, key: str, path: str) -> Any:
        if key not in obj:
            raise self.fail(f"{path}.{key}" if path else key, "is missing")
        return obj[key]

    def array(self, value: Any, path: str) -> list:
        return self.typed(value, list, "an array", path)

    def number(self, value: Any, path: str) -> float:
        self.is_number(value, path)
        try:
            number = float(value)
        except OverflowError:
            raise self.fail(path, f"{value} is too large") from None
        if not math.isfinite(number):
            raise self.fail(path, f"must be finite, not {value}")
        return number

    def boolean(self, value: Any, path: str) -> bool:
        return self.typed(value, bool, "true or false", path)

    def version(self, obj: dict, path: str, allowed: Sequence[int], what: str) -> int:
        value = self.member(obj, "version", path)
        supported = " or ".join(str(v) for v in allowed)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(
                f"{path}.version",
                f"must be a number ({what} version {supported}), not {json_type_name(value)}",
            )
        if value not in allowed:
            raise self.fail(
                f"{path}.version", f"is {_short(value)}; {what} version {supported} is supported"
            )
        return int(value)

    def lat_lon(self, value: Any, path: str, *, with_alt: bool) -> tuple[float, float, float]:
        array = self.array(value, path)
        want = 3 if with_alt else 2
        if len(array) != want:
            shape = "[latitude, longitude, altitude]" if with_alt else "[latitude, longitude]"
            raise self.fail(path, f"has {len(array)} values; expected {shape}")
        lat = self.number(array[0], f"{path}[0]")
        lon = self.number(array[1], f"{path}[1]")
        if not -90.0 <= lat <= 90.0:
            raise self.fail(f"{path}[0]", f"latitude {lat} is outside [-90, 90]")
        if not -180.0 <= lon <= 180.0:
            raise self.fail(f"{path}[1]", f"longitude {lon} is outside [-180, 180]")
        alt = self.number(array[2], f"{path}[2]") if with_alt else 0.0
        return lat, lon, alt


def parse_geofence_json(geo_fence: Any, rally_points: Any, source: str) -> Airspace:
    """Read a ``.plan`` file's ``geoFence`` and ``rallyPoints`` objects (parsed JSON).

    Takes what QGroundControl's ``GeoFenceController::load`` and ``RallyPointController::load``
    take: ``geoFence`` version 2 with ``polygons`` and ``circles`` arrays (and an optional
    ``breachReturn`` [lat, lon, alt]); polygons with ``version`` 1, ``inclusion`` and
    ``polygon`` [[lat, lon], ...]; circles with ``version`` 1, ``inclusion`` and ``circle``
    {``center`` [lat, lon], ``radius``}; ``rallyPoints`` version 2 (``points`` [[lat, lon,
    alt], ...], relative to home) or 3 (``points`` [{``coordinate`` [lat, lon, alt],
    ``frame``}]). Stricter than QGC where QGC would load something a vehicle cannot use:
    version 1 fences (which QGC silently ignores) are refused, nulls are not numbers, and
    every shape must be valid (>= 3 vertices, simple, radius > 0). Unknown keys are ignored.

    Wiring into ``parse_plan``: ``airspace = parse_geofence_json(document["geoFence"],
    document["rallyPoints"], source)``.

    Args:
        geo_fence: the ``geoFence`` value.
        rally_points: the ``rallyPoints`` value.
        source: the file, for error messages.

    Returns:
        The :class:`Airspace`.

    Raises:
        MissionFileError: naming ``source``, the key path (``geoFence.polygons[1].polygon[3]``)
            and the problem.
    """
    r = _Reader(str(source))
    fence = r.obj(geo_fence, "geoFence")
    r.version(fence, "geoFence", (GEOFENCE_VERSION,), "geoFence")
    polygons_json = r.array(r.member(fence, "polygons", "geoFence"), "geoFence.polygons")
    circles_json = r.array(r.member(fence, "circles", "geoFence"), "geoFence.circles")
    polygons = []
    for i, value in enumerate(polygons_json):
        path = f"geoFence.polygons[{i}]"
        polygon_json = r.obj(value, path)
        r.version(polygon_json, path, (FENCE_POLYGON_VERSION,), "a fence polygon")
        inclusion = r.boolean(r.member(polygon_json, "inclusion", path), f"{path}.inclusion")
        vertices_json = r.array(r.member(polygon_json, "polygon", path), f"{path}.polygon")
        vertices = [
            r.lat_lon(v, f"{path}.polygon[{k}]", with_alt=False)[:2]
            for k, v in enumerate(vertices_json)
        ]
        try:
            polygons.append(FencePolygon(tuple(vertices), inclusion))
        except ValueError as exc:
            raise r.fail(f"{path}.polygon", str(exc)) from None
    circles = []
    for i, value in enumerate(circles_json):
        path = f"geoFence.circles[{i}]"
        circle_json = r.obj(value, path)
        if circle_json.get("homeCentered") is True or circle_json.get("version") == 2:
            raise r.fail(
                f"{path}.version",
                "a home-centred circle (version 2, homeCentered) is not supported; only fixed "
                "circles (version 1)",
            )
        r.version(circle_json, path, (FENCE_CIRCLE_VERSION,), "a fence circle")
        inclusion = r.boolean(r.member(circle_json, "inclusion", path), f"{path}.inclusion")
        shape = r.obj(r.member(circle_json, "circle", path), f"{path}.circle")
        lat, lon, _ = r.lat_lon(
            r.member(shape, "center", f"{path}.circle"), f"{path}.circle.center", with_alt=False
        )
        radius = r.number(r.member(shape, "radius", f"{path}.circle"), f"{path}.circle.radius")
        try:
            circles.append(FenceCircle((lat, lon), radius, inclusion))
        except ValueError as exc:
            raise r.fail(f"{path}.circle.radius", str(exc)) from None
    breach_return = None
    if "breachReturn" in fence:
        lat, lon, alt = r.lat_lon(fence["breachReturn"], "geoFence.breachReturn", with_alt=True)
        breach_return = FenceReturnPoint(lat, lon, alt)

    rally = r.obj(rally_points, "rallyPoints")
    version = r.version(rally, "rallyPoints", RALLY_VERSIONS_READ, "rallyPoints")
    points_json = r.array(r.member(rally, "points", "rallyPoints"), "rallyPoints.points")
    points = []
    for i, value in enumerate(points_json):
        path = f"rallyPoints.points[{i}]"
        frame = FRAME_RELATIVE
        coordinate = value
        if version == 3:
            point_json = r.obj(value, path)
            coordinate = r.member(point_json, "coordinate", path)
            frame_value = r.number(r.member(point_json, "frame", path), f"{path}.frame")
            if frame_value not in RALLY_FRAMES:
                raise r.fail(
                    f"{path}.frame",
                    f"is {frame_value:g}; expected 3 (relative to home), 0 (AMSL) or 10 (terrain)",
                )
            frame = int(frame_value)
            path = f"{path}.coordinate"
        lat, lon, alt = r.lat_lon(coordinate, path, with_alt=True)
        points.append(RallyPoint(lat, lon, alt, frame))
    return Airspace(tuple(polygons), tuple(circles), tuple(points), breach_return)


__all__ = [
    "CMD_FENCE_CIRCLE_EXCLUSION",
    "CMD_FENCE_CIRCLE_INCLUSION",
    "CMD_FENCE_POLYGON_EXCLUSION",
    "CMD_FENCE_POLYGON_INCLUSION",
    "CMD_FENCE_RETURN_POINT",
    "CMD_RALLY_POINT",
    "FRAME_AMSL",
    "FRAME_RELATIVE",
    "FRAME_TERRAIN",
    "MAX_RADIUS_M",
    "METRES_PER_DEGREE",
    "RALLY_FRAMES",
    "Airspace",
    "AirspaceRules",
    "FenceCircle",
    "FencePolygon",
    "FenceReturnPoint",
    "FenceViolation",
    "RallyPoint",
    "airspace_from_items",
    "airspace_items",
    "airspace_rules",
    "ardupilot_fence_bytes",
    "capacity_warnings",
    "clockwise",
    "edge_error_m",
    "exclusion_zone_circle",
    "exclusion_zone_polygon",
    "fence_circle_from_local",
    "fence_polygon_from_local",
    "fence_violations",
    "format_geofence_json",
    "inclusion_polygon_for_bounds",
    "parse_geofence_json",
    "polygon_problem",
    "rally_item_alt_m",
    "rally_point_from_local",
]
