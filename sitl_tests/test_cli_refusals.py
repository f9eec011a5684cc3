"""What the CLI refuses before anything reaches a vehicle, and what it refuses to write.

Each test runs ``mavplan`` in-process (``mavplan.cli.main``) against a simulated vehicle on
loopback UDP and checks the exit status, the message, and that the vehicle's store did not
change (nothing was sent) or that no file was written.
"""

from __future__ import annotations

import json
import logging
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.cli import main
from mavplan.link import connect
from mavplan.mission.files import read_mission_file, write_mission_file
from mavplan.mission.items import HomePosition, Mission, MissionItem

ROOT = Path(__file__).resolve().parent.parent
HOME = HomePosition(473769000, 85417000, 408.0)


def mission(*, items=None, speed_m_s: float | None = None, home: HomePosition = HOME) -> Mission:
    """A PX4 quad mission: takeoff, (DO_CHANGE_SPEED,) three waypoints near ``home``."""
    if items is None:
        items = [MissionItem(22, 3, (0, 0, 0, math.nan), home.lat_e7, home.lon_e7, 20.0)]
        if speed_m_s is not None:
            items.append(MissionItem(178, 2, (1.0, speed_m_s, -1.0, 0.0)))
        items += [
            MissionItem(16, 3, (0, 2, 0, math.nan), home.lat_e7 + 300 * i, home.lon_e7, 30.0)
            for i in range(1, 4)
        ]
    return Mission(tuple(items), home, M.MAV_AUTOPILOT_PX4, M.MAV_TYPE_QUADROTOR)


@pytest.fixture(autouse=True)
def _cli_logging_removed_after_each_test():
    """``main()`` logs to the sys.stderr of its call (here capsys's, closed after the test):
    take its handler away again so later tests' logs do not go to a closed file."""
    yield
    root = logging.getLogger("mavplan")
    for handler in [h for h in root.handlers if getattr(h, "_mavplan_cli", False)]:
        root.removeHandler(handler)
    root.propagate = True


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def vehicle(sim_vehicle, free_udp_port):
    """A PX4 quad at ``HOME`` already holding a mission; ``.url`` is the GCS side."""
    sim = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="px4", home=HOME)
    sim.url_gcs = f"udpin:127.0.0.1:{free_udp_port}"
    with connect(sim.url_gcs, heartbeat_timeout_s=10.0) as link:
        assert link.upload(mission()).verified
    sim.before = sim.mission()
    sim.uploads_before = sim.completed_uploads
    return sim


def unchanged(sim) -> bool:
    return sim.mission() == sim.before and sim.completed_uploads == sim.uploads_before


# ------------------------------------------------------------------ values a field cannot carry


@pytest.mark.parametrize(
    ("where", "value"),
    [("param2", 1e39), ("param2", math.inf), ("alt_m", 1e39), ("alt_m", math.nan)],
)
def test_a_value_beyond_its_mavlink_field_is_refused_before_mission_count(
    vehicle, capsys, tmp_path, where, value
):
    bad = list(mission().items)
    w = bad[1]
    if where == "alt_m":
        bad[1] = MissionItem(w.command, w.frame, w.params, w.lat_e7, w.lon_e7, value)
    else:
        bad[1] = MissionItem(w.command, w.frame, (w.params[0], value, 0, 0), w.lat_e7, w.lon_e7, 30)
    with connect(vehicle.url_gcs, heartbeat_timeout_s=10.0) as link:
        from mavplan.errors import InputError

        with pytest.raises(InputError, match="seq 1") as exc:
            link.upload(mission(items=bad))
    assert ("float32" in str(exc.value)) or ("finite" in str(exc.value))
    assert unchanged(vehicle)


def test_a_plan_speed_of_1e400_is_refused_with_exit_2_and_nothing_sent(vehicle, capsys, tmp_path):
    path = tmp_path / "fast.plan"
    write_mission_file(mission(speed_m_s=7.5), path)
    path.write_text(path.read_text().replace("7.5", "1e400"))
    code, out, err = run(capsys, "upload", str(path), "--connect", vehicle.url_gcs)
    assert code == 2, err
    assert "fast.plan" in err and ("finite" in err or "float32" in err or "inf" in err.lower())
    assert unchanged(vehicle)


# ------------------------------------------------------------------ dangerous, unless --force


