"""Views from a planned mission (everything the planner knows) or from a mission file alone."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from mavplan.geodesy import LocalFrame
from mavplan.views.scene import (
    CORRIDOR_CLEARANCES,
    AirspacePoint,
    Boundary,
    FenceZone,
    Marker,
    Polyline,
    SegmentSet,
    Solid,
    View,
    Waypoint,
    ccw,
    fence_circle_ring_lat_lon,
    route_piece_m,
    solid_label,
)

if TYPE_CHECKING:
    from mavplan.mission.airspace import Airspace
    from mavplan.mission.items import Mission
    from mavplan.pipeline import PlannedMission


def command_name(command: int) -> str:
    """``16`` -> ``"WAYPOINT"`` (the MAV_CMD name without its ``MAV_CMD_`` / ``NAV_`` prefix)."""
    from pymavlink.dialects.v20 import common as mavlink

    entry = mavlink.enums["MAV_CMD"].get(command)
    if entry is None:
        return str(command)
    return entry.name.removeprefix("MAV_CMD_").removeprefix("NAV_")


def mission_waypoints(
    mission: Mission, frame: LocalFrame, first_seq: int | None = None
) -> tuple[Waypoint, ...]:
    """The mission's positioned items (takeoff, waypoints, loiters, land) with their sequence
    numbers, altitudes AMSL and above home, and ENU positions.

    ``first_seq`` is the number of ``mission.items[0]``: None numbers the items as the link
    does (ArduPilot's home is seq 0, PX4 starts at 0); a .waypoints file's line numbers are
    ``first_seq=1`` (its line 0 is home).

    An item at latitude/longitude 0/0 (a takeoff "here", as some ground stations write it)
    is drawn at the previous position. Terrain-relative altitudes are drawn as above home:
    without a terrain model that is the best a drawing can do.
    """
    from pymavlink.dialects.v20 import common as mavlink

    from mavplan.mission.items import POSITION_COMMANDS

    home = mission.home
    home_alt = home.alt_amsl_m if math.isfinite(home.alt_amsl_m) else frame.alt_amsl_m
    lat, lon = frame.lat_deg, frame.lon_deg
    rows = []
    if first_seq is None:
        first_seq = 1 if mission.home_in_sequence else 0
    for seq, item in enumerate(mission.items, start=first_seq):
        if item.command not in POSITION_COMMANDS or not item.is_global:
            continue
        if (item.lat_e7, item.lon_e7) != (0, 0):
            lat, lon = item.lat_deg, item.lon_deg
        alt_amsl = item.alt_m if item.frame == mavlink.MAV_FRAME_GLOBAL else home_alt + item.alt_m
        rows.append((seq, command_name(item.command), lat, lon, alt_amsl))
    if not rows:
        return ()
    enu = frame.to_enu(
        np.array([r[2] for r in rows]),
        np.array([r[3] for r in rows]),
        np.array([r[4] for r in rows]),
    )
    return tuple(
        Waypoint(seq, name, la, lo, alt, alt - home_alt, np.asarray(p, dtype=float))
        for (seq, name, la, lo, alt), p in zip(rows, np.asarray(enu).reshape(-1, 3), strict=True)
    )


def _zone_label(kind: str, shape: str, index: int, name: str | None, radius_m=None) -> str:
    text = f"{kind} {shape} [{index}]"
    if name:
        text += f" {name}"
    if radius_m is not None:
        text += f", r {round(radius_m, 1):g} m"
    return text


def airspace_layers(
    airspace: Airspace,
    frame: LocalFrame,
    home_alt_amsl_m: float,
    names: Mapping[tuple[str, int], str] | None = None,
) -> tuple[tuple[FenceZone, ...], tuple[AirspacePoint, ...], tuple[str, ...]]:
    """The mission's airspace as view layers: fence zones, rally and return points, notes.

    Args:
        airspace: ``Mission.airspace`` (geodetic, as the .plan holds it).
        frame: the view's local frame; zones and points get ENU positions in it.
        home_alt_amsl_m: home's altitude, for altitudes relative to home.
        names: the scene's names of zones, keyed ``("polygon", i)`` / ``("circle", i)`` by
            their index in ``airspace.polygons`` / ``.circles``; zones without one are
            labelled by index.

    Returns:
        ``(fences, points, notes)``; all empty for an empty airspace.
    """
    names = names or {}

    def local_xy(lat_lon: np.ndarray) -> np.ndarray:
        enu = frame.to_enu(lat_lon[:, 0], lat_lon[:, 1], np.full(len(lat_lon), frame.alt_amsl_m))
        return np.asarray(enu, dtype=float)[:, :2]

    fences: list[FenceZone] = []
    for i, polygon in enumerate(airspace.polygons):
        # Counter-clockwise in latitude/longitude is counter-clockwise in the local frame.
        ring = ccw(np.array(polygon.vertices_lat_lon_deg, dtype=float)[:, ::-1])[:, ::-1]
        kind = "inclusion" if polygon.inclusion else "exclusion"
        name = names.get(("polygon", i))
        fences.append(
            FenceZone(
                f"fence_{kind}",
                "polygon",
                i,
                _zone_label(kind, "polygon", i, name),
                ring,
                local_xy(ring),
                name=name,
            )
        )
    for i, circle in enumerate(airspace.circles):
        kind = "inclusion" if circle.inclusion else "exclusion"
        name = names.get(("circle", i))
        ring = fence_circle_ring_lat_lon(
            circle.center_lat_lon_deg, circle.radius_m, inclusion=circle.inclusion
        )
        fences.append(
            FenceZone(
                f"fence_{kind}",
                "circle",
                i,
                _zone_label(kind, "circle", i, name, circle.radius_m),
                ring,
                local_xy(ring),
                center_lat_lon_deg=circle.center_lat_lon_deg,
                radius_m=circle.radius_m,
                name=name,
            )
        )

    from mavplan.mission.airspace import FRAME_AMSL, FRAME_TERRAIN

    notes: list[str] = []
    rows = []  # (kind, index, lat, lon, alt AMSL, alt note)
    for i, point in enumerate(airspace.rally_points):
        if point.frame == FRAME_AMSL:
            rows.append(("rally", i, point.lat_deg, point.lon_deg, point.alt_m, "AMSL"))
            continue
        if point.frame == FRAME_TERRAIN and not notes:
            notes.append("rally altitudes above terrain are drawn as heights above home")
        note = "above terrain" if point.frame == FRAME_TERRAIN else "above home"
        rows.append(("rally", i, point.lat_deg, point.lon_deg, home_alt_amsl_m + point.alt_m, note))
    if airspace.breach_return is not None:
        back = airspace.breach_return
        rows.append(
            (
                "fence_return",
                0,
                back.lat_deg,
                back.lon_deg,
                home_alt_amsl_m + back.alt_m,
                "above home",
            )
        )
    points: list[AirspacePoint] = []
    if rows:
        enu = np.asarray(
            frame.to_enu(
                np.array([r[2] for r in rows]),
                np.array([r[3] for r in rows]),
                np.array([r[4] for r in rows]),
            ),
            dtype=float,
        )
        for (kind, i, lat, lon, alt, note), position in zip(rows, enu, strict=True):
            rel = alt - home_alt_amsl_m
            given = (
                f"{round(alt, 1):g} m AMSL ({round(rel, 1):g} m above home)"
                if note == "AMSL"
                else f"{round(rel, 1):g} m {note}"
            )
            label = f"rally [{i}] {given}" if kind == "rally" else f"fence return point {given}"
            points.append(AirspacePoint(kind, i, label, lat, lon, alt, rel, position, note))
    return tuple(fences), tuple(points), tuple(notes)


def scene_zone_names(
    zones, airspace: Airspace, frame: LocalFrame, tolerance_m: float = 0.05
) -> dict[tuple[str, int], str]:
    """The scene's names of its exclusion fences, found by geometry, for :func:`airspace_layers`.

    Args:
        zones: the scenario's ``no_fly`` zones (each with ``kind``, ``name``, and
            ``center_xy_m`` and ``radius_m`` or ``polygon_xy_m``, local metres).
        airspace: the mission's airspace.
        frame: the scenario's local frame.
        tolerance_m: how close a fence vertex or centre must be to the zone's (the written
            fence is on the 1e-7 degree grid, about 1 cm).

    Returns:
        ``{("polygon" | "circle", index in airspace.polygons / .circles): name}`` for every
        exclusion fence that is a named zone: a circle with the zone's centre and radius, a
        polygon with a vertex at each of the zone's vertices (the written one may have more:
        long edges are split). Matching the shapes, not the order, keeps the names right
        whatever order the fence was written in, and a fence edited since keeps none.
    """

    def local(lat_lon) -> np.ndarray:
        a = np.asarray(lat_lon, dtype=float).reshape(-1, 2)
        return np.asarray(frame.to_enu(a[:, 0], a[:, 1], np.zeros(len(a))), dtype=float)[:, :2]

    named = [z for z in zones if getattr(z, "name", None)]
    names: dict[tuple[str, int], str] = {}
    for i, polygon in enumerate(airspace.polygons):
        if polygon.inclusion:
            continue
        vertices = local(polygon.vertices_lat_lon_deg)
        for zone in (z for z in named if z.kind == "polygon" and z.polygon_xy_m is not None):
            corners = np.asarray(zone.polygon_xy_m, dtype=float)
            gaps = np.linalg.norm(corners[:, None, :] - vertices[None], axis=2).min(axis=1)
            if len(vertices) >= len(corners) and bool(np.all(gaps < tolerance_m)):
                names[("polygon", i)] = zone.name
                break
    for i, circle in enumerate(airspace.circles):
        if circle.inclusion:
            continue
        centre = local(circle.center_lat_lon_deg)[0]
        for zone in (z for z in named if z.kind == "circle" and z.center_xy_m is not None):
            if (
                math.dist(centre, zone.center_xy_m) < tolerance_m
                and abs(circle.radius_m - float(zone.radius_m)) < 1e-3
            ):
                names[("circle", i)] = zone.name
                break
    return names


def _leg_names(track_m: np.ndarray, waypoints: tuple[Waypoint, ...]) -> list[str]:
    """What a pilot calls each leg of the track: ``to item 3`` (the item it flies to, found
    by its horizontal position), ``back home``, else ``leg k``."""
    names = []
    for k in range(max(len(track_m) - 1, 1)):
        end = track_m[min(k + 1, len(track_m) - 1), :2]
        item = next(
            (w for w in waypoints if math.dist(w.position_m[:2], end) < 0.01),
            None,
        )
        if item is not None:
            names.append(f"item {item.seq}")
        elif math.dist(end, track_m[0, :2]) < 0.01:
            names.append("home")
        else:
            names.append(f"leg {k + 1}")
    return names


def fence_notes(
    airspace: Airspace,
    fences: tuple[FenceZone, ...],
    frame: LocalFrame,
    track_m: np.ndarray,
    waypoints: tuple[Waypoint, ...],
) -> tuple[str, ...]:
    """One warning per fence zone the track breaks, for the figure's notes.

    The legs are checked as the autopilots test them, straight in latitude/longitude
    (:func:`mavplan.mission.airspace.fence_violations`), and named by the item they fly to:
    ``fence: the track enters exclusion circle [0], r 150 m (on the way to items 3, 4)``.
    Empty when the track keeps to the fence.
    """
    if not airspace.has_fence:
        return ()
    from mavplan.mission.airspace import fence_violations

    track = np.asarray(track_m, dtype=float)
    lat, lon, _ = frame.to_geodetic(track)
    by_zone = {f"{f.shape}s[{f.index}]": f for f in fences}
    names = _leg_names(track, waypoints)
    legs: dict[str, list[str]] = {}
    for violation in fence_violations(airspace, list(zip(lat, lon, strict=True))):
        where = legs.setdefault(violation.zone, [])
        if names[violation.leg] not in where:
            where.append(names[violation.leg])
    notes = []
    for zone, fence in by_zone.items():  # in the fences' order, not the legs'
        if zone not in legs:
            continue
        where = legs[zone]
        verb = "leaves" if fence.inclusion else "enters"
        shown = ", ".join(where[:4]) + (", ..." if len(where) > 4 else "")
        notes.append(f"fence: the track {verb} {fence.label} (on the way to {shown})")
    return tuple(notes)


def view_of_planned(planned: PlannedMission) -> View:
    """Everything the planner knows: obstacles, bounds, both RRT trees, the stages' paths, the
    flown legs and the mission's waypoints."""
    from mavplan.pipeline import curve_points_m, local_frame

    plan = planned.plan
    scenario = plan.scenario
    frame = local_frame(scenario)
    lo, hi = np.asarray(scenario.bounds.min_m, float), np.asarray(scenario.bounds.max_m, float)
    bounds = Boundary(
        "bounds",
        "flight volume (bounds)",
        np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]),
        float(lo[2]),
        float(hi[2]),
    )
    trees: list[SegmentSet] = []
    if plan.rrt is not None and len(plan.rrt.nodes) > 1:
        rrt = plan.rrt
        child = np.flatnonzero(rrt.parents >= 0)
        edges = np.stack([rrt.nodes[rrt.parents[child]], rrt.nodes[child]], axis=1)
        sizes = list(rrt.tree_sizes)
        if len(sizes) == 2:
            in_start = child < sizes[0]
            trees.append(
                SegmentSet(
                    "tree_start", f"RRT tree from the start ({sizes[0]} nodes)", edges[in_start]
                )
            )
            trees.append(
                SegmentSet(
                    "tree_goal", f"RRT tree from the goal ({sizes[1]} nodes)", edges[~in_start]
                )
            )
        else:
            trees.append(SegmentSet("tree", f"RRT tree ({sum(sizes)} nodes)", edges))
    # A direct start-goal line grows no tree: draw no empty layer.
    trees = [tree for tree in trees if len(tree.segments_m)]
    pieces = sum(len(p.smooth.pieces) for p in plan.leg_plans or (plan,))
    search = {"multi-rrt": "multi-RRT", "rrt": "RRT", "rrt-dijkstra": "RRT"}[plan.algorithm]
    refine = "Dijkstra" if plan.algorithm == "rrt-dijkstra" else "improved A*"
    paths: tuple[Polyline, ...] = (
        Polyline("rrt", f"{search} path ({len(plan.rrt_path_m)} waypoints)", plan.rrt_path_m),
        Polyline("astar", f"{refine} path ({len(plan.astar_path_m)} waypoints)", plan.astar_path_m),
        Polyline(
            "bezier",
            f"Bezier curve ({pieces} piece{'s' if pieces != 1 else ''})",
            # With stops, each leg's curve in turn.
            np.vstack([curve_points_m(p.smooth, 200) for p in plan.leg_plans or (plan,)]),
        ),
    )
    waypoints = mission_waypoints(planned.mission, frame)
    flown = Polyline(
        "flown",
        f"flown legs ({len(waypoints)} positioned items, {planned.check.length_m:.0f} m)",
        planned.check.flown_m,
    )
    markers = (
        Marker(
            "start",
            "start",
            np.asarray(scenario.start.position_m, float),
            scenario.start.heading_deg,
        ),
        Marker(
            "goal", "goal", np.asarray(scenario.goal.position_m, float), scenario.goal.heading_deg
        ),
        *(
            Marker("stop", f"stops[{i}]", np.asarray(stop.position_m, float), stop.heading_deg)
            for i, stop in enumerate(scenario.stops)
        ),
    )
    solids = tuple(
        Solid(solid_label(i, shape), "obstacle", shape, i)
        for i, shape in enumerate(scenario.obstacles)
    )
    check = planned.check
    clearance = (
        f"nearest obstacle {check.min_clearance_m:.1f} m (required {scenario.clearance_m:g} m)"
        if math.isfinite(check.min_clearance_m)
        else "no obstacles"
    )
    subtitle = (
        f"{check.length_m:.0f} m flown, highest "
        f"{float(check.flown_m[:, 2].max() - scenario.start.position_m[2]):.0f} m above home, "
        f"{clearance}; {plan.algorithm}, seed {plan.seed}"
    )
    notes = []
    if scenario.mission.end == "rtl":
        notes.append("end: rtl: the autopilot's return-to-launch path is not drawn")
    home_alt = planned.mission.home.alt_amsl_m
    airspace = planned.mission.airspace
    fences, airspace_points, airspace_notes = airspace_layers(
        airspace,
        frame,
        home_alt if math.isfinite(home_alt) else frame.alt_amsl_m,
        scene_zone_names(getattr(scenario, "no_fly", ()), airspace, frame)
        if airspace.has_fence
        else None,
    )
    notes += airspace_notes
    notes += fence_notes(planned.mission.airspace, fences, frame, planned.check.flown_m, waypoints)
    report = getattr(planned, "failsafe", None)
    unsafe = tuple(report.unsafe_spans_m()) if report is not None else ()
    paths += tuple(
        Polyline(
            "failsafe_unsafe",
            (
                f"failsafe return not clear ({report.altitude_param} "
                f"{report.rtl_altitude_m:g} m)"
                if k == 0
                else "_failsafe return not clear"
            ),
            route_piece_m(planned.check.flown_m, a, b),
        )
        for k, (a, b) in enumerate(unsafe)
        if report is not None
    )
    if report is not None:
        notes.append(f"failsafe: {report.summary_line()}")
    return View(
        title=scenario.name,
        frame=frame,
        flown=flown,
        waypoints=waypoints,
        markers=markers,
        subtitle=subtitle,
        solids=solids,
        boundaries=(bounds,),
        trees=tuple(trees),
        paths=paths,
        ceiling_m=float(hi[2]),
        home_z_m=float(scenario.start.position_m[2]),
        corridor_m=CORRIDOR_CLEARANCES * float(scenario.clearance_m),
        fences=fences,
        airspace_points=airspace_points,
        notes=tuple(notes),
        failsafe_unsafe_m=unsafe,
        failsafe_line=None if report is None else report.summary_line(),
    )


