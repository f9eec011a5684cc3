"""A return from anywhere on the route (contract section 11): the autopilots' own return
model, the check from every point, the lowest safe return altitude, warn / refuse / off."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.cli import main
from mavplan.dialects import dialect_for
from mavplan.dialects.returns import ARDUCOPTER_RETURN, PX4_RETURN, ReturnTarget
from mavplan.errors import PlanningError, ScenarioError
from mavplan.failsafe import sample_route, spacing_m
from mavplan.pipeline import plan_mission
from mavplan.scenario import parse_scenario_data

#: Home at the origin; the route flies east, then north, then west round a 60 m tower that
#: stands between its middle and home, at 20 m (lower than the tower, far from it). A
#: return home from the north-east part of the route flies straight through the tower unless
#: it is at least 60 m (top) + 5 m (clearance) = 65 m up; both autopilots measure that above
#: home here (PX4 above the destination, home, at z 0).
TOWER = {
    "name": "tower",
    "vehicle": {"frame": "quad", "autopilot": "ardupilot"},
    "origin": {"lat": 47.3769, "lon": 8.5417, "alt": 408.0},
    "start": {"position": [0, 0, 0]},
    "stops": [{"position": [300, 0, 20]}, {"position": [300, 300, 20]}],
    "goal": {"position": [0, 300, 20]},
    "bounds": {"min": [-50, -50, 0], "max": [350, 350, 120]},
    "clearance": 5,
    "obstacles": [{"type": "box", "name": "tower", "min": [130, 130, 0], "max": [170, 170, 60]}],
    "mission": {"end": "land"},
    "planner": {"seed": 1},
}
TOWER_TOP_PLUS_CLEARANCE_M = 65


def tower(autopilot: str = "ardupilot", **mission) -> dict:
    data = copy.deepcopy(TOWER)
    data["vehicle"]["autopilot"] = autopilot
    data["mission"].update(mission)
    return data


def plan_json(tmp_path, capsys, data: dict, *extra: str) -> tuple[int, dict]:
    path = tmp_path / "tower.yaml"
    path.write_text(yaml.safe_dump(data))
    status = main(["plan", str(path), "-o", str(tmp_path / "out"), "--json", *extra])
    return status, json.loads(capsys.readouterr().out)


# ------------------------------------------------------------------ the scene known by hand


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_lowest_safe_return_altitude_is_the_tower_top_plus_the_clearance(autopilot):
    planned = plan_mission(parse_scenario_data(tower(autopilot), "tower.yaml"))
    report = planned.failsafe
    assert report is not None
    assert abs(report.min_safe_rtl_altitude_m - TOWER_TOP_PLUS_CLEARANCE_M) <= 1
    # At the stock altitude (ArduCopter 15 m, PX4 30 m) the returns from the far corner hit it.
    assert report.rtl_altitude_m == dialect_for(autopilot).rtl_altitude_m
    assert len(report.unsafe) == 1
    stretch = report.unsafe[0]
    assert stretch.label == 'obstacles[0] "tower"' and stretch.distance_m == 0.0
    # Only returns from beyond the first stop (300 m east, 10 m up, so at least 300 m along)
    # cross the tower; the last point (the landing at the goal, west) does not.
    assert 300 < stretch.from_m < stretch.to_m < report.route_length_m
    assert report.checked_points >= report.route_length_m / spacing_m(5)
    line = report.summary_line()
    assert line.startswith(f"a failsafe return from {stretch.from_m:.0f}-{stretch.to_m:.0f} m")
    assert f'would hit obstacles[0] "tower" at {report.altitude_param}' in line
    assert line.endswith(f"{report.altitude_param} {report.min_safe_rtl_altitude_m} m clears every return")


@pytest.mark.parametrize(("autopilot", "param", "units"), [("ardupilot", "RTL_ALT", 100), ("px4", "RTL_RETURN_ALT", 1)])
def test_rtl_altitude_auto_takes_the_lowest_safe_altitude_and_requires_it_of_the_vehicle(
    autopilot, param, units, tmp_path, capsys
):
    status, out = plan_json(tmp_path, capsys, tower(autopilot, end="rtl", rtl_altitude="auto"))
    assert status == 0, out
    failsafe = out["failsafe"]
    assert failsafe["rtl_altitude_auto"] is True and failsafe["unsafe"] == []
    alt = failsafe["rtl_altitude_m"]
    assert alt == failsafe["min_safe_rtl_altitude_m"]
    assert abs(alt - TOWER_TOP_PLUS_CLEARANCE_M) <= 1
    # The estimate's return to launch flies at it too.
    assert any(f"at {alt:g} m above home" in w for w in out["warnings"])
    # ... and the vehicle must be set up with it (contract section 10: upload --set-params).
    (wanted,) = [r for r in out["vehicle_requirements"] if r["param"] == param]
    assert (wanted["need"], wanted["value"], wanted["set_to"]) == ("equals", alt * units, alt * units)
    assert "mission.rtl_altitude: auto" in wanted["why"]
    planned = plan_mission(parse_scenario_data(tower(autopilot, end="rtl", rtl_altitude="auto"), "t"))
    (requirement,) = planned.failsafe.requirements
    assert (requirement.param, requirement.need, requirement.value) == (param, "equals", alt * units)
    assert requirement.set_to == alt * units and "auto" in requirement.why


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_refuse_exits_3_naming_the_tower_and_writes_nothing(autopilot, tmp_path, capsys):
    status, out = plan_json(tmp_path, capsys, tower(autopilot, failsafe="refuse"))
    assert status == 3
    assert 'obstacles[0] "tower"' in out["error"] and "mission.failsafe: refuse" in out["error"]
    assert f"{TOWER_TOP_PLUS_CLEARANCE_M} m clears every return" in out["error"]
    assert not (tmp_path / "out").exists()
    # High enough, refuse plans.
    status, out = plan_json(tmp_path, capsys, tower(autopilot, failsafe="refuse", rtl_altitude=70))
    assert status == 0, out
    assert out["failsafe"]["unsafe"] == [] and out["failsafe"]["ok"] is True


def test_warn_plans_and_the_json_and_summary_say_where(tmp_path, capsys):
    status, out = plan_json(tmp_path, capsys, tower())
    assert status == 0
    failsafe = out["failsafe"]
    assert set(failsafe) >= {
        "rtl_altitude_m", "destination", "checked_points", "unsafe", "min_safe_rtl_altitude_m",
        "point_of_no_return_m",
    }  # fmt: skip
    (stretch,) = failsafe["unsafe"]
    assert stretch["obstacle"] == 'obstacles[0] "tower"' and stretch["distance_m"] == 0.0
    assert stretch["from_m"] < stretch["to_m"]
    assert failsafe["point_of_no_return_m"] is None  # 0.9 km on a 74 Wh quad
    assert "RALLY_LIMIT_KM" in failsafe["destination"]["rule"]
    path = tmp_path / "tower.yaml"
    assert main(["plan", str(path), "-o", str(tmp_path / "text")]) == 0
    text = capsys.readouterr().out
    assert 'failsafe          a failsafe return from ' in text and "RTL_ALT 65 m clears" in text


def test_off_checks_nothing(tmp_path, capsys):
    status, out = plan_json(tmp_path, capsys, tower(failsafe="off"))
    assert status == 0 and out["failsafe"] is None


def test_a_clear_route_says_so_in_the_contracts_words():
    data = tower("px4")
    data["obstacles"] = []
    report = plan_mission(parse_scenario_data(data, "t")).failsafe
    assert report.summary_line() == (
        "a failsafe return is clear from every point of the route (RTL_RETURN_ALT 30 m)"
    )
    assert report.min_safe_rtl_altitude_m == 0


def test_a_long_route_on_a_small_battery_passes_its_point_of_no_return(tmp_path, capsys):
    data = tower(failsafe="refuse")
    data["obstacles"] = []
    data["vehicle"]["battery_wh"] = 12
    data["mission"]["rtl_altitude"] = 30
    status, out = plan_json(tmp_path, capsys, data)
    assert status == 3, out
    assert "battery no longer brings it back" in out["error"]
    data["mission"]["failsafe"] = "warn"
    status, out = plan_json(tmp_path, capsys, data)
    pnr = out["failsafe"]["point_of_no_return_m"]
    assert status == 0 and 0 < pnr < out["failsafe"]["route_length_m"]


@pytest.mark.parametrize(
    ("mission", "key", "words"),
    [
        ({"failsafe": "sometimes"}, "mission.failsafe", "warn"),
        ({"rtl_altitude": "high"}, "mission.rtl_altitude", "auto"),
        ({"rtl_altitude": -3}, "mission.rtl_altitude", ""),
    ],
)
def test_bad_failsafe_keys_are_refused_with_their_key_path(mission, key, words):
    with pytest.raises(ScenarioError) as info:
        parse_scenario_data(tower(**mission), "tower.yaml")
    assert info.value.key_path == key and words in info.value.problem


def test_an_end_rtl_whose_final_return_hits_the_tower_is_still_refused():
    data = tower(end="rtl", rtl_altitude=30, failsafe="off")
    data["goal"] = {"position": [300, 300, 20]}
    data["stops"] = [{"position": [300, 0, 20]}]
    with pytest.raises(PlanningError) as info:
        plan_mission(parse_scenario_data(data, "t"))
    assert "end: rtl" in str(info.value) and '"tower"' in str(info.value)


# ------------------------------------------------------------------ the checked points


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.lists(
        st.tuples(*[st.floats(-500, 500, allow_nan=False)] * 3), min_size=2, max_size=8
    ),
    st.floats(0.5, 50),
)
def test_the_checked_points_hold_every_vertex_and_are_never_farther_apart_than_the_step(
    route, step
):
    route = np.array(route)
    points, along = sample_route(route, step)
    gaps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert gaps.max() <= step + 1e-6
    for vertex in route:
        assert np.min(np.linalg.norm(points - vertex, axis=1)) < 1e-6
    assert np.all(np.diff(along) >= -1e-9)
    assert along[-1] == pytest.approx(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())


# ------------------------------------------------------------------ the model against the sources


def ardu_transcribed(cur_cm, rally_alt_cm, dist_cm, p) -> float:
    """ModeRTL::compute_return_target (ArduCopter/mode_rtl.cpp:399-503) transcribed line by
    line, in cm above home."""
    target_alt = max(rally_alt_cm, 0)
    min_rtl_alt = max(30.0, cur_cm + max(0, p["RTL_CLIMB_MIN"]))
    target_alt = max(target_alt, max(p["RTL_ALT"], min_rtl_alt))
    if p["RTL_CONE_SLOPE"] >= 0.5:
        target_alt = min(target_alt, max(dist_cm * p["RTL_CONE_SLOPE"], min_rtl_alt))
    if p["FENCE_ENABLE"] and int(p["FENCE_TYPE"]) & 1:
        target_alt = min(target_alt, (p["FENCE_ALT_MAX"] - p["FENCE_MARGIN"]) * 100)
    return max(target_alt, cur_cm)


def px4_transcribed(cur, dest_alt, dist, p) -> float:
    """RTL::calculate_return_alt_from_cone_half_angle (navigator/rtl.cpp:513-546), AMSL m."""
    if p["RTL_CONE_ANG"] <= 0:
        return max(cur, dest_alt + p["RTL_RETURN_ALT"])
    min_rtl_alt = dest_alt + 2.0 * p["NAV_ACC_RAD"]
    ret = dest_alt + p["RTL_RETURN_ALT"]
    if dist <= p["RTL_MIN_DIST"]:
        half = math.radians(min(max(p["RTL_CONE_ANG"], 1.0), 89.0))
        ret = min(dist / math.tan(half) + dest_alt, ret)
    ret = max(ret, min_rtl_alt)
    return max(ret, cur)


heights = st.floats(0, 200, allow_nan=False)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    cur=heights, rally=st.floats(-20, 150), dist=st.floats(0, 800), rtl=st.floats(0, 150),
    climb=st.floats(0, 30), slope=st.sampled_from([0.0, 0.4, 0.5, 1.0, 3.0, 10.0]),
    fence=st.booleans(), fence_max=st.floats(10, 200), home=st.floats(-10, 50),
)  # fmt: skip
def test_arducopters_return_altitude_is_its_source_formula(
    cur, rally, dist, rtl, climb, slope, fence, fence_max, home
):
    p = ARDUCOPTER_RETURN.params_for(
        rtl, {"RTL_CLIMB_MIN": climb * 100, "RTL_CONE_SLOPE": slope, "FENCE_ENABLE": float(fence),
              "FENCE_ALT_MAX": fence_max},
    )  # fmt: skip
    z = ARDUCOPTER_RETURN.return_z_m(
        here_z_m=home + cur, home_z_m=home, dist_m=dist, floor_alt_m=rally, params=p
    )
    expected = home + ardu_transcribed(cur * 100, rally * 100, dist * 100, p) / 100
    assert float(z) == pytest.approx(expected, abs=1e-6)
    assert float(z) >= home + cur - 1e-9  # it never descends for the return


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    cur=heights, dest=st.floats(-20, 100), dist=st.floats(0, 50), rtl=st.floats(0, 150),
    cone=st.sampled_from([0.0, 1.0, 30.0, 45.0, 89.0, 90.0]), min_dist=st.floats(0, 30),
)  # fmt: skip
def test_px4s_return_altitude_is_its_source_formula(cur, dest, dist, rtl, cone, min_dist):
    p = PX4_RETURN.params_for(rtl, {"RTL_CONE_ANG": cone, "RTL_MIN_DIST": min_dist})
    z = PX4_RETURN.return_z_m(
        here_z_m=cur, home_z_m=0.0, dist_m=dist, floor_alt_m=0.0, params=p, dest_z_m=dest
    )
    assert float(z) == pytest.approx(px4_transcribed(cur, dest, dist, p), abs=1e-6)


def test_the_altitude_rules_take_arrays_as_they_take_numbers():
    p = ARDUCOPTER_RETURN.params_for(15)
    many = ARDUCOPTER_RETURN.return_z_m(
        here_z_m=np.array([0.0, 20.0, 3.0]), home_z_m=0.0, dist_m=np.array([100.0, 100.0, 2.0]),
        floor_alt_m=np.zeros(3), params=p,
    )  # fmt: skip
    assert many.tolist() == [15.0, 20.0, 6.0]  # the cone: 2 m x slope 3 = 6 m near home


HOME = ReturnTarget((0.0, 0.0), 0.0, 0.0)


def test_arducopter_takes_a_rally_point_only_nearer_than_home_and_within_rally_limit_km():
    rally = [ReturnTarget((250.0, 0.0), 30.0, 0.0), ReturnTarget((600.0, 0.0), 30.0, 0.0)]
    here = np.array([[100.0, 0.0], [200.0, 0.0], [500.0, 0.0], [950.0, 0.0]])
    p = ARDUCOPTER_RETURN.params_for(15)
    # 100 m: home is nearer; 200 m: rally[0] (50 m); 500 m: rally[1] (100 m); 950 m: the
    # nearest rally point is 350 m away, beyond RALLY_LIMIT_KM 0.3: home.
    assert ARDUCOPTER_RETURN.choose(here, HOME, rally, p).tolist() == [-1, 0, 1, -1]
    # RALLY_INCL_HOME 0: the nearest valid rally point whatever home's distance.
    p = ARDUCOPTER_RETURN.params_for(15, {"RALLY_INCL_HOME": 0, "RALLY_LIMIT_KM": 0})
    assert ARDUCOPTER_RETURN.choose(here, HOME, rally, p).tolist() == [0, 0, 1, 1]


def test_px4_takes_the_closest_place_but_ignores_rally_points_by_home_and_near_ties():
    rally = [ReturnTarget((5.0, 0.0), 0.0, 0.0), ReturnTarget((100.0, 0.0), 0.0, 0.0)]
    here = np.array([[4.0, 0.0], [49.0, 0.0], [50.5, 0.0], [60.0, 0.0]])
    p = PX4_RETURN.params_for(30)
    # rally[0] is within 10 m of home: ignored. rally[1] wins only when more than 2 m closer.
    assert PX4_RETURN.choose(here, HOME, rally, p).tolist() == [-1, -1, -1, 1]


def test_px4_descends_to_rtl_descend_alt_and_lands_and_arducopter_lands_straight():
    start = np.array([[200.0, 0.0, 20.0]])
    px4, _ = PX4_RETURN.path_m(start[0], HOME, [], 0.0, PX4_RETURN.params_for(30))
    assert px4.tolist() == [
        [200, 0, 20], [200, 0, 30], [0, 0, 30], [0, 0, 10], [0, 0, 0]
    ]  # fmt: skip
    ardu, _ = ARDUCOPTER_RETURN.path_m(start[0], HOME, [], 0.0, ARDUCOPTER_RETURN.params_for(15))
    assert ardu.tolist() == [
        [200, 0, 20], [200, 0, 20], [0, 0, 20], [0, 0, 0], [0, 0, 0]
    ]  # fmt: skip


# ------------------------------------------------------------------ what a person sees


def test_the_unsafe_stretch_is_red_in_the_figure_and_page_and_a_property_of_the_exported_path(
    tmp_path, capsys
):
    from xml.etree import ElementTree

    status, out = plan_json(tmp_path, capsys, tower(), "--formats", "plan,html,geojson,kml")
    assert status == 0
    (stretch,) = out["failsafe"]["unsafe"]
    document = json.loads((tmp_path / "out" / "tower.geojson").read_text())
    (path,) = [f for f in document["features"] if f["properties"]["kind"] == "flown_path"]
    assert path["properties"]["failsafe_unsafe_m"] == [[stretch["from_m"], stretch["to_m"]]]
    assert path["properties"]["failsafe"].startswith("a failsafe return from")
    kml = ElementTree.parse(tmp_path / "out" / "tower.kml").getroot()
    data = {
        d.get("name"): d.findtext("{http://www.opengis.net/kml/2.2}value")
        for d in kml.iter("{http://www.opengis.net/kml/2.2}Data")
    }
    assert data["failsafe_unsafe_m"] == f"{stretch['from_m']:.1f}-{stretch['to_m']:.1f}"
    page = (tmp_path / "out" / "tower.html").read_text()
    assert "failsafe return not clear" in page and "#e00000" in page


def test_the_view_draws_each_unsafe_stretch_along_the_flown_track():
    from mavplan.views.build import view_of_planned

    planned = plan_mission(parse_scenario_data(tower(), "tower.yaml"))
    view = view_of_planned(planned)
    (red,) = [p for p in view.paths if p.key == "failsafe_unsafe"]
    (a, b), = view.failsafe_unsafe_m
    length = np.linalg.norm(np.diff(red.points_m, axis=0), axis=1).sum()
    assert length == pytest.approx(b - a, abs=0.01)
    # It lies on the flown track: each end within a centimetre of it.
    track = planned.check.flown_m
    for end in (red.points_m[0], red.points_m[-1]):
        legs = zip(track[:-1], track[1:], strict=True)
        assert min(_distance_to_segment(end, p, q) for p, q in legs) < 0.01


def _distance_to_segment(x, p, q) -> float:
    d = q - p
    t = 0.0 if not d.any() else float(np.clip(np.dot(x - p, d) / np.dot(d, d), 0, 1))
    return float(np.linalg.norm(x - (p + t * d)))
