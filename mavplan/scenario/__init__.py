"""Scenario files -> typed, validated objects (every key and limit: ``docs/scenario-format.md``).

A scenario is YAML (or the same structure as JSON). :func:`parse_scenario` turns its text into a
frozen :class:`Scenario` whose obstacles and bounds are :mod:`mavplan.geometry` objects, so the
planner gets a :class:`mavplan.geometry.World` from :meth:`Scenario.world` and nothing else.
:func:`load_scenario` is the only function that opens a file; :func:`parse_scenario_data`
validates data that is already decoded (a batch job's mapping).

Every problem becomes a :class:`mavplan.errors.ScenarioError` (exit status 2) naming the file, the
key path (``obstacles[3].radius``) and what is wrong in plain words. The modules, one job each:

* :mod:`~mavplan.scenario.types`: the result types;
* :mod:`~mavplan.scenario.text`: text -> data (libyaml, bounded expansion and nesting);
* :mod:`~mavplan.scenario.schema`: data -> checked values, key by key, with the limits;
* :mod:`~mavplan.scenario.geometry_checks`: start, goal and columns against the built world.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mavplan import geometry
from mavplan.dialects import dialect_for
from mavplan.errors import ScenarioError
from mavplan.inputs import FileProblem, read_regular_file
from mavplan.scenario import bounds as bounds_forms
from mavplan.scenario import geometry_checks, schema
from mavplan.scenario.schema import (
    ALGORITHMS,
    ALTITUDE_FRAMES,
    BAD,
    DEFAULT_ACCEPTANCE_RADIUS_M,
    MISSION_ENDS,
    OBSTACLE_TYPES,
    Collector,
    ok,
)
from mavplan.scenario.text import MAX_SCENARIO_CHARS, load_text
from mavplan.scenario.types import (
    GeofenceSettings,
    MissionSettings,
    NoFlyZone,
    Origin,
    PlannerSettings,
    Pose,
    Scenario,
    Stop,
    VehicleSpec,
)
from mavplan.validation import MAX_HORIZONTAL_M, MIN_SPEED_M_S, Problem, describe, fmt
from mavplan.vehicles import FRAMES

__all__ = [
    "ALGORITHMS",
    "GeofenceSettings",
    "NoFlyZone",
    "ALTITUDE_FRAMES",
    "MISSION_ENDS",
    "OBSTACLE_TYPES",
    "MissionSettings",
    "Origin",
    "PlannerSettings",
    "Pose",
    "Scenario",
    "Stop",
    "VehicleSpec",
    "load_scenario",
    "parse_scenario",
    "parse_scenario_data",
]


def _rtl_number(value: float | str | None) -> float | None:
    """``mission.rtl_altitude`` as metres (``auto``: None until the plan resolves it)."""
    return None if value is None or value == "auto" else float(value)


def _default_name(source: str) -> str:
    """The file's stem, or ``scenario`` for text that came from no file (``<string>``)."""
    if source.startswith("<"):
        return "scenario"
    stem = Path(source).stem or "scenario"
    try:
        return schema.name(stem)
    except Problem as p:
        raise ScenarioError(
            source, "name", f"is not given, and the file's stem cannot be one: it {p.problem}"
        ) from None


def _raise_collected(c: Collector, source: str) -> None:
    """Report the first problem (and the next few, each with its key path)."""
    if not c.problems:
        return
    key_path, problem = c.problems[0]
    rest = c.problems[1:]
    if rest:
        shown = "; ".join(f"{p or '(top level)'}: {m}" for p, m in rest[:3])
        more = f", ... ({len(rest) - 3} more)" if len(rest) > 3 else ""
        problem += f" [also: {shown}{more}]"
    raise ScenarioError(source, key_path, problem)


