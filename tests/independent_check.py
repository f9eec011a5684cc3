"""Contract section 4, checked on written files with code that shares nothing with the planner.

Reads the scenario with plain ``yaml``, the .plan with plain ``json`` and the .waypoints by
splitting on tabs; converts WGS84 to the local frame from the frame's definition (x, y: the
geodesic distance s and azimuth from the origin, x = s sin(azimuth), y = s cos(azimuth), which
is the azimuthal equidistant projection; z: altitude minus the origin's) with ``pyproj.Geod``
(Karney's geodesic, exact to nanometres), not mavplan's projection pipeline; measures distances
to obstacles by dense sampling with shapely (footprints) and numpy (spheres). Positions written
with 1e-7 degrees are off by at most ~1.1 cm, inside the planner's 0.1 m margin. Dense sampling gives an *upper* bound of a leg's true minimum
distance; with a sample spacing ``s`` the true minimum is at least ``sampled - s / 2`` (the
distance to a set is 1-Lipschitz), and that lower bound is what is compared with the clearance.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyproj
import shapely
import yaml

SAMPLE_SPACING_M = 0.1

CMD_WAYPOINT, CMD_LOITER_UNLIM, CMD_LAND, CMD_TAKEOFF = 16, 17, 21, 22
FRAME_GLOBAL, FRAME_RELATIVE = 0, 3
POSITION_CMDS = {CMD_WAYPOINT, CMD_LOITER_UNLIM, CMD_LAND, CMD_TAKEOFF}


@dataclass
class FileItem:
    command: int
    frame: int
    params: tuple
    lat: float
    lon: float
    alt: float


def read_plan(path: Path) -> tuple[dict, list[FileItem]]:
    doc = json.loads(Path(path).read_text())
    items = []
    for it in doc["mission"]["items"]:
        p = it["params"]
        assert len(p) == 7, f"{path}: an item has {len(p)} params, not 7"
        params = tuple(math.nan if v is None else float(v) for v in p[:4])
        items.append(
            FileItem(it["command"], it["frame"], params, float(p[4]), float(p[5]), float(p[6]))
        )
    return doc, items


def read_waypoints(path: Path) -> tuple[FileItem, list[FileItem]]:
    lines = Path(path).read_text().splitlines()
    assert lines[0].strip() == "QGC WPL 110", f"{path}: first line is {lines[0]!r}"
    rows = []
    for n, line in enumerate(lines[1:], start=1):
        fields = line.split("\t")
        assert len(fields) == 12, f"{path}: line {n} has {len(fields)} tab-separated fields"
        for k in (8, 9):
            assert len(fields[k].split(".")[-1]) >= 8, (
                f"{path}: line {n}: lat/lon with < 8 decimals"
            )
        rows.append(
            FileItem(
                int(fields[3]),
                int(fields[2]),
                tuple(float(v) for v in fields[4:8]),
                float(fields[8]),
                float(fields[9]),
                float(fields[10]),
            )
        )
    return rows[0], rows[1:]


class Aeqd:
    """WGS84 <-> the local frame at an origin: geodesic distance and azimuth, height difference."""

    def __init__(self, lat0: float, lon0: float, h0: float):
        self.geod = pyproj.Geod(ellps="WGS84")
        self.lat0, self.lon0, self.h0 = lat0, lon0, h0

    def __call__(self, lat: float, lon: float, h: float) -> np.ndarray:
        azimuth_deg, _, s_m = self.geod.inv(self.lon0, self.lat0, lon, lat)
        a = math.radians(azimuth_deg)
        return np.array([s_m * math.sin(a), s_m * math.cos(a), h - self.h0])

    def geodetic(self, point) -> tuple[float, float, float]:
        x, y, z = (float(v) for v in point)
        lon, lat, _ = self.geod.fwd(
            self.lon0, self.lat0, math.degrees(math.atan2(x, y)), math.hypot(x, y)
        )
        return lat, lon, self.h0 + z


def _footprint(obstacle: dict):
    kind = obstacle["type"]
    if kind == "box":
        (x0, y0, z0), (x1, y1, z1) = obstacle["min"], obstacle["max"]
        return shapely.box(x0, y0, x1, y1), (z0, z1)
    if kind == "cylinder":
        cx, cy = obstacle["center"]
        # A disk: the exact distance to a circle is |d - r|, so no polygon approximation.
        return ("disk", cx, cy, obstacle["radius"]), tuple(obstacle["z"])
    if kind == "prism":
        return shapely.Polygon(obstacle["polygon"]), tuple(obstacle["z"])
    raise AssertionError(f"not a prism-like obstacle: {kind}")


def distances_to_obstacle(points: np.ndarray, obstacle: dict) -> np.ndarray:
    """Distance from each point to the obstacle's solid (0 inside)."""
    if obstacle["type"] == "sphere":
        c = np.asarray(obstacle["center"], float)
        return np.maximum(np.linalg.norm(points - c, axis=1) - obstacle["radius"], 0.0)
    footprint, (z0, z1) = _footprint(obstacle)
    if isinstance(footprint, tuple):
        _, cx, cy, r = footprint
        d_xy = np.maximum(np.hypot(points[:, 0] - cx, points[:, 1] - cy) - r, 0.0)
    else:
        d_xy = shapely.distance(footprint, shapely.points(points[:, :2]))
    d_z = np.maximum(np.maximum(z0 - points[:, 2], points[:, 2] - z1), 0.0)
    # Distance to a product set A x B is hypot(d_A, d_B): holds for any footprint, convex or not.
    return np.hypot(d_xy, d_z)


