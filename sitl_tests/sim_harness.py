"""The built-in simulated vehicle behind the same harness as the real SITL (``sitl.py``).

:func:`start_sim` starts a :class:`~mavplan.sim.SimVehicle` on a loopback UDP port and returns
a :class:`SimSitl`: a :class:`~sitl_tests.sitl.Sitl` whose helpers (``start_mission``,
``set_mode``, ``wait_disarmed``, the recorder...) are the very ones the SITL tests use, so a
test parametrised over ``sim`` and ``sitl`` runs the same assertions against both.

The simulated vehicle has one link: it answers whoever spoke last. So the product uses it first
(``mavplan upload --connect udpout:...``) and the harness link opens at its first message
(a SITL's harness link is open from the start, on another port; nothing is lost, since the
tests read the record only from ``start_mission`` on).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mavplan.mission.items import HomePosition
from mavplan.sim import SimVehicle, free_udp_port
from sitl_tests.sitl import HARNESS_COMPONENT, HARNESS_SYSTEM, STREAMS_HZ, Home, Recorder, Sitl


@dataclass
class SimSitl(Sitl):
    """A :class:`Sitl` whose autopilot is the built-in simulated vehicle."""

    vehicle: SimVehicle | None = None
    _port: int = 0
    _connect_lock: threading.Lock | None = None

    def send(self, name: str, *args: Any) -> None:
        self._ensure_link()
        super().send(name, *args)

    def _ensure_link(self) -> None:
        assert self._connect_lock is not None
        with self._connect_lock:
            if self._link is not None:
                return
            from pymavlink import mavutil

            self._link = mavutil.mavlink_connection(
                f"udpout:127.0.0.1:{self._port}",
                source_system=HARNESS_SYSTEM,
                source_component=HARNESS_COMPONENT,
            )
            self._link.mav.heartbeat_send(6, 8, 0, 0, 4, 3)  # the vehicle now talks to us
            self._start_reader()
        deadline = time.monotonic() + 10.0
        while self.recorder.last("HEARTBEAT") is None and time.monotonic() < deadline:
            time.sleep(0.05)
        with self._send_lock:
            for msg_name, rate in STREAMS_HZ.items():
                from pymavlink.dialects.v20 import common as mavlink

                msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{msg_name}", None)
                if msg_id is not None:
                    self._link.mav.command_long_send(1, 1, 511, 0, msg_id, 1e6 / rate, 0, 0, 0, 0, 0)

    def set_param(self, name: str, value: float) -> None:
        assert self.vehicle is not None
        self.vehicle.set_parameter(name, value)

    def stop(self) -> None:
        self._stop.set()
        if self._link is not None:
            with contextlib.suppress(OSError):
                self._link.close()
        if self._reader is not None:
            self._reader.join(2.0)
        if self.vehicle is not None:
            self.vehicle.stop()
        if self.process is not None:  # a `mavplan sim` process: Ctrl-C, as a user stops it
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()

    def log_text(self, tail_lines: int = 200) -> str:
        texts = self.recorder.statustexts()
        return f"simulated {self.autopilot} (product {self.product_url})\n--- STATUSTEXT ---\n" + "\n".join(
            texts
        )


def start_sim(
    autopilot: str,
    home: Home,
    *,
    frame: str = "quad",
    speedup: float = 5.0,
    params: Mapping[str, float] | None = None,
    workdir: Path | None = None,
) -> SimSitl:
    """A started simulated ``autopilot`` vehicle at ``home`` with start ``params``."""
    port = free_udp_port()
    vehicle = SimVehicle(
        f"udpin:127.0.0.1:{port}",
        frame=frame,
        autopilot=autopilot,
        home=HomePosition(
            int(round(home.lat_deg * 1e7)), int(round(home.lon_deg * 1e7)), home.alt_amsl_m
        ),
        parameters=dict(params or {}),
        speedup=speedup,
    ).start()
    assert vehicle.wait_ready(5.0)
    return SimSitl(
        autopilot=autopilot,
        workdir=workdir or Path("."),
        home=home,
        product_url=f"udpout:127.0.0.1:{port}",
        process=None,  # type: ignore[arg-type]
        stdout_path=Path("/dev/null"),
        recorder=Recorder(),
        speedup=speedup,
        vehicle=vehicle,
        _port=port,
        _connect_lock=threading.Lock(),
    )


def start_sim_process(
    autopilot: str, home: Home, *args: str, speedup: float = 5.0, workdir: Path | None = None
) -> SimSitl:
    """``mavplan sim --connect udpin:127.0.0.1:PORT --autopilot A --home ... --speedup N ARGS``
    as a process (stopped with SIGINT), behind the same harness."""
    port = free_udp_port()
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    process = subprocess.Popen(
        [
            sys.executable, "-m", "mavplan.cli", "sim",
            "--connect", f"udpin:127.0.0.1:{port}",
            "--autopilot", autopilot,
            f"--home={home.lat_deg},{home.lon_deg},{home.alt_amsl_m}",  # "-35,...": not an option
            "--speedup", str(speedup),
            *args,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )  # fmt: skip
    _wait_listening(process, port)
    return SimSitl(
        autopilot=autopilot,
        workdir=workdir or Path("."),
        home=home,
        product_url=f"udpout:127.0.0.1:{port}",
        process=process,
        stdout_path=Path("/dev/null"),
        recorder=Recorder(),
        speedup=speedup,
        _port=port,
        _connect_lock=threading.Lock(),
    )


def _wait_listening(process: subprocess.Popen, port: int, timeout_s: float = 60.0) -> None:
    """Until the ``mavplan sim`` process answers on its port (a probe heartbeat, repeated)."""
    from pymavlink import mavutil

    probe = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=250)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if process.poll() is not None:
                raise AssertionError(f"mavplan sim exited: {process.stderr.read() if process.stderr else ''}")
            probe.mav.heartbeat_send(6, 8, 0, 0, 4, 3)
            if probe.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is not None:
                return
        raise AssertionError("mavplan sim did not answer")
    finally:
        probe.close()
