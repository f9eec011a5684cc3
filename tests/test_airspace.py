"""Fences and rally points: values, MAVLink items per dialect, the .plan's geoFence/rallyPoints.

Independent readers: MAVSDK's ``import_qgroundcontrol_mission`` (its C++ importer) for the
.plan text, shapely for "inside the fence" in latitude/longitude (how both autopilots test
it), and the geodesy frame's own inverse for positions.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink
from shapely.geometry import Point, Polygon

from mavplan.errors import InputError, MissionFileError
from mavplan.geodesy import LocalFrame
from mavplan.mission.airspace import (
    METRES_PER_DEGREE,
    Airspace,
    FenceCircle,
    FencePolygon,
    FenceReturnPoint,
    RallyPoint,
    airspace_from_items,
    airspace_items,
    capacity_warnings,
    edge_error_m,
    exclusion_zone_circle,
    exclusion_zone_polygon,
    fence_circle_from_local,
    fence_polygon_from_local,
    fence_violations,
    format_geofence_json,
    inclusion_polygon_for_bounds,
    parse_geofence_json,
    polygon_problem,
    rally_point_from_local,
)
from mavplan.mission.items import HomePosition, Mission, MissionItem, deg_to_e7
from mavplan.mission.plan_file import format_plan

FIXTURES = Path(__file__).parent / "fixtures" / "airspace"
DIALECTS = ("px4", "ardupilot")


def square(lat: float, lon: float, half_deg: float) -> tuple[tuple[float, float], ...]:
    """A clockwise square (NW, NE, SE, SW) round (lat, lon)."""
    return (
        (lat + half_deg, lon - half_deg),
        (lat + half_deg, lon + half_deg),
        (lat - half_deg, lon + half_deg),
        (lat - half_deg, lon - half_deg),
    )


def two_zone_airspace() -> Airspace:
    """An inclusion square, an exclusion triangle, an exclusion circle, two rally points."""
    return Airspace(
        polygons=(
            FencePolygon(square(47.3977, 8.5456, 0.01), True),
            FencePolygon(((47.40, 8.54), (47.401, 8.5415), (47.399, 8.5425)), False),
        ),
        circles=(FenceCircle((47.395, 8.55), 150.0, False),),
        rally_points=(RallyPoint(47.3960, 8.5400, 30.0), RallyPoint(47.3990, 8.5500, 45.0)),
    )


# ----------------------------------------------------------------------------------- values


def test_values_sit_on_the_link_grid():
    polygon = FencePolygon(((47.123456789, 8.0), (47.2, 8.1), (47.2, 8.0)), True)
    assert polygon.vertices_lat_lon_deg[0] == (47.1234568, 8.0)
    assert RallyPoint(-35.00000004, 149.0, 10).lat_deg == -35.0


@pytest.mark.parametrize(
    "vertices, problem",
    [
        (((0.0, 0.0), (1.0, 1.0)), "has 2 vertices"),
        (((0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.0, 0.0)), "do not repeat the first vertex"),
        (((0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0)), "edges cross or touch"),
        (((0.0, 0.0), (0.0, 1.0), (0.0, 2.0)), "edges cross or touch"),
        (((91.0, 0.0), (0.0, 1.0), (1.0, 1.0)), "latitude 91.0 is outside"),
        (((math.nan, 0.0), (0.0, 1.0), (1.0, 1.0)), "must be finite"),
        (((0.0, -179.0), (1.0, 179.0), (1.0, -179.0)), "antimeridian"),
    ],
)
def test_a_polygon_that_is_not_a_simple_ring_is_refused(vertices, problem):
    with pytest.raises(ValueError, match=problem):
        FencePolygon(vertices, False)


@pytest.mark.parametrize("radius", [0.0, -5.0, math.inf, math.nan, 3e7])
def test_a_circle_needs_a_positive_finite_radius(radius):
    with pytest.raises(ValueError, match="radius"):
        FenceCircle((47.0, 8.0), radius, False)


def test_a_rally_point_needs_a_known_frame():
    with pytest.raises(ValueError, match="frame 7"):
        RallyPoint(47.0, 8.0, 30.0, 7)


# ------------------------------------------------------------------------------------ items


@pytest.mark.parametrize("dialect", DIALECTS)
def test_items_are_what_qgc_sends(dialect):
    fence, rally = airspace_items(two_zone_airspace(), dialect)
    assert [i.command for i in fence] == [5001] * 4 + [5002] * 3 + [5004]
    assert [i.params for i in fence] == [(4.0, 0, 0, 0)] * 4 + [(3.0, 0, 0, 0)] * 3 + [
        (150.0, 0, 0, 0)
    ]
    assert {(i.frame, i.alt_m, i.autocontinue) for i in fence} == {(0, 0.0, False)}
    assert (fence[0].lat_e7, fence[0].lon_e7) == (deg_to_e7(47.4077), deg_to_e7(8.5356))
    assert (fence[-1].lat_e7, fence[-1].lon_e7) == (473950000, 85500000)
    assert [(i.command, i.frame, i.alt_m, i.autocontinue) for i in rally] == [
        (5100, 3, 30.0, False),
        (5100, 3, 45.0, False),
    ]


def test_ardupilot_rally_altitudes_are_whole_metres_and_px4_keeps_them():
    airspace = Airspace(rally_points=(RallyPoint(47.0, 8.0, 30.6), RallyPoint(47.0, 8.1, -2.5)))
    assert [i.alt_m for i in airspace_items(airspace, "ardupilot")[1]] == [31.0, -2.0]
    assert [i.alt_m for i in airspace_items(airspace, "px4")[1]] == [30.6, -2.5]


def test_frames_an_autopilot_refuses_are_refused_before_sending():
    amsl = Airspace(rally_points=(RallyPoint(47.0, 8.0, 530.0, mavlink.MAV_FRAME_GLOBAL),))
    with pytest.raises(ValueError, match="ardupilot takes rally points in frame \\[3\\]"):
        airspace_items(amsl, "ardupilot")
    assert airspace_items(amsl, "px4")[1][0].frame == mavlink.MAV_FRAME_GLOBAL
    terrain = Airspace(rally_points=(RallyPoint(47.0, 8.0, 30.0, 10),))
    with pytest.raises(ValueError, match="px4 takes rally points in frames \\[0, 3\\]"):
        airspace_items(terrain, "px4")
    with pytest.raises(ValueError, match="int16"):
        airspace_items(Airspace(rally_points=(RallyPoint(47.0, 8.0, 40000.0),)), "ardupilot")


def test_ardupilot_refuses_a_polygon_its_uint8_count_cannot_hold():
    angles = np.linspace(0, 2 * math.pi, 300, endpoint=False)
    ring = tuple((47 + 0.01 * math.sin(a), 8 + 0.01 * math.cos(a)) for a in angles)
    airspace = Airspace(polygons=(FencePolygon(ring, True),))
    with pytest.raises(ValueError, match="300 vertices; ardupilot holds at most 255"):
        airspace_items(airspace, "ardupilot")
    assert len(airspace_items(airspace, "px4")[0]) == 300
    assert "300 fence items; a usual px4 build stores 64" in capacity_warnings(airspace, "px4")[0]


def test_the_return_point_goes_last_relative_to_home():
    airspace = Airspace(
        polygons=(FencePolygon(square(47.0, 8.0, 0.01), True),),
        breach_return=FenceReturnPoint(47.001, 8.001, 25.0),
    )
    fence, _ = airspace_items(airspace, "px4")
    assert (fence[-1].command, fence[-1].frame, fence[-1].alt_m) == (5000, 3, 25.0)
    assert airspace_from_items(fence) == airspace


@st.composite
def star_polygons(draw, lat: float, lon: float):
    """A simple ring: vertices sorted by angle round (lat, lon), 20 m to 5 km out."""
    n = draw(st.integers(3, 12))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    radii = draw(st.lists(st.floats(2e-4, 0.045), min_size=n, max_size=n))
    cos_lat = math.cos(math.radians(lat))
    ring = tuple(
        (lat + r * math.sin(a), lon + r * math.cos(a) / cos_lat)
        for a, r in zip(angles, radii, strict=True)
    )
    assume(
        polygon_problem([(b, a) for a, b in ((round(p, 7), round(q, 7)) for p, q in ring)]) is None
    )
    return FencePolygon(ring, draw(st.booleans()))


@st.composite
def airspaces(draw):
    lat = draw(st.floats(-70, 70))
    lon = draw(st.floats(-170, 170))
    polygons = tuple(draw(st.lists(star_polygons(lat, lon), max_size=3)))
    circles = tuple(
        FenceCircle(
            (lat + draw(st.floats(-0.05, 0.05)), lon + draw(st.floats(-0.05, 0.05))),
            draw(st.floats(1.0, 5000.0)),
            draw(st.booleans()),
        )
        for _ in range(draw(st.integers(0, 3)))
    )
    rally = tuple(
        RallyPoint(
            lat + draw(st.floats(-0.05, 0.05)),
            lon + draw(st.floats(-0.05, 0.05)),
            float(draw(st.integers(-100, 500))),
        )
        for _ in range(draw(st.integers(0, 4)))
    )
    breach = None
    if draw(st.booleans()):
        breach = FenceReturnPoint(lat, lon, float(draw(st.integers(0, 100))))
    return Airspace(polygons, circles, rally, breach)


@pytest.mark.parametrize("dialect", DIALECTS)
@settings(max_examples=120, derandomize=True, deadline=None)
@given(airspace=airspaces())
def test_items_and_airspace_round_trip_exactly(dialect, airspace):
    fence, rally = airspace_items(airspace, dialect)
    assert airspace_from_items(fence, rally) == airspace
    assert airspace_items(airspace_from_items(fence, rally), dialect) == (fence, rally)


def vertex(count: float, command: int = 5001, lat_e7: int = 470000000) -> MissionItem:
    return MissionItem(command, 0, (count, 0, 0, 0), lat_e7, 80000000)


def corner_items(count: int, command: int = 5001) -> list[MissionItem]:
    ring = square(47.0, 8.0, 0.01)[:count] if count <= 4 else []
    return [
        MissionItem(command, 0, (count, 0, 0, 0), deg_to_e7(lat), deg_to_e7(lon))
        for lat, lon in ring
    ]


@pytest.mark.parametrize(
    "items, where, problem",
    [
        (
            corner_items(4)[:2] + [vertex(5, lat_e7=470500000)] + corner_items(4)[3:],
            "fence seq 2",
            "vertex count 5 inside the polygon that started at seq 0 with vertex count 4",
        ),
        (
            corner_items(4)[:3] + [vertex(4, command=5002, lat_e7=470500000)],
            "fence seq 3",
            "command 5002 inside the polygon of 4 vertices that started at seq 0",
        ),
        (
            corner_items(4)[:2] + [MissionItem(5003, 0, (50, 0, 0, 0), 470000000, 80000000)],
            "fence seq 2",
            "before the polygon that started at seq 0 is complete (2 of 4 vertices)",
        ),
        (corner_items(4)[:3], "fence seq 0", "has only 3"),
        ([vertex(2), vertex(2, lat_e7=470100000)], "fence seq 0", "at least 3"),
        ([vertex(3.5)], "fence seq 0", "whole number"),
        ([MissionItem(16, 0, (0, 0, 0, 0), 0, 0)], "fence seq 0", "command 16 is not a fence item"),
        (
            [MissionItem(5003, 0, (-1, 0, 0, 0), 470000000, 80000000)],
            "fence seq 0",
            "radius -1.0 m must be > 0",
        ),
        (
            [MissionItem(5000, 3, (0, 0, 0, 0), 470000000, 80000000, 10.0)] * 2,
            "fence seq 1",
            "a second fence return point",
        ),
    ],
)
def test_inconsistent_fence_items_are_refused_with_the_seq(items, where, problem):
    with pytest.raises(InputError) as info:
        airspace_from_items(items, source="vehicle 1")
    assert info.value.source == "vehicle 1"
    assert info.value.key_path == where
    assert problem in info.value.problem


ITEM_FLOATS = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, 3.0, 4.0, 50.0]
)
FUZZ_ITEMS = st.builds(
    MissionItem,
    command=st.sampled_from([5000, 5001, 5002, 5003, 5004, 5005, 5100, 16]),
    frame=st.sampled_from([0, 3, 5, 6, 10, 2]),
    params=st.tuples(ITEM_FLOATS, ITEM_FLOATS, ITEM_FLOATS, ITEM_FLOATS),
    lat_e7=st.integers(-(2**31), 2**31 - 1) | st.integers(469000000, 471000000),
    lon_e7=st.integers(-(2**31), 2**31 - 1) | st.integers(79000000, 81000000),
    alt_m=ITEM_FLOATS,
)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(fence=st.lists(FUZZ_ITEMS, max_size=12), rally=st.lists(FUZZ_ITEMS, max_size=4))
def test_reading_items_raises_only_its_own_error(fence, rally):
    """A vehicle's download may hold anything: an InputError naming the seq, or an Airspace."""
    try:
        airspace = airspace_from_items(fence, rally, source="vehicle")
    except InputError as exc:
        assert exc.key_path.startswith(("fence seq", "rally seq")) and exc.problem
        return
    if all(p.frame in (0, 3) for p in airspace.rally_points):  # what PX4 takes
        assert airspace_from_items(*airspace_items(airspace, "px4")) == airspace


