"""``mavplan upload`` / ``mavplan check`` and the vehicle's parameters (contract section 10),
as a user runs them: the CLI in its own process, the built-in simulated vehicle (its parameter
store holds each autopilot's SITL defaults and answers in its encoding) over a real UDP socket.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.files import write_mission_file
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.vehicles import AUTOPILOTS, FRAMES

ROOT = Path(__file__).resolve().parent.parent
HOME = HomePosition(473977419, 85455938, 488.0)
NAN = float("nan")


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mavplan.cli", *argv],
        text=True,
        capture_output=True,
        timeout=180,
        cwd=ROOT,
        check=False,
    )


def _at(command: int, north_e7: int, alt_m: float, params=(0, 0, 0, NAN)) -> MissionItem:
    return MissionItem(command, 3, tuple(float(p) for p in params), HOME.lat_e7 + north_e7,
                       HOME.lon_e7, alt_m)  # fmt: skip


def land_stop_file(tmp_path: Path, autopilot: str = "ardupilot", *, release=False, wait_s=0.0):
    """Takeoff, a waypoint, a landing stop (maybe a release and a wait on the ground), takeoff
    again, home: the delivery of issue 19 as a mission file."""
    on_ground = []
    if release:
        on_ground.append(MissionItem(mavlink.MAV_CMD_DO_GRIPPER, 2, (1, 0, 0, 0)))
    if wait_s:
        on_ground.append(MissionItem(mavlink.MAV_CMD_NAV_DELAY, 2, (wait_s, -1, -1, -1)))
    items = (
        _at(22, 0, 20.0),
        _at(16, 900, 20.0),
        _at(21, 1800, 0.0),
        *on_ground,
        _at(22, 1800, 20.0),
        _at(16, 0, 20.0),
        _at(21, 0, 0.0),
    )
    mission = Mission(items, HOME, AUTOPILOTS[autopilot].mav_autopilot, FRAMES["quad"].mav_type)
    path = tmp_path / f"delivery-{autopilot}.plan"
    write_mission_file(mission, path)
    return path


@pytest.fixture
def vehicle(sim_vehicle, free_udp_port):
    def start(autopilot: str = "ardupilot", **kw):
        sim = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot=autopilot, home=HOME, **kw)
        return sim, f"udpin:127.0.0.1:{free_udp_port}"

    return start


def test_upload_refuses_a_land_stop_on_stock_arducopter_with_exit_6_and_sends_nothing(
    tmp_path, vehicle
):
    sim, url = vehicle()
    up = run_cli("upload", str(land_stop_file(tmp_path)), "--connect", url)
    assert up.returncode == 6, up.stderr
    assert "the vehicle is not set up for this mission" in up.stderr
    assert (
        "MIS_OPTIONS: on the vehicle 0, required bits 4 set (item 3 NAV_LAND is followed by a "
        "NAV_TAKEOFF" in up.stderr
    ), up.stderr
    assert "nothing was changed on the vehicle" in up.stderr
    assert len(sim.mission()) <= 1  # ArduPilot's home only: nothing was sent
    assert sim.parameter("MIS_OPTIONS") == 0.0


def test_upload_json_refusal_carries_the_unmet_parameters(tmp_path, vehicle):
    _, url = vehicle()
    up = run_cli("upload", str(land_stop_file(tmp_path)), "--connect", url, "--json")
    assert up.returncode == 6
    out = json.loads(up.stdout)
    assert (out["status"], out["exit_status"]) == ("not_set_up", 6)
    (row,) = [r for r in out["unmet"] if r["param"] == "MIS_OPTIONS"]
    assert (row["found"], row["required"]) == (0.0, "bits 4 set")
    assert out["changed"] == []


def test_set_params_sets_mis_options_prints_old_to_new_then_uploads(tmp_path, vehicle):
    sim, url = vehicle()
    up = run_cli("upload", str(land_stop_file(tmp_path)), "--connect", url, "--set-params")
    assert up.returncode == 0, up.stderr
    assert "set MIS_OPTIONS 0 -> 4 (the vehicle confirmed it)" in up.stdout
    assert "vehicle parameters: " in up.stdout and "as the mission needs" in up.stdout
    assert sim.parameter("MIS_OPTIONS") == 4.0
    assert len(sim.mission()) == 6 + 1  # home at seq 0
    again = run_cli("upload", str(land_stop_file(tmp_path)), "--connect", url, "--json")
    assert again.returncode == 0, again.stderr
    setup = json.loads(again.stdout)["vehicle_setup"]
    assert setup["changed"] == [] and all(c["status"] != "FAIL" for c in setup["checks"])


def test_ignore_params_warns_and_uploads(tmp_path, vehicle):
    sim, url = vehicle()
    up = run_cli("upload", str(land_stop_file(tmp_path)), "--connect", url, "--ignore-params")
    assert up.returncode == 0, up.stderr
    assert "--ignore-params: MIS_OPTIONS: on the vehicle 0, required bits 4 set" in up.stderr
    assert sim.parameter("MIS_OPTIONS") == 0.0 and len(sim.mission()) == 7


def test_a_gripper_needs_a_reboot_refused_without_reboot_and_nothing_is_set(tmp_path, vehicle):
    sim, url = vehicle(parameters={"SERVO9_FUNCTION": 28})
    path = land_stop_file(tmp_path, release=True)
    up = run_cli("upload", str(path), "--connect", url, "--set-params")
    assert up.returncode == 6, up.stderr
    assert "GRIP_ENABLE, GRIP_TYPE take effect only after the vehicle reboots" in up.stderr
    assert "run again with --reboot" in up.stderr
    assert "nothing was changed on the vehicle" in up.stderr
    assert (sim.parameter("MIS_OPTIONS"), sim.parameter("GRIP_ENABLE")) == (0.0, 0.0)
    assert len(sim.mission()) <= 1


def test_set_params_with_reboot_reboots_the_vehicle_reads_again_and_uploads(tmp_path, vehicle):
    sim, url = vehicle(parameters={"SERVO9_FUNCTION": 28})
    path = land_stop_file(tmp_path, release=True)
    up = run_cli("upload", str(path), "--connect", url, "--set-params", "--reboot", "--json")
    assert up.returncode == 0, up.stderr
    setup = json.loads(up.stdout)["vehicle_setup"]
    assert setup["rebooted"] is True
    changed = {c["param"]: (c["old"], c["new"]) for c in setup["changed"]}
    assert changed["MIS_OPTIONS"] == (0.0, 4.0) and changed["GRIP_ENABLE"] == (0.0, 1.0)
    assert (sim.parameter("GRIP_ENABLE"), sim.parameter("GRIP_TYPE")) == (1.0, 1.0)
    assert all(c["status"] == "ok" for c in setup["checks"])


def test_a_value_its_type_cannot_hold_is_refused_before_anything_is_set(tmp_path, vehicle):
    # 200 s on the ground after the landing: DISARM_DELAY (an int8, seconds) would have to be
    # at least 215; it holds at most 127. Nothing is set, not even MIS_OPTIONS.
    sim, url = vehicle()
    path = land_stop_file(tmp_path, wait_s=200)
    up = run_cli("upload", str(path), "--connect", url, "--set-params")
    assert up.returncode == 6, up.stderr
    assert "DISARM_DELAY is an integer in [-128, 127], not 215" in up.stderr
    assert "nothing was changed on the vehicle" in up.stderr
    assert sim.parameter("MIS_OPTIONS") == 0.0


def test_a_vehicle_that_echoes_another_value_stops_the_set_up_naming_what_was_changed(
    tmp_path, vehicle
):
    sim, url = vehicle(parameters={"SERVO9_FUNCTION": 28})
    store = sim._params  # a vehicle that keeps DISARM_DELAY at 10 whatever it is sent
    original = store._received_value
    store._received_value = lambda name, raw: 10.0 if name == "DISARM_DELAY" else original(
        name, raw
    )
    path = land_stop_file(tmp_path, wait_s=20)
    up = run_cli("upload", str(path), "--connect", url, "--set-params")
    assert up.returncode == 6, up.stderr
    assert "set DISARM_DELAY to 35, but the vehicle answers DISARM_DELAY = 10" in up.stderr
    assert "already changed on the vehicle: MIS_OPTIONS 0 -> 4" in up.stderr
    assert "nothing was uploaded" in up.stderr
    assert len(sim.mission()) <= 1


def test_reboot_without_set_params_is_a_command_line_error(tmp_path, vehicle):
    _, url = vehicle()
    up = run_cli("upload", str(land_stop_file(tmp_path)), "--connect", url, "--reboot")
    assert up.returncode == 2 and "--reboot reboots after --set-params" in up.stderr


def test_check_lists_each_row_and_exits_5_then_0_once_set_up_and_uploaded(tmp_path, vehicle):
    sim, url = vehicle()
    path = str(land_stop_file(tmp_path))
    before = run_cli("check", path, "--connect", url, "--json")
    assert before.returncode == 5, before.stderr  # nothing on board yet (and MIS_OPTIONS 0)
    rows = {r["check"]: r for r in json.loads(before.stdout)["checks"]}
    assert set(rows["parameter MIS_OPTIONS"]) == {"check", "status", "expected", "found", "why"}
    assert rows["parameter MIS_OPTIONS"]["status"] == "FAIL"
    assert rows["mission on board"]["status"] == "FAIL"
    assert rows["home"]["status"] == "ok" and rows["armed"]["status"] == "ok"
    assert rows["GPS"]["status"] == "unknown"  # the built-in vehicle sends no GPS_RAW_INT
    up = run_cli("upload", path, "--connect", url, "--set-params")
    assert up.returncode == 0, up.stderr
    after = run_cli("check", path, "--connect", url)
    assert after.returncode == 0, after.stdout + after.stderr
    assert "ok      parameter MIS_OPTIONS: expected bits 4 set, found 4" in after.stdout
    assert "ok      mission on board: expected the file's 7 mission items, found 7 items" in (
        after.stdout
    )


def test_check_exits_6_when_only_a_parameter_fails(tmp_path, vehicle):
    sim, url = vehicle()
    path = str(land_stop_file(tmp_path))
    assert run_cli("upload", path, "--connect", url, "--ignore-params").returncode == 0
    done = run_cli("check", path, "--connect", url)
    assert done.returncode == 6, done.stdout + done.stderr
    assert "FAIL    parameter MIS_OPTIONS: expected bits 4 set, found 0" in done.stdout


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_link_lists_every_parameter_of_the_built_in_vehicle_at_its_table_default(
    vehicle, autopilot
):
    from mavplan.dialects import dialect_for, f32
    from mavplan.link import connect

    sim, url = vehicle(autopilot)
    with connect(url, heartbeat_timeout_s=5.0) as link:
        listed = link.list_parameters()
        assert link.read_parameter("RTL_ALT" if autopilot == "ardupilot" else "RTL_RETURN_ALT")
    for name, spec in dialect_for(autopilot).parameters.items():
        assert (listed[name].value, listed[name].param_type) == (f32(spec.default), spec.param_type)
