"""Plain data -> checked scenario values, key by key (the rules of ``docs/scenario-format.md``).

Each section is a table of keys; each key has one check from :mod:`mavplan.validation` that
returns the value or raises a :class:`~mavplan.validation.Problem` with the message the user
reads. Problems are collected with their key paths (several may be reported at once) instead
of stopping at the first. Adding an optional key is one table row and one attribute of the
section's type in :mod:`mavplan.scenario.types`.

The checks that need the built geometry (start and goal clear of obstacles, the takeoff
column) are in :mod:`mavplan.scenario.geometry_checks`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mavplan import geometry
from mavplan.planning.anytime import DEFAULT_QUALITY, QUALITIES
from mavplan.planning.budget import MAX_STEPS_PER_SCENE
from mavplan.planning.registry import ALGORITHMS  # the one table of planners
from mavplan.validation import (
    MAX_HORIZONTAL_M,
    MAX_VERTICAL_M,
    Problem,
    choice,
    describe,
    fmt,
    in_range,
    number,
    whole,
)
from mavplan.vehicles import AUTOPILOTS, FRAMES

OBSTACLE_TYPES = ("box", "cylinder", "sphere", "prism", "geojson", "osm")
#: Obstacle sources read from a map file (the entry stands for many obstacles).
MAP_SOURCES = ("geojson", "osm")
ALTITUDE_FRAMES = ("relative", "amsl")
MISSION_ENDS = ("none", "land", "rtl", "loiter", "return")
#: ``mission.failsafe`` (contract section 11; ``mavplan.failsafe.FAILSAFE_MODES``).
FAILSAFE_MODES = ("warn", "refuse", "off")

# Origin altitudes outside this are almost surely a unit mistake (feet, centimetres): the lowest
# dry land is about -430 m AMSL, the highest about 8850 m.
ALT_AMSL_RANGE_M = (-1000.0, 10000.0)
#: Take-off mass and whole battery energy a scenario may give the estimate.
MASS_RANGE_KG = (0.1, 200.0)
BATTERY_RANGE_WH = (1.0, 20000.0)
NAME_MAX_CHARS = 100
#: A name's UTF-8 bytes: file systems allow 255 per name, and the temporary file written
#: beside ``<name>.waypoints`` adds about 35.
NAME_MAX_BYTES = 200
# Characters that would make `<name>.plan` unsafe or non-portable as a file name.
_NAME_FORBIDDEN = re.compile(r'[/\\<>:"|?*\x00-\x1f\x7f]')

#: Obstacles in one scenario.
MAX_OBSTACLES = 100_000
#: Vertices of one prism footprint, and of all prisms together (a city district's buildings):
#: footprints are checked and split in O(n log n) (GEOS), so the work stays bounded by these.
MAX_PRISM_VERTICES = 50_000
MAX_TOTAL_PRISM_VERTICES = 500_000
#: The diagonal of ``bounds`` divided by ``planner.step``: the planner's own cap
#: (:data:`mavplan.planning.budget.MAX_STEPS_PER_SCENE`), checked here when the file is read.
MAX_SCENE_STEPS = MAX_STEPS_PER_SCENE
#: The diagonal of ``bounds`` divided by ``mission.path_tolerance``: the legs are cut from
#: curve samples a tenth of the tolerance apart, about 100,000 per diagonal at this limit.
MAX_SCENE_TOLERANCES = 10_000
MAX_CLEARANCE_M = 1_000.0
MAX_ITERATIONS = 1_000_000
MAX_TIMEOUT_S = 3_600.0
MAX_SEED = 2**64 - 1
#: ``mission.max_items``: MISSION_COUNT is a uint16.
MAX_ITEMS = 65_535
#: Acceptance radius: below 0.1 m no autopilot holds position that well; both treat 0 as
#: "use my default". It may not exceed ``clearance`` (the vehicle turns early by that much),
#: or 0.1 m when the clearance is smaller (the planner keeps 0.1 m more than the clearance).
ACCEPTANCE_RADIUS_RANGE_M = (0.1, 100.0)
MAX_PATH_TOLERANCE_M = 1_000.0
DEFAULT_ACCEPTANCE_RADIUS_M = 2.0


class Collector:
    """Problems found so far, each with its key path, in the order the file is read."""

    #: Problems kept (a file of 100,000 bad obstacles is not reported 100,000 times).
    LIMIT = 20

    def __init__(self) -> None:
        self.problems: list[tuple[str, str]] = []

    def add(self, path: str, problem: str) -> None:
        if len(self.problems) < self.LIMIT:
            self.problems.append((path, problem))

    def check(self, path: str, check: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``check(*args, **kwargs)``, or :data:`BAD` after recording its problem at ``path``."""
        try:
            return check(*args, **kwargs)
        except Problem as p:
            self.add(join(path, p.at), p.problem)
            return BAD


