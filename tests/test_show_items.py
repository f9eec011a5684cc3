"""``mavplan show FILE --items``: the items list a pilot checks before flight, from the file's
own numbers (seq as uploaded, relative and AMSL altitudes from the planned home, holds, the
speed in effect)."""

from __future__ import annotations

import json
from pathlib import Path

from mavplan.cli import main
from mavplan.mission.files import read_mission_file

FIXTURES = Path(__file__).parent / "fixtures" / "missions"


def test_items_of_an_ardupilot_plan_number_from_1_and_give_both_altitudes(capsys):
    path = FIXTURES / "ardupilot_hexa_rtl.plan"
    assert main(["show", str(path), "--items", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["items"]
    mission = read_mission_file(path)
    assert [r["seq"] for r in rows] == list(range(1, len(mission.items) + 1))
    takeoff = rows[0]
    assert takeoff["command"] == "NAV_TAKEOFF" and takeoff["frame"] == "GLOBAL_RELATIVE_ALT"
    assert takeoff["alt_amsl_m"] - takeoff["alt_rel_m"] == mission.home.alt_amsl_m
    speeds = [r for r in rows if r["command"] == "DO_CHANGE_SPEED"]
    assert speeds and all(r["lat"] is None and r["alt_rel_m"] is None for r in speeds)
    first_speed = next(float(i.params[1]) for i in mission.items if i.command == 178)
    waypoints = [r for r in rows if r["command"] == "NAV_WAYPOINT"]
    assert waypoints and all(r["speed_m_s"] == first_speed for r in waypoints)


def test_items_of_a_waypoints_file_number_as_its_lines(capsys):
    path = FIXTURES / "px4_quad_land.waypoints"
    assert main(["show", str(path), "--items"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[1].split()[:3] == ["seq", "command", "frame"]
    assert lines[2].split()[0] == "1", "line 0 of a .waypoints file is home"
    assert not (FIXTURES / "px4_quad_land.png").exists(), "--items draws nothing"
