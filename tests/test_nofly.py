"""No-fly zones, geofence and rally points: scenario keys, planning round them, the written fence.

The scenario half of ``docs/scenario-format.md``, "Airspace": the keys and their errors, the
zones as planner obstacles of unlimited height, the ``.plan``'s geoFence/rallyPoints of a scene,
and the mission check of the written legs against the written fence.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from mavplan.cli import main
from mavplan.errors import PlanningError, ScenarioError
from mavplan.geodesy import LocalFrame
from mavplan.mission.airspace import fence_violations
from mavplan.mission.plan_file import format_plan, parse_plan
from mavplan.pipeline import (
    check_mission,
    flown_geometry_m,
    plan_mission,
    scene_airspace,
    written_path_lat_lon_deg,
)
from mavplan.scenario import parse_scenario_data
from mavplan.scenario.types import NO_FLY_Z_PAD_M

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
HOSPITAL = MISSIONS / "hospital-nofly.yaml"

BASE = {
    "vehicle": {"frame": "quad", "autopilot": "px4"},
    "origin": {"lat": 47.3769, "lon": 8.5417, "alt": 408.0},
    "start": {"position": [0, 0, 0]},
    "goal": {"position": [800, 0, 30]},
    "bounds": {"min": [-100, -200, 0], "max": [900, 200, 120]},
    "clearance": 10,
    "planner": {"seed": 1, "step": 40},
}


def scene(**keys) -> dict:
    data = copy.deepcopy(BASE)
    data.update(copy.deepcopy(keys))
    return data


def refused(data: dict) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        parse_scenario_data(data, "scene.yaml")
    return info.value


def hospital_data(**changes) -> dict:
    data = yaml.safe_load(HOSPITAL.read_text())
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


# ------------------------------------------------------------------------------ the keys


def test_zones_geofence_and_rally_points_read_in_both_forms():
    frame = LocalFrame(47.3769, 8.5417, 408.0)
    lat, lon, _ = (float(v[0]) for v in frame.to_geodetic(np.array([400.0, 50.0, 0.0])))
    s = parse_scenario_data(
        scene(
            no_fly=[
                {"type": "circle", "name": "helipad", "center": {"lat": lat, "lon": lon}, "radius": 30},
                {"type": "polygon", "polygon": [[600, 100], [650, 100], [650, 150], [600, 150]]},
                {"type": "polygon", "polygon_geo": [[47.3760, 8.5450], [47.3760, 8.5460], [47.3755, 8.5455]]},
            ],
            geofence={"margin": 10},
            rally=[{"position": [100, -150, 30]}, {"lat": 47.3770, "lon": 8.5420, "alt": 25}],
        ),
        "scene.yaml",
    )  # fmt: skip
    helipad, block, geo = s.no_fly
    assert (helipad.kind, helipad.name, helipad.radius_m) == ("circle", "helipad", 30.0)
    assert helipad.center_xy_m == pytest.approx((400.0, 50.0), abs=1e-3)
    assert block.polygon_xy_m == ((600, 100), (650, 100), (650, 150), (600, 150))
    # polygon_geo is lat first; its first vertex is 8.5450 E, i.e. about 249 m east of the origin
    assert geo.polygon_xy_m[0][0] == pytest.approx(249.2, abs=0.5)
    assert s.geofence.inclusion == "bounds" and s.geofence.margin_m == 10.0
    assert s.rally_m[0] == (100.0, -150.0, 30.0) and s.rally_m[1][2] == 25.0
    # The zones are obstacles after the scene's own, named as the file names them.
    assert len(s.planning_obstacles()) == 3 and s.obstacles == ()
    assert s.obstacle_label(0) == 'no_fly[0] "helipad" (circle)'
    assert s.obstacle_label(1) == "no_fly[1] (polygon)"


def test_a_file_without_the_keys_means_what_it_meant_before():
    s = parse_scenario_data(scene(), "scene.yaml")
    assert (s.no_fly, s.geofence, s.rally_m) == ((), None, ())
    assert scene_airspace(s).is_empty
    assert parse_scenario_data(scene(geofence=None), "s.yaml").geofence.inclusion == "bounds"


BAD_KEYS = [
    ({"no_fly": [{"type": "circle", "center": [0, 300], "radius": -5}]}, "no_fly[0].radius", "must be > 0, got -5"),
    ({"no_fly": [{"type": "hexagon"}]}, "no_fly[0].type", "unknown no-fly zone type 'hexagon'; expected one of circle, polygon"),
    ({"no_fly": [{"center": [0, 300], "radius": 5}]}, "no_fly[0].type", "is required"),
    ({"no_fly": [{"type": "circle", "radius": 5}]}, "no_fly[0].center", "is required"),
    ({"no_fly": [{"type": "circle", "center": {"lat": 95, "lon": 8}, "radius": 5}]}, "no_fly[0].center.lat", "must be within [-90, 90] degrees, got 95"),
    ({"no_fly": [{"type": "circle", "center": {"lat": 47.3}, "radius": 5}]}, "no_fly[0].center.lon", "is required"),
    ({"no_fly": [{"type": "circle", "center": {"lat": 47, "lon": 8, "alt": 3}, "radius": 5}]}, "no_fly[0].center.alt", "unknown key 'alt'"),
    ({"no_fly": [{"type": "circle", "center": [0, float("nan")], "radius": 5}]}, "no_fly[0].center[1]", "NaN is not allowed"),
    ({"no_fly": [{"type": "circle", "center": [0, 300], "radius": 5, "z": [0, 9]}]}, "no_fly[0].z", "unknown key 'z'"),
    ({"no_fly": [{"type": "polygon"}]}, "no_fly[0].polygon", "is required (or polygon_geo"),
    ({"no_fly": [{"type": "polygon", "polygon": [[0, 300], [10, 300], [5, 310]], "polygon_geo": [[47, 8], [47, 8.1], [47.1, 8]]}]}, "no_fly[0].polygon_geo", "not both"),
    ({"no_fly": [{"type": "polygon", "polygon": [[0, 300], [10, 310], [10, 300], [0, 310]]}]}, "no_fly[0].polygon", "self-intersecting"),
    ({"no_fly": [{"type": "polygon", "polygon": [[0, 300], [10, 300]]}]}, "no_fly[0].polygon", "at least 3 vertices"),
    ({"no_fly": [{"type": "polygon", "polygon_geo": [[47.38, 8.55], [47.38, 188], [47.39, 8.55]]}]}, "no_fly[0].polygon_geo[1][1]", "must be within [-180, 180] degrees"),
    ({"no_fly": [{"type": "polygon", "polygon_geo": [[47.38, 8.55], [47.38]]}]}, "no_fly[0].polygon_geo[1]", "[lat, lon] pair"),
    ({"no_fly": [{"type": "polygon", "polygon_geo": [[48.5, 8.55], [48.5, 8.56], [48.51, 8.55]]}]}, "no_fly[0].polygon_geo", "m from the origin; points must be within 100000 m"),
    ({"no_fly": [{"type": "polygon", "polygon": [[i, 300 + (i % 2)] for i in range(260)]}]}, "no_fly[0].polygon", "has 260 vertices; a no-fly polygon has at most 250"),
    ({"no_fly": [{"type": "circle", "center": [0, 300 + 20 * i], "radius": 1} for i in range(101)]}, "no_fly", "has 101 zones; a scenario has at most 100"),
    ({"no_fly": {"type": "circle"}}, "no_fly", "must be a list of zones"),
    ({"no_fly": [{"type": "circle", "name": "", "center": [0, 300], "radius": 5}]}, "no_fly[0].name", "must not be empty"),
    ({"geofence": {"inclusion": "polygon"}}, "geofence.inclusion", "unknown geofence inclusion 'polygon'; expected one of bounds, none"),
    ({"geofence": {"margin": -1}}, "geofence.margin", "must be >= 0, got -1"),
    ({"geofence": {"margin": float("inf")}}, "geofence.margin", "inf is not allowed"),
    ({"geofence": {"breach_return": [0, 0]}}, "geofence.breach_return", "unknown key"),
    ({"geofence": [1]}, "geofence", "must be a mapping of keys"),
    ({"rally": [{"position": [0, 0]}]}, "rally[0].position", "must be a list of 3 numbers"),
    ({"rally": [{"lat": 47.38}]}, "rally[0].lon", "is required with lat"),
    ({"rally": [{"position": [100, 0, 30], "lat": 47.38, "lon": 8.5, "alt": 3}]}, "rally[0].lat", "not both"),
    ({"rally": [{"position": [100, 0, 30]}] * 101}, "rally", "has 101 points; a scenario has at most 100"),
    ({"rally": [{"position": [100, 500, 30]}]}, "rally[0].position", "outside bounds: y = 500 is above bounds.max 200"),
]  # fmt: skip


@pytest.mark.parametrize(("keys", "path", "words"), BAD_KEYS, ids=[c[1] for c in BAD_KEYS])
def test_bad_airspace_keys_name_the_file_the_key_path_and_the_problem(keys, path, words):
    error = refused(scene(**keys))
    assert error.source == "scene.yaml"
    assert error.key_path == path, str(error)
    assert words in error.problem, str(error)
    assert error.exit_status == 2


def test_zone_vertices_count_towards_the_total_vertex_limit(monkeypatch):
    # The total is 500,000 vertices (a city district's map data): 100 zones of 250 vertices
    # cannot reach it, so the limit is lowered here to see the zones counted.
    from mavplan.scenario import schema

    monkeypatch.setattr(schema, "MAX_TOTAL_PRISM_VERTICES", 20_000)
    ring = [[4 * math.cos(k / 40), 150 + 4 * math.sin(k / 40)] for k in range(250)]
    zones = [
        {"type": "polygon", "polygon": [[x - 50 + 9 * i, y] for x, y in ring]} for i in range(100)
    ]
    error = refused(scene(no_fly=zones))
    assert error.key_path == "no_fly"
    assert "its polygons have 25,000 vertices" in error.problem


HELIPAD = {"type": "circle", "name": "helipad", "center": [400, 0], "radius": 60}


@pytest.mark.parametrize(
    ("keys", "path", "words"),
    [
        ({"start": {"position": [400, 30, 0]}}, "start.position", 'inside or touching no_fly[0] "helipad" (circle)'),
        ({"goal": {"position": [410, 0, 100]}}, "goal.position", 'inside or touching no_fly[0] "helipad"'),
        # unlimited height: 1 km above the zone is still in it
        ({"goal": {"position": [410, 0, 1000]}, "bounds": {"min": [-100, -200, 0], "max": [900, 200, 1200]}}, "goal.position", 'no_fly[0] "helipad"'),
        ({"goal": {"position": [465, 0, 30]}}, "goal.position", 'within clearance (10 m) of no_fly[0] "helipad" (circle): 5 m away'),
        ({"stops": [{"position": [380, -20, 30]}]}, "stops[0].position", 'no_fly[0] "helipad"'),
        ({"stops": [{"position": [380, -20, 0], "land": True}]}, "stops[0].position", 'no_fly[0] "helipad"'),
        ({"goal": {"position": [400, 55, 0]}, "mission": {"end": "land"}}, "goal.position", 'no_fly[0] "helipad"'),
        ({"rally": [{"position": [400, 40, 30]}]}, "rally[0].position", 'inside or touching no_fly[0] "helipad"'),
        ({"rally": [{"lat": 47.3769, "lon": 8.5470, "alt": 30}]}, "rally[0]", 'no_fly[0] "helipad"'),
    ],
)  # fmt: skip
def test_a_point_in_a_no_fly_zone_or_within_clearance_of_it_is_refused(keys, path, words):
    error = refused(scene(no_fly=[HELIPAD], **keys))
    assert error.key_path == path, str(error)
    assert words in error.problem, str(error)


def test_a_start_beside_a_zone_is_refused_at_any_height():
    # 5.2 m from the zone's edge with clearance 10, 110 m up: the zone has no top.
    zone = {"type": "circle", "center": [0, 15], "radius": 9.8}
    error = refused(scene(no_fly=[zone], start={"position": [0, 0, 110]}))
    assert error.key_path == "start.position"
    assert "within clearance (10 m) of no_fly[0] (circle): 5.2 m away" in error.problem


def test_points_must_keep_inside_the_inclusion_fence_by_the_edge_tolerance():
    # On the edge of bounds with margin 0: the written fence (straight in lat/lon) may leave it out.
    error = refused(scene(goal={"position": [900, 0, 30]}, geofence={"margin": 0}))
    assert error.key_path == "goal.position"
    assert "inside the inclusion fence" in error.problem and "geofence.margin" in error.problem
    # The same point with a margin, or without an inclusion fence, is fine.
    parse_scenario_data(scene(goal={"position": [900, 0, 30]}, geofence={"margin": 1}), "s.yaml")
    parse_scenario_data(scene(goal={"position": [900, 0, 30]}, geofence={"inclusion": "none"}), "s.yaml")  # fmt: skip
    parse_scenario_data(scene(goal={"position": [900, 0, 30]}), "s.yaml")


def test_the_zones_reach_far_beyond_everything_flown_or_checked():
    s = parse_scenario_data(
        scene(no_fly=[HELIPAD], rally=[{"position": [100, 150, 110]}], mission={"rtl_altitude": 400}),
        "s.yaml",
    )  # fmt: skip
    z_min, z_max = s.no_fly_z_range_m()
    assert z_min == -NO_FLY_Z_PAD_M  # the ground, z = 0
    assert z_max == 400 + NO_FLY_Z_PAD_M  # the RTL climb is above bounds' 120 m ceiling
    (cylinder,) = s.no_fly_obstacles()
    assert (cylinder.z_min_m, cylinder.z_max_m) == (z_min, z_max)


# ------------------------------------------------------------------- hypothesis: the parser

finite = st.floats(-80.0, 80.0, allow_nan=False)
radius = st.floats(0.5, 40.0, allow_nan=False)


@st.composite
def zones(draw):
    """Valid zones in the band y in [100, 190] of BASE (the route runs along y = 0)."""
    out = []
    for _ in range(draw(st.integers(0, 4))):
        cx, cy = draw(st.floats(-50.0, 850.0)), draw(st.floats(150.0, 160.0))
        if draw(st.booleans()):
            out.append({"type": "circle", "center": [cx, cy], "radius": draw(st.floats(0.5, 25.0))})
        else:
            n = draw(st.integers(3, 12))
            r = draw(st.floats(1.0, 25.0))
            ring = [
                [cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n)]
                for k in range(n)
            ]
            out.append({"type": "polygon", "polygon": ring})
        if draw(st.booleans()):
            out[-1]["name"] = draw(st.text("abcdefgh -", min_size=1, max_size=12).filter(str.strip))
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    zones(), st.sampled_from([None, {"inclusion": "bounds", "margin": 5}, {"inclusion": "none"}])
)
def test_valid_zones_read_back_as_given_and_become_the_fence(zone_list, geofence):
    keys = {"no_fly": zone_list}
    if geofence is not None:
        keys["geofence"] = geofence
    s = parse_scenario_data(scene(**keys), "s.yaml")
    assert len(s.no_fly) == len(zone_list)
    for zone, given_zone in zip(s.no_fly, zone_list, strict=True):
        assert zone.kind == given_zone["type"] and zone.name == given_zone.get("name")
        if zone.kind == "circle":
            assert zone.center_xy_m == tuple(given_zone["center"])
            assert zone.radius_m == given_zone["radius"]
        else:
            assert zone.polygon_xy_m == tuple(tuple(v) for v in given_zone["polygon"])
    airspace = scene_airspace(s)
    inclusion = geofence is not None and geofence.get("inclusion") == "bounds"
    assert len(airspace.circles) == sum(z["type"] == "circle" for z in zone_list)
    assert len(airspace.polygons) == sum(z["type"] == "polygon" for z in zone_list) + inclusion
    assert all(not c.inclusion for c in airspace.circles)
    assert [p.inclusion for p in airspace.polygons] == [True] * inclusion + [False] * (
        len(airspace.polygons) - inclusion
    )


@settings(max_examples=80, deadline=None)
@given(
    st.sampled_from(["radius", "center", "polygon", "type", "margin", "rally"]),
    st.one_of(
        st.just(float("nan")), st.just(float("inf")), st.just(-1.0), st.just(0.0), st.text(max_size=4),
        st.booleans(), st.none(), st.lists(st.floats(allow_nan=True), max_size=3), st.just({}),
    ),
)  # fmt: skip
def test_any_bad_value_is_refused_with_its_key_path_never_a_crash(where, value):
    zone = {"type": "circle", "center": [400, 150], "radius": 20}
    keys: dict = {"no_fly": [zone]}
    if where in ("radius", "center", "type"):
        zone[where] = value
        expect = f"no_fly[0].{where}"
    elif where == "polygon":
        keys["no_fly"] = [{"type": "polygon", "polygon": value}]
        expect = "no_fly[0].polygon"
    elif where == "margin":
        keys["geofence"] = {"margin": value}
        expect = "geofence.margin"
    else:
        keys["rally"] = [{"position": [100, 100, value]}]
        expect = "rally[0].position"
    # Two finite numbers are a centre like any other: the zone is then valid, or refused
    # for where it lies (covering the start: "start.position: inside ... no_fly[0]").
    a_centre = (
        where == "center"
        and isinstance(value, list)
        and len(value) == 2
        and all(math.isfinite(v) for v in value)
    )
    try:
        parse_scenario_data(scene(**keys), "s.yaml")
    except ScenarioError as error:
        assert error.source == "s.yaml"
        if a_centre and not error.key_path.startswith(expect):
            assert "no_fly[0]" in error.problem, str(error)
        else:
            assert error.key_path.startswith(expect), str(error)
    else:  # the only good values among these: a margin of 0, a rally point on the ground
        assert a_centre or (where, value) in {("margin", 0.0), ("rally", 0.0)}


# -------------------------------------------------------------------- planning round them


def hospital(data: dict | None = None):
    return parse_scenario_data(data or hospital_data(), str(HOSPITAL))


def local_zones(s):
    out = []
    for zone in s.no_fly:
        if zone.kind == "circle":
            out.append((zone, Point(zone.center_xy_m).buffer(zone.radius_m, 256)))
        else:
            out.append((zone, Polygon(zone.polygon_xy_m)))
    return out


def test_the_shipped_scene_plans_round_zones_that_the_straight_route_crosses():
    with_zones = hospital()
    without = hospital(hospital_data(no_fly=None))
    straight = LineString([with_zones.start.position_m[:2], with_zones.goal.position_m[:2]])
    assert all(straight.intersects(shape) for _, shape in local_zones(with_zones))

    # Without the zones, the planned path goes through them (the fence would stop it).
    planned_without = plan_mission(without)
    flown_without = LineString(planned_without.check.flown_m[:, :2])
    assert any(flown_without.intersects(shape) for _, shape in local_zones(with_zones))
    violations = fence_violations(
        scene_airspace(with_zones), written_path_lat_lon_deg(planned_without.mission)
    )
    assert {v.zone for v in violations} >= {"circles[0]"}

    for seed in (1, 2, 3):
        planned = plan_mission(with_zones, seed=seed)
        flown = flown_geometry_m(with_zones, planned.mission)
        path = LineString(flown[:, :2])
        for zone, shape in local_zones(with_zones):
            assert path.distance(shape) >= with_zones.clearance_m - 1e-3, (seed, zone.name)
        assert planned.check.min_clearance_m >= with_zones.clearance_m
        airspace = planned.mission.airspace
        assert fence_violations(airspace, written_path_lat_lon_deg(planned.mission)) == []
        # The exclusion fences are the zones as given, not inflated.
        assert airspace.circles[0].radius_m == 90.0


def test_the_mission_check_refuses_a_written_leg_through_an_exclusion_fence():
    s = hospital()
    planned = plan_mission(s)
    mission = planned.mission
    # Move one waypoint onto the helipad's centre: a leg now crosses the zone.
    circle = mission.airspace.circles[0]
    waypoints = [k for k, item in enumerate(mission.items) if item.command == 16]
    k = waypoints[len(waypoints) // 2]
    moved = dataclasses.replace(
        mission.items[k],
        lat_e7=round(circle.center_lat_lon_deg[0] * 1e7),
        lon_e7=round(circle.center_lat_lon_deg[1] * 1e7),
    )
    bad = dataclasses.replace(mission, items=(*mission.items[:k], moved, *mission.items[k + 1 :]))
    problems = check_mission(s, bad).problems
    assert any(
        "from the exclusion circle's centre (radius 90 m" in p
        and 'the exclusion fence of no_fly[0] "helipad"' in p
        for p in problems
    ), problems
    # A fence that is not the scene's is a problem too.
    no_fence = dataclasses.replace(
        mission, airspace=dataclasses.replace(mission.airspace, circles=())
    )
    assert any("not the scenario's" in p for p in check_mission(s, no_fence).problems)


def test_an_rtl_whose_straight_line_home_crosses_a_zone_is_refused():
    data = scene(
        no_fly=[{"type": "circle", "name": "stadium", "center": [400, 100], "radius": 50}],
        goal={"position": [800, 200, 30]},
        mission={"end": "rtl", "rtl_altitude": 60},
    )
    with pytest.raises(PlanningError) as info:
        plan_mission(parse_scenario_data(data, "s.yaml"))
    assert 'no_fly[0] "stadium"' in str(info.value) and "straight line home" in str(info.value)
    # ... and the return to a rally point is checked as well.
    data = scene(
        no_fly=[{"type": "circle", "name": "stadium", "center": [400, 100], "radius": 50}],
        goal={"position": [800, 150, 30]},
        rally=[{"position": [0, 50, 30]}],
        mission={"end": "rtl", "rtl_altitude": 60},
    )
    with pytest.raises(PlanningError) as info:
        plan_mission(parse_scenario_data(data, "s.yaml"))
    assert "the return to rally[0]" in str(info.value)


# ------------------------------------------------------------------------ the written files


def test_more_zones_than_a_usual_autopilot_stores_plan_with_a_warning_not_a_refusal():
    circles = [{"type": "circle", "center": [-50 + 14 * i, 170], "radius": 2} for i in range(66)]
    s = parse_scenario_data(scene(no_fly=circles), "s.yaml")
    from mavplan.summary import summarize

    summary = summarize(plan_mission(s))
    assert summary.fence_items == 66
    assert any("66 fence items; a usual px4 build stores 64" in w for w in summary.warnings)


def test_the_shipped_scene_writes_two_exclusion_zones_an_inclusion_polygon_and_two_rally_points(
    tmp_path, capsys
):
    status = main(["plan", str(HOSPITAL), "-o", str(tmp_path), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert status == 0, summary
    assert (summary["fence_items"], summary["rally_points"]) == (4 + 4 + 1, 2)
    assert any("in the .plan only" in w for w in summary["warnings"])
    text = (tmp_path / "hospital-nofly.plan").read_text()
    document = json.loads(text)
    fence = document["geoFence"]
    assert [p["inclusion"] for p in fence["polygons"]] == [True, False]
    assert [c["inclusion"] for c in fence["circles"]] == [False]
    assert fence["circles"][0]["circle"]["radius"] == 90
    assert len(document["rallyPoints"]["points"]) == 2
    # Rally altitudes are above home (the start): for ArduPilot, the given z.
    assert [p[2] for p in document["rallyPoints"]["points"]] == [30, 30]
    back = parse_plan(text, "hospital-nofly.plan")
    written = plan_mission(hospital()).mission
    assert back.airspace == written.airspace
    assert format_plan(back) == text
    # The .waypoints file carries no fence (Mission Planner's format has no place for one).
    assert "5001" not in (tmp_path / "hospital-nofly.waypoints").read_text().split()


def test_a_scene_without_geofence_and_no_fly_writes_no_fence_and_no_fly_alone_only_exclusions():
    s = hospital(hospital_data(geofence=None, no_fly=None, rally=None))
    airspace = plan_mission(s).mission.airspace
    assert airspace.is_empty
    s = hospital(hospital_data(geofence=None, rally=None))
    airspace = scene_airspace(s)
    assert [p.inclusion for p in airspace.polygons] == [False] and len(airspace.circles) == 1
    assert airspace.rally_points == ()
    s = hospital(hospital_data(no_fly=None, rally=None))
    airspace = scene_airspace(s)
    assert [p.inclusion for p in airspace.polygons] == [True] and airspace.circles == ()
    s = hospital(hospital_data(geofence={"inclusion": "none"}, no_fly=None))
    airspace = scene_airspace(s)
    assert not airspace.has_fence and len(airspace.rally_points) == 2


def test_the_inclusion_polygon_lies_margin_outside_bounds():
    s = hospital()
    airspace = scene_airspace(s)
    frame = LocalFrame(s.origin.lat_deg, s.origin.lon_deg, s.origin.alt_amsl_m)
    lat, lon = np.array(airspace.polygons[0].vertices_lat_lon_deg).T
    xy = frame.to_enu(lat, lon, np.full(len(lat), s.origin.alt_amsl_m))[:, :2]
    (x0, y0, _), (x1, y1, _) = s.bounds.min_m, s.bounds.max_m
    assert xy[:, 0].min() == pytest.approx(x0 - 10, abs=0.02)
    assert xy[:, 0].max() == pytest.approx(x1 + 10, abs=0.02)
    assert xy[:, 1].min() == pytest.approx(y0 - 10, abs=0.02)
    assert xy[:, 1].max() == pytest.approx(y1 + 10, abs=0.02)


@pytest.mark.parametrize(
    ("where", "position"),
    [("start", [650, 361, 0]), ("goal", [300, 170, 0])],
)
def test_a_zone_covering_start_or_goal_is_refused_through_the_cli(
    tmp_path, capsys, where, position
):
    data = hospital_data()
    data[where] = {"position": position}
    path = tmp_path / "covered.yaml"
    path.write_text(yaml.safe_dump(data))
    status = main(["plan", str(path), "-o", str(tmp_path / "out"), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert status == 2
    assert result["status"] != "ok"
    zone = '"helipad"' if where == "start" else '"school"'
    assert f"{where}.position" in result["error"] and zone in result["error"]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_cli_prints_the_nearest_zone_by_its_name(tmp_path, capsys):
    assert main(["plan", str(HOSPITAL), "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "nearest obstacle  no_fly[" in out or "nearest obstacle  obstacles[" in out
    assert "the fence and rally points are in the .plan only" in out
    assert "  fence             9 fence items, 2 rally points" in out


def test_the_independent_check_measures_the_zones_too(tmp_path, capsys):
    """tests/independent_check.py reads no_fly itself: a path planned without the zones fails it."""
    from tests.independent_check import check_files

    data = hospital_data(no_fly=None, geofence=None, rally=None)
    path = tmp_path / "hospital-nofly.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["plan", str(path), "-o", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    out = tmp_path / "out"
    report = check_files(HOSPITAL, out / "hospital-nofly.plan", out / "hospital-nofly.waypoints")
    assert any("of no_fly[" in p for p in report.problems), report.problems


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-60.0, 60.0),
    st.floats(-170.0, 170.0),
    st.floats(-5000.0, 5000.0),
    st.floats(-5000.0, 5000.0),
    st.floats(1.0, 500.0),
    st.integers(3, 9),
)
def test_lat_lon_zones_are_the_same_zones_as_their_local_metres(lat0, lon0, cx, cy, r, n):
    """A zone given as {lat, lon} / polygon_geo reads as the local zone it was converted from."""
    frame = LocalFrame(lat0, lon0, 100.0)
    ring = [
        (cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n))
        for k in range(n)
    ]
    lat, lon, _ = frame.to_geodetic(np.array([[x, y, 0.0] for x, y in [*ring, (cx, cy)]]))
    data = scene(
        origin={"lat": lat0, "lon": lon0, "alt": 100.0},
        bounds={"min": [-6000, -6000, 0], "max": [6000, 6000, 120]},
        start={"position": [-5900, -5900, 0]},
        goal={"position": [-5800, -5900, 30]},
        no_fly=[
            {"type": "polygon", "polygon_geo": [[float(a), float(b)] for a, b in zip(lat[:-1], lon[:-1], strict=True)]},
            {"type": "circle", "center": {"lat": float(lat[-1]), "lon": float(lon[-1])}, "radius": r},
        ],
    )  # fmt: skip
    s = parse_scenario_data(data, "s.yaml")
    polygon, circle = s.no_fly
    assert np.allclose(polygon.polygon_xy_m, ring, atol=1e-3)
    assert np.allclose(circle.center_xy_m, (cx, cy), atol=1e-3)


def test_writing_only_a_waypoints_file_says_the_fence_is_not_written(tmp_path, capsys):
    assert main(["plan", str(HOSPITAL), "-o", str(tmp_path), "--formats", "waypoints"]) == 0
    out = capsys.readouterr().out
    assert "the fence and rally points are NOT written" in out
    assert not (tmp_path / "hospital-nofly.plan").exists()


airspace_values = st.recursive(
    st.none()
    | st.booleans()
    | st.floats()
    | st.integers(-(10**20), 10**20)
    | st.text(max_size=6)
    | st.sampled_from(["circle", "polygon", "bounds", "none"]),
    lambda children: (
        st.lists(children, max_size=5)
        | st.dictionaries(
            st.sampled_from(
                ["type", "name", "center", "radius", "polygon", "polygon_geo", "lat", "lon"]
                + ["alt", "position", "inclusion", "margin", "x"]
            ),
            children,
            max_size=5,
        )
    ),
    max_leaves=20,
)


@settings(
    max_examples=150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(st.sampled_from(["no_fly", "geofence", "rally"]), airspace_values)
def test_random_airspace_structures_give_a_scenario_error_or_a_scenario(key, value):
    try:
        parse_scenario_data(scene(**{key: value}), "fuzz.yaml")
    except ScenarioError as error:
        assert error.exit_status == 2 and error.problem
        # (a valid random zone may also cover the start or the goal)
        assert error.key_path.startswith((key, "start.", "goal.")), str(error)


def test_with_a_thin_inclusion_margin_the_planner_keeps_off_the_edge_of_bounds():
    from mavplan.pipeline import planning_world

    thin = parse_scenario_data(scene(geofence={"margin": 0.1}), "s.yaml")
    world = planning_world(thin)
    assert world.bounds.min_m[:2] == pytest.approx((-100 + 0.2, -200 + 0.2))
    assert world.bounds.max_m == pytest.approx((900 - 0.2, 200 - 0.2, 120))
    for geofence in ({"margin": 0.3}, {"inclusion": "none"}):
        wide = parse_scenario_data(scene(geofence=geofence), "s.yaml")
        assert planning_world(wide).bounds == wide.bounds
    assert plan_mission(thin).check.ok


def test_a_zone_too_small_for_the_written_grid_is_refused_naming_it():
    tiny = {"type": "polygon", "polygon": [[400, 150], [400.004, 150], [400, 150.004]]}
    s = parse_scenario_data(scene(no_fly=[tiny]), "s.yaml")
    with pytest.raises(ScenarioError) as info:
        plan_mission(s)
    assert info.value.key_path == "no_fly[0]" and "1e-7 degree grid" in info.value.problem


def test_an_rtl_with_rally_points_clear_of_the_zones_plans_and_checks_every_return():
    # The check of the straight lines to the rally points ran only on refused plans before:
    # a planned end: rtl with rally points must come through with the fence and rally checked.
    data = scene(
        no_fly=[{"type": "circle", "name": "stadium", "center": [400, 100], "radius": 50}],
        goal={"position": [800, 20, 30]},
        rally=[{"position": [700, -50, 30]}, {"position": [50, -50, 30]}],
        mission={"end": "rtl", "rtl_altitude": 60},
    )
    result = plan_mission(parse_scenario_data(data, "s.yaml"))
    assert len(result.mission.airspace.rally_points) == 2
    assert not check_mission(parse_scenario_data(data, "s.yaml"), result.mission).problems


def test_the_fence_of_a_changed_scenario_is_its_own():
    # scene_airspace keeps the last few scenarios' fences: a scenario that differs (a copy
    # with another zone) gets its own, never the one kept for the first.
    first = parse_scenario_data(
        scene(no_fly=[{"type": "circle", "center": [400, 0], "radius": 50}]), "a.yaml"
    )
    assert scene_airspace(first) is scene_airspace(first)
    moved = dataclasses.replace(
        first, no_fly=(dataclasses.replace(first.no_fly[0], center_xy_m=(400.0, 60.0)),)
    )
    assert scene_airspace(moved) != scene_airspace(first)
    fresh = parse_scenario_data(
        scene(no_fly=[{"type": "circle", "center": [400, 60], "radius": 50}]), "b.yaml"
    )
    assert scene_airspace(moved) == scene_airspace(fresh)