def view_of_mission(mission: Mission, title: str, first_seq: int | None = None) -> View:
    """A mission file alone: its waypoints and the track between them, drawn from home.

    The track starts on the ground at home, goes to each positioned item in turn, ends on the
    ground below a LAND, and goes straight back to home for a RETURN_TO_LAUNCH (the
    autopilot's own return path, e.g. ArduPilot's climb to ``RTL_ALT``, is not known here).
    """
    from pymavlink.dialects.v20 import common as mavlink

    notes = ["drawn from the mission file alone: no obstacles, no planning stages"]
    home = mission.home
    if home.known:
        frame = LocalFrame(home.lat_deg, home.lon_deg, home.alt_amsl_m)
    else:
        first = next((item for item in mission.items if item.is_global and item.lat_e7), None)
        if first is None:
            raise ValueError("the mission has no home and no positioned item: nothing to draw")
        frame = LocalFrame(first.lat_deg, first.lon_deg, 0.0)
        notes.append("the file has no home position: heights are drawn above 0 m AMSL")
    if any(item.frame == mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT for item in mission.items):
        notes.append("terrain-relative altitudes are drawn as heights above home")
    waypoints = mission_waypoints(mission, frame, first_seq)
    home_m = np.zeros(3)
    track = [home_m]
    for wp in waypoints:
        if wp.command == "LAND":
            track.append(np.array([wp.position_m[0], wp.position_m[1], track[-1][2]]))
        track.append(wp.position_m)
    if any(item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH for item in mission.items):
        track += [np.array([0.0, 0.0, track[-1][2]]), home_m]
        notes.append("RETURN_TO_LAUNCH is drawn as a straight line home")
    points = np.stack(track)
    markers = [Marker("home", "home", home_m)]
    if waypoints:
        markers.append(Marker("end", "last item", points[-1]))
    length_m = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    home_alt = home.alt_amsl_m if home.known else frame.alt_amsl_m
    fences, airspace_points, airspace_notes = airspace_layers(mission.airspace, frame, home_alt)
    notes += airspace_notes
    notes += fence_notes(mission.airspace, fences, frame, points, waypoints)
    flown = Polyline(
        "flown", f"track ({len(waypoints)} positioned items, {length_m:.0f} m)", points
    )
    return View(
        title=title,
        frame=frame,
        flown=flown,
        waypoints=waypoints,
        markers=tuple(markers),
        subtitle=f"{len(waypoints)} positioned items, {length_m:.0f} m, highest "
        f"{float(points[:, 2].max()):.0f} m above home",
        fences=fences,
        airspace_points=airspace_points,
        notes=tuple(notes),
    )