def _too_far(c: Collector, key: str, lat: float, lon: float, x: float, y: float) -> bool:
    """Whether a lat/lon point lies beyond the coordinate limit (the problem is added)."""
    if not max(abs(x), abs(y)) > MAX_HORIZONTAL_M:  # a NaN is not "far" (refused where it is read)
        return False
    c.add(
        key,
        f"lat {fmt(lat)}, lon {fmt(lon)} is {fmt(round(math.hypot(x, y)))} m from the "
        f"origin; points must be within {fmt(MAX_HORIZONTAL_M)} m of it",
    )
    return True


class _Points:
    """Points of the scenario (start, goal, stops) in the local frame, from either form.

    ``lat``/``lon`` convert with :class:`mavplan.geodesy.LocalFrame` at the origin (aeqd on
    WGS84); ``alt`` is z, metres above the origin (``docs/scenario-format.md``, "Coordinates").
    """

    def __init__(self, origin: Any):
        self._origin = origin
        self._frame: Any = None
        self._geo: set[str] = set()

    def frame(self) -> Any:
        """The :class:`mavplan.geodesy.LocalFrame` at the (valid) origin."""
        if self._frame is None:
            from mavplan.geodesy import LocalFrame  # noqa: PLC0415 - pyproj only when needed

            o = self._origin
            self._frame = LocalFrame(o["lat"], o["lon"], o["alt"])
        return self._frame

    def path(self, key: str) -> str:
        """The key path messages give for the point at ``key``."""
        return key if key in self._geo else f"{key}.position"

    def xy(self, c: Collector, lat_lon: Any, key: str) -> list[tuple[float, float]] | Any:
        """``[(lat, lon), ...]`` degrees -> local ``[(x, y), ...]`` metres (the ground
        positions, as for every point), or BAD naming the first beyond the frame's reach."""
        self._geo.add(key)
        if not ok(self._origin) or not ok(*self._origin.values()):
            return BAD  # the origin's own problem is reported
        import numpy as np  # noqa: PLC0415

        frame = self.frame()
        lats = np.array([p[0] for p in lat_lon], dtype=float)
        lons = np.array([p[1] for p in lat_lon], dtype=float)
        enu = np.asarray(frame.to_enu(lats, lons, np.full(len(lats), frame.alt_amsl_m)))
        out = []
        for (lat, lon), (x, y) in zip(lat_lon, enu.reshape(-1, 3)[:, :2], strict=True):
            if _too_far(c, key, lat, lon, x, y):
                return BAD
            out.append((float(x), float(y)))
        return out

    def resolve(self, c: Collector, fields: Any, key: str) -> Any:
        form = schema.point_form(c, fields, key)
        if form is BAD:
            return BAD
        kind, values = form
        if kind == "enu":
            return values
        self._geo.add(key)
        if not ok(self._origin) or not ok(*self._origin.values()):
            return BAD  # the origin's own problem is reported
        lat, lon, alt = values
        frame = self.frame()
        enu = frame.to_enu(lat, lon, frame.alt_amsl_m + alt)[0]
        x, y = float(enu[0]), float(enu[1])
        if _too_far(c, key, lat, lon, x, y):
            return BAD
        # z is alt itself (metres above the origin), not a difference of altitudes.
        return (x, y, float(alt))


def _checked_stops(source, fields, xyz, points, world, labels, m) -> tuple[Stop, ...]:
    """Each stop inside ``bounds`` and clear of the obstacles (a ``land: true`` stop may stand
    on a roof), and for a landing stop its approach, landing column and takeoff column."""
    out = []
    for i, (f, p) in enumerate(zip(fields, xyz, strict=True)):
        key = f"stops[{i}]"
        if not f["land"]:
            geometry_checks.check_pose(source, key, p, world, labels, points.path(key))
        else:
            geometry_checks.check_landing_point(source, key, p, world, labels, points.path(key))
            landing = geometry_checks.check_landing(
                source, p, world, labels, m["landing_approach"], f"{key}.land", key
            )
            geometry_checks.check_stop_takeoff(
                source, f"{key}.land", landing, m["takeoff_altitude"], world, labels
            )
        out.append(Stop(p, f["heading"], f["hold"], f["action"], f["land"]))
    return tuple(out)