def test_a_rally_list_with_another_command_is_refused():
    with pytest.raises(InputError, match="rally seq 0: command 16 is not a rally point"):
        airspace_from_items([], [MissionItem(16, 3, (0, 0, 0, 0), 0, 0)])


# ------------------------------------------------------------------------------------- JSON


def test_geofence_json_is_what_qgc_writes_byte_for_byte():
    airspace = two_zone_airspace()
    geo_fence, rally_points = format_geofence_json(airspace)
    text = json.dumps(
        {"geoFence": geo_fence, "rallyPoints": rally_points}, indent=4, sort_keys=True
    )
    assert text + "\n" == (FIXTURES / "two_zones.json").read_text()
    assert geo_fence["polygons"][1] == {
        "inclusion": False,
        "polygon": [[47.4, 8.54], [47.401, 8.5415], [47.399, 8.5425]],
        "version": 1,
    }
    assert geo_fence["circles"][0] == {
        "circle": {"center": [47.395, 8.55], "radius": 150.0},
        "inclusion": False,
        "version": 1,
    }
    assert rally_points == {"points": [[47.396, 8.54, 30.0], [47.399, 8.55, 45.0]], "version": 2}
    assert parse_geofence_json(geo_fence, rally_points, "two_zones.json") == airspace


def test_an_empty_airspace_writes_the_empty_sections_format_plan_writes():
    mission = Mission((), HomePosition(470000000, 80000000, 400.0), 12, 2)
    document = json.loads(format_plan(mission))
    assert format_geofence_json(Airspace()) == (document["geoFence"], document["rallyPoints"])
    assert parse_geofence_json(document["geoFence"], document["rallyPoints"], "x") == Airspace()