def densify(vertices: np.ndarray, spacing_m: float = SAMPLE_SPACING_M) -> np.ndarray:
    out = [vertices[:1]]
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        n = max(1, math.ceil(np.linalg.norm(b - a) / spacing_m))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


@dataclass
class IndependentReport:
    flown_m: np.ndarray
    min_clearance_lower_bound_m: float
    problems: list[str]


def check_files(scenario_path: Path, plan_path: Path, waypoints_path: Path) -> IndependentReport:
    """Every invariant of contract section 4 that can be read off the files; problems in words."""
    sc = yaml.safe_load(Path(scenario_path).read_text())
    problems: list[str] = []
    doc, items = read_plan(plan_path)
    home, wp_items = read_waypoints(waypoints_path)

    # 4.5: the two files describe the same mission.
    if len(items) != len(wp_items):
        problems.append(f".plan has {len(items)} items, .waypoints {len(wp_items)}")
    for k, (a, b) in enumerate(zip(items, wp_items, strict=False)):
        same = (
            a.command == b.command
            and a.frame == b.frame
            and abs(a.lat - b.lat) < 1e-8
            and abs(a.lon - b.lon) < 1e-8
            and abs(a.alt - b.alt) < 1e-3
            and all(
                (math.isnan(x) and (math.isnan(y) or y == 0)) or abs(x - y) < 1e-6
                for x, y in zip(a.params, b.params, strict=True)
            )
        )
        if not same:
            problems.append(f"item {k} differs between .plan {a} and .waypoints {b}")
    for key in ("geoFence", "rallyPoints", "mission"):
        if key not in doc:
            problems.append(f".plan lacks {key}")
    if doc.get("fileType") != "Plan" or doc.get("version") != 1:
        problems.append(".plan fileType/version wrong")

    # 4.6: dialects.
    frame_type = {"quad": 2, "hexa": 13, "octo": 14}[sc["vehicle"]["frame"]]
    autopilot = {"px4": 12, "ardupilot": 3}[sc["vehicle"]["autopilot"]]
    if doc["mission"]["vehicleType"] != frame_type or doc["mission"]["firmwareType"] != autopilot:
        problems.append(".plan vehicleType/firmwareType do not match the scenario")
    # Section 1: the home is the start (where the vehicle stands), not the origin.
    origin = sc["origin"]
    frame = Aeqd(origin["lat"], origin["lon"], origin["alt"])
    start = point_of(sc["start"], frame)
    start_lat, start_lon, start_alt = frame.geodetic(start)
    planned_home = doc["mission"]["plannedHomePosition"]
    for where, (lat, lon, alt) in (
        (".waypoints line 0", (home.lat, home.lon, home.alt)),
        (".plan plannedHomePosition", planned_home),
    ):
        if (
            abs(lat - start_lat) > 1e-7
            or abs(lon - start_lon) > 1e-7
            or abs(alt - start_alt) > 1e-3
        ):
            problems.append(
                f"{where} {(lat, lon, alt)} is not the start {(start_lat, start_lon, start_alt)}"
            )
    if autopilot == 12 and any(it.command == 82 for it in items):
        problems.append("a PX4 mission holds MAV_CMD_NAV_SPLINE_WAYPOINT")
    nav = [it for it in items if it.command in POSITION_CMDS]
    if autopilot == 12 and (not nav or nav[0].command != CMD_TAKEOFF):
        problems.append("takeoff is not the first navigation item on PX4")

    # 4.4: capacity (ArduPilot's home occupies a slot).
    mission_cfg = sc.get("mission", {})
    max_items = mission_cfg.get("max_items", 700)
    count = len(items) + (1 if autopilot == 3 else 0)
    if count > max_items:
        problems.append(f"{count} items > max_items {max_items}")

    # The flown geometry: takeoff column, legs, landing columns (4.1). Relative altitudes are
    # heights above the start. LAND descends to the first surface below: the top face of an
    # obstacle under it, or z = 0 / the volume floor; a TAKEOFF after it climbs from there.
    obstacles = expand_geojson(sc.get("obstacles") or [], Path(scenario_path).parent, frame)
    zones = no_fly_zones(sc, frame)
    goal = point_of(sc["goal"], frame)
    stops = [(point_of(stop, frame), stop) for stop in sc.get("stops") or []]
    floor_z = max(0.0, sc["bounds"]["min"][2])
    flown = [start]
    exempt: dict[int, int] = {}  # segment index -> the obstacle a column stands on
    landed_on = None
    lands = 0
    for k, it in enumerate(nav):
        h = it.alt if it.frame == FRAME_GLOBAL else start_alt + it.alt
        point = frame(it.lat, it.lon, h)
        if it.command == CMD_LAND:
            lands += 1
            before = nav[k - 1]
            if abs(it.lat - before.lat) > 1e-7 or abs(it.lon - before.lon) > 1e-7:
                problems.append(f"LAND {it} is not straight below the last waypoint {before}")
            point[2], landed_on = surface_below(
                point[0], point[1], flown[-1][2], obstacles, floor_z
            )
            j = len(flown) - 1
            while j >= 1 and np.allclose(flown[j][:2], point[:2], atol=1e-6):
                j -= 1
            if landed_on is not None:
                exempt.update({i: landed_on for i in range(j, len(flown))})
        elif it.command == CMD_TAKEOFF and landed_on is not None:
            exempt[len(flown) - 1] = landed_on
            landed_on = None
        flown.append(point)
    flown = np.stack(flown)
    end = mission_cfg.get("end", "none")

    # 4.2: first waypoint after takeoff is the top of the column; last waypoint is the goal.
    takeoff_alt = mission_cfg.get("takeoff_altitude", 10)
    top = np.array([start[0], start[1], max(start[2], takeoff_alt)])
    if np.linalg.norm(flown[1] - top) > 1.0:
        problems.append(f"takeoff item at {flown[1]} is not the top of the takeoff column {top}")
    if np.linalg.norm(flown[2] - top) > 1.0:
        problems.append(f"first waypoint {flown[2]} is not the path's first point {top}")
    final_land = bool(nav) and nav[-1].command == CMD_LAND
    if end == "land" and not final_land:
        problems.append("end: land, but the mission does not end with a landing")
    if lands != final_land + sum(1 for _, stop in stops if stop.get("land")):
        problems.append(f"{lands} landings, not one per landing stop (and the goal)")
    if final_land:
        # 4.2: the last waypoint is the approach point, landing_approach above the surface; the
        # goal is flown through on the way (or lies on the final column below it). With
        # end: return the landing is back at the start, at the start's height.
        at = start if end == "return" else goal
        surface_z = surface_below(at[0], at[1], at[2], obstacles, floor_z)[0]
        if end == "return":
            surface_z = max(surface_z, start[2])
        approach_m = mission_cfg.get("landing_approach", max(float(sc["clearance"]), 5.0))
        approach = np.array([at[0], at[1], surface_z + approach_m])
        if np.linalg.norm(flown[-2] - approach) > 1.0:
            problems.append(f"last waypoint {flown[-2]} is not the approach point {approach}")
        near = float(np.linalg.norm(densify(flown[-3:], 0.05) - goal, axis=1).min())
        if end == "return":
            near = float(np.linalg.norm(flown - goal, axis=1).min())
        if near > 1.0:
            problems.append(f"the mission passes {near:.2f} m from the goal {goal}")
    elif np.linalg.norm(flown[-1] - goal) > 1.0:
        problems.append(f"last waypoint {flown[-1]} is not the goal {goal}")
    if "heading" in sc["goal"]:
        waypoints = [it for it in items if it.command == CMD_WAYPOINT]
        if end == "return":  # the goal's waypoint, before the way home
            waypoints = [
                it
                for it in waypoints
                if np.linalg.norm(
                    frame(
                        it.lat, it.lon, it.alt if it.frame == FRAME_GLOBAL else start_alt + it.alt
                    )
                    - goal
                )
                <= 1.0
            ]
        if (
            not waypoints
            or abs(((waypoints[-1].params[3] - sc["goal"]["heading"]) + 180) % 360 - 180) > 1e-6
        ):
            problems.append("the goal waypoint's yaw (param4) is not the goal heading")
    # Section 6: the stops are passed in order, each within 1 m (a landing stop: its column).
    k = 0
    for n, (point, stop) in enumerate(stops):
        for j in range(k, len(flown)):
            piece = flown[max(j - 1, 0) : j + 2] if stop.get("land") else flown[j : j + 1]
            if float(np.linalg.norm(densify(piece, 0.05) - point, axis=1).min()) <= 1.0:
                k = j
                break
        else:
            problems.append(f"stops[{n}] {point} is not passed within 1 m, in order")

    # end: rtl: the autopilot's own return from the last waypoint (climb to its RTL altitude
    # above home if lower, straight home, descend) is flown geometry too.
    if end == "rtl":
        rtl_alt = mission_cfg.get("rtl_altitude", {12: 60.0, 3: 15.0}[autopilot])
        z = max(flown[-1][2], start[2] + rtl_alt)
        last = flown[-1]
        home_leg = [[last[0], last[1], z], [start[0], start[1], z], start]
        flown = np.vstack([flown, home_leg])

    # 4.1: clearance and bounds along every flown leg; a column onto a roof is exempt from
    # the clearance to that roof only.
    lo, hi = np.asarray(sc["bounds"]["min"], float), np.asarray(sc["bounds"]["max"], float)
    clearance = float(sc["clearance"])
    lower_bound = math.inf
    for seg in range(len(flown) - 1):
        samples = densify(flown[seg : seg + 2])
        if np.any(samples < lo - 1e-2) or np.any(samples > hi + 1e-2):
            problems.append(f"flown segment {seg} leaves the bounds")
        for j, obstacle in enumerate(obstacles):
            if exempt.get(seg) == j:
                continue
            d = float(distances_to_obstacle(samples, obstacle).min()) - SAMPLE_SPACING_M / 2
            lower_bound = min(lower_bound, d)
            if d < clearance:
                problems.append(
                    f"flown segment {seg} comes within {d:.3f} m of obstacles[{j}] "
                    f"(clearance {clearance})"
                )
        for j, zone in enumerate(zones):  # unlimited height: the horizontal distance counts
            d = float(distances_to_obstacle(samples, zone).min()) - SAMPLE_SPACING_M / 2
            lower_bound = min(lower_bound, d)
            if d < clearance:
                problems.append(
                    f"flown segment {seg} comes within {d:.3f} m of no_fly[{j}] "
                    f"(clearance {clearance})"
                )
    return IndependentReport(flown, lower_bound, problems)