class _Bad:
    """The value of a key whose check failed (its problem is already recorded)."""

    def __repr__(self) -> str:
        return "BAD"


BAD: Any = _Bad()


def join(path: str, at: str) -> str:
    """``join("obstacles", "[3]")`` -> ``obstacles[3]``; ``join("", ".x")`` -> ``x``."""
    if not at:
        return path
    if not path:
        return at[1:] if at.startswith(".") else at
    return path + at


def key_at(path: str, key: Any) -> str:
    return join(path, f".{key}" if isinstance(key, str) else f"[{key!r}]")


def ok(*values: Any) -> bool:
    return not any(v is BAD for v in values)


# ------------------------------------------------------------------------------ value checks


def coordinate(value: Any, axis: int) -> float:
    """One ENU coordinate: |x|, |y| <= MAX_HORIZONTAL_M, |z| <= MAX_VERTICAL_M."""
    limit = MAX_VERTICAL_M if axis == 2 else MAX_HORIZONTAL_M
    if type(value) is float and -limit <= value <= limit:  # the common case, fast (no NaN)
        return value
    x = number(value)
    if abs(x) > limit:
        raise Problem(
            f"must be within [{fmt(-limit)}, {fmt(limit)}] m, got {fmt(x)} "
            f"({'z' if axis == 2 else 'x and y'} are metres from the origin)"
        )
    return x


def vector(value: Any, axes: Sequence[int], what: str) -> tuple[float, ...]:
    """A list of ``len(axes)`` coordinates (``axes`` picks each one's limit: 0 x, 1 y, 2 z)."""
    n = len(axes)
    if not isinstance(value, list | tuple) or len(value) != n:
        raise Problem(f"must be a list of {n} numbers {what}, got {describe(value)}")
    out = []
    for i, (v, axis) in enumerate(zip(value, axes, strict=True)):
        try:
            out.append(coordinate(v, axis))
        except Problem as p:
            raise Problem(p.problem, f"[{i}]") from None
    return tuple(out)


def vec3(value: Any) -> tuple[float, float, float]:
    return vector(value, (0, 1, 2), "[x, y, z] (ENU metres)")  # type: ignore[return-value]


def vec2(value: Any) -> tuple[float, float]:
    return vector(value, (0, 1), "[x, y] (ENU metres)")  # type: ignore[return-value]


def z_range(value: Any) -> tuple[float, float]:
    z = vector(value, (2, 2), "[z_min, z_max] (metres)")
    if not z[0] < z[1]:
        raise Problem(f"z_min must be < z_max ({fmt(z[0])} >= {fmt(z[1])})")
    return z  # type: ignore[return-value]


def length(value: Any) -> float:
    """A positive length no larger than the scene can be (a radius)."""
    return number(value, gt=0.0, le=2 * MAX_HORIZONTAL_M)


def heading(value: Any) -> float | None:
    """A heading in degrees, normalised to [0, 360); ``None`` stays ``None``."""
    if value is None:
        return None
    h = number(value) % 360.0
    # A tiny negative heading rounds to exactly 360.0 in floating point.
    return 0.0 if h >= 360.0 else h + 0.0


def name(value: Any) -> str:
    """A mission name usable as a file name (``<name>.plan``) on every desktop system."""
    if not isinstance(value, str):
        raise Problem(f"must be a string, got {describe(value)}")
    if not value.strip():
        raise Problem("must not be empty")
    if len(value) > NAME_MAX_CHARS:
        raise Problem(f"must be at most {NAME_MAX_CHARS} characters, got {len(value)}")
    try:
        size = len(value.encode("utf-8"))
    except UnicodeEncodeError:
        raise Problem(
            "must be text a file name can hold (it holds a lone UTF-16 surrogate)"
        ) from None
    if size > NAME_MAX_BYTES:
        raise Problem(f"must be at most {NAME_MAX_BYTES} bytes in UTF-8, got {size}")
    bad = _NAME_FORBIDDEN.search(value)
    if bad:
        raise Problem(
            f"must be usable as a file name; {bad.group()!r} is not allowed "
            '(nor any of / \\ < > : " | ? * or control characters)'
        )
    if value.startswith(".") or value != value.strip():
        raise Problem("must not start with '.' or start or end with spaces")
    return value