def test_a_qgc_file_with_rally_version_3_and_a_breach_return_reads():
    document = json.loads((FIXTURES / "qgc_written.plan").read_text())
    airspace = parse_geofence_json(document["geoFence"], document["rallyPoints"], "qgc.plan")
    assert [p.inclusion for p in airspace.polygons] == [True]
    assert airspace.polygons[0].vertices_lat_lon_deg[0] == (47.3980777, 8.5438346)
    assert airspace.circles == (FenceCircle((47.3975676, 8.5446498), 319.85, True),)
    assert airspace.breach_return == FenceReturnPoint(47.3970, 8.5450, 40.0)
    assert airspace.rally_points == (
        RallyPoint(47.397604, 8.5509154, 50.0, 3),
        RallyPoint(47.3990202, 8.5426327, 510.5, 0),
    )
    with pytest.raises(ValueError, match="relative to home only"):
        format_geofence_json(airspace)


def valid_json() -> tuple[dict, dict]:
    airspace = Airspace(
        polygons=(
            FencePolygon(square(47.0, 8.0, 0.01), True),
            FencePolygon(square(47.0, 8.0, 0.001), False),
        ),
        circles=(FenceCircle((47.005, 8.005), 50.0, False),),
        rally_points=(RallyPoint(47.001, 8.001, 20.0),),
        breach_return=FenceReturnPoint(47.0, 8.0, 30.0),
    )
    return format_geofence_json(airspace)


