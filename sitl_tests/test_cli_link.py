"""The ``mavplan`` console script's link commands, run as separate processes over real sockets.

Every command runs as ``python -m mavplan.cli ...`` in its own process, as a user types it: the
README's two-terminal flow, ``upload --sim --json``, the exit statuses of a missing vehicle (4)
and of a mission for another frame (5), Ctrl-C in the middle of an upload, and the progress bar,
which belongs on a terminal's stderr only.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.compare import compare_items
from mavplan.mission.files import read_mission_file, write_mission_files
from mavplan.pipeline import plan_mission
from mavplan.scenario import load_scenario
from mavplan.sim import FaultConfig, ScriptedFailure

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
CLI = [sys.executable, "-m", "mavplan.cli"]


def run_cli(*argv: str, timeout_s: float = 120.0, **kwargs) -> subprocess.CompletedProcess:
    """Run ``mavplan ARGV`` to completion; stdout and stderr captured as text."""
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("stderr", subprocess.PIPE)
    return subprocess.run(
        [*CLI, *argv], text=True, timeout=timeout_s, cwd=kwargs.pop("cwd", ROOT), **kwargs
    )


@pytest.fixture(scope="module")
def urban_block(tmp_path_factory) -> Path:
    """``urban-block.plan`` (a PX4 quad mission) written by the Python API."""
    mission = plan_mission(load_scenario(MISSIONS / "urban-block.yaml")).mission
    out = tmp_path_factory.mktemp("plans")
    (plan,) = [p for p in write_mission_files(mission, out, "urban-block") if p.suffix == ".plan"]
    return plan


# ------------------------------------------------------------------ the README flow


def test_readme_two_terminal_flow_plans_uploads_and_downloads(tmp_path, free_udp_port):
    url = f"127.0.0.1:{free_udp_port}"
    sim = subprocess.Popen(
        [*CLI, "sim", "--connect", f"udpout:{url}", "--frame", "hexa", "--autopilot", "ardupilot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        planned = run_cli("plan", "missions/urban-block.yaml", "-o", str(tmp_path / "out"))
        assert planned.returncode == 0, planned.stderr
        plan_file = tmp_path / "out" / "urban-block.plan"
        assert plan_file.is_file() and (tmp_path / "out" / "urban-block.waypoints").is_file()

        up = run_cli("upload", str(plan_file), "--connect", f"udpin:{url}", "--force")
        assert up.returncode == 0, up.stderr
        assert "uploaded the mission to" in up.stdout and "read it back: identical" in up.stdout

        back = tmp_path / "back.plan"
        down = run_cli("download", "--connect", f"udpin:{url}", "-o", str(back))
        assert down.returncode == 0, down.stderr
        assert f"into {back}" in down.stdout
    finally:
        sim.send_signal(signal.SIGINT)  # Ctrl-C stops the simulated vehicle
        _, sim_err = sim.communicate(timeout=60)
    assert sim.returncode == 0, sim_err
    assert f"simulated ardupilot hexa on udpout:{url}" in sim_err
    # The hexa holds the quad's mission, in ArduPilot's dialect (its home at seq 0).
    sent = replace(read_mission_file(plan_file), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    got = read_mission_file(back)
    assert (got.autopilot, got.vehicle_type) == (
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_TYPE_HEXAROTOR,
    )
    assert len(got.items) == len(sent.items)
    assert not compare_items(sent.link_items(), got.link_items(), got.autopilot)


# ------------------------------------------------------------------ --sim --json


def test_upload_of_a_scenario_to_the_built_in_sim_prints_one_json_object_of_what_it_holds():
    done = run_cli("upload", "missions/paper-case-1.yaml", "--sim", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)  # the whole of stdout is one object
    assert summary["status"] == "ok" and summary["verified"] is True
    mission = plan_mission(load_scenario(MISSIONS / "paper-case-1.yaml")).mission
    sent = mission.link_items()
    assert summary["mission_items"] == len(sent)
    held = summary["vehicle_holds"]
    assert [row["seq"] for row in held] == list(range(len(sent)))
    assert [(row["lat_deg"], row["lon_deg"]) for row in held] == [
        (item.lat_deg, item.lon_deg) for item in sent
    ]
    assert [row["command"] for row in held][:2] == ["NAV_TAKEOFF", "DO_CHANGE_SPEED"]
    # The scenario was planned here: the plan's own summary (as `plan --json` gives it) is included.
    for key in ("length_m", "min_clearance_m", "planning_time_s", "stages", "files"):
        assert key in summary, key


# ------------------------------------------------------------------ exit statuses


@pytest.mark.parametrize("as_json", [False, True], ids=["text", "json"])
def test_upload_with_no_vehicle_exits_4_naming_the_url(urban_block, free_udp_port, as_json):
    url = f"udpin:127.0.0.1:{free_udp_port}"
    args = ["upload", str(urban_block), "--connect", url, "--heartbeat-timeout", "0.5"]
    done = run_cli(*args, *(["--json"] if as_json else []))
    assert done.returncode == 4, done.stderr
    assert f"no autopilot HEARTBEAT on {url} within 0.5 s" in done.stderr
    if as_json:
        error = json.loads(done.stdout)
        assert (error["status"], error["exit_status"]) == ("link_failure", 4)
        assert url in error["error"]
    else:
        assert done.stdout == ""


def test_upload_of_a_quad_mission_to_a_hexa_exits_5_without_force_and_sends_nothing(
    urban_block, sim_vehicle, free_udp_port
):
    sim = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", frame="hexa", autopilot="ardupilot")
    held_before = sim.mission()
    done = run_cli("upload", str(urban_block), "--connect", f"udpin:127.0.0.1:{free_udp_port}")
    assert done.returncode == 5, done.stderr
    assert "quad (MAV_TYPE 2) on px4" in done.stderr
    assert "hexa (MAV_TYPE 13) on ardupilot" in done.stderr
    assert "--force" in done.stderr
    assert sim.mission() == held_before and sim.completed_uploads == 0


# ------------------------------------------------------------------ Ctrl-C


class RecordingRelay:
    """A UDP relay between a vehicle and a ground station that records what the GCS sends.

    The vehicle talks ``udpout:`` to :attr:`vehicle_port`; the relay forwards to the GCS
    listening on ``gcs_port`` and back. Messages from the GCS are parsed (pymavlink MAVLink 2)
    and kept in :attr:`uplink` in arrival order, after they were passed on to the vehicle.
    """

    def __init__(self, gcs_port: int):
        self._to_vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._to_vehicle.bind(("127.0.0.1", 0))
        self.vehicle_port = self._to_vehicle.getsockname()[1]
        self._to_gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._to_gcs.bind(("127.0.0.1", 0))
        self._gcs = ("127.0.0.1", gcs_port)
        self._vehicle = None
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.uplink: list = []
        self.item_sent = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        sockets = [self._to_vehicle, self._to_gcs]
        while not self._stop.is_set():
            ready, _, _ = select.select(sockets, [], [], 0.05)
            for sock in ready:
                data, sender = sock.recvfrom(65536)
                if sock is self._to_vehicle:
                    self._vehicle = sender
                    self._to_gcs.sendto(data, self._gcs)
                elif self._vehicle is not None:
                    self._to_vehicle.sendto(data, self._vehicle)
                    for msg in self._parser.parse_buffer(data) or []:
                        self.uplink.append(msg)
                        if msg.get_type() == "MISSION_ITEM_INT":
                            self.item_sent.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._to_vehicle.close()
        self._to_gcs.close()


@pytest.mark.parametrize("as_json", [False, True], ids=["text", "json"])
def test_ctrl_c_during_an_upload_exits_1_and_cancels_the_transfer_on_the_vehicle(
    urban_block, sim_vehicle, free_udp_port, as_json
):
    relay = RecordingRelay(free_udp_port)
    try:
        # The vehicle asks for item 0, then never for item 1: the upload stalls.
        sim_vehicle(
            f"udpout:127.0.0.1:{relay.vehicle_port}",
            faults=FaultConfig(script=ScriptedFailure.WRITE_REQUEST_1_NO_RESPONSE),
            home=read_mission_file(urban_block).home,
        )
        upload = subprocess.Popen(
            [
                *CLI,
                "upload",
                str(urban_block),
                "--connect",
                f"udpin:127.0.0.1:{free_udp_port}",
                *(["--json"] if as_json else []),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert relay.item_sent.wait(15), "the upload never started"
        upload.send_signal(signal.SIGINT)
        out, err = upload.communicate(timeout=60)
        deadline = time.monotonic() + 15.0  # only a failing run waits this long
        while time.monotonic() < deadline and not _cancel_acks(relay.uplink):
            time.sleep(0.02)
    finally:
        relay.close()
    assert upload.returncode == 1, err
    assert "interrupted" in err and "MAV_MISSION_OPERATION_CANCELLED" in err
    if as_json:
        interrupted = json.loads(out)  # still exactly one object on stdout
        assert (interrupted["status"], interrupted["exit_status"]) == ("interrupted", 1)
        assert "MAV_MISSION_OPERATION_CANCELLED" in interrupted["error"]
    else:
        assert out == ""
    cancels = _cancel_acks(relay.uplink)
    assert len(cancels) == 1, "the vehicle was not told the upload was cancelled"
    kinds = [m.get_type() for m in relay.uplink]
    assert (
        kinds.index("MISSION_COUNT")
        < kinds.index("MISSION_ITEM_INT")
        < relay.uplink.index(cancels[0])
    )
    assert cancels[0].mission_type == mavlink.MAV_MISSION_TYPE_MISSION


def _cancel_acks(messages: list) -> list:
    return [
        m
        for m in messages
        if m.get_type() == "MISSION_ACK" and m.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    ]


# ------------------------------------------------------------------ progress bar


def _run_with_stderr_on_a_pty(*argv: str, timeout_s: float = 30.0) -> tuple[int, str, str]:
    """Run ``mavplan ARGV`` with stderr on a pseudo-terminal (stdout a pipe): status, out, err."""
    master, slave = os.openpty()
    try:
        proc = subprocess.Popen(
            [*CLI, *argv], stdout=subprocess.PIPE, stderr=slave, cwd=ROOT, text=True
        )
        os.close(slave)
        slave = -1
        chunks = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.1)
            if ready:
                try:
                    data = os.read(master, 4096)
                except OSError:  # EIO: the child closed the terminal
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        out, _ = proc.communicate(timeout=60)
        return proc.returncode, out, b"".join(chunks).decode(errors="replace")
    finally:
        os.close(master)
        if slave >= 0:
            os.close(slave)


@pytest.mark.slow  # one of the suite's four slowest (--durations)
@pytest.mark.parametrize(
    ("stderr_kind", "as_json", "bar_expected"),
    [("terminal", False, True), ("terminal", True, False), ("pipe", False, False)],
    ids=["terminal", "terminal-json", "pipe"],
)
def test_progress_bar_is_drawn_on_stderr_only_when_it_is_a_terminal_and_not_json(
    stderr_kind, as_json, bar_expected
):
    argv = ["upload", "missions/paper-case-1.yaml", "--sim", *(["--json"] if as_json else [])]
    if stderr_kind == "terminal":
        status, out, err = _run_with_stderr_on_a_pty(*argv)
    else:
        done = run_cli(*argv)
        status, out, err = done.returncode, done.stdout, done.stderr
    assert status == 0, err
    n = len(plan_mission(load_scenario(MISSIONS / "paper-case-1.yaml")).mission.link_items())
    full_bar = f"upload [{'#' * 30}] {n}/{n}"
    assert (full_bar in err) is bar_expected, err
    assert ("\rupload [" in err) is bar_expected
    assert "upload [" not in out  # never on stdout
    if as_json:
        assert json.loads(out)["status"] == "ok"
