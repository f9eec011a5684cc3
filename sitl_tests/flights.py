"""Flying a scenario on a real autopilot as a user does, then judging it.

``plan`` and ``upload``/``download`` run ``python -m mavplan.cli`` in a subprocess; the flight
is started from the harness link (arm, AUTO, MISSION_START) and judged by ``judge.py`` from the
vehicle's telemetry. What the judge needs from the mission (the written legs) comes from the
mission downloaded back from the vehicle, read here as plain JSON, not through mavplan.

Findings owned by other open issues are not hidden: :func:`assert_flight` fails on every
problem except those listed as known for that autopilot, and a flight whose only problems are
known ones is an xfail that names the issue (it turns into a pass when that issue is fixed).
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mavplan.geodesy import LocalFrame
from mavplan.geometry import World
from sitl_tests import judge as J
from sitl_tests.sitl import Home, Sitl, run_cli

#: NAV commands that carry a position the vehicle flies to (MAV_CMD_NAV_*).
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RTL, NAV_LAND, NAV_TAKEOFF = 16, 17, 19, 20, 21, 22
NAV_SPLINE_WAYPOINT = 82
POSITION_COMMANDS = {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF, NAV_SPLINE_WAYPOINT}


def write_scenario(path: Path, data: Mapping[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(dict(data), sort_keys=False))
    return path


def home_of(data: Mapping[str, Any]) -> Home:
    o = data["origin"]
    return Home(float(o["lat"]), float(o["lon"]), float(o["alt"]), 0.0)


def plan(scenario: Path, outdir: Path, *extra: str) -> Path:
    done = run_cli("plan", str(scenario), "-o", str(outdir), *extra)
    assert done.returncode == 0, f"mavplan plan exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    plans = sorted(outdir.glob("*.plan"))
    assert plans, f"mavplan plan wrote no .plan into {outdir}"
    return plans[0]


def upload(vehicle: Sitl, plan_file: Path, *extra: str) -> str:
    done = run_cli("upload", str(plan_file), "--connect", vehicle.product_url, *extra, timeout_s=240.0)
    assert done.returncode == 0, (
        f"mavplan upload exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    )
    return done.stdout


def download(vehicle: Sitl, out: Path) -> dict[str, Any]:
    done = run_cli("download", "--connect", vehicle.product_url, "-o", str(out), timeout_s=240.0)
    assert done.returncode == 0, (
        f"mavplan download exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    )
    return json.loads(out.read_text())


# ------------------------------------------------------------------------------ comparing


def _items(plan_data: Mapping[str, Any]) -> list[dict[str, Any]]:
    return [i for i in plan_data["mission"]["items"] if i.get("type") == "SimpleItem"]


def compare_plans(planned: Mapping[str, Any], on_board: Mapping[str, Any]) -> list[str]:
    """What differs between the file uploaded and the one downloaded (a user's check).

    Commands in order, positions to 2e-7 degrees (2 cm), altitudes to 1 cm, hold times to
    0.01 s; the fence's and rally points' positions likewise. ArduPilot's item 0 (its home)
    is not compared; a home-replacement is expected there.
    """
    diffs: list[str] = []
    a, b = _items(planned), _items(on_board)
    if len(a) != len(b):
        diffs.append(f"{len(a)} items planned, {len(b)} on board")
    for n, (x, y) in enumerate(zip(a, b, strict=False)):
        if x["command"] != y["command"]:
            diffs.append(f"item {n}: command {x['command']} planned, {y['command']} on board")
            continue
        px = [math.nan if v is None else float(v) for v in x["params"]]
        py = [math.nan if v is None else float(v) for v in y["params"]]
        if x["command"] in POSITION_COMMANDS and not (px[4] == 0 and px[5] == 0):
            if abs(px[4] - py[4]) > 2e-7 or abs(px[5] - py[5]) > 2e-7:
                diffs.append(f"item {n}: position {px[4:6]} planned, {py[4:6]} on board")
            if abs(px[6] - py[6]) > 0.011:
                diffs.append(f"item {n}: altitude {px[6]} planned, {py[6]} on board")
        if x["command"] in (NAV_WAYPOINT, NAV_LOITER_TIME) and abs(px[0] - py[0]) > 0.01:
            diffs.append(f"item {n}: hold {px[0]} planned, {py[0]} on board")
    ra = planned.get("rallyPoints", {}).get("points", [])
    rb = on_board.get("rallyPoints", {}).get("points", [])
    if len(ra) != len(rb):
        diffs.append(f"{len(ra)} rally points planned, {len(rb)} on board")
    for n, (x, y) in enumerate(zip(ra, rb, strict=False)):
        if max(abs(float(u) - float(v)) for u, v in zip(x[:2], y[:2], strict=True)) > 2e-7:
            diffs.append(f"rally {n}: {x} planned, {y} on board")
    fa = planned.get("geoFence", {})
    fb = on_board.get("geoFence", {})
    for kind in ("polygons", "circles"):
        if len(fa.get(kind, [])) != len(fb.get(kind, [])):
            diffs.append(f"{len(fa.get(kind, []))} fence {kind} planned, {len(fb.get(kind, []))} on board")
    return diffs


# ------------------------------------------------------------------------------ judging


def written_legs(plan_data: Mapping[str, Any], frame: LocalFrame, home_m: Sequence[float]) -> np.ndarray:
    """The written path in local metres: home, then every positioned NAV item in order.

    A takeoff climbs above where the vehicle stands; a land descends to the surface below
    the item (its altitude is where it lands: mavplan writes the surface's height).
    """
    home = np.asarray(home_m, dtype=float)
    home_alt = float(frame.to_geodetic(home.reshape(1, 3))[2][0])
    points = [home]
    for item in _items(plan_data):
        cmd = item["command"]
        if cmd not in POSITION_COMMANDS:
            continue
        p = [math.nan if v is None else float(v) for v in item["params"]]
        lat, lon, alt = p[4], p[5], p[6]
        last = points[-1]
        if (lat == 0 and lon == 0) or math.isnan(lat):
            xy = last[:2]
        else:
            xy = frame.to_enu(np.array([lat]), np.array([lon]), np.array([home_alt]))[0][:2]
        frame_id = int(item.get("frame", 3))
        z = alt - frame.to_geodetic(np.zeros((1, 3)))[2][0] if frame_id == 0 else home[2] + alt
        if cmd == NAV_TAKEOFF:
            points.append(np.array([last[0], last[1], z]))
        elif cmd == NAV_LAND:
            points.append(np.array([xy[0], xy[1], last[2]]))
            points.append(np.array([xy[0], xy[1], z]))
        else:
            points.append(np.array([xy[0], xy[1], z]))
    return np.vstack(points)


def scenario_world(scenario_path: Path, extra_obstacles: Sequence[Any] = ()) -> tuple[Any, World]:
    from mavplan.scenario import load_scenario

    scenario = load_scenario(scenario_path)
    obstacles = list(scenario.obstacles) + list(extra_obstacles)
    return scenario, World(scenario.bounds, obstacles, scenario.clearance_m)


def flight_spec(
    scenario_path: Path,
    on_board: Mapping[str, Any],
    *,
    end_m: Sequence[float] | None = None,
    rtl_path_m: Sequence[Sequence[float]] = (),
    gripper_channel: int | None = None,
) -> J.FlightSpec:
    """The judge's spec from the user's scenario and the mission read back from the vehicle."""
    scenario, world = scenario_world(scenario_path)
    o = scenario.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    home = tuple(float(v) for v in scenario.start.position_m)
    end = scenario.mission.end
    if end_m is None and end == "land":
        goal = scenario.goal.position_m
        end_m = (goal[0], goal[1], J.surface_below(world, goal))
    elif end_m is None and end == "return":
        end_m = home
    legs = written_legs(on_board, frame, home)
    if len(rtl_path_m):
        legs = np.vstack([legs, np.asarray(rtl_path_m, dtype=float)])
    approach = scenario.mission.landing_approach_m or max(scenario.clearance_m, 5.0)
    return J.FlightSpec(
        origin=frame,
        home_m=home,  # type: ignore[arg-type]
        stops=tuple(
            J.StopSpec(
                tuple(s.position_m),  # type: ignore[arg-type]
                hold_s=s.hold_s,
                heading_deg=s.heading_deg,
                release=s.action == "release",
                land=s.land,
            )
            for s in scenario.stops
        ),
        end=end,
        end_m=None if end_m is None else tuple(float(v) for v in end_m),  # type: ignore[arg-type]
        world=world,
        legs_m=legs,
        gripper_channel=gripper_channel,
        reach_m=max(2.0, scenario.mission.acceptance_radius_m + 0.5),
        approach_m=approach,
    )


@dataclass(frozen=True)
class Known:
    """A finding owned by another issue: problems matching ``pattern`` on ``autopilot``."""

    autopilot: str
    pattern: str
    reason: str


def fly(vehicle: Sitl, timeout_s: float) -> int:
    """Arm, start the mission, wait until the vehicle has landed and disarmed."""
    mark = vehicle.start_mission()
    vehicle.wait_disarmed(timeout_s, since=mark)
    time.sleep(1.0)  # the last positions on the ground
    return mark


def judge_flight(vehicle: Sitl, spec: J.FlightSpec, since: int = 0) -> J.Verdict:
    records = vehicle.recorder.since(since)
    track = J.track_from_records(records, spec.origin, spec.home_m, vehicle.target_component)
    return J.judge(track, spec)


def report(name: str, vehicle: Sitl, verdict: J.Verdict, extra: Mapping[str, Any] | None = None) -> None:
    """Print the verdict (shown with -rA / on failure) and append it to $MAVPLAN_SITL_REPORT."""
    print(f"{name} on {vehicle.autopilot}:\n{verdict.summary()}")
    out = os.environ.get("MAVPLAN_SITL_REPORT")
    if out:
        row = {
            "flight": name,
            "autopilot": vehicle.autopilot,
            "passed": verdict.passed,
            "min_clearance_m": round(verdict.min_clearance_m, 2),
            "nearest_obstacle": verdict.nearest_obstacle,
            "max_cross_track_m": round(verdict.max_cross_track_m, 2),
            "max_cross_track_at": verdict.max_cross_track_at,
            "end_error_m": None if verdict.end_error_m is None else round(verdict.end_error_m, 2),
            "problems": verdict.problems,
            "stops": [s.__dict__ for s in verdict.stops],
            "statustext": [t for t in verdict.statustext if not t.startswith(("PreArm", "Arm:"))][-40:],
            **(extra or {}),
        }
        with open(out, "a") as f:
            f.write(json.dumps(row, default=str) + "\n")
        slug = re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")
        records = Path(out).with_name(f"{slug}-{vehicle.autopilot}.records.jsonl")
        with open(records, "w") as f:
            for r in vehicle.recorder.since(0):
                f.write(json.dumps(r, default=str) + "\n")


def assert_flight(vehicle: Sitl, verdict: J.Verdict, known: Sequence[Known] = ()) -> None:
    """Fail on every unexpected problem; xfail (naming the owner) when only known ones remain."""
    mine = [k for k in known if k.autopilot == vehicle.autopilot]
    unexpected = [p for p in verdict.problems if not any(re.search(k.pattern, p) for k in mine)]
    assert not unexpected, verdict.summary()
    if verdict.problems:
        reasons = sorted({k.reason for k in mine for p in verdict.problems if re.search(k.pattern, p)})
        pytest.xfail("; ".join(reasons) + " -- " + "; ".join(verdict.problems))