def mutate(geo_fence: dict, rally_points: dict, path: list, value) -> tuple[dict, dict]:
    document = json.loads(json.dumps({"geoFence": geo_fence, "rallyPoints": rally_points}))
    target = document
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return document["geoFence"], document["rallyPoints"]


@pytest.mark.parametrize(
    "path, value, key_path, problem",
    [
        (
            ["geoFence", "polygons", 1, "polygon", 3],
            [47.0, "8"],
            "geoFence.polygons[1].polygon[3][1]",
            "must be a number, not a string",
        ),
        (
            ["geoFence", "polygons", 1, "polygon", 3],
            [47.0],
            "geoFence.polygons[1].polygon[3]",
            "has 1 values; expected [latitude, longitude]",
        ),
        (
            ["geoFence", "polygons", 1, "polygon", 3],
            [95.0, 8.0],
            "geoFence.polygons[1].polygon[3][0]",
            "latitude 95.0 is outside",
        ),
        (
            ["geoFence", "polygons", 1, "polygon", 2],
            [47.002, 7.9995],
            "geoFence.polygons[1].polygon",
            "edges cross or touch",
        ),
        (
            ["geoFence", "polygons", 0, "inclusion"],
            1,
            "geoFence.polygons[0].inclusion",
            "must be true or false",
        ),
        (
            ["geoFence", "polygons", 0, "inclusion"],
            KeyError,
            "geoFence.polygons[0].inclusion",
            "is missing",
        ),
        (
            ["geoFence", "polygons", 0, "version"],
            2,
            "geoFence.polygons[0].version",
            "a fence polygon version 1 is supported",
        ),
        (["geoFence", "version"], 1, "geoFence.version", "geoFence version 2 is supported"),
        (["geoFence", "circles"], KeyError, "geoFence.circles", "is missing"),
        (
            ["geoFence", "circles", 0, "circle", "radius"],
            0,
            "geoFence.circles[0].circle.radius",
            "must be > 0",
        ),
        (
            ["geoFence", "circles", 0, "circle", "center"],
            None,
            "geoFence.circles[0].circle.center",
            "must be an array, not null",
        ),
        (
            ["geoFence", "circles", 0, "version"],
            2,
            "geoFence.circles[0].version",
            "home-centred circle",
        ),
        (
            ["geoFence", "breachReturn"],
            [47.0, 8.0],
            "geoFence.breachReturn",
            "expected [latitude, longitude, altitude]",
        ),
        (
            ["rallyPoints", "points", 0, 2],
            None,
            "rallyPoints.points[0][2]",
            "must be a number, not null",
        ),
        (
            ["rallyPoints", "version"],
            1,
            "rallyPoints.version",
            "rallyPoints version 2 or 3 is supported",
        ),
        (["rallyPoints"], [], "rallyPoints", "must be an object, not an array"),
        (
            ["geoFence", "polygons", 0, "polygon", 0, 0],
            10**400,
            "geoFence.polygons[0].polygon[0][0]",
            "too large",
        ),
    ],
)
def test_broken_geofence_json_names_the_key_path(path, value, key_path, problem):
    geo_fence, rally_points = mutate(*valid_json(), path, value)
    with pytest.raises(MissionFileError) as info:
        parse_geofence_json(geo_fence, rally_points, "mission.plan")
    assert (info.value.source, info.value.key_path) == ("mission.plan", key_path)
    assert problem in info.value.problem
    assert str(info.value).startswith(f"mission.plan: {key_path}: ")


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.floats()
    | st.text(max_size=5),
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(
            st.sampled_from(
                [
                    "version",
                    "polygons",
                    "circles",
                    "polygon",
                    "inclusion",
                    "circle",
                    "center",
                    "radius",
                    "points",
                    "coordinate",
                    "frame",
                    "breachReturn",
                    "homeCentered",
                    "x",
                ]
            ),
            children,
            max_size=5,
        )
    ),
    max_leaves=20,
)


