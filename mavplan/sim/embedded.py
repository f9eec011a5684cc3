"""A simulated vehicle for one mission, started in-process on loopback (``upload --sim``)."""

from __future__ import annotations

import logging
import socket

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import named_dialect
from mavplan.errors import InputError
from mavplan.mission.items import Mission
from mavplan.sim.vehicle import SimVehicle, check_home
from mavplan.vehicles import FRAME_OF_MAV_TYPE

log = logging.getLogger(__name__)


def free_udp_port() -> int:
    """A loopback UDP port that nothing used a moment ago."""
    return _free_port(socket.SOCK_DGRAM)


def free_tcp_port() -> int:
    """A loopback TCP port that nothing listened on a moment ago."""
    return _free_port(socket.SOCK_STREAM)


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_sim_for(
    mission: Mission, *, signing_key: bytes | None = None, source: str = "mission"
) -> tuple[SimVehicle, str]:
    """Start a simulated vehicle of ``mission``'s frame and autopilot, homed at its planned home.

    It talks to ``udpin:127.0.0.1:PORT`` on a free port, as a SITL talks to a ground station.
    With ``signing_key`` it signs its messages and accepts only signed ones.

    Args:
        mission: the mission to be uploaded (its frame, autopilot and home).
        signing_key: a 32-byte key (bytes, or an object with ``secret``), or None.
        source: the mission's file, for error messages.

    Returns:
        ``(vehicle, url)``: the started :class:`SimVehicle` (stop it) and the URL to connect to.

    Raises:
        InputError: the mission does not say which frame and autopilot it is for, or its home
            is one no vehicle can report.
    """
    frame = FRAME_OF_MAV_TYPE.get(mission.vehicle_type)
    autopilot = named_dialect(mission.autopilot)
    if frame is None or autopilot is None:
        raise InputError(
            source,
            "",
            "the file does not say which frame and autopilot it is for: give --frame and "
            "--autopilot for the simulated vehicle",
        )
    if mission.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
        raise InputError(source, "", "the simulated vehicle takes a flight mission")
    try:
        check_home(mission.home)
    except ValueError as exc:
        raise InputError(source, "home", str(exc)) from None
    port = free_udp_port()
    sim = SimVehicle(
        f"udpout:127.0.0.1:{port}",
        frame=frame.name,
        autopilot=autopilot.name,
        home=mission.home,
        signing_key=signing_key,
        require_signing=signing_key is not None,
    )
    sim.start()
    log.info("simulated %s %s started on udp 127.0.0.1:%d", autopilot.name, frame.name, port)
    return sim, f"udpin:127.0.0.1:{port}"


__all__ = ["free_tcp_port", "free_udp_port", "start_sim_for"]