def no_fly_zones(sc: dict, frame: Aeqd) -> list[dict]:
    """The scenario's ``no_fly`` zones as cylinders and prisms of unlimited height (local
    metres): a centre ``{lat, lon}`` and ``polygon_geo`` ``[[lat, lon], ...]`` (lat first)
    converted with the geodesic frame."""
    out = []
    unlimited = [-math.inf, math.inf]
    for zone in sc.get("no_fly") or []:
        if zone["type"] == "circle":
            center = zone["center"]
            if isinstance(center, dict):
                center = frame(center["lat"], center["lon"], frame.h0)[:2].tolist()
            out.append({"type": "cylinder", "center": center, "radius": zone["radius"],
                        "z": unlimited, "name": zone.get("name")})  # fmt: skip
        else:
            ring = zone.get("polygon") or [
                frame(lat, lon, frame.h0)[:2].tolist() for lat, lon in zone["polygon_geo"]
            ]
            out.append({"type": "prism", "polygon": ring, "z": unlimited, "name": zone.get("name")})
    return out


def point_of(spec: dict, frame: Aeqd) -> np.ndarray:
    """A scenario point: ``position`` [x, y, z] or ``lat``/``lon``/``alt`` (alt = z)."""
    if "position" in spec:
        return np.asarray(spec["position"], float)
    return frame(spec["lat"], spec["lon"], frame.h0 + spec["alt"])