def all_paths(value, prefix=()):
    yield list(prefix)
    if isinstance(value, dict):
        for key, child in value.items():
            yield from all_paths(child, (*prefix, key))
    elif isinstance(value, list):
        for i, child in enumerate(value):
            yield from all_paths(child, (*prefix, i))


@settings(max_examples=400, derandomize=True, deadline=None)
@given(data=st.data())
def test_the_geofence_parser_raises_only_its_own_error(data):
    geo_fence, rally_points = valid_json()
    document = {"geoFence": geo_fence, "rallyPoints": rally_points}
    paths = [p for p in all_paths(document) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        value = data.draw(JSON_VALUES | st.just(KeyError))
        try:
            geo_fence, rally_points = mutate(geo_fence, rally_points, path, value)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed the path
    if data.draw(st.booleans()):
        geo_fence = data.draw(JSON_VALUES) if data.draw(st.booleans()) else geo_fence
    try:
        airspace = parse_geofence_json(geo_fence, rally_points, "fuzz.plan")
    except MissionFileError as exc:
        assert exc.source == "fuzz.plan" and exc.problem
        return
    # What the parser accepts, the writer writes back and the parser reads the same.
    if all(p.frame == 3 for p in airspace.rally_points):
        assert parse_geofence_json(*format_geofence_json(airspace), "again") == airspace


# ------------------------------------------------------------------------- scene -> fence

FRAME = LocalFrame(47.3977419, 8.5455938, 488.0)


def test_bounds_become_a_clockwise_rectangle_outside_them_by_the_margin():
    ring = inclusion_polygon_for_bounds((-100.0, -50.0), (400.0, 300.0), 10.0)
    assert ring == [(-110.0, 310.0), (410.0, 310.0), (410.0, -60.0), (-110.0, -60.0)]
    assert Polygon(ring).exterior.is_ccw is False
    with pytest.raises(ValueError, match="margin"):
        inclusion_polygon_for_bounds((0, 0), (1, 1), -1)
    with pytest.raises(ValueError, match="below bounds max"):
        inclusion_polygon_for_bounds((0, 0), (0, 1), 0)


def test_no_fly_shapes_are_kept_as_given_but_clockwise():
    ccw = [(0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 50.0)]
    assert exclusion_zone_polygon(ccw) == [(0.0, 0.0), (0.0, 50.0), (100.0, 50.0), (100.0, 0.0)]
    assert exclusion_zone_circle([620, 520], 150) == ((620.0, 520.0), 150.0)
    with pytest.raises(ValueError, match="edges cross"):
        exclusion_zone_polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(ValueError, match="radius must be > 0"):
        exclusion_zone_circle((0, 0), 0)


def test_local_shapes_land_where_the_frame_puts_them():
    zone = [(500.0, 400.0), (700.0, 400.0), (600.0, 650.0)]
    polygon = fence_polygon_from_local(zone, FRAME, inclusion=False)
    lat, lon = np.array(polygon.vertices_lat_lon_deg).T
    back = FRAME.to_enu(lat, lon, np.full(lat.shape, FRAME.alt_amsl_m))[:, :2]
    assert np.allclose(back, exclusion_zone_polygon(zone), atol=0.02)  # 1e-7 deg ~ 1.1 cm
    circle = fence_circle_from_local((620.0, 520.0), 150.0, FRAME, inclusion=False)
    ((x, y, _),) = FRAME.to_enu(*circle.center_lat_lon_deg, FRAME.alt_amsl_m)
    assert (abs(x - 620) < 0.02, abs(y - 520) < 0.02, circle.radius_m) == (True, True, 150.0)
    rally = rally_point_from_local((400.0, -50.0, 30.0), FRAME, home_z_m=0.0)
    ((x, y, _),) = FRAME.to_enu(rally.lat_deg, rally.lon_deg, FRAME.alt_amsl_m)
    assert (abs(x - 400) < 0.02, abs(y + 50) < 0.02, rally.alt_m, rally.frame) == (
        True,
        True,
        30.0,
        3,
    )


def test_long_edges_are_split_where_lat_lon_edges_would_cut_the_corner():
    frame = LocalFrame(60.0, 8.0, 100.0)
    assert edge_error_m(frame, (-5000, 5000), (5000, 5000)) > 3.0
    ring = inclusion_polygon_for_bounds((-5000, -5000), (5000, 5000), 10)
    polygon = fence_polygon_from_local(ring, frame, inclusion=True)
    assert len(polygon.vertices_lat_lon_deg) > 4
    small = fence_polygon_from_local(
        inclusion_polygon_for_bounds((0, 0), (800, 600), 5), FRAME, inclusion=True
    )
    assert len(small.vertices_lat_lon_deg) == 4


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    lat=st.floats(-70, 70),
    lon=st.floats(-179, 179),
    x0=st.floats(-8000, 7000),
    y0=st.floats(-8000, 7000),
    width=st.floats(20, 10000),
    depth=st.floats(20, 10000),
    margin=st.floats(0.5, 50),
    fractions=st.lists(st.floats(0, 1), min_size=4, max_size=12),
)
def test_the_flight_volume_lies_inside_its_written_inclusion_fence(
    lat, lon, x0, y0, width, depth, margin, fractions
):
    """Inside as the autopilots test it: in latitude/longitude, edges straight there."""
    frame = LocalFrame(lat, lon, 0.0)
    lo, hi = (x0, y0), (x0 + width, y0 + depth)
    polygon = fence_polygon_from_local(
        inclusion_polygon_for_bounds(lo, hi, margin), frame, inclusion=True
    )
    fence = Polygon([(b, a) for a, b in polygon.vertices_lat_lon_deg])
    # The bounds' corners and points along its edges (where a chord cuts in the most).
    edge_points = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    for f in fractions:
        edge_points += [
            (lo[0] + f * width, lo[1]),
            (lo[0] + f * width, hi[1]),
            (lo[0], lo[1] + f * depth),
            (hi[0], lo[1] + f * depth),
        ]
    plat, plon, _ = frame.to_geodetic(np.array([[x, y, 0.0] for x, y in edge_points]))
    outside = [p for p in zip(plon, plat, strict=True) if not fence.contains(Point(p))]
    assert not outside