def _check_landing_stops_fly(source, fields, autopilot: str, split: bool) -> None:
    """A ``land: true`` stop on an autopilot that cannot take off again within one mission
    (PX4 v1.15 rejects the whole mission: "takeoff not first waypoint item") is refused unless
    ``mission.split_at_landings`` writes one mission per landing."""
    if split or dialect_for(autopilot).takeoff_after_landing:
        return
    for i, f in enumerate(fields):
        if f["land"]:
            raise ScenarioError(
                source,
                f"stops[{i}].land",
                f"{autopilot} cannot take off again within one mission (it rejects the whole "
                "mission: 'takeoff not first waypoint item'); set mission.split_at_landings: "
                "true to write one mission per landing, or remove land: true",
            )


def _no_fly_zones(c: Collector, zones: list[Any], points: _Points) -> list[NoFlyZone | Any]:
    """Checked ``no_fly`` keys -> :class:`NoFlyZone` s in local metres (lat/lon converted)."""
    out: list[NoFlyZone | Any] = []
    for i, zone in enumerate(zones):
        key = f"no_fly[{i}]"
        if zone is BAD:
            out.append(BAD)
            continue
        kind, f = zone
        if kind == "circle":
            center = f["center"]
            if not ok(center, f["radius"]):
                out.append(BAD)
                continue
            form, values = center
            if form == "geo":
                xy = points.xy(c, [values], f"{key}.center")
                if xy is BAD:
                    out.append(BAD)
                    continue
                values = xy[0]
            out.append(NoFlyZone("circle", f["name"], values, f["radius"]))
            continue
        if f["polygon"] is not None:
            ring = f["polygon"]
        else:
            geo = f["polygon_geo"]
            ring = BAD if geo is BAD else points.xy(c, list(geo), f"{key}.polygon_geo")
            if ring is not BAD:  # simple, with area, once in local metres
                ring = c.check(f"{key}.polygon_geo", schema.polygon, [list(v) for v in ring])
        out.append(BAD if ring is BAD else NoFlyZone("polygon", f["name"], None, None, ring))
    return out


def _metric_bounds(form: Any) -> Any:
    """The checked ``bounds`` as ``{min, max}`` (metres), ``{min: None, max: None}`` for the
    forms that need the frame and the points (degrees, auto), or BAD."""
    if form is BAD:
        return BAD
    kind, values = form
    if kind == "metres":
        return {"min": values[0], "max": values[1]}
    return {"min": None, "max": None}


def _derived_bounds(form: Any, points: _Points, route: list[Any], zones: list[Any]) -> Any:
    """``bounds`` in degrees or ``auto`` -> ``{min, max}`` metres (BAD when what they are
    computed from is wrong: its own problem is reported)."""
    kind, values = form
    if not ok(points._origin) or not ok(*points._origin.values()):
        return BAD
    if kind == "degrees":
        lat, lon, z = values
        (x0, y0), (x1, y1) = bounds_forms.degrees_box_m(points.frame(), lat, lon)
        return {"min": (x0, y0, z[0]), "max": (x1, y1, z[1])}
    if any(q is BAD for q in route) or any(zone is BAD for zone in zones):
        return BAD
    lo, hi = bounds_forms.auto_box_m(route, bounds_forms.zone_extents_xy_m(zones), values)
    return {"min": lo, "max": hi}


def _map_obstacles(kind, fields, i, source, base_dir, frame, files, bounds) -> Any:
    """The obstacles of a ``type: geojson`` or ``type: osm`` entry (modules loaded lazily)."""
    given = files.get(fields["file"])  # a batch worker's copy (text, or bytes: a .pbf)
    if kind == "osm":
        from mavplan.scenario.osm import load_osm_obstacles  # noqa: PLC0415

        raw = given.encode("utf-8") if isinstance(given, str) else given
        return load_osm_obstacles(
            fields, f"obstacles[{i}]", source, base_dir, frame, bounds, raw=raw
        )
    from mavplan.scenario.geojson import load_geojson_obstacles  # noqa: PLC0415

    text = given if isinstance(given, str) else None
    return load_geojson_obstacles(
        fields, f"obstacles[{i}]", source, base_dir, frame, text, bounds
    )