def surface_below(x: float, y: float, z: float, obstacles: list, floor_z: float):
    """(z, obstacle index or None) of the first surface below (x, y, z): the highest flat top
    face (box, cylinder, prism) under the point at or below z, else the floor."""
    best, which = min(z, floor_z), None
    for j, obstacle in enumerate(obstacles):
        if obstacle["type"] == "sphere":
            continue
        footprint, (_, z1) = _footprint(obstacle)
        if isinstance(footprint, tuple):
            inside = math.hypot(x - footprint[1], y - footprint[2]) <= footprint[3]
        else:
            inside = bool(footprint.covers(shapely.Point(x, y)))
        if inside and z1 <= z + 1e-6 and z1 > best:
            best, which = min(z1, z), j
    return best, which


def _metres(value) -> float:
    """A map height in metres: ``12``, ``12 m``, ``40'`` / ``40 ft`` (feet), ``6'6"``, and the
    largest of ``25;28``."""
    if not isinstance(value, str):
        return float(value)
    if ";" in value:
        return max(_metres(v) for v in value.split(";") if v.strip())
    text = value.strip()
    if text.endswith('"') and "'" in text:
        feet, inches = text[:-1].split("'")
        return float(feet) * 0.3048 + float(inches) * 0.0254
    for unit in ("ft", "'"):
        if text.endswith(unit):
            return float(text.removesuffix(unit)) * 0.3048
    return float(text.removesuffix("m").strip())