# ---------------------------------------------------------------------- legs against fences


def test_a_leg_through_an_exclusion_zone_or_out_of_the_inclusion_is_reported():
    airspace = Airspace(
        polygons=(
            FencePolygon(square(47.0, 8.0, 0.01), True),
            FencePolygon(((47.008, 7.992), (47.008, 7.994), (47.006, 7.993)), False),
        ),
        circles=(FenceCircle((47.0, 8.0), 150.0, False),),
    )
    assert fence_violations(airspace, [(47.002, 7.995), (47.002, 8.005)]) == []  # 222 m north
    through = fence_violations(airspace, [(47.0, 7.995), (47.0, 8.005)])
    assert [(v.leg, v.zone) for v in through] == [(0, "circles[0]")]
    assert "comes 0.00 m from the exclusion circle's centre (radius 150 m" in str(through[0])
    out = fence_violations(airspace, [(47.0, 7.995), (47.005, 7.995), (47.02, 7.995)])
    assert [(v.leg, v.zone, v.problem) for v in out] == [
        (1, "polygons[0]", "leaves the inclusion polygon")
    ]
    assert [v.zone for v in fence_violations(airspace, [(47.007, 7.99), (47.007, 7.996)])] == [
        "polygons[1]"
    ]
    # 222 m from the circle's centre is clear of it, but not with a 100 m margin.
    margin = fence_violations(airspace, [(47.002, 7.995), (47.002, 8.005)], margin_m=100)
    assert [v.zone for v in margin] == ["circles[0]"]


