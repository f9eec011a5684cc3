"""A failsafe return flown on the real autopilots (ArduCopter and PX4 SITL), against the model
the failsafe check uses (contract section 11; mavplan/dialects/returns.py).

The route detours round a 40 m tower that stands between its second leg and home, at 20 m.
``mission.rtl_altitude: auto`` finds the lowest return altitude that clears every return (the
tower's top plus the clearance); the harness sets it on the vehicle (RTL_ALT in cm,
RTL_RETURN_ALT in m) over its own link, flies the mission, and switches to RTL mode on the
second leg, where a return at the stock altitude would hit the tower, as a link-loss failsafe
does. The flown return keeps the clearance, lands at home (the destination), and stays within
5 m horizontally of the model's return from where the vehicle began it.

Each flight appends its numbers to ``$MAVPLAN_SITL_REPORT`` when set (``flights.report``).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mavplan.dialects import dialect_for
from mavplan.dialects.returns import ReturnTarget
from mavplan.geodesy import LocalFrame
from mavplan.geometry import World
from mavplan.scenario import load_scenario
from sitl_tests import flights as F
from sitl_tests import judge as J
from sitl_tests.sitl import run_cli

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

ORIGIN = {"lat": 47.3769, "lon": 8.5417, "alt": 408.0}
SPEEDUP = {"ardupilot": 5.0, "px4": 4.0}
#: Where on the second leg (x 160, y north) the return is started: its straight line home
#: crosses the tower (y >= 110 does).
TRIGGER_Y_M = 125.0
#: How close to the obstacles the flown track may come: the clearance less the judge's
#: tolerance for a real controller (as sitl_tests/test_flights.py).
TRACK_TOLERANCE_M = 0.5
#: The largest horizontal deviation of the flown return from the model (issue 20).
MAX_DEVIATION_M = 5.0


def tower_route(autopilot: str) -> dict[str, Any]:
    return {
        "name": f"failsafe-tower-{autopilot}",
        "vehicle": {"frame": "quad", "autopilot": autopilot, "cruise_speed": 6},
        "origin": dict(ORIGIN),
        "start": {"position": [0, 0, 0]},
        "stops": [{"position": [160, 0, 20]}],
        "goal": {"position": [160, 160, 20]},
        "bounds": {"min": [-40, -40, 0], "max": [200, 200, 80]},
        "clearance": 5,
        "obstacles": [{"type": "box", "name": "tower", "min": [60, 60, 0], "max": [100, 100, 40]}],
        "planner": {"seed": 1, "step": 25},
        "mission": {
            "takeoff_altitude": 10, "end": "land", "rtl_altitude": "auto", "path_tolerance": 2,
        },
    }  # fmt: skip


def plan_json(scenario: Path, outdir: Path) -> tuple[Path, dict[str, Any]]:
    done = run_cli("plan", str(scenario), "-o", str(outdir), "--json")
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}"
    return next(outdir.glob("*.plan")), json.loads(done.stdout)


def horizontal_speeds(track: J.Track) -> np.ndarray:
    dt = np.diff(track.t_s)
    v = np.linalg.norm(np.diff(track.xyz_m[:, :2], axis=0), axis=1) / np.maximum(dt, 1e-3)
    return np.concatenate((v, v[-1:]))


def distance_to_polyline_xy(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Horizontal distance of each point to the polyline's footprint."""
    a, b = polyline[:-1, :2], polyline[1:, :2]
    best = np.full(len(points), np.inf)
    for p, q in zip(a, b, strict=True):
        d = q - p
        length2 = float(d @ d)
        t = np.zeros(len(points)) if length2 == 0 else np.clip((points[:, :2] - p) @ d / length2, 0, 1)
        best = np.minimum(best, np.linalg.norm(points[:, :2] - (p + t[:, None] * d), axis=1))
    return best


