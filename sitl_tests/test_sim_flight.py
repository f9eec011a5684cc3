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

from sitl_tests.sim_harness import start_sim, start_sim_process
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


def upload(v, tmp_path: Path, text: str = SCENARIO) -> None:
    scenario = tmp_path / "delivery.yaml"
    scenario.write_text(text)
    args = ["upload", str(scenario), "--connect", v.product_url]
    help_text = run_cli("upload", "--help").stdout
    if "--ignore-params" in help_text:
        args.append("--ignore-params")  # the tests choose the vehicle's set-up themselves
    done = run_cli(*args)
    assert done.returncode == 0, done.stderr


def fly(v, tmp_path: Path, timeout_s: float = 240.0, text: str = SCENARIO) -> list[dict]:
    upload(v, tmp_path, text)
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

    def where_at(t):
        return min(positions, key=lambda p: abs(p["_t"] - t))

    stop_done = [
        r
        for r in records
        if r["mavpackettype"] == "STATUSTEXT"
        and str(r["text"]).startswith("Reached command #")
        and dist_m(ne_m(where_at(r["_t"])), STOP1_NE_M) < 2.0
    ]
    assert stop_done and stop_done[0]["_t"] <= at
    where = where_at(at)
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


FAR_SCENARIO = """\
name: sim-vs-sitl-fence
vehicle: {frame: quad, autopilot: ardupilot}
origin: {lat: -35.363261, lon: 149.16523, alt: 584.09}
start: {position: [0, 0, 0]}
goal: {position: [0, 220, 0]}
bounds: {min: [-20, -20, 0], max: [20, 240, 40]}
clearance: 3
obstacles: []
mission: {takeoff_altitude: 20, end: land}
"""


def test_an_enabled_circle_fence_turns_a_far_leg_into_a_return_at_fence_radius(
    vehicle, tmp_path
):
    """FENCE_ENABLE 1 with the stock FENCE_TYPE 7 and the SITL's FENCE_RADIUS 150: the copter
    switches to RTL about 150 m from home, flies back and lands there."""
    v = vehicle({"FENCE_ENABLE": 1})
    records = fly(v, tmp_path, timeout_s=300.0, text=FAR_SCENARIO)
    beats = [r for r in records if r["mavpackettype"] == "HEARTBEAT" and r["_src"][1] == 1]
    rtl = [b for b in beats if b["custom_mode"] == 6]
    assert rtl, sorted({b["custom_mode"] for b in beats})
    positions = [r for r in records if r["mavpackettype"] == "GLOBAL_POSITION_INT"]
    at_switch = min(positions, key=lambda p: abs(p["_t"] - rtl[0]["_t"]))
    farthest = max(math.hypot(*ne_m(p)) for p in positions)
    print(f"RTL at {math.hypot(*ne_m(at_switch)):.1f} m, farthest {farthest:.1f} m")
    assert 140 < math.hypot(*ne_m(at_switch)) < 175
    assert farthest < 185
    assert math.hypot(*ne_m(positions[-1])) < 3.0 and positions[-1]["relative_alt"] < 1000


PX4_SCENARIO = SCENARIO.replace("autopilot: ardupilot", "autopilot: px4").replace(
    "  - {position: [40, 40, 0], land: true}\n", "  - {position: [40, 40, 10]}\n"
)


@pytest.fixture(
    params=["sim", pytest.param("sitl", marks=[pytest.mark.sitl, pytest.mark.slow])]
)
def px4_vehicle(request, start_sitl, tmp_path):
    started = []

    def start(params: dict[str, float]):
        if request.param == "sim":
            v = start_sim("px4", HOME, speedup=4.0, params=params, workdir=tmp_path)
            started.append(v)
            return v
        return start_sitl("px4", HOME, speedup=4.0, params=params)

    yield start
    for v in started:
        v.stop()


def test_px4_holds_at_a_do_gripper_for_mis_pd_to_and_takes_the_stop_heading(
    px4_vehicle, tmp_path
):
    v = px4_vehicle({})
    records = fly(v, tmp_path, timeout_s=300.0, text=PX4_SCENARIO)
    positions = [r for r in records if r["mavpackettype"] == "GLOBAL_POSITION_INT"]

    def first_reached(seq):
        hit = next(r for r in records if r["mavpackettype"] == "MISSION_ITEM_REACHED" and r["seq"] == seq)
        return min(positions, key=lambda p: abs(p["_t"] - hit["_t"]))

    items = v_items(tmp_path)
    stop = next(i for i, it in enumerate(items) if it.command == 16 and it.params[0] > 0)
    gripper = next(i for i, it in enumerate(items) if it.command == 211)
    at_stop, after = first_reached(stop), first_reached(gripper)
    assert dist_m(ne_m(at_stop), STOP1_NE_M) < 2.0
    assert abs((at_stop["hdg"] / 100 - 90 + 180) % 360 - 180) < 15
    waited_s = (after["time_boot_ms"] - at_stop["time_boot_ms"]) / 1000
    print(f"waited {waited_s:.1f} s at the DO_GRIPPER")
    assert waited_s >= 4.5  # MIS_PD_TO 5 s (vehicle time)
    assert dist_m(ne_m(after), STOP1_NE_M) < 2.0  # held at the stop meanwhile
    assert dist_m(ne_m(positions[-1]), GOAL_NE_M) < 3.0


def v_items(tmp_path: Path):
    """The items ``mavplan upload`` sent (planned again into a .plan, read back)."""
    from mavplan.mission.files import read_mission_file

    done = run_cli("plan", str(tmp_path / "delivery.yaml"), "-o", str(tmp_path), "--formats", "plan")
    assert done.returncode == 0, done.stderr
    (plan,) = tmp_path.glob("*.plan")
    return list(read_mission_file(plan).items)


def test_mavplan_sim_with_param_mis_options_4_flies_the_delivery_to_its_end(tmp_path):
    """The command a user runs: ``mavplan sim --param MIS_OPTIONS=4 --speedup 5``, a
    ``mavplan upload``, then arm and start from a pymavlink ground station."""
    v = start_sim_process("ardupilot", HOME, "--param", "MIS_OPTIONS=4", workdir=tmp_path)
    try:
        records = fly(v, tmp_path)
        texts = [str(r["text"]) for r in records if r["mavpackettype"] == "STATUSTEXT"]
        first_land = land_seq(records)
        assert f"Mission: {first_land + 1} Takeoff" in texts
        last = [r for r in records if r["mavpackettype"] == "GLOBAL_POSITION_INT"][-1]
        assert dist_m(ne_m(last), GOAL_NE_M) < 3.0
    finally:
        v.stop()
    _, err = v.process.communicate(timeout=30)
    assert v.process.returncode == 0, err
    assert "its parameters: MIS_OPTIONS 4" in err