def _cross_checks(c: Collector, top: dict, v: dict, b: dict, p: dict, m: dict) -> None:
    """Rules between keys, each run only when the keys it reads are valid."""
    if ok(v) and ok(v["frame"], v["cruise_speed"]) and v["cruise_speed"] is not None:
        speed, limit = v["cruise_speed"], FRAMES[v["frame"]].max_speed_m_s
        if speed > limit:
            c.add(
                "vehicle.cruise_speed",
                f"must be <= {fmt(limit)} m/s (the {v['frame']} frame's maximum), got {fmt(speed)}",
            )
        elif speed < MIN_SPEED_M_S:
            c.add(
                "vehicle.cruise_speed",
                f"must be at least {fmt(MIN_SPEED_M_S)} m/s (a slower DO_CHANGE_SPEED reads "
                f"as a stop), got {fmt(speed)}",
            )
    if ok(b) and ok(b["min"], b["max"]):
        before = len(c.problems)
        c.check("bounds", schema.min_max, b["min"], b["max"])
        if len(c.problems) == before and ok(p):
            diagonal_m = math.dist(b["min"], b["max"])
            step = p["step"]
            if step is not None and step is not BAD and diagonal_m / step > schema.MAX_SCENE_STEPS:
                c.add(
                    "planner.step",
                    f"must be >= {diagonal_m / schema.MAX_SCENE_STEPS:.3g} m, got {fmt(step)}: the "
                    f"diagonal of bounds ({diagonal_m:.6g} m) may be at most "
                    f"{schema.MAX_SCENE_STEPS:,} steps",
                )
            tol = m["path_tolerance"] if ok(m) else BAD
            if tol is not BAD and diagonal_m / tol > schema.MAX_SCENE_TOLERANCES:
                c.add(
                    "mission.path_tolerance",
                    f"must be >= {diagonal_m / schema.MAX_SCENE_TOLERANCES:.3g} m, got {fmt(tol)}: "
                    f"the diagonal of bounds ({diagonal_m:.6g} m) may be at most "
                    f"{schema.MAX_SCENE_TOLERANCES:,} tolerances",
                )
    clearance = top["clearance"]
    if ok(m, clearance):
        radius = m["acceptance_radius"]
        lo = schema.ACCEPTANCE_RADIUS_RANGE_M[0]
        # The planner keeps clearance + 0.1 m (PLANNING_MARGIN_M, = lo) from every obstacle,
        # so a corner cut by at most max(clearance, lo) never reaches one.
        most = max(clearance, lo)
        if radius is None:
            m["acceptance_radius"] = min(DEFAULT_ACCEPTANCE_RADIUS_M, most)
        elif radius is not BAD:
            if radius < lo:
                c.add(
                    "mission.acceptance_radius",
                    f"must be at least {fmt(lo)} m, got {fmt(radius)} (autopilots read a "
                    "smaller radius as 'use my default')",
                )
            elif radius > most:
                c.add(
                    "mission.acceptance_radius",
                    f"must be <= clearance ({fmt(clearance)} m), got {fmt(radius)}: the vehicle "
                    "counts a waypoint reached that far from it and turns early, cutting "
                    "the corner by up to that much",
                )