@pytest.mark.parametrize(
    "autopilot",
    ["ardupilot", pytest.param("px4", marks=pytest.mark.xdist_group("px4"))],
)
def test_a_return_started_mid_route_flies_the_model_keeps_the_clearance_and_lands_home(
    start_sitl, tmp_path, autopilot
):
    data = tower_route(autopilot)
    scenario_path = F.write_scenario(tmp_path / f"{data['name']}.yaml", data)
    plan_file, planned = plan_json(scenario_path, tmp_path / "out")
    failsafe = planned["failsafe"]
    rtl_m = float(failsafe["rtl_altitude_m"])
    assert failsafe["unsafe"] == [] and rtl_m == failsafe["min_safe_rtl_altitude_m"]
    assert 45 <= rtl_m <= 46  # the tower's 40 m top plus the 5 m clearance

    model = dialect_for(autopilot).return_model
    options = {"frame": "quad"} if autopilot == "ardupilot" else {}
    vehicle = start_sitl(autopilot, F.home_of(data), speedup=SPEEDUP[autopilot], **options)
    # The altitude the check relied on, put on the vehicle over the harness link.
    vehicle.set_param(model.altitude_param, model.altitude_param_value(rtl_m))
    F.upload(vehicle, plan_file)

    scenario = load_scenario(scenario_path)
    o = scenario.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    home = np.asarray(scenario.start.position_m, dtype=float)
    mark = vehicle.start_mission()

    def on_second_leg(r: dict[str, Any]) -> bool:
        if r["mavpackettype"] != "GLOBAL_POSITION_INT":
            return False
        x, y, _ = frame.to_enu([r["lat"] * 1e-7], [r["lon"] * 1e-7], [o.alt_amsl_m])[0]
        return x > 150.0 and y > TRIGGER_Y_M

    vehicle.recorder.wait(on_second_leg, 600.0, since=mark, what="the second leg")
    switch = vehicle.recorder.mark()
    vehicle.set_mode("RTL")
    vehicle.wait_disarmed(600.0, since=mark)
    time.sleep(1.0)

    track = J.track_from_records(
        vehicle.recorder.since(switch), frame, home, vehicle.target_component
    )
    assert len(track.t_s) > 20
    world = World(scenario.bounds, scenario.planning_obstacles(), 0.0)
    clearance = float(np.min([world.nearest_obstacle(p)[1] for p in track.xyz_m]))
    assert clearance >= scenario.clearance_m - TRACK_TOLERANCE_M, clearance

    # Where it landed: home, the destination the model chose.
    params = model.params_for(rtl_m)
    target = ReturnTarget((float(home[0]), float(home[1])), 0.0, float(home[2]))
    landed = track.xyz_m[-1]
    assert math.hypot(*(landed[:2] - home[:2])) < 2.0, landed
    assert not track.final_armed

    # The model's return from where the autopilot starts its climb (model.climbs_over:
    # ArduCopter over its stopping point, mode_rtl.cpp build_path; PX4 over where it was when
    # the return began, rtl_direct.cpp: it brakes past it along the route, then flies back).
    # Until the climb begins the vehicle is braking (and PX4 coming back) along the route,
    # whose own returns are checked: that part is measured against the route.
    speeds = horizontal_speeds(track)
    stopped = int(np.argmax(speeds < 0.5)) if np.any(speeds < 0.5) else 0
    origin = track.xyz_m[stopped] if model.climbs_over == "stopping point" else track.xyz_m[0]
    path, dest = model.path_m(origin, target, [], float(home[2]), params)
    assert dest == -1
    climbing = int(np.argmax(track.xyz_m[:, 2] > track.xyz_m[0, 2] + 1.0))
    route = np.array([[w["x"], w["y"], w["z"]] for w in planned["waypoints"]], dtype=float)
    braking = distance_to_polyline_xy(track.xyz_m[: climbing + 1], route)
    after = track.xyz_m[climbing:]
    horizontal = distance_to_polyline_xy(after, path)
    on_line = speeds[climbing:] > 0.5 * float(speeds[climbing:].max())
    vertical = float(np.max(np.abs(after[on_line, 2] - path[2, 2])))
    results = {
        "climbs_over": model.climbs_over,
        "switch_m": np.round(track.xyz_m[0], 2).tolist(),
        "braking_m": round(float(np.linalg.norm(track.xyz_m[stopped, :2] - track.xyz_m[0, :2])), 2),
        "braking_off_route_m": round(float(braking.max()), 2),
        "model_start_m": np.round(origin, 2).tolist(),
        "max_horizontal_deviation_m": round(float(horizontal.max()), 2),
        "max_vertical_deviation_on_line_m": round(vertical, 2),
        "model_line_z_m": float(path[2, 2]),
    }
    row = {
        "flight": "failsafe return from the second leg",
        "autopilot": autopilot,
        "rtl_altitude_m": rtl_m,
        "min_clearance_m": round(clearance, 2),
        "landed_from_home_m": round(math.hypot(*(landed[:2] - home[:2])), 2),
        **results,
    }
    print(json.dumps(row))
    if os.environ.get("MAVPLAN_FAILSAFE_TRACK"):
        step = max(1, len(track.t_s) // 60)
        dev = distance_to_polyline_xy(track.xyz_m, path)
        for k in range(0, len(track.t_s), step):
            p = track.xyz_m[k]
            print(f"track {track.t_s[k]:8.1f} {p[0]:8.2f} {p[1]:8.2f} {p[2]:7.2f} dev {dev[k]:5.2f}")
    out = os.environ.get("MAVPLAN_SITL_REPORT")
    if out:
        with open(out, "a") as f:
            f.write(json.dumps(row) + "\n")
    assert results["max_horizontal_deviation_m"] < MAX_DEVIATION_M, results
    assert results["braking_off_route_m"] < MAX_DEVIATION_M, results
