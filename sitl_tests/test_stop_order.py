"""Items that fly as they say, on the real ArduCopter (issue 19): at a hover stop with a heading
and a release the vehicle turns, holds, releases AT the stop and only then leaves; a landing
stop with a release lands, releases, waits on the ground and takes off again; the speeds are
the mission's; set up from the ``.param`` file mavplan writes, the fence acts and holds the route. Flown from the files ``mavplan plan`` writes, uploaded with ``mavplan upload``,
judged from the vehicle's own telemetry (``judge.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.geodesy import LocalFrame
from sitl_tests.judge import FlightSpec, StopSpec, judge, track_from_records
from sitl_tests.sitl import Home, run_cli

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

HOME = Home(47.397742, 8.545594, 488.0, 0.0)
#: GRIP_RELEASE's default PWM (AP_Gripper.cpp:10-13).
GRIP_RELEASE_US = 1100

#: An open field: a hover stop facing south with a release, a landing stop with a release.
SCENE = """\
name: stoporder
vehicle: {{frame: quad, autopilot: ardupilot, cruise_speed: 8}}
origin: {{lat: {lat}, lon: {lon}, alt: {alt}}}
start: {{position: [0, 0, 0]}}
goal: {{position: [40, 100, 0]}}
stops:
  - {{position: [80, 40, 20], hold: 5, heading: 180, action: release}}
  - {{position: [120, 100, 0], land: true, action: release}}
