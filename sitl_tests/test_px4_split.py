"""A landing stop on the real PX4 v1.15 (issue 19): the whole mission, a takeoff after a
landing, is rejected ("takeoff not first waypoint item"); with ``mission.split_at_landings``
the two missions mavplan writes are flown one after the other: the first lands on the stop,
the second takes off from there, waits MIS_PD_TO at a release, and lands at the goal."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mavplan.geodesy import LocalFrame
from sitl_tests.judge import track_from_records
from sitl_tests.sitl import Home, run_cli

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

HOME = Home(47.397742, 8.545594, 488.0, 0.0)

SCENE = """\
name: split
vehicle: {{frame: quad, autopilot: px4, cruise_speed: 6}}
origin: {{lat: {lat}, lon: {lon}, alt: {alt}}}
start: {{position: [0, 0, 0]}}
goal: {{position: [0, 80, 0]}}
stops:
  - {{position: [60, 40, 0], land: true, action: release}}
  - {{position: [30, 60, 12], action: release}}
bounds: {{min: [-30, -30, 0], max: [100, 110, 40]}}
clearance: 3
obstacles: []
mission: {{takeoff_altitude: 12, end: land, path_tolerance: 2, split_at_landings: true}}
"""


def _fly(vehicle, plan_path, timeout_s=400.0):
    # The stock SITL keeps PD_GRIPPER_EN 0 (and denies the reboot it needs): the flight judges
    # the split missions as PX4 flies them, gripper wait included.
    done = run_cli("upload", str(plan_path), "--connect", vehicle.product_url, "--ignore-params")
    assert done.returncode == 0, done.stdout + done.stderr
    mark = vehicle.start_mission()
    vehicle.wait_disarmed(timeout_s, since=mark)
    after = vehicle.recorder.mark()
    vehicle.recorder.wait(lambda r: r["mavpackettype"] == "GLOBAL_POSITION_INT", 10.0, since=after)
    return mark


@pytest.mark.xdist_group("px4")
def test_px4_rejects_a_takeoff_after_a_landing_and_flies_the_split_missions(start_sitl, tmp_path):
    from mavplan.mission.files import write_mission_files
    from mavplan.pipeline import plan_mission
    from mavplan.scenario import parse_scenario

    text = SCENE.format(lat=HOME.lat_deg, lon=HOME.lon_deg, alt=HOME.alt_amsl_m)
    scene = tmp_path / "split.yaml"
    scene.write_text(text)
    done = run_cli("plan", str(scene), "-o", str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "split.1.plan").exists() and (tmp_path / "split.2.plan").exists()
    whole = plan_mission(parse_scenario(text, str(scene))).mission
    write_mission_files(whole, tmp_path / "whole", "whole")

    vehicle = start_sitl("px4", HOME)
    # The whole mission: PX4's feasibility check refuses it, and it does not take off.
    # --ignore-params: the whole mission must reach PX4 for PX4 itself to reject it (the
    # set-up check would stop it first: PD_GRIPPER_EN needs a reboot).
    done = run_cli(
        "upload", str(tmp_path / "whole" / "whole.plan"), "--connect", vehicle.product_url,
        "--ignore-params",
    )  # fmt: skip
    print("upload of the whole mission:", done.returncode, done.stdout[-300:], done.stderr[-300:])
    vehicle.arm()
    vehicle.command(300, 0, 0, accept=(0, 1, 2, 3, 4))  # MISSION_START: refused or ignored
    # PX4 says it in its log (the STATUSTEXT goes to the product's link, not the harness's).
    deadline = 30.0
    while deadline > 0 and "takeoff not first waypoint item" not in vehicle.log_text(400):
        time.sleep(1.0)
        deadline -= 1.0
    log = vehicle.log_text(400)
    rejected = [line for line in log.splitlines() if "rejected" in line or "denied" in line]
    print("PX4 said:", rejected)
    assert any("Mission rejected: takeoff not first waypoint item" in line for line in rejected)
    assert not (vehicle.recorder.last("GLOBAL_POSITION_INT")["relative_alt"] > 1000)
    if vehicle.armed():
        vehicle.command(400, 0)  # disarm (PX4 disarms by itself after a while too)

    frame = LocalFrame(HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m)
    first = _fly(vehicle, tmp_path / "split.1.plan")
    one = track_from_records(vehicle.recorder.since(first), frame, (0.0, 0.0, 0.0))
    landed_at = one.xyz_m[-1]
    print("part 1 ended at", np.round(landed_at, 2).tolist(), "disarmed")
    assert np.linalg.norm(landed_at[:2] - [60.0, 40.0]) <= 2.0 and abs(landed_at[2]) <= 0.6
    second = _fly(vehicle, tmp_path / "split.2.plan")
    two = track_from_records(vehicle.recorder.since(second), frame, (0.0, 0.0, 0.0))
    # The hover release: PX4 holds at the stop for MIS_PD_TO (5 s) at the DO_GRIPPER, gripper
    # or not (PD_GRIPPER_EN 0 here), as the estimate counts it.
    near = np.linalg.norm(two.xyz_m - [30.0, 60.0, 12.0], axis=1) <= 1.0
    dwell = float(two.t_s[near][-1] - two.t_s[near][0])
    print(f"held {dwell:.1f} s within 1 m of the hover release stop")
    assert 4.5 <= dwell <= 9.0
    ended_at = two.xyz_m[-1]
    print("part 2 ended at", np.round(ended_at, 2).tolist(), "disarmed")
    assert two.xyz_m[:, 2].max() >= 10.0  # it took off again from the stop
    assert np.linalg.norm(ended_at[:2] - [0.0, 80.0]) <= 2.0 and abs(ended_at[2]) <= 0.6