@settings(max_examples=150, derandomize=True, deadline=None)
@given(
    data=st.data(),
    lat=st.floats(-70, 70),
    lon=st.floats(-170, 170),
)
def test_fence_violations_agree_with_sampling_the_leg(data, lat, lon):
    zone = data.draw(star_polygons(lat, lon))
    circle = FenceCircle(
        (lat + data.draw(st.floats(-0.03, 0.03)), lon + data.draw(st.floats(-0.03, 0.03))),
        data.draw(st.floats(10, 3000)),
        False,
    )
    airspace = Airspace(
        polygons=(FencePolygon(zone.vertices_lat_lon_deg, False),), circles=(circle,)
    )
    ends = [
        (lat + data.draw(st.floats(-0.06, 0.06)), lon + data.draw(st.floats(-0.06, 0.06)))
        for _ in range(2)
    ]
    reported = {v.zone for v in fence_violations(airspace, ends)}
    t = np.linspace(0.0, 1.0, 2001)
    s_lat = ends[0][0] + t * (ends[1][0] - ends[0][0])
    s_lon = ends[0][1] + t * (ends[1][1] - ends[0][1])
    shape = Polygon([(b, a) for a, b in airspace.polygons[0].vertices_lat_lon_deg])
    deep = shape.buffer(-1e-6)  # ~0.1 m inside, away from rounding at the edge
    if any(deep.contains(Point(x, y)) for x, y in zip(s_lon, s_lat, strict=True)):
        assert "polygons[0]" in reported
    if "polygons[0]" not in reported:
        assert not any(shape.contains(Point(x, y)) for x, y in zip(s_lon, s_lat, strict=True))
    c_lat, c_lon = circle.center_lat_lon_deg
    dist = np.hypot(
        (s_lon - c_lon) * METRES_PER_DEGREE * math.cos(math.radians(c_lat)),
        (s_lat - c_lat) * METRES_PER_DEGREE,
    )
    if dist.min() < circle.radius_m - 0.1:
        assert "circles[0]" in reported
    if "circles[0]" not in reported:
        assert dist.min() > circle.radius_m - 1e-6


# ------------------------------------------------------------------------------- MAVSDK

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw  # noqa: E402

AUTOPILOT_NUMBER = {
    "px4": mavlink.MAV_AUTOPILOT_PX4,
    "ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
}


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def mavsdk_importer(request):
    """(dialect, MissionRaw) of a vehicle over a raw:// link (the importer does no I/O)."""
    lines: list[str] = []
    mavsdk.log_subscribe(lambda level, message, file, line: lines.append(message) or True)
    instance = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    )
    try:
        assert instance.add_any_connection("raw://") == mavsdk.ConnectionResult.SUCCESS
        link = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        heartbeat = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR,
            AUTOPILOT_NUMBER[request.param],
            0,
            0,
            mavlink.MAV_STATE_STANDBY,
            3,
        )
        instance.pass_received_raw_bytes(bytes(heartbeat.pack(link)))
        system = instance.first_autopilot(5.0)
        assert system is not None, lines
        yield request.param, MissionRaw(system)
    finally:
        instance.destroy()
        mavsdk.log_unsubscribe()


def plan_text_with(airspace: Airspace) -> str:
    mission = Mission(
        items=(MissionItem(22, 3, (0, 0, 0, 0), 473977419, 85455938, 20.0),),
        home=HomePosition(473977419, 85455938, 488.0),
        autopilot=mavlink.MAV_AUTOPILOT_PX4,
        vehicle_type=mavlink.MAV_TYPE_QUADROTOR,
    )
    document = json.loads(format_plan(mission))
    document["geoFence"], document["rallyPoints"] = format_geofence_json(airspace)
    return json.dumps(document, indent=4, sort_keys=True) + "\n"


def scene_airspace() -> Airspace:
    """Two no-fly zones, the bounds with a margin, two rally points, as the contract's scene."""
    return Airspace(
        polygons=(
            fence_polygon_from_local(
                inclusion_polygon_for_bounds((-200, -200), (1500, 1200), 10), FRAME, inclusion=True
            ),
            fence_polygon_from_local(
                [(900, 100), (1100, 150), (1000, 400)], FRAME, inclusion=False
            ),
        ),
        circles=(fence_circle_from_local((620, 520), 150, FRAME, inclusion=False),),
        rally_points=(
            rally_point_from_local((400, -50, 30), FRAME),
            rally_point_from_local((1200, 900, 45), FRAME),
        ),
    )


def assert_imported_items_are(imported, fence, rally) -> None:
    """MAVSDK's imported geofence and rally items are ``fence`` and ``rally`` (our
    :class:`MissionItem` s) item for item: seq, type, command, frame, position, params as
    float32, altitude and autocontinue."""
    for got_list, want_list, mission_type in (
        (imported.geofence_items, fence, mavlink.MAV_MISSION_TYPE_FENCE),
        (imported.rally_items, rally, mavlink.MAV_MISSION_TYPE_RALLY),
    ):
        assert len(got_list) == len(want_list)
        for seq, (got, want) in enumerate(zip(got_list, want_list, strict=True)):
            where = f"{mission_type}/{seq}"
            assert (got.seq, got.mission_type, got.command, got.frame) == (
                seq,
                mission_type,
                want.command,
                want.frame,
            ), where
            assert (got.x, got.y) == (want.lat_e7, want.lon_e7), where
            params = (got.param1, got.param2, got.param3, got.param4)
            assert params == tuple(float(np.float32(p)) for p in want.params), where
            assert got.z == float(np.float32(want.alt_m)), where
            assert bool(got.autocontinue) == want.autocontinue, where