bounds: {{min: [-30, -30, 0], max: [160, 140, 60]}}
clearance: 3
obstacles: []
geofence: {{inclusion: bounds, margin: 5}}
mission: {{takeoff_altitude: 15, end: land, path_tolerance: 2}}
"""

#: The vehicle's wiring, which mavplan checks but never sets: the gripper on output 9, as the
#: SITL README says (GRIP_AUTOCLOSE: it grabs again 2 s after a release, so the second release
#: shows on the output too). Everything else comes from the .param file mavplan writes.
WIRING = {"SERVO9_FUNCTION": 28, "GRIP_AUTOCLOSE": 2}


def test_arducopter_turns_holds_and_releases_at_the_stop_then_lands_releases_and_continues(
    start_sitl, tmp_path
):
    from mavplan.pipeline import plan_mission
    from mavplan.scenario import parse_scenario

    text = SCENE.format(lat=HOME.lat_deg, lon=HOME.lon_deg, alt=HOME.alt_amsl_m)
    scene = tmp_path / "stoporder.yaml"
    scene.write_text(text)
    done = run_cli("plan", str(scene), "-o", str(tmp_path), "--formats", "plan,params")
    assert done.returncode == 0, done.stderr
    scenario = parse_scenario(text, str(scene))
    planned = plan_mission(scenario)

    # The vehicle set up from mavplan's own .param file (read by pymavlink, as MAVProxy does):
    # MIS_OPTIONS 4, GRIP_ENABLE 1, GRIP_TYPE 1, FENCE_ENABLE 1, FENCE_TYPE 4, FENCE_RADIUS and
    # FENCE_ALT_MAX holding the route (the SITL's copter.parm has FENCE_RADIUS 150 m: the goal
    # side of the route is 156 m out).
    from pymavlink import mavparm

    wanted = mavparm.MAVParmDict()
    assert wanted.load(str(tmp_path / "stoporder.param"))
    set_up = {**dict(wanted), **WIRING}
    print("set up:", set_up)
    assert set_up["FENCE_RADIUS"] > 156.0 and set_up["MIS_OPTIONS"] == 4
    assert set_up["FENCE_TYPE"] == 7  # the stock bits kept, the polygon bit among them
    # FENCE_ENABLE 1 before the polygon is on board fails ArduCopter's pre-arm ("polygon
    # fence not loaded"): set it after the upload, as upload --set-params would.
    enable = set_up.pop("FENCE_ENABLE")
    vehicle = start_sitl("ardupilot", HOME, speedup=5, defaults=set_up)
    vehicle.request_messages({"SERVO_OUTPUT_RAW": 5.0, "GLOBAL_POSITION_INT": 10.0})
    # FENCE_ENABLE is still 0 here (set just after the fence, below), so upload's set-up check
    # would refuse: the test sets the vehicle up itself from mavplan's own .param file.
    done = run_cli(
        "upload", str(tmp_path / "stoporder.plan"), "--connect", vehicle.product_url,
        "--ignore-params",
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    vehicle.set_param("FENCE_ENABLE", enable)
    mark = vehicle.start_mission()
    vehicle.wait_disarmed(600.0, since=mark)
    after = vehicle.recorder.mark()  # one more position, reported disarmed
    vehicle.recorder.wait(lambda r: r["mavpackettype"] == "GLOBAL_POSITION_INT", 10.0, since=after)

    frame = LocalFrame(HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m)
    track = track_from_records(vehicle.recorder.since(mark), frame, (0.0, 0.0, 0.0))
    stops = tuple(
        StopSpec(s.position_m, s.hold_s, s.heading_deg, s.action == "release", s.land)
        for s in scenario.stops
    )
    spec = FlightSpec(
        origin=frame,
        home_m=(0.0, 0.0, 0.0),
        stops=stops,
        end="land",
        end_m=(40.0, 100.0, 0.0),
        world=scenario.world(),
        legs_m=planned.check.flown_m,
        gripper_channel=9,
    )
    verdict = judge(track, spec)
    report = verdict.summary()
    # Every release: the gripper output going to GRIP_RELEASE (1100 us; it grabs again after
    # GRIP_AUTOCLOSE), where the vehicle was then (the judge counts the first only).
    releases = [
        (ts, track.xyz_m[int(np.searchsorted(track.t_s, ts).clip(0, len(track.t_s) - 1))])
        for (_, a), (ts, b) in zip(track.servo[:-1], track.servo[1:], strict=True)
        if a[8] != GRIP_RELEASE_US and b[8] == GRIP_RELEASE_US
    ]
    report += "\n" + "\n".join(
        f"release at t {ts:.1f} s at {np.round(p, 2).tolist()}" for ts, p in releases
    )
    print(report)  # kept in the test's output: what was flown
    problems = [p for p in verdict.problems if not p.startswith("stop 1: released")]
    texts = " ".join(vehicle.recorder.statustexts(mark)).lower()
    assert "fence" not in texts or "breach" not in texts, texts  # the fence held, no return
    assert problems == [], report
    hover, landing = verdict.stops
    assert len(releases) == 2, report
    (t_hover, at_hover), (t_land, at_land) = releases
    # The release at the hover stop: at the stop, facing south, after the hold, and the
    # vehicle is still there after it (it leaves only then).
    assert np.linalg.norm(at_hover[:2] - np.array([80.0, 40.0])) <= 1.0, report
    assert hover.heading_error_deg is not None and hover.heading_error_deg <= 10.0, report
    assert t_hover - hover.t_reached_s >= 5.0, report
    away = np.linalg.norm(track.xyz_m[:, :2] - np.array([80.0, 40.0]), axis=1) > 1.0
    t_leave = float(track.t_s[(track.t_s > t_hover) & away][0])
    print(f"left the stop (1 m) {t_leave - t_hover:.1f} s after the release")
    assert t_leave - t_hover >= 1.5, report
    # The landing stop: landed, released on the ground, took off again.
    assert landing.landed and landing.continued, report
    assert np.linalg.norm(at_land[:2] - np.array([120.0, 100.0])) <= 1.5, report
    assert at_land[2] <= 0.6, report
    # The legs are flown at the mission's 8 m/s, not WPNAV_SPEED's 10 m/s.
    dt = np.diff(track.t_s)
    v = np.linalg.norm(np.diff(track.xyz_m[:, :2], axis=0), axis=1)[dt > 0] / dt[dt > 0]
    assert 7.0 <= np.percentile(v, 99) <= 8.8, report