def min_max(lo: tuple[float, ...], hi: tuple[float, ...]) -> None:
    """Require ``min < max`` on every axis; name the first axis where it is not."""
    for axis, a, b in zip("xyz", lo, hi, strict=True):
        if not a < b:
            raise Problem(f"min must be < max on every axis ({axis}: {fmt(a)} >= {fmt(b)})")


def polygon(value: Any) -> tuple[tuple[float, float], ...]:
    """A prism footprint: 3 to MAX_PRISM_VERTICES [x, y] vertices, a simple polygon with area.

    A closing vertex equal to the first (GeoJSON habit) is dropped. Simplicity is GEOS's
    ``is_simple`` (via shapely), near-linear in the vertex count.
    """
    if not isinstance(value, list | tuple):
        raise Problem(f"must be a list of [x, y] vertices (ENU metres), got {describe(value)}")
    if len(value) > MAX_PRISM_VERTICES + 1:
        raise Problem(f"has {len(value)} vertices; a prism has at most {MAX_PRISM_VERTICES}")
    points: list[tuple[float, float]] = []
    for i, v in enumerate(value):
        try:
            points.append(vec2(v))
        except Problem as p:
            raise Problem(p.problem, f"[{i}]{p.at}") from None
    if len(points) > 3 and points[0] == points[-1]:
        points.pop()
    n = len(points)
    if n < 3:
        raise Problem(f"must have at least 3 vertices, got {n}")
    if n > MAX_PRISM_VERTICES:
        raise Problem(f"has {n} vertices; a prism has at most {MAX_PRISM_VERTICES}")
    for i in range(n):
        a, b = points[i], points[(i + 1) % n]
        if a == b:
            raise Problem(
                f"vertices {i} and {(i + 1) % n} are the same point [{fmt(a[0])}, {fmt(a[1])}]"
            )
    if n > 3:  # three distinct vertices with area always make a simple triangle
        where = _self_intersection(points)
        if where is not None:
            raise Problem(f"is self-intersecting (edges cross or touch near {where})")
    area2 = math.fsum(
        points[i][0] * points[(i + 1) % n][1] - points[(i + 1) % n][0] * points[i][1]
        for i in range(n)
    )
    if area2 == 0.0:
        raise Problem("has zero area (all vertices on one line)")
    return tuple(points)


def _self_intersection(points: Sequence[tuple[float, float]]) -> str | None:
    """Where the closed ring through ``points`` meets itself, or ``None`` when it is simple."""
    import shapely  # noqa: PLC0415 - only scenarios with prisms of 4+ vertices need it
    from shapely.validation import explain_validity  # noqa: PLC0415

    ring = shapely.LinearRing(points)
    if ring.is_simple:
        return None
    reason = explain_validity(shapely.Polygon(points))
    found = re.search(r"\[([-0-9.e+]+) ([-0-9.e+]+)\]", reason)
    if found is None:
        return "a vertex" if "Ring" in reason else reason
    return f"[{fmt(round(float(found.group(1)), 3))}, {fmt(round(float(found.group(2)), 3))}]"


# ------------------------------------------------------------------------------ sections


@dataclass(frozen=True)
class Key:
    """One key of a section: its check, and its default (``REQUIRED`` when it has none)."""

    check: Callable[[Any], Any]
    default: Any = None
    required: bool = False