def expand_geojson(obstacles: list, folder: Path, frame: Aeqd) -> list:
    """``type: geojson`` entries -> the prisms and cylinders they stand for, read with plain
    ``json``: every polygon's outer ring (holes filled), Points with a ``radius``."""
    out = []
    for obstacle in obstacles:
        if obstacle["type"] == "osm":
            out.extend(expand_osm(folder / obstacle["file"], frame, obstacle.get("default_height")))
            continue
        if obstacle["type"] != "geojson":
            out.append(obstacle)
            continue
        doc = json.loads((folder / obstacle["file"]).read_text())
        height_key = obstacle.get("height", "height")
        base_key = obstacle.get("base", "min_height")
        for feature in doc["features"]:
            props = feature.get("properties") or {}

            def value(key, props=props):
                return key if not isinstance(key, str) else props.get(key)

            base = _metres(value(base_key)) if value(base_key) is not None else 0.0
            top = value(height_key)
            # Simple 3D Buildings (contract section 12): levels x 3 m + roof:height above
            # the ground, not above the base.
            top = (
                _metres(top)
                if top is not None
                else 3.0 * _metres(props["building:levels"])
                + _metres(props.get("roof:height", 0))
                if "building:levels" in props
                else obstacle.get("default_height")
            )
            geom = feature["geometry"]
            if geom["type"] == "Point":
                if "radius" in props:
                    lon, lat = geom["coordinates"][:2]
                    x, y, _ = frame(lat, lon, frame.h0)
                    out.append(
                        {
                            "type": "cylinder",
                            "center": [x, y],
                            "radius": _metres(props["radius"]),
                            "z": [base, top],
                        }
                    )
                continue
            polygons = [geom["coordinates"]] if geom["type"] == "Polygon" else geom["coordinates"]
            for polygon in polygons:
                ring = [frame(lat, lon, frame.h0)[:2].tolist() for lon, lat, *_ in polygon[0][:-1]]
                out.append({"type": "prism", "polygon": ring, "z": [base, top]})
    return out


def expand_osm(path: Path, frame: Aeqd, default_height: float | None) -> list:
    """The closed building ways of an OpenStreetMap file as prisms, read with pyosmium's
    plain way iteration (node locations looked up by hand); heights: ``height`` in metres,
    else ``building:levels`` x 3 m, else ``default_height``."""
    import osmium

    nodes: dict[int, tuple[float, float]] = {}
    ways: dict[int, list[int]] = {}
    shapes = []  # (node refs of a closed ring, tags)
    for obj in osmium.FileProcessor(str(path)):
        if obj.is_node():
            nodes[obj.id] = (obj.location.lon, obj.location.lat)
        elif obj.is_way():
            ways[obj.id] = refs = [n.ref for n in obj.nodes]
            shapes.append((refs, dict(obj.tags)))
        elif obj.is_relation() and obj.tags.get("type") == "multipolygon":
            # Outer rings drawn as one closed way each (the tests' files draw them so).
            tags = dict(obj.tags)
            for member in obj.members:
                if member.type == "w" and member.role == "outer":
                    shapes.append((ways[member.ref], tags))
    out = []
    for refs, tags in shapes:
        if "building" not in tags and "building:part" not in tags:
            continue
        if len(refs) < 4 or refs[0] != refs[-1]:
            continue
        if "height" in tags:
            top = _metres(tags["height"])
        elif "building:levels" in tags:
            top = 3.0 * _metres(tags["building:levels"]) + _metres(tags.get("roof:height", 0))
        else:
            top = default_height
        base = _metres(tags.get("min_height", 0))
        ring = [frame(nodes[r][1], nodes[r][0], frame.h0)[:2].tolist() for r in refs[:-1]]
        out.append({"type": "prism", "polygon": ring, "z": [base, top]})
    return out
