"""The built-in vehicle flies a mavplan mission as the real ArduCopter does: the same test,
the same assertions, against ``mavplan sim``'s vehicle and against ArduCopter SITL.

Each test plans and uploads a small delivery with ``mavplan upload`` (a stop with a hold, a
heading and a release, then a ``land: true`` stop on the ground, then the goal), arms and
starts it over the harness's own link, and judges what the vehicle reports: STATUSTEXT,
MISSION_ITEM_REACHED, HEARTBEAT armed flag, GLOBAL_POSITION_INT, SERVO_OUTPUT_RAW.

Where the two disagree, the sim is wrong: the SITL runs (``sitl`` + ``slow``) skip without
``MAVPLAN_ARDUCOPTER_SITL``; the sim runs always run.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sitl_tests.sim_harness import start_sim
from sitl_tests.sitl import Home, run_cli

HOME = Home(-35.363261, 149.16523, 584.09, 0.0)

SCENARIO = """\
name: sim-vs-sitl
vehicle: {frame: quad, autopilot: ardupilot}
origin: {lat: -35.363261, lon: 149.16523, alt: 584.09}
start: {position: [0, 0, 0]}
stops:
  - {position: [0, 40, 10], hold: 2, heading: 90, action: release}
  - {position: [40, 40, 0], land: true}
goal: {position: [0, 5, 0]}
bounds: {min: [-20, -20, 0], max: [80, 80, 40]}
clearance: 3
obstacles: []
mission: {takeoff_altitude: 10, end: land}
"""
STOP1_NE_M = (40.0, 0.0)
STOP2_NE_M = (40.0, 40.0)
GOAL_NE_M = (5.0, 0.0)
#: The gripper on output 9, as the SITL README says (GRIP_TYPE 1 servo, SERVO9_FUNCTION 28).
GRIPPER = {"GRIP_ENABLE": 1, "GRIP_TYPE": 1, "SERVO9_FUNCTION": 28}
GRIP_RELEASE_PWM = 1100
SPEEDUP = 5.0


@pytest.fixture(
    params=[
        "sim",
        pytest.param("sitl", marks=[pytest.mark.sitl, pytest.mark.slow]),
    ]
)
def vehicle(request, start_sitl, tmp_path):
    """Factory: ``vehicle(params)`` -> a started harness (sim or ArduCopter SITL) with those
    start parameters (SITL: a ``--defaults`` file, so no reboot is needed)."""
    started = []

    def start(params: dict[str, float]):
        if request.param == "sim":
            v = start_sim("ardupilot", HOME, speedup=SPEEDUP, params=params, workdir=tmp_path)
            started.append(v)
            return v
        return start_sitl("ardupilot", HOME, speedup=SPEEDUP, defaults=params)

    yield start
    for v in started:
        v.stop()


def ne_m(record) -> tuple[float, float]:
    """A GLOBAL_POSITION_INT's north, east metres from HOME."""
    north = math.radians(record["lat"] * 1e-7 - HOME.lat_deg) * 6378137.0
    east = (
        math.radians(record["lon"] * 1e-7 - HOME.lon_deg)
        * 6378137.0
        * math.cos(math.radians(HOME.lat_deg))
    )
    return north, east