def test_an_empty_plan_is_refused_without_force_saying_it_would_clear_the_mission(
    vehicle, capsys, tmp_path
):
    path = tmp_path / "empty.plan"
    write_mission_file(mission(items=[]), path)
    code, _, err = run(capsys, "upload", str(path), "--connect", vehicle.url_gcs)
    assert code == 2, err
    assert "empty.plan" in err and "clear the vehicle's mission" in err and "--force" in err
    assert unchanged(vehicle)
    code, _, err = run(capsys, "upload", str(path), "--connect", vehicle.url_gcs, "--force")
    assert code == 0, err
    assert vehicle.mission() == []


def test_a_vehicle_home_thousands_of_km_away_is_refused_without_force(
    sim_vehicle, free_udp_port, capsys, tmp_path
):
    sim = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="px4")  # Canberra
    path = tmp_path / "zurich.plan"
    write_mission_file(mission(), path)
    url = f"udpin:127.0.0.1:{free_udp_port}"
    code, _, err = run(capsys, "upload", str(path), "--connect", url)
    assert code == 5, err
    assert "km from the planned home" in err and "--force" in err
    assert sim.mission() == [] and sim.completed_uploads == 0
    code, out, err = run(capsys, "upload", str(path), "--connect", url, "--force")
    assert code == 0, err
    assert "from the planned home" in err  # still said, as a warning
    assert len(sim.mission()) == 4


def test_a_waypoints_file_without_frame_and_autopilot_says_the_vehicle_check_was_skipped(
    vehicle, capsys, tmp_path
):
    path = tmp_path / "m.waypoints"
    write_mission_file(mission(), path)
    code, _, err = run(capsys, "upload", str(path), "--connect", vehicle.url_gcs)
    assert code == 0, err
    assert "vehicle check was skipped" in err and "--frame" in err


# ------------------------------------------------------------------ impossible values received


@pytest.mark.parametrize(
    ("field", "value", "said"),
    [
        ("lat_e7", 2**31 - 1, "latitude 2147483647"),
        ("alt_m", math.inf, "altitude inf"),
        ("alt_m", math.nan, "altitude nan"),
    ],
)
def test_a_download_of_impossible_values_exits_4_naming_them_and_writes_nothing(
    vehicle, capsys, tmp_path, field, value, said
):
    held = vehicle._server._stores[M.MAV_MISSION_TYPE_MISSION]
    w = held[2]
    fields = {"lat_e7": w.lat_e7, "alt_m": w.alt_m, field: value}
    held[2] = MissionItem(w.command, w.frame, w.params, fields["lat_e7"], w.lon_e7, fields["alt_m"])
    out_path = tmp_path / "back.plan"
    code, _, err = run(capsys, "download", "--connect", vehicle.url_gcs, "-o", str(out_path))
    assert code == 4, err
    assert "impossible mission item" in err and "seq 2" in err and said in err
    assert not out_path.exists() and list(tmp_path.iterdir()) == []


def test_a_downloaded_plan_carries_the_missions_speed_not_the_frames_default(
    sim_vehicle, free_udp_port, capsys, tmp_path
):
    sim = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="px4", home=HOME)
    url = f"udpin:127.0.0.1:{free_udp_port}"
    with connect(url, heartbeat_timeout_s=10.0) as link:
        assert link.upload(mission(speed_m_s=7.5)).verified
    assert len(sim.mission()) == 5
    out_path = tmp_path / "back.plan"
    code, _, err = run(capsys, "download", "--connect", url, "-o", str(out_path))
    assert code == 0, err
    back = read_mission_file(out_path)
    assert back.cruise_speed_m_s == 7.5 and back.hover_speed_m_s == 7.5
    assert back.home == HOME


# ------------------------------------------------------------------ signing with --sim


def test_upload_to_the_embedded_sim_with_a_signing_key_works(capsys, tmp_path):
    path = tmp_path / "m.plan"
    write_mission_file(mission(), path)
    code, out, err = run(capsys, "upload", str(path), "--sim", "--signing-key", "a passphrase")
    assert code == 0, err
    assert "uploaded the mission to sim and read it back: identical" in out


@pytest.mark.parametrize("key", ["", "   "])
def test_an_empty_signing_key_is_an_error(capsys, tmp_path, key):
    path = tmp_path / "m.plan"
    write_mission_file(mission(), path)
    code, _, err = run(capsys, "upload", str(path), "--sim", "--signing-key", key)
    assert code == 2 and "--signing-key" in err and "empty" in err


def test_a_directory_named_relatively_is_not_a_passphrase(capsys, tmp_path, monkeypatch):
    path = tmp_path / "m.plan"
    write_mission_file(mission(), path)
    (tmp_path / "keys").mkdir()
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "upload", "m.plan", "--sim", "--signing-key", "keys")
    assert code == 2 and "keys" in err and "directory" in err