def parse_scenario_data(
    data: Mapping[str, Any],
    source: str = "<data>",
    base_dir: Path | None = None,
    files: Mapping[str, str | bytes] | None = None,
) -> Scenario:
    """Validate an already-decoded scenario (the structure of a YAML/JSON scenario file).

    Args:
        data: the top-level mapping, as ``yaml.safe_load`` or ``json.load`` would give it.
        source: named in every error message and used for the default ``name`` (its stem;
            ``scenario`` for sources in angle brackets such as ``<data>``).
        base_dir: the folder relative file references (``type: geojson`` obstacles' ``file``)
            are resolved against; default: the folder of ``source``.
        files: the contents of referenced files by the name the scenario gives them (a batch
            worker's copies); a file not in it is read from disk.

    Returns:
        The validated :class:`Scenario`.

    Raises:
        ScenarioError: any key missing, unknown or wrong (the first few are all named).
    """
    files = dict(files or {})
    source = str(source)
    if not isinstance(data, Mapping):
        raise ScenarioError(
            source,
            "",
            "the top level must be a mapping of keys (vehicle, origin, start, goal, bounds, "
            f"clearance, obstacles, ...), got {describe(data)}",
        )
    c = Collector()
    top = schema.section(c, dict(data), "", schema.TOP_KEYS)
    v = schema.section(c, top["vehicle"], "vehicle", schema.VEHICLE_KEYS)
    o = schema.section(c, top["origin"], "origin", schema.ORIGIN_KEYS)
    start = schema.section(c, top["start"], "start", schema.POSE_KEYS)
    goal = schema.section(c, top["goal"], "goal", schema.POSE_KEYS)
    bounds_form = bounds_forms.form(c, top["bounds"])
    b = _metric_bounds(bounds_form)
    obstacles = schema.obstacles(c, top["obstacles"])
    p = schema.section(c, top["planner"], "planner", schema.PLANNER_KEYS)
    m = schema.section(c, top["mission"], "mission", schema.MISSION_KEYS)
    if b is BAD or b["min"] is not None:  # metres (or wrong): checked as before
        _cross_checks(c, top, v, b, p, m)
    points = _Points(o)
    start_xyz = points.resolve(c, start, "start")
    goal_xyz = points.resolve(c, goal, "goal")
    stop_fields = schema.stops(c, top["stops"])
    stop_xyz = [points.resolve(c, f, f"stops[{i}]") for i, f in enumerate(stop_fields)]
    zones = _no_fly_zones(c, schema.no_fly(c, top["no_fly"]), points)
    geofence = (
        None
        if top["geofence"] is None and "geofence" not in data
        else schema.section(c, top["geofence"], "geofence", schema.GEOFENCE_KEYS)
    )
    rally_fields = schema.rally(c, top["rally"])
    rally_xyz = [points.resolve(c, f, f"rally[{i}]") for i, f in enumerate(rally_fields)]
    if b is not BAD and b["min"] is None:  # degrees or auto: from the frame and the points
        b = _derived_bounds(bounds_form, points, [start_xyz, goal_xyz, *stop_xyz, *rally_xyz], zones)
        _cross_checks(c, top, v, b, p, m)
    _raise_collected(c, source)

    bounds = geometry.Bounds(b["min"], b["max"])
    built: list[Any] = []
    label_list: list[str] = []
    warnings: list[str] = []
    for i, (kind, fields) in enumerate(obstacles):
        if kind in schema.MAP_SOURCES:
            found = _map_obstacles(kind, fields, i, source, base_dir, points.frame(), files, bounds)
            built.extend(found.obstacles)
            label_list.extend(found.labels)
            warnings.extend(found.warnings)
            _check_obstacle_count(source, f"obstacles[{i}]", len(built), fields["file"])
            continue
        try:
            built.append(schema.build_obstacle(kind, fields))
        except ValueError as exc:  # the geometry's own assertions; validation should have said
            raise ScenarioError(source, f"obstacles[{i}]", str(exc)) from None
        label_list.append(geometry_checks.obstacle_label(f"obstacles[{i}]", built[-1]))
    built, label_list, merged_note = geometry_checks.merge_identical(built, label_list)
    if merged_note:
        warnings.append(merged_note)
    scene = Scenario(  # the airspace part, for the zones' obstacles and labels
        name="",
        source=source,
        vehicle=VehicleSpec(v["frame"], v["autopilot"]),
        origin=Origin(o["lat"], o["lon"], o["alt"]),
        start=Pose(start_xyz),
        goal=Pose(goal_xyz),
        bounds=bounds,
        clearance_m=top["clearance"],
        obstacles=tuple(built),
        mission=MissionSettings(rtl_altitude_m=_rtl_number(m["rtl_altitude"])),
        no_fly=tuple(zones),
        rally_m=tuple(rally_xyz),
    )
    geometry_checks.check_vertex_total(source, built)
    zone_vertices = sum(len(z.polygon_xy_m or ()) for z in scene.no_fly)
    if zone_vertices:  # counted before the prisms are built (their checks cost n^2)
        prism_vertices = sum(len(o.polygon_xy_m) for o in built if isinstance(o, geometry.Prism))
        if prism_vertices + zone_vertices > schema.MAX_TOTAL_PRISM_VERTICES:
            raise ScenarioError(
                source,
                "no_fly",
                f"its polygons have {zone_vertices:,} vertices, the obstacles' prisms "
                f"{prism_vertices:,}; at most {schema.MAX_TOTAL_PRISM_VERTICES:,} are accepted "
                "together",
            )
    try:
        zone_obstacles = scene.no_fly_obstacles()
    except ValueError:  # the geometry's own assertions; validation should have said
        z_min, z_max = scene.no_fly_z_range_m()
        for i, zone in enumerate(zones):
            try:
                zone.obstacle(z_min, z_max)
            except ValueError as exc:
                raise ScenarioError(source, f"no_fly[{i}]", str(exc)) from None
        raise
    built.extend(zone_obstacles)
    if zones:
        _check_obstacle_count(source, "no_fly", len(built), None)
    label_list.extend(zone.label(i) for i, zone in enumerate(zones))
    labels = tuple(label_list)
    # Every check below keeps the clearance from the no-fly zones too (they are obstacles).
    world = geometry.World(bounds, tuple(built), top["clearance"])
    geometry_checks.check_pose(source, "start", start_xyz, world, labels, points.path("start"))
    if m["end"] == "land":
        geometry_checks.check_landing_point(
            source, "goal", goal_xyz, world, labels, points.path("goal")
        )
    else:
        geometry_checks.check_pose(source, "goal", goal_xyz, world, labels, points.path("goal"))
    geometry_checks.check_start_goal_apart(source, start_xyz, goal_xyz)
    mission_keys = top["mission"] if isinstance(top["mission"], dict) else {}
    geometry_checks.check_takeoff(
        source,
        start_xyz,
        m["takeoff_altitude"],
        world,
        labels,
        given="takeoff_altitude" in mission_keys,
    )
    built_stops = _checked_stops(source, stop_fields, stop_xyz, points, world, labels, m)
    _check_landing_stops_fly(source, stop_fields, v["autopilot"], m["split_at_landings"])
    geometry_checks.check_route_apart(
        source, [start_xyz, *stop_xyz, goal_xyz], [f"stops[{i}]" for i in range(len(stop_xyz))]
    )
    if m["end"] == "land":
        geometry_checks.check_landing(source, goal_xyz, world, labels, m["landing_approach"])
    if m["end"] == "return":
        geometry_checks.check_landing(
            source,
            start_xyz,
            world,
            labels,
            m["landing_approach"],
            what="the start (end: return lands there)",
            at_point=True,
        )
    for i, point in enumerate(rally_xyz):
        key = f"rally[{i}]"
        geometry_checks.check_rally(source, points.path(key), point, world, labels)
    fence = (
        None if geofence is None else GeofenceSettings(geofence["inclusion"], geofence["margin"])
    )
    if fence is not None and fence.inclusion == "bounds":
        named = [("start", start_xyz), ("goal", goal_xyz)]
        named += [(f"stops[{i}]", q) for i, q in enumerate(stop_xyz)]
        named += [(f"rally[{i}]", q) for i, q in enumerate(rally_xyz)]
        for key, q in named:
            geometry_checks.check_inside_inclusion(
                source, points.path(key), q, bounds, fence.margin_m
            )

    scenario = Scenario(
        name=top["name"] if top["name"] is not None else _default_name(source),
        source=source,
        vehicle=VehicleSpec(
            v["frame"],
            v["autopilot"],
            v["cruise_speed"],
            v["mass_kg"],
            v["battery_wh"],
            v["reserve"],
        ),
        origin=Origin(o["lat"], o["lon"], o["alt"]),
        start=Pose(start_xyz, start["heading"]),
        goal=Pose(goal_xyz, goal["heading"]),
        bounds=bounds,
        clearance_m=top["clearance"],
        obstacles=scene.obstacles,
        planner=PlannerSettings(
            p["seed"], p["step"], p["max_iterations"], p["timeout"], p["algorithm"], p["quality"]
        ),
        mission=MissionSettings(
            m["altitude_frame"],
            m["takeoff_altitude"],
            m["end"],
            m["max_items"],
            m["path_tolerance"],
            m["acceptance_radius"],
            m["landing_approach"],
            _rtl_number(m["rtl_altitude"]),
            split_at_landings=m["split_at_landings"],
            failsafe=m["failsafe"],
            rtl_altitude_auto=m["rtl_altitude"] == "auto",
        ),
        stops=built_stops,
        obstacle_labels=labels[: len(scene.obstacles)],
        warnings=tuple(warnings),
        no_fly=scene.no_fly,
        geofence=fence,
        rally_m=scene.rally_m,
        bounds_given_as=bounds_form[0],
    )
    if zone_obstacles and scenario.no_fly_z_range_m() == scene.no_fly_z_range_m():
        object.__setattr__(scenario, "_no_fly_obstacles", zone_obstacles)  # built once
    return scenario


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from YAML or JSON text (opens no file).

    Args:
        text: the scenario (``docs/scenario-format.md``). JSON is read as JSON when ``source``
            ends in ``.json`` or the text starts with ``{`` or ``[``; anything else as YAML.
        source: where the text came from, used in every error message and as the default
            ``name`` (its stem; ``scenario`` for ``<string>``).

    Returns:
        The validated :class:`Scenario` (positions ENU metres, headings in [0, 360) degrees).

    Raises:
        ScenarioError: the text is empty, too long, not YAML/JSON (with line and column), its
            top level is not a mapping, or any key is missing, unknown or wrong; the message
            names ``source``, the key path (``obstacles[3].radius``) and the problem. Exit 2.
    """
    source = str(source)
    if not isinstance(text, str):
        raise TypeError(f"parse_scenario takes text (str), not {type(text).__name__}")
    text = text.removeprefix("\ufeff")
    if not text.strip():
        raise ScenarioError(source, "", "the file is empty; expected a scenario mapping")
    data = load_text(text, source)
    if data is None:
        raise ScenarioError(source, "", "the file holds no scenario (only comments or null)")
    return parse_scenario_data(data, source)


def _check_obstacle_count(source: str, key_path: str, count: int, file: str | None) -> None:
    """The obstacle limit counts every source: the scenario's list, each map-data file's
    features and the no-fly zones (each becomes an obstacle the planner keeps clear of)."""
    if count <= schema.MAX_OBSTACLES:
        return
    what = f"with the features of {file}" if file else "with the no-fly zones"
    raise ScenarioError(
        source,
        key_path,
        f"{what} the scene has {count:,} obstacles; at most {schema.MAX_OBSTACLES:,} are "
        "accepted (map data counts one obstacle a feature or part)",
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (YAML, or JSON for ``*.json``).

    Args:
        path: the file; its stem is the default ``name``.

    Returns:
        The validated :class:`Scenario`.

    Raises:
        ScenarioError: the file cannot be read, is not UTF-8 text, or is not a valid scenario
            (see :func:`parse_scenario`). Exit status 2.
    """
    source = str(path)
    limit = 4 * MAX_SCENARIO_CHARS  # UTF-8: at most 4 bytes a character
    try:
        raw = read_regular_file(path, max_bytes=limit, what="a scenario")
    except FileProblem as exc:
        raise ScenarioError(source, "", exc.problem) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            source, "", f"is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from None
    return parse_scenario(text, source)
