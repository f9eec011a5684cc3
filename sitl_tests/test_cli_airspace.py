"""``mavplan upload`` / ``download`` with a mission's fence and rally points, as a user runs them.

Each command is its own process (``python -m mavplan.cli``) over real UDP sockets; the vehicle is
a :class:`~mavplan.sim.SimVehicle` in the test process, so its stores and parameters can be
looked at afterwards.
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.airspace import Airspace
from mavplan.mission.files import read_mission_file, write_mission_file
from mavplan.mission.items import MissionItem

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_airspace_link import HOME, big_fence, scene_airspace, scene_mission  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "mavplan.cli"]
FENCE, RALLY = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, *argv], text=True, capture_output=True, timeout=120, cwd=ROOT, check=False
    )


def plan_file(tmp_path: Path, autopilot: str, airspace: Airspace | None = None) -> Path:
    path = tmp_path / f"scene-{autopilot}.plan"
    write_mission_file(scene_mission(autopilot, airspace), path)
    return path


@pytest.fixture
def vehicle(sim_vehicle, free_udp_port):
    def start(autopilot: str, **kw):
        sim = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot=autopilot, home=HOME, **kw)
        return sim, f"udpin:127.0.0.1:{free_udp_port}"

    return start


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_upload_lists_each_part_and_download_writes_the_same_airspace(tmp_path, vehicle, autopilot):
    sim, url = vehicle(autopilot)
    # Stock ArduCopter does not act on the fence (FENCE_ENABLE 0): warned, uploaded anyway.
    up = run_cli(
        "upload", str(plan_file(tmp_path, autopilot)), "--connect", url, "--ignore-params"
    )
    assert up.returncode == 0, up.stderr
    assert (
        f"uploaded the mission, fence and rally points to {url} and read them back: identical"
        in up.stdout
    )
    lines = up.stdout.splitlines()
    for part, items in (("mission", 9 + (autopilot == "ardupilot")), ("fence", 8), ("rally", 2)):
        (line,) = [ln for ln in lines if ln.split()[:1] == [part]]
        assert f"{items} items" in line and "upload " in line and "read-back " in line
    assert len(sim.mission(FENCE)) == 8 and len(sim.mission(RALLY)) == 2

    back = tmp_path / "back.plan"
    down = run_cli("download", "--connect", url, "-o", str(back))
    assert down.returncode == 0, down.stderr
    assert "8 fence items and 2 rally points" in down.stdout
    assert read_mission_file(back).airspace == scene_airspace()

    wpl = tmp_path / "back.waypoints"
    down = run_cli("download", "--connect", url, "-o", str(wpl), "--json")
    assert down.returncode == 0, down.stderr
    summary = json.loads(down.stdout)
    assert (summary["fence_items"], summary["rally_points"], summary["airspace_written"]) == (
        8,
        2,
        False,
    )
    assert "were not written: a .waypoints file cannot hold them" in down.stderr
    assert len(read_mission_file(wpl).items) == 9


def test_upload_json_has_the_parts(tmp_path, vehicle):
    _, url = vehicle("px4")
    up = run_cli("upload", str(plan_file(tmp_path, "px4")), "--connect", url, "--json")
    assert up.returncode == 0, up.stderr
    summary = json.loads(up.stdout)
    assert [p["part"] for p in summary["parts"]] == ["mission", "fence", "rally"]
    assert [p["items"] for p in summary["parts"]] == [9, 8, 2]
    assert all(p["verified"] and p["upload_time_s"] >= 0 for p in summary["parts"])
    assert summary["left_alone"] == [] and summary["fence"]["active"] is True
    assert summary["fence"]["parameters"] == {"GF_ACTION": 2.0}


def test_only_fence_sends_the_fence_and_says_the_rest_was_left(tmp_path, vehicle):
    sim, url = vehicle("ardupilot")
    up = run_cli(
        "upload",
        str(plan_file(tmp_path, "ardupilot")),
        "--connect",
        url,
        "--only",
        "fence",
        "--ignore-params",
    )
    assert up.returncode == 0, up.stderr
    assert "uploaded the fence to" in up.stdout
    assert "the vehicle's mission and rally points were left as they are (--only fence)" in (
        up.stdout
    )
    assert len(sim.mission(FENCE)) == 8 and sim.mission(RALLY) == [] and len(sim.mission()) == 1


def test_a_mission_without_airspace_says_fence_and_rally_were_left(tmp_path, vehicle):
    _, url = vehicle("px4")
    up = run_cli("upload", str(plan_file(tmp_path, "px4", Airspace())), "--connect", url)
    assert up.returncode == 0, up.stderr
    assert "uploaded the mission to" in up.stdout
    assert (
        "the vehicle's fence and rally points were left as they are (the file has no fence or "
        "rally points)" in up.stdout
    )


def test_a_refused_fence_exits_5_naming_the_part_and_the_mission_already_on_board(
    tmp_path, vehicle
):
    sim, url = vehicle("px4")
    airspace = replace(big_fence(80), rally_points=scene_airspace().rally_points)
    up = run_cli("upload", str(plan_file(tmp_path, "px4", airspace)), "--connect", url)
    assert up.returncode == 5, up.stderr
    assert "the fence upload failed" in up.stderr and "MAV_MISSION_NO_SPACE" in up.stderr
    assert "mission: sent and verified (9 items)" in up.stderr
    assert "rally: not sent, its previous rally points kept" in up.stderr
    assert len(sim.mission()) == 9 and sim.mission(FENCE) == []


def test_ardupilot_fence_not_enabled_is_said_and_enable_fence_sets_it(tmp_path, vehicle):
    sim, url = vehicle("ardupilot", parameters={"FENCE_TYPE": 3})
    path = str(plan_file(tmp_path, "ardupilot"))
    # Contract section 10: the parameters are read first; not as required, nothing is sent.
    up = run_cli("upload", path, "--connect", url)
    assert up.returncode == 6, up.stderr
    assert "FENCE_ENABLE: on the vehicle 0, required = 1" in up.stderr
    assert "FENCE_TYPE: on the vehicle 3, required bits 4 set" in up.stderr
    assert len(sim.mission()) == 1 and sim.mission(FENCE) == []  # only ArduPilot's home
    up = run_cli("upload", path, "--connect", url, "--ignore-params")
    assert up.returncode == 0, up.stderr
    assert "fence: uploaded but not enabled (FENCE_ENABLE 0)" in up.stdout
    assert "FENCE_TYPE 3 has no polygon bit (4)" in up.stdout
    assert (sim.parameter("FENCE_ENABLE"), sim.parameter("FENCE_TYPE")) == (0.0, 3.0)
    # --enable-fence sets the switches after the fence upload; --set-params the circle's
    # radius (stock 150 m, the fence reaches 1932 m) before it.
    up = run_cli("upload", path, "--connect", url, "--enable-fence", "--set-params")
    assert up.returncode == 0, up.stderr
    assert "set FENCE_RADIUS 150 -> 1940 (the vehicle confirmed it)" in up.stdout
    assert "fence: set FENCE_ENABLE 0 -> 1 (the vehicle confirmed it)" in up.stdout
    assert "fence: set FENCE_TYPE 3 -> 7 (the vehicle confirmed it)" in up.stdout
    assert "fence: the vehicle will act on it (FENCE_ENABLE 1, FENCE_TYPE 7)" in up.stdout
    assert (sim.parameter("FENCE_ENABLE"), sim.parameter("FENCE_TYPE")) == (1.0, 7.0)


def test_px4_gf_action_0_is_said_and_enable_fence_sets_hold(tmp_path, vehicle):
    sim, url = vehicle("px4", parameters={"GF_ACTION": 0})
    path = str(plan_file(tmp_path, "px4"))
    up = run_cli("upload", path, "--connect", url)
    assert up.returncode == 6 and "GF_ACTION: on the vehicle 0" in up.stderr, up.stderr
    up = run_cli("upload", path, "--connect", url, "--ignore-params")
    assert "PX4 will not act on a breach" in up.stdout, up.stderr
    up = run_cli("upload", path, "--connect", url, "--enable-fence")
    assert up.returncode == 0, up.stderr
    assert "fence: set GF_ACTION 0 -> 2 (the vehicle confirmed it)" in up.stdout
    assert sim.parameter("GF_ACTION") == 2.0


def test_enable_fence_without_a_fence_is_refused_with_exit_2(tmp_path, vehicle):
    _, url = vehicle("px4")
    up = run_cli(
        "upload", str(plan_file(tmp_path, "px4", Airspace())), "--connect", url, "--enable-fence"
    )
    assert up.returncode == 2 and "--enable-fence needs a fence" in up.stderr


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_upload_sim_takes_the_three_parts(tmp_path, autopilot):
    up = run_cli(
        "upload", str(plan_file(tmp_path, autopilot)), "--sim", "--json", "--set-params"
    )
    assert up.returncode == 0, up.stderr
    summary = json.loads(up.stdout)
    assert [(p["part"], p["verified"]) for p in summary["parts"]] == [
        ("mission", True),
        ("fence", True),
        ("rally", True),
    ]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_hospital_scene_plans_and_uploads_mission_fence_and_rally_verified(tmp_path, autopilot):
    """Issue 9's end-to-end case: two no-fly zones, a margin and two rally points, planned and
    uploaded as three verified parts to the simulated vehicle of either autopilot."""
    text = (ROOT / "missions" / "hospital-nofly.yaml").read_text()
    scene = tmp_path / "hospital.yaml"
    scene.write_text(text.replace("autopilot: ardupilot", f"autopilot: {autopilot}"))
    up = run_cli("upload", str(scene), "--sim", "--json", "--ignore-params")
    assert up.returncode == 0, up.stderr
    summary = json.loads(up.stdout)
    assert [(p["part"], p["verified"]) for p in summary["parts"]] == [
        ("mission", True),
        ("fence", True),
        ("rally", True),
    ]
    # inclusion polygon (4) + school (4) + helipad circle (1); two rally points
    assert [p["items"] for p in summary["parts"]][1:] == [9, 2]
    assert summary["fence"]["active"] is (autopilot == "px4")  # ArduCopter: FENCE_ENABLE 0


def test_upload_lists_what_each_held_item_means_and_the_fence_zones_and_rally_points(
    tmp_path, vehicle
):
    """Items that are no positions read as what they do, never as a waypoint at 0, 0."""
    sim, url = vehicle("ardupilot")
    base = scene_mission("ardupilot")
    actions = (
        MissionItem(178, 2, (1, 10, -1, 0)),  # DO_CHANGE_SPEED 10 m/s ground speed
        MissionItem(115, 2, (45, 0, 0, 0)),  # CONDITION_YAW to 45 deg, absolute
        MissionItem(93, 2, (5, -1, -1, -1)),  # NAV_DELAY 5 s
        MissionItem(211, 2, (1, 0, 0, 0)),  # DO_GRIPPER 1 release
    )
    items = (base.items[0], *actions, *base.items[1:])
    path = tmp_path / "actions.plan"
    write_mission_file(replace(base, items=items), path)
    up = run_cli("upload", str(path), "--connect", url, "--ignore-params")
    assert up.returncode == 0, up.stderr
    listing = up.stdout.split("the vehicle now holds", 1)[1]
    assert "0.0000000" not in listing
    rows = {ln.split()[0]: ln.split(None, 2)[1:] for ln in listing.splitlines()[1:15]}
    assert rows["0"][1].endswith("(home, AMSL)")  # ArduPilot's seq 0
    assert rows["2"] == ["DO_CHANGE_SPEED", "speed 10 m/s"]
    assert rows["3"] == ["CONDITION_YAW", "heading 45 deg"]
    assert rows["4"] == ["NAV_DELAY", "wait 5 s"]
    assert rows["5"] == ["DO_GRIPPER", "gripper 1 release"]
    assert rows["6"][0] == "NAV_WAYPOINT" and rows["6"][1].startswith("47.39")
    assert "the vehicle now holds 8 fence items:" in up.stdout
    fence = up.stdout.split("the vehicle now holds 8 fence items:\n", 1)[1].splitlines()
    assert fence[0].startswith("  inclusion polygon, 4 vertices, lat 47.39")
    assert fence[1].startswith("  exclusion polygon, 3 vertices")
    assert fence[2].startswith("  exclusion circle r 150.0 m at 47.40")
    assert fence[3] == "the vehicle now holds 2 rally points:"
    assert fence[4].startswith("  point 0: 47.39") and fence[4].endswith(" 30.00")
    assert fence[5].startswith("  point 1: ") and fence[5].endswith(" 45.00")
    assert len(sim.mission()) == 14

    up = run_cli("upload", str(path), "--connect", url, "--json", "--ignore-params")
    held = json.loads(up.stdout)["vehicle_holds"]
    assert [row["position"] for row in held][:7] == [True, True] + [False] * 4 + [True]
    assert held[2]["summary"] == "speed 10 m/s" and held[2]["params"][1] == 10

    # download lists the same, in the same words.
    down = run_cli("download", "--connect", url, "-o", str(tmp_path / "back.plan"))
    assert down.returncode == 0, down.stderr
    listing = down.stdout.split("the vehicle holds 14 mission items:\n", 1)[1]
    assert "0.0000000" not in listing
    assert "     3 CONDITION_YAW          heading 45 deg\n" in listing
    assert "the vehicle holds 8 fence items:\n  inclusion polygon, 4 vertices" in listing
    assert "the vehicle holds 2 rally points:\n  point 0: 47.39" in listing
    down = run_cli("download", "--connect", url, "-o", str(tmp_path / "back.plan"), "--json")
    assert json.loads(down.stdout)["vehicle_holds"] == held


# ------------------------------------------------------------------ mavplan sim's vehicle kinds


@contextlib.contextmanager
def sim_process(port: int, *flags: str):
    """``mavplan sim`` in its own process, standing at the scene's home; Ctrl-C at the end."""
    home = f"{HOME.lat_deg},{HOME.lon_deg},{HOME.alt_amsl_m}"
    process = subprocess.Popen(
        [*CLI, "sim", "--connect", f"udpout:127.0.0.1:{port}", "--home", home, *flags],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    err: list[str] = []
    try:
        yield err
    finally:
        process.send_signal(signal.SIGINT)
        _, text = process.communicate(timeout=60)
        err.append(text)
    assert process.returncode == 0, text


def test_sim_param_starts_the_vehicle_with_its_fence_enabled(tmp_path, free_udp_port):
    url = f"udpin:127.0.0.1:{free_udp_port}"
    flags = ("--autopilot", "ardupilot", "--param", "FENCE_ENABLE=1", "--param", "FENCE_TYPE=4")
    with sim_process(free_udp_port, *flags) as err:
        up = run_cli(
            "upload", str(plan_file(tmp_path, "ardupilot")), "--connect", url, "--ignore-params"
        )
    assert up.returncode == 0, up.stderr
    assert "fence: the vehicle will act on it (FENCE_ENABLE 1, FENCE_TYPE 4)" in up.stdout
    assert "its parameters: FENCE_ENABLE 1, FENCE_TYPE 4" in err[0]


@pytest.mark.parametrize(
    ("flags", "problem"),
    [
        (("--param", "FENCE_ENABLE=1"), "FENCE_ENABLE=1: px4 simulates no parameter 'FENCE_ENABLE'"),
        (("--autopilot", "ardupilot", "--param", "FENCE_TYPE=300"), "FENCE_TYPE=300: FENCE_TYPE "
         "is an integer in [-128, 127], not 300"),
        (("--param", "GF_ACTION=1", "--param", "GF_ACTION=2"), "GF_ACTION=2: given twice"),
        (("--param", "GF_ACTION"), "'GF_ACTION': expected NAME=VALUE"),
    ],
)  # fmt: skip
def test_sim_refuses_a_parameter_it_does_not_simulate_with_exit_2_naming_it(
    free_udp_port, flags, problem
):
    done = run_cli("sim", "--connect", f"udpout:127.0.0.1:{free_udp_port}", *flags)
    assert done.returncode == 2, done.stderr
    assert "--param" in done.stderr and problem in done.stderr


def test_sim_without_fence_support_refuses_the_fence_and_gives_an_empty_one(
    tmp_path, free_udp_port
):
    url = f"udpin:127.0.0.1:{free_udp_port}"
    with sim_process(free_udp_port, "--no-fence-support") as err:
        up = run_cli("upload", str(plan_file(tmp_path, "px4")), "--connect", url)
        back = tmp_path / "back.plan"
        down = run_cli("download", "--connect", url, "-o", str(back))
    assert up.returncode == 5, up.stderr
    assert "the fence upload failed" in up.stderr and "MAV_MISSION_UNSUPPORTED" in up.stderr
    assert "mission: sent and verified (9 items)" in up.stderr
    assert down.returncode == 0, down.stderr
    assert "does not give out its fence (MAV_MISSION_UNSUPPORTED)" in down.stderr
    assert read_mission_file(back).airspace == Airspace()
    assert "fence and rally get MAV_MISSION_UNSUPPORTED" in err[0]


@pytest.mark.slow  # one of the suite's four slowest (--durations)
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_vehicle_that_ignores_fence_requests_downloads_its_mission_and_fails_a_fence_upload(
    tmp_path, free_udp_port, autopilot
):
    url = f"udpin:127.0.0.1:{free_udp_port}"
    mission_only = plan_file(tmp_path, autopilot, Airspace())
    with sim_process(free_udp_port, "--autopilot", autopilot, "--ignore-fence-requests") as err:
        up = run_cli("upload", str(mission_only), "--connect", url)
        assert up.returncode == 0, up.stderr
        back = tmp_path / "back.plan"
        down = run_cli("download", "--connect", url, "-o", str(back), "--json")
        with_fence = run_cli(
            "upload", str(plan_file(tmp_path, autopilot)), "--connect", url, "--ignore-params"
        )
    assert down.returncode == 0, down.stderr
    summary = json.loads(down.stdout)
    link_items = 9 + (autopilot == "ardupilot")  # ArduPilot: home at seq 0
    assert (summary["mission_items"], summary["fence_items"], summary["rally_points"]) == (
        link_items,
        0,
        0,
    )
    fence_warning, rally_warning = summary["warnings"]
    assert fence_warning.startswith("the vehicle did not answer the fence list request")
    assert rally_warning.startswith("the rally points were not asked for after the unanswered")
    assert fence_warning in down.stderr
    assert len(read_mission_file(back).items) == 9
    assert read_mission_file(back).airspace == Airspace()

    assert with_fence.returncode == 4, with_fence.stderr
    assert "the fence upload failed" in with_fence.stderr
    assert "it may keep the mission only" in with_fence.stderr
    assert "mission: sent and verified" in with_fence.stderr
    assert "fence and rally get no answer" in err[0]


def fence_values(vehicle) -> dict[str, float]:
    """The simulated vehicle's fence parameters (its store holds the whole parameter table)."""
    return {k: v for k, v in vehicle.parameters.items() if k in ("FENCE_ENABLE", "FENCE_TYPE")}