def section(c: Collector, value: Any, path: str, keys: Mapping[str, Key]) -> dict[str, Any]:
    """Check a mapping against its key table: ``{key: checked value or BAD}`` (or BAD).

    ``None`` (a key with nothing after it) is an empty mapping. Unknown keys and missing
    required keys are problems; a missing optional key takes its default.
    """
    if value is BAD:
        return BAD
    if value is None:
        value = {}
    if not isinstance(value, dict):
        c.add(path, f"must be a mapping of keys, got {describe(value)}")
        return BAD
    for key in value:
        if key not in keys:
            shown = key if not isinstance(key, str) or len(key) <= 40 else key[:37] + "..."
            c.add(key_at(path, key), f"unknown key {shown!r}; expected one of {', '.join(keys)}")
    out: dict[str, Any] = {}
    for key, spec in keys.items():
        if key in value:
            out[key] = c.check(key_at(path, key), spec.check, value[key])
        elif spec.required:
            c.add(key_at(path, key), "is required")
            out[key] = BAD
        else:
            out[key] = spec.default
    return out


def _rtl_altitude(value: Any) -> float | str:
    """``mission.rtl_altitude``: metres above home (> 0), or ``auto`` (the lowest return
    altitude that clears every failsafe return, contract section 11)."""
    if value == "auto":
        return "auto"
    if isinstance(value, str):
        raise Problem(f"must be a number of metres or auto, got {value!r}")
    return number(value, gt=0.0, le=MAX_VERTICAL_M)