def dist_m(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def upload(v, tmp_path: Path) -> None:
    scenario = tmp_path / "delivery.yaml"
    scenario.write_text(SCENARIO)
    args = ["upload", str(scenario), "--connect", v.product_url]
    help_text = run_cli("upload", "--help").stdout
    if "--ignore-params" in help_text:
        args.append("--ignore-params")  # the tests choose the vehicle's set-up themselves
    done = run_cli(*args)
    assert done.returncode == 0, done.stderr


def fly(v, tmp_path: Path, timeout_s: float = 240.0) -> list[dict]:
    upload(v, tmp_path)
    mark = v.start_mission()
    v.wait_disarmed(timeout_s, since=mark)
    return v.recorder.since(mark)


def land_seq(records) -> int:
    texts = [str(r["text"]) for r in records if r["mavpackettype"] == "STATUSTEXT"]
    lands = [int(t.split()[1]) for t in texts if t.startswith("Mission: ") and t.endswith(" Land")]
    assert lands, texts
    return lands[0]


def test_a_stock_arducopter_lands_on_the_land_stop_disarms_and_the_mission_is_over(
    vehicle, tmp_path
):
    v = vehicle({})
    records = fly(v, tmp_path)
    texts = [str(r["text"]) for r in records if r["mavpackettype"] == "STATUSTEXT"]
    first_land = land_seq(records)
    assert "Disarming motors" in texts
    # Disarmed on the land stop, on the ground: the rest of the delivery never flies.
    last = [r for r in records if r["mavpackettype"] == "GLOBAL_POSITION_INT"][-1]
    assert dist_m(ne_m(last), STOP2_NE_M) < 3.0
    assert last["relative_alt"] < 1000
    reached = [r["seq"] for r in records if r["mavpackettype"] == "MISSION_ITEM_REACHED"]
    assert not [s for s in reached if s > first_land], reached
    assert not [t for t in texts if t.startswith("Mission: ") and int(t.split()[1]) > first_land]
    # The gripper is not enabled: "Gripper Released" is said, the output never moves.
    assert "Gripper Released" in texts
    servo9 = {r["servo9_raw"] for r in records if r["mavpackettype"] == "SERVO_OUTPUT_RAW"}
    assert len(servo9) <= 1, servo9


def test_with_mis_options_4_and_a_gripper_it_lands_takes_off_again_and_releases_after_the_stop(
    vehicle, tmp_path
):
    v = vehicle({"MIS_OPTIONS": 4, **GRIPPER})
    records = fly(v, tmp_path, timeout_s=300.0)
    texts = [str(r["text"]) for r in records if r["mavpackettype"] == "STATUSTEXT"]
    first_land = land_seq(records)
    positions = [r for r in records if r["mavpackettype"] == "GLOBAL_POSITION_INT"]
    # It touched down on the land stop and flew on to land at the goal.
    on_stop = [p for p in positions if dist_m(ne_m(p), STOP2_NE_M) < 3 and p["relative_alt"] < 500]
    assert on_stop, "never on the ground at the land stop"
    assert any(t == f"Mission: {first_land + 2} Takeoff" or t.endswith(" Takeoff") for t in texts)
    assert dist_m(ne_m(positions[-1]), GOAL_NE_M) < 3.0
    assert positions[-1]["relative_alt"] < 1000
    assert texts.count("Disarming motors") == 1
    # The release: the output goes to GRIP_RELEASE once, after the stop's waypoint completed.
    servo = [r for r in records if r["mavpackettype"] == "SERVO_OUTPUT_RAW"]
    released = [r for r in servo if r["servo9_raw"] == GRIP_RELEASE_PWM]
    assert released, sorted({r["servo9_raw"] for r in servo})
    at = released[0]["_t"]
    stop_done = [
        r for r in records if r["mavpackettype"] == "STATUSTEXT" and str(r["text"]) == "Reached command #3"
    ]
    assert stop_done and stop_done[0]["_t"] <= at
    where = min(positions, key=lambda p: abs(p["_t"] - at))
    print(f"released {dist_m(ne_m(where), STOP1_NE_M):.1f} m from the stop")


def test_a_gripper_enabled_over_the_link_works_only_after_a_reboot_of_the_built_in_vehicle(
    tmp_path,
):
    """GRIP_ENABLE takes effect only after MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: the vehicle goes
    silent, comes back with its heartbeat and home, and then the release moves the output."""
    v = start_sim("ardupilot", HOME, speedup=SPEEDUP, params={"MIS_OPTIONS": 4}, workdir=tmp_path)
    try:
        for name, value in GRIPPER.items():
            mark = v.recorder.mark()
            v.send("param_set", 1, 1, name.encode(), float(value), 9)  # type ignored (C cast)
            echo = v.recorder.wait(
                lambda r, n=name: r["mavpackettype"] == "PARAM_VALUE" and r["param_id"] == n,
                5.0,
                since=mark,
                what=f"the echo of {name}",
            )
            assert echo["param_value"] == value and echo["param_index"] == 65535
        assert v.vehicle.flight.servo_outputs()[8] == 0  # not yet: set, not booted with
        mark = v.recorder.mark()
        v.command(246, 1)  # MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: reboot the autopilot
        ack = v.recorder.wait(lambda r: r["mavpackettype"] == "COMMAND_ACK", 5.0, since=mark)
        after = v.recorder.wait(lambda r: r["_t"] > ack["_t"], 10.0, since=mark)
        # Silent for the reboot (a slow machine only makes the pause longer).
        pause_s = v.vehicle.flight.rules.reboot_pause_s / SPEEDUP
        assert after["_t"] - ack["_t"] >= 0.9 * pause_s
        assert after["mavpackettype"] == "HEARTBEAT" and not after["base_mode"] & 128
        assert v.command(410, timeout_s=5.0) == 0  # MAV_CMD_GET_HOME_POSITION answers again
        records = fly(v, tmp_path)
        servo = {r["servo9_raw"] for r in records if r["mavpackettype"] == "SERVO_OUTPUT_RAW"}
        assert GRIP_RELEASE_PWM in servo
    finally:
        v.stop()