# ------------------------------------------------------------------ flags of sim and the link


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--faults", "loss=2"], "probability"),
        (["--capacity", "-1"], "number of items"),
        (["--home", "47.3,8.5,1e39"], "altitude"),
        (["--home", "95,8.5,400"], "latitude"),
        (["--home", "47.3,8.5"], "LAT,LON,ALT"),
    ],
)
def test_sim_refuses_bad_flags_with_exit_2_and_a_message(capsys, argv, said):
    with pytest.raises(SystemExit) as exc:
        main(["sim", "--connect", "udpout:127.0.0.1:14550", *argv])
    assert exc.value.code == 2
    assert said in capsys.readouterr().err


@pytest.mark.parametrize("url", ["nonsense:1:2", "udpout:127.0.0.1:99999", ""])
def test_sim_refuses_a_bad_url_with_exit_2(capsys, url):
    code, _, err = run(capsys, "sim", "--connect", url)
    assert code == 2 and "--connect" in err and "Traceback" not in err


@pytest.mark.parametrize("timeout", ["nan", "inf", "-1", "0"])
def test_a_heartbeat_timeout_that_is_no_duration_is_exit_2(capsys, tmp_path, timeout):
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "download",
                "--connect",
                "udpin:127.0.0.1:9",
                "-o",
                "x.plan",
                "--heartbeat-timeout",
                timeout,
            ]
        )
    assert exc.value.code == 2
    assert "--heartbeat-timeout" in capsys.readouterr().err


def test_sim_help_shows_choices_defaults_and_the_failure_script_names(capsys):
    with pytest.raises(SystemExit):
        main(["sim", "--help"])
    raw = capsys.readouterr().out
    text = " ".join(raw.split())  # argparse wraps lines (also at hyphens)
    compact = "".join(raw.split())
    assert "{hexa,octo,quad}" in text and "default quad" in text
    assert "{ardupilot,px4}" in text and "default px4" in text
    assert "write-final-ack-missing-requests" in compact and "--home LAT,LON,ALT" in text


# ------------------------------------------------------------------ mavplan sim as a process


def test_sim_logs_each_mission_it_receives_and_ctrl_c_stops_it_without_a_traceback(
    free_udp_port,
):
    url = f"127.0.0.1:{free_udp_port}"
    home = f"{HOME.lat_deg},{HOME.lon_deg},{HOME.alt_amsl_m}"
    sim = subprocess.Popen(
        [sys.executable, "-m", "mavplan.cli", "sim", "--connect", f"udpout:{url}", "--home", home],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        with connect(f"udpin:{url}", heartbeat_timeout_s=60.0) as link:
            report = link.upload(mission())
        assert report.verified and not report.warnings  # its home is the planned home
    finally:
        sim.send_signal(signal.SIGINT)
        _, err = sim.communicate(timeout=60)
    assert sim.returncode == 0, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "received a mission: the vehicle now holds 4 items" in err
    assert "47.3769000, 8.5417000" in err  # the home it says it stands at


def test_json_output_of_a_refusal_is_one_object(vehicle, capsys, tmp_path):
    path = tmp_path / "empty.plan"
    write_mission_file(mission(items=[]), path)
    code, out, _ = run(capsys, "upload", str(path), "--connect", vehicle.url_gcs, "--json")
    assert code == 2 and json.loads(out)["status"] == "invalid_input"


@pytest.mark.parametrize("alt_m", [1e39, math.inf, math.nan])
def test_the_embedded_sim_refuses_a_home_no_vehicle_can_report_instead_of_crashing(alt_m):
    from mavplan.errors import InputError
    from mavplan.sim import SimVehicle, start_sim_for

    bad = mission(home=HomePosition(HOME.lat_e7, HOME.lon_e7, alt_m))
    with pytest.raises(InputError, match="home altitude"):
        start_sim_for(bad, source="m.plan")
    with pytest.raises(ValueError, match="home altitude"):
        SimVehicle("udpout:127.0.0.1:9", home=bad.home)


def test_a_source_address_out_of_range_names_its_flags(capsys, tmp_path):
    path = tmp_path / "m.plan"
    write_mission_file(mission(), path)
    code, _, err = run(
        capsys, "upload", str(path), "--connect", "udpin:127.0.0.1:9", "--source-system", "300"
    )
    assert code == 2 and "--source-system" in err and "300/190" in err