def _optional(check: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """``check``, but ``null`` means "not given"."""
    return lambda v: None if v is None else check(v)


VEHICLE_KEYS = {
    "frame": Key(lambda v: choice(v, tuple(FRAMES), "frame"), required=True),
    "autopilot": Key(lambda v: choice(v, tuple(AUTOPILOTS), "autopilot"), required=True),
    "cruise_speed": Key(_optional(lambda v: number(v, gt=0.0))),
    # The energy estimate's overrides (docs/scenario-format.md, "vehicle"); the ranges span
    # everything from a 250 g racer to a heavy-lift octocopter.
    "mass_kg": Key(_optional(lambda v: in_range(v, *MASS_RANGE_KG, "kg"))),
    "battery_wh": Key(_optional(lambda v: in_range(v, *BATTERY_RANGE_WH, "Wh"))),
    "reserve": Key(_optional(lambda v: in_range(v, 0.0, 0.9, "(a fraction of the battery)"))),
}
ORIGIN_KEYS = {
    "lat": Key(lambda v: in_range(v, -90.0, 90.0, "degrees"), required=True),
    "lon": Key(lambda v: in_range(v, -180.0, 180.0, "degrees"), required=True),
    "alt": Key(lambda v: in_range(v, *ALT_AMSL_RANGE_M, "metres AMSL"), required=True),
}
#: A point is ``position: [x, y, z]`` or ``lat``, ``lon`` (degrees) and ``alt`` (metres above
#: the origin, i.e. z); :func:`point_form` says which, or what is wrong.
POINT_KEYS = {
    "position": Key(_optional(vec3)),
    "lat": Key(_optional(lambda v: in_range(v, -90.0, 90.0, "degrees"))),
    "lon": Key(_optional(lambda v: in_range(v, -180.0, 180.0, "degrees"))),
    "alt": Key(_optional(lambda v: coordinate(v, 2))),
}
POSE_KEYS = {**POINT_KEYS, "heading": Key(heading)}
#: Stops in one scenario, and the longest hold (seconds).
MAX_STOPS = 100
MAX_HOLD_S = 3_600.0
STOP_ACTIONS = ("none", "release")


def boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise Problem(f"must be true or false, got {describe(value)}")
    return value


STOP_KEYS = {
    **POSE_KEYS,
    "hold": Key(lambda v: number(v, ge=0.0, le=MAX_HOLD_S), 0.0),
    "action": Key(lambda v: choice(v, STOP_ACTIONS, "stop action"), "none"),
    "land": Key(boolean, False),
}
BOUNDS_KEYS = {"min": Key(vec3, required=True), "max": Key(vec3, required=True)}


def obstacle_name(value: Any) -> str:
    """An obstacle's ``name``: a short text that messages quote (``obstacles[8] "crane"``)."""
    if not isinstance(value, str):
        raise Problem(f"must be a string, got {describe(value)}")
    if not value.strip():
        raise Problem("must not be empty")
    if len(value) > NAME_MAX_CHARS:
        raise Problem(f"must be at most {NAME_MAX_CHARS} characters, got {len(value)}")
    if re.search(r"[\x00-\x1f\x7f]", value):
        raise Problem("must not hold control characters")
    return value


OBSTACLE_NAME = Key(_optional(obstacle_name))
OBSTACLE_KEYS = {
    "box": {"type": Key(str), **BOUNDS_KEYS, "name": OBSTACLE_NAME},
    "cylinder": {
        "type": Key(str),
        "center": Key(vec2, required=True),
        "radius": Key(length, required=True),
        "z": Key(z_range, required=True),
        "name": OBSTACLE_NAME,
    },
    "sphere": {
        "type": Key(str),
        "center": Key(vec3, required=True),
        "radius": Key(length, required=True),
        "name": OBSTACLE_NAME,
    },
    "prism": {
        "type": Key(str),
        "polygon": Key(polygon, required=True),
        "z": Key(z_range, required=True),
        "name": OBSTACLE_NAME,
    },
}


def _file_name(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise Problem(
            f"must be a file name (a path relative to the scenario), got {describe(value)}"
        )
    return value


def _property_or_number(what: str) -> Callable[[Any], Any]:
    def check(value: Any) -> Any:
        if isinstance(value, str) and value:
            return value
        try:
            return coordinate(value, 2)
        except Problem:
            raise Problem(
                f"must be a property name (text) or a number of metres ({what}), "
                f"got {describe(value)}"
            ) from None

    return check


def _property_name(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise Problem(f"must be a property name (text), got {describe(value)}")
    return value


def _default_height(value: Any) -> float:
    height = number(value, gt=0.0, le=1_000.0)
    return height


OBSTACLE_KEYS["geojson"] = {
    "type": Key(str),
    "file": Key(_file_name, required=True),
    "height": Key(_property_or_number("the top's z"), "height"),
    "base": Key(_property_or_number("the bottom's z"), "min_height"),
    "name": Key(_property_name, "name"),
    # Contract section 12: metres for a building without height or levels (else refused),
    # and strict: refuse every feature the tolerant reader would skip, repair or default.
    "default_height": Key(_optional(_default_height)),
    "strict": Key(boolean, False),
}
OBSTACLE_KEYS["osm"] = {
    "type": Key(str),
    "file": Key(_file_name, required=True),
    "name": Key(_property_name, "name"),
    "default_height": Key(_optional(_default_height)),
    "strict": Key(boolean, False),
}
PLANNER_KEYS = {
    "seed": Key(lambda v: whole(v, ge=0, le=MAX_SEED), 1),
    "step": Key(_optional(lambda v: number(v, gt=0.0))),
    "max_iterations": Key(lambda v: whole(v, ge=1, le=MAX_ITERATIONS), 20000),
    "timeout": Key(lambda v: number(v, gt=0.0, le=MAX_TIMEOUT_S), 10.0),
    "algorithm": Key(lambda v: choice(v, ALGORITHMS, "algorithm"), "multi-rrt"),
    "quality": Key(lambda v: choice(v, QUALITIES, "quality"), DEFAULT_QUALITY),
}
MISSION_KEYS = {
    "altitude_frame": Key(lambda v: choice(v, ALTITUDE_FRAMES, "altitude frame"), "relative"),
    "takeoff_altitude": Key(lambda v: number(v, gt=0.0), 10.0),
    "end": Key(lambda v: choice(v, MISSION_ENDS, "mission end"), "none"),
    "max_items": Key(lambda v: whole(v, ge=2, le=MAX_ITEMS), 700),
    "path_tolerance": Key(lambda v: number(v, gt=0.0, le=MAX_PATH_TOLERANCE_M), 5.0),
    "acceptance_radius": Key(lambda v: number(v, gt=0.0, le=ACCEPTANCE_RADIUS_RANGE_M[1])),
    "landing_approach": Key(_optional(lambda v: number(v, gt=0.0, le=MAX_VERTICAL_M))),
    "rtl_altitude": Key(_optional(lambda v: _rtl_altitude(v))),
    "failsafe": Key(lambda v: choice(v, FAILSAFE_MODES, "failsafe mode"), "warn"),
    "split_at_landings": Key(boolean, False),
}
# ----------------------------------------------------------------------------- airspace

NO_FLY_TYPES = ("circle", "polygon")
GEOFENCE_INCLUSIONS = ("bounds", "none")
#: No-fly zones in one scenario. Each becomes planner obstacles and a fence zone; a usual
#: autopilot build stores 64 (PX4) or 70 (ArduCopter, 16 KB board) fence items, a circle
#: being one item and a polygon one per vertex: more than that plans, with a warning.
MAX_NO_FLY_ZONES = 100
#: Vertices of one no-fly polygon: ArduPilot keeps a polygon's vertex count in a uint8
#: (at most 255), and the written fence may split very long edges (docs/airspace.md).
MAX_NO_FLY_VERTICES = 250
#: Rally points in one scenario (a usual build stores 32 on PX4, 46 on ArduCopter: more
#: plans, with a warning).
MAX_RALLY_POINTS = 100
#: ``geofence.margin``: how far outside ``bounds`` the inclusion polygon lies, metres.
MAX_GEOFENCE_MARGIN_M = 10_000.0


def lat_lon_mapping(value: Any) -> tuple[float, float]:
    """``{lat, lon}`` degrees (a circle's centre given geodetically)."""
    if not isinstance(value, dict):
        raise Problem(
            f"must be [x, y] (ENU metres) or {{lat, lon}} (degrees), got {describe(value)}"
        )
    for key in value:
        if key not in ("lat", "lon"):
            shown = key if not isinstance(key, str) or len(key) <= 40 else key[:37] + "..."
            raise Problem(f"unknown key {shown!r}; expected lat, lon", f".{key}")
    out = []
    for key, lo, hi in (("lat", -90.0, 90.0), ("lon", -180.0, 180.0)):
        if key not in value:
            raise Problem("is required (a centre needs lat and lon)", f".{key}")
        try:
            out.append(in_range(value[key], lo, hi, "degrees"))
        except Problem as p:
            raise Problem(p.problem, f".{key}") from None
    return out[0], out[1]


def center_form(value: Any) -> tuple[str, tuple[float, float]]:
    """A no-fly circle's centre: ``("enu", (x, y))`` from ``[x, y]``, ``("geo", (lat, lon))``
    from ``{lat, lon}``."""
    if isinstance(value, dict):
        return "geo", lat_lon_mapping(value)
    return "enu", vec2(value)


def _vertex_count(value: Any, what: str) -> None:
    if not isinstance(value, list | tuple):
        raise Problem(f"must be a list of {what} vertices, got {describe(value)}")
    if len(value) > MAX_NO_FLY_VERTICES + 1:
        raise Problem(
            f"has {len(value)} vertices; a no-fly polygon has at most {MAX_NO_FLY_VERTICES} "
            "(ArduPilot keeps a fence polygon's vertex count in one byte)"
        )


def no_fly_polygon(value: Any) -> tuple[tuple[float, float], ...]:
    """A no-fly footprint in local metres: as a prism's (:func:`polygon`), at most
    MAX_NO_FLY_VERTICES vertices."""
    _vertex_count(value, "[x, y] (ENU metres)")
    return polygon(value)


def polygon_geo(value: Any) -> tuple[tuple[float, float], ...]:
    """``[[lat, lon], ...]`` degrees, latitude first as in a ``.plan`` (GeoJSON is lon first);
    a closing vertex equal to the first is dropped. Simplicity is checked once the ring is in
    local metres (:func:`polygon`)."""
    _vertex_count(value, "[lat, lon] (degrees)")
    out: list[tuple[float, float]] = []
    for i, v in enumerate(value):
        if not isinstance(v, list | tuple) or len(v) != 2:
            raise Problem(
                f"must be a [lat, lon] pair (degrees, latitude first), got {describe(v)}", f"[{i}]"
            )
        try:
            lat = in_range(v[0], -90.0, 90.0, "degrees (latitude, first)")
        except Problem as p:
            raise Problem(p.problem, f"[{i}][0]") from None
        try:
            lon = in_range(v[1], -180.0, 180.0, "degrees (longitude, second)")
        except Problem as p:
            raise Problem(p.problem, f"[{i}][1]") from None
        out.append((lat, lon))
    if len(out) > 3 and out[0] == out[-1]:
        out.pop()
    if len(out) < 3:
        raise Problem(f"must have at least 3 vertices, got {len(out)}")
    return tuple(out)


NO_FLY_KEYS = {
    "circle": {
        "type": Key(str),
        "name": OBSTACLE_NAME,
        "center": Key(center_form, required=True),
        "radius": Key(length, required=True),
    },
    "polygon": {
        "type": Key(str),
        "name": OBSTACLE_NAME,
        "polygon": Key(_optional(no_fly_polygon)),
        "polygon_geo": Key(_optional(polygon_geo)),
    },
}
GEOFENCE_KEYS = {
    "inclusion": Key(lambda v: choice(v, GEOFENCE_INCLUSIONS, "geofence inclusion"), "bounds"),
    "margin": Key(lambda v: number(v, ge=0.0, le=MAX_GEOFENCE_MARGIN_M), 0.0),
}
RALLY_KEYS = POINT_KEYS


def no_fly_zone(c: Collector, value: Any, path: str) -> tuple[str, dict[str, Any]] | Any:
    """One ``no_fly`` mapping -> ``(type, checked keys)``, or BAD."""
    if not isinstance(value, dict):
        c.add(path, f"must be a mapping of keys, got {describe(value)}")
        return BAD
    if "type" not in value:
        c.add(join(path, ".type"), f"is required (one of {', '.join(NO_FLY_TYPES)})")
        return BAD
    kind = value["type"]
    if not isinstance(kind, str) or kind not in NO_FLY_TYPES:
        shown = kind if not isinstance(kind, str) or len(kind) <= 40 else kind[:37] + "..."
        c.add(
            join(path, ".type"),
            f"unknown no-fly zone type {shown!r}; expected one of {', '.join(NO_FLY_TYPES)}",
        )
        return BAD
    fields = section(c, value, path, NO_FLY_KEYS[kind])
    if fields is BAD:
        return BAD
    if kind == "polygon":
        given = [k for k in ("polygon", "polygon_geo") if k in value and value[k] is not None]
        if len(given) == 2:
            c.add(
                join(path, ".polygon_geo"),
                "give either polygon [[x, y], ...] or polygon_geo [[lat, lon], ...], not both",
            )
            return BAD
        if not given:
            c.add(join(path, ".polygon"), "is required (or polygon_geo [[lat, lon], ...])")
            return BAD
    return kind, fields


def bounded_list(
    c: Collector, value: Any, path: str, *, of: str | None, counted: str, limit: int
) -> list[Any]:
    """A list key of at most ``limit`` entries, or ``[]``; ``of`` says what the list holds
    ("a list of points", or just "a list" when None), ``counted`` what is counted.

    Absent (``None``) is an empty list; anything but a list, or a longer list, is a problem
    (and ``[]``): the entries are not looked at, so a huge list costs nothing more.
    """
    if value is None:
        return []
    if not isinstance(value, list):
        what = "a list" if of is None else f"a list of {of}"
        c.add(path, f"must be {what}, got {describe(value)}")
        return []
    if len(value) > limit:
        c.add(path, f"has {len(value):,} {counted}; a scenario has at most {limit:,}")
        return []
    return value


def no_fly(c: Collector, value: Any, path: str = "no_fly") -> list[Any]:
    """The ``no_fly`` list -> ``[(type, keys) or BAD, ...]``."""
    value = bounded_list(c, value, path, of="zones", counted="zones", limit=MAX_NO_FLY_ZONES)
    return [no_fly_zone(c, item, f"{path}[{i}]") for i, item in enumerate(value)]


def rally(c: Collector, value: Any, path: str = "rally") -> list[Any]:
    """The ``rally`` list -> ``[checked point keys or BAD, ...]``."""
    value = bounded_list(c, value, path, of="points", counted="points", limit=MAX_RALLY_POINTS)
    return [section(c, item, f"{path}[{i}]", RALLY_KEYS) for i, item in enumerate(value)]


TOP_KEYS = {
    "name": Key(_optional(name)),
    "vehicle": Key(lambda v: v, required=True),
    "origin": Key(lambda v: v, required=True),
    "start": Key(lambda v: v, required=True),
    "goal": Key(lambda v: v, required=True),
    "bounds": Key(lambda v: v, required=True),
    "clearance": Key(lambda v: number(v, ge=0.0, le=MAX_CLEARANCE_M), required=True),
    "obstacles": Key(lambda v: v),
    "stops": Key(lambda v: v),
    "planner": Key(lambda v: v),
    "mission": Key(lambda v: v),
    "no_fly": Key(lambda v: v),
    "geofence": Key(lambda v: v),
    "rally": Key(lambda v: v),
}


def point_form(c: Collector, fields: Any, path: str) -> Any:
    """A checked point section -> ``("enu", (x, y, z))``, ``("geo", (lat, lon, alt))`` or BAD.

    Exactly one form: ``position``, or all of ``lat``, ``lon`` and ``alt``.
    """
    if fields is BAD:
        return BAD
    given = {k for k in ("position", "lat", "lon", "alt") if fields[k] is not None}
    geo = given & {"lat", "lon", "alt"}
    if "position" in given and geo:
        c.add(
            key_at(path, sorted(geo, key=("lat", "lon", "alt").index)[0]),
            "give either position [x, y, z] or lat, lon and alt, not both",
        )
        return BAD
    if not given:
        c.add(key_at(path, "position"), "is required (or lat, lon and alt)")
        return BAD
    if "position" in given:
        return BAD if fields["position"] is BAD else ("enu", fields["position"])
    for key, other in (("lat", "lon"), ("lon", "lat")):
        if key in geo and other not in geo:
            c.add(key_at(path, other), f"is required with {key} (a point needs both)")
            return BAD
    if "alt" not in geo:
        c.add(key_at(path, "alt"), "is required with lat and lon (metres above the origin)")
        return BAD
    if "lat" not in geo:
        c.add(key_at(path, "alt"), "goes with lat and lon (or give position [x, y, z])")
        return BAD
    values = (fields["lat"], fields["lon"], fields["alt"])
    return BAD if not ok(*values) else ("geo", values)


def stops(c: Collector, value: Any, path: str = "stops") -> list[Any]:
    """The stop list -> ``[checked stop keys or BAD, ...]``."""
    value = bounded_list(c, value, path, of="points", counted="stops", limit=MAX_STOPS)
    return [section(c, item, f"{path}[{i}]", STOP_KEYS) for i, item in enumerate(value)]


def obstacle(c: Collector, value: Any, path: str) -> tuple[str, dict[str, Any]] | Any:
    """One obstacle mapping -> ``(type, checked keys)``, or BAD."""
    if not isinstance(value, dict):
        c.add(path, f"must be a mapping of keys, got {describe(value)}")
        return BAD
    kind = value.get("type")
    if "type" not in value:
        c.add(join(path, ".type"), f"is required (one of {', '.join(OBSTACLE_TYPES)})")
        return BAD
    if not isinstance(kind, str) or kind not in OBSTACLE_TYPES:
        shown = kind if not isinstance(kind, str) or len(kind) <= 40 else kind[:37] + "..."
        c.add(
            join(path, ".type"),
            f"unknown obstacle type {shown!r}; expected one of {', '.join(OBSTACLE_TYPES)}",
        )
        return BAD
    fields = section(c, value, path, OBSTACLE_KEYS[kind])
    if fields is BAD:
        return BAD
    if kind == "box" and ok(fields["min"], fields["max"]):
        c.check(path, min_max, fields["min"], fields["max"])
    return kind, fields


def build_obstacle(kind: str, f: Mapping[str, Any]) -> Any:
    """Checked keys -> the :mod:`mavplan.geometry` obstacle (the geometry may assert more)."""
    name = f["name"]
    if kind == "box":
        return geometry.Box(f["min"], f["max"], name)
    if kind == "cylinder":
        return geometry.Cylinder(f["center"], f["radius"], f["z"][0], f["z"][1], name)
    if kind == "sphere":
        return geometry.Sphere(f["center"], f["radius"], name)
    return geometry.Prism(f["polygon"], f["z"][0], f["z"][1], name)


def obstacles(c: Collector, value: Any, path: str = "obstacles") -> list[Any]:
    """The obstacle list -> ``[(type, keys) or BAD, ...]``; the counts are bounded first."""
    value = bounded_list(c, value, path, of=None, counted="obstacles", limit=MAX_OBSTACLES)
    vertices = sum(
        len(o["polygon"])
        for o in value
        if isinstance(o, dict) and o.get("type") == "prism" and isinstance(o.get("polygon"), list)
    )
    if vertices > MAX_TOTAL_PRISM_VERTICES:
        c.add(
            path,
            f"its prisms have {vertices:,} vertices together; at most "
            f"{MAX_TOTAL_PRISM_VERTICES:,} are accepted",
        )
        return []
    return [obstacle(c, item, f"{path}[{i}]") for i, item in enumerate(value)]