def test_mavsdk_reads_our_geofence_and_rally_points_item_for_item(mavsdk_importer, tmp_path):
    dialect, mission_raw = mavsdk_importer
    airspace = scene_airspace()
    path = tmp_path / "scene.plan"
    path.write_text(plan_text_with(airspace))
    imported = mission_raw.import_qgroundcontrol_mission(str(path))
    fence, rally = airspace_items(airspace, dialect)
    assert_imported_items_are(imported, fence, rally)
    # And back: MAVSDK's items, read as ours, are the airspace we wrote.
    back = airspace_from_items(
        [
            MissionItem(i.command, i.frame, (i.param1, i.param2, i.param3, i.param4), i.x, i.y, i.z)
            for i in imported.geofence_items
        ],
        [
            MissionItem(i.command, i.frame, (0, 0, 0, 0), i.x, i.y, i.z)
            for i in imported.rally_items
        ],
    )
    assert back == airspace


def test_ardupilot_capacity_is_warned_in_items_and_in_storage_bytes():
    def ring(n: int) -> FencePolygon:
        angles = np.linspace(0, 2 * math.pi, n, endpoint=False)
        return FencePolygon(
            tuple((47 + 0.01 * math.sin(a), 8 + 0.01 * math.cos(a)) for a in angles), True
        )

    assert capacity_warnings(Airspace(polygons=(ring(60),)), "ardupilot") == []
    warnings = capacity_warnings(Airspace(polygons=(ring(80),)), "ardupilot")
    assert [w.split(";")[0] for w in warnings] == [
        "80 fence items",
        "the fence needs 647 bytes of storage",
    ]
    assert capacity_warnings(Airspace(polygons=(ring(60),)), "px4") == []


def written_path(mission: Mission) -> list[tuple[float, float]]:
    """The latitudes/longitudes the mission file holds, home first (the takeoff column)."""
    points = [(mission.home.lat_deg, mission.home.lon_deg)]
    points += [(i.lat_deg, i.lon_deg) for i in mission.items if i.is_global and i.lat_e7]
    return points


@pytest.mark.parametrize("dialect", DIALECTS)
def test_a_written_mission_is_checked_against_the_scene_fence(dialect):
    from mavplan.dialects import dialect_for
    from mavplan.mission.builder import build_mission
    from mavplan.vehicles import frame_profile

    def mission(path):
        return build_mission(
            np.array(path, dtype=float),
            frame=FRAME,
            profile=frame_profile("quad"),
            dialect=dialect_for(dialect),
            cruise_speed_m_s=None,
            start_enu_m=(0.0, 0.0, 0.0),
            takeoff_altitude_m=20.0,
            goal_heading_deg=None,
            end="land",
            altitude_frame="relative",
            acceptance_radius_m=2.0,
            max_items=500,
        )

    airspace = scene_airspace()  # helipad circle at (620, 520), r 150; bounds -210..1510
    through = mission([[0, 0, 20], [620, 520, 40], [1200, 900, 40]])
    around = mission([[0, 0, 20], [800, 300, 40], [1200, 900, 40]])
    outside = mission([[0, 0, 20], [-400, 600, 40], [1200, 900, 40]])
    assert {v.zone for v in fence_violations(airspace, written_path(through))} == {"circles[0]"}
    assert fence_violations(airspace, written_path(around), margin_m=5) == []
    assert {v.zone for v in fence_violations(airspace, written_path(outside))} == {"polygons[0]"}


def test_a_path_is_checked_against_the_fence_as_each_of_its_legs_alone():
    # One GEOS call per zone for all legs: the same violations as one leg at a time.
    from mavplan.mission.airspace import Airspace, fence_violations
    from mavplan.mission.fence import FenceCircle, FencePolygon

    square = ((47.3700, 8.5400), (47.3700, 8.5440), (47.3670, 8.5440), (47.3670, 8.5400))
    inner = ((47.3690, 8.5415), (47.3690, 8.5425), (47.3680, 8.5425), (47.3680, 8.5415))
    airspace = Airspace(
        (FencePolygon(square, True), FencePolygon(inner, False)),
        (FenceCircle((47.3675, 8.5405), 30.0, False),),
    )
    path = [
        (47.3695, 8.5405),
        (47.3685, 8.5430),  # across the exclusion polygon
        (47.3685, 8.5430),  # a leg of no length
        (47.3675, 8.5402),  # into the exclusion circle
        (47.3660, 8.5420),  # out of the inclusion polygon
    ]
    for margin in (0.0, 5.0):
        whole = [
            (v.leg, v.zone, v.problem) for v in fence_violations(airspace, path, margin_m=margin)
        ]
        legwise = [
            (k, v.zone, v.problem)
            for k in range(len(path) - 1)
            for v in fence_violations(airspace, path[k : k + 2], margin_m=margin)
        ]
        assert whole == legwise
        assert {zone for _, zone, _ in whole} == {"polygons[0]", "polygons[1]", "circles[0]"}
