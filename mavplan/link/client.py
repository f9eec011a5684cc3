"""Upload, download, clear and set-current over a real connection.

:class:`VehicleLink` runs the pure state machines of :mod:`mavplan.link.transfer` over a
:class:`~mavplan.link.connection.Connection`: it receives with short time-outs and calls
``tick()`` between messages. Every failure is an exception of :mod:`mavplan.errors`:
``MissionRejectedError`` (exit 5) when the vehicle refuses (its MAV_MISSION_RESULT named) or
reads back something else, ``LinkError`` (exit 4) when it stops answering. Ctrl-C during a
transfer sends ``MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED)`` and re-raises.

:class:`VehicleLink` is made of parts, one module each: :mod:`~mavplan.link.session` (running
a state machine over the connection), :mod:`~mavplan.link.preflight` (the checks before an
upload), :mod:`~mavplan.link.mission_client` (mission, fence and rally transfers),
:mod:`~mavplan.link.param_client` (parameters) and :mod:`~mavplan.link.reports` (what an
upload reports).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, dialect_for
from mavplan.errors import InputError
from mavplan.link.connection import open_connection
from mavplan.link.mission_client import MissionClient
from mavplan.link.param_client import ParamClient

# Re-exported: what a caller of the link imports from here (the parts live in their modules).
from mavplan.link.preflight import (
    HOME_HORIZONTAL_TOLERANCE_M,
    HOME_REFUSE_DISTANCE_M,
    HOME_VERTICAL_TOLERANCE_M,
)
from mavplan.link.reports import (
    PART_OF_TYPE,
    PART_TYPES,
    PARTS,
    FenceCheck,
    PartReport,
    UploadReport,
    airspace_counts,
)
from mavplan.link.signing import SigningKey
from mavplan.mission.items import HomePosition, Mission, mission_speed_m_s


class VehicleLink(MissionClient, ParamClient):
    """A connected vehicle: mission upload/download/clear/set-current
    (:class:`~mavplan.link.mission_client.MissionClient`) and its parameters
    (:class:`~mavplan.link.param_client.ParamClient`), on one
    :class:`~mavplan.link.session.LinkSession` (its arguments: the connection, the default
    time-outs, the clock; its ``rtt`` is shared by every transfer on the connection).
    """


def connect(
    url: str,
    *,
    baud: int = 57600,
    source_system: int = 255,
    source_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
    signing_key: SigningKey | None = None,
    heartbeat_timeout_s: float = 10.0,
) -> VehicleLink:
    """Connect to the vehicle at ``url`` and wait for its autopilot's HEARTBEAT.

    Args:
        url: pymavlink connection string or serial device path.
        baud: serial speed (ignored for UDP/TCP).
        source_system, source_component: our MAVLink address (255 / MAV_COMP_ID_MISSIONPLANNER).
        signing_key: MAVLink 2 signing key (see :mod:`mavplan.link.signing`), or None.
        heartbeat_timeout_s: how long to wait for the vehicle, seconds.

    Returns:
        A :class:`VehicleLink` (use it as a context manager).

    Raises:
        ConnectionUrlError: a malformed URL (an :class:`~mavplan.errors.InputError`).
        InputError: a heartbeat time-out that is not a positive finite number of seconds.
        LinkError: the port cannot be opened, or no autopilot HEARTBEAT in time.
    """
    if (
        isinstance(heartbeat_timeout_s, bool)
        or not isinstance(heartbeat_timeout_s, int | float)
        or not (math.isfinite(heartbeat_timeout_s) and heartbeat_timeout_s > 0)
    ):
        raise InputError(
            "heartbeat_timeout_s",
            "",
            f"must be a positive number of seconds, not {heartbeat_timeout_s!r}",
        )
    conn = open_connection(
        url,
        baud=baud,
        source_system=source_system,
        source_component=source_component,
        signing_key=signing_key,
    )
    try:
        conn.wait_for_vehicle(heartbeat_timeout_s)
    except BaseException:
        conn.close()
        raise
    return VehicleLink(conn)


def substitute_missing_home(mission: Mission) -> tuple[Mission, str | None]:
    """The downloaded mission with a home a file can hold, and a warning when one was made up.

    A vehicle that neither keeps home in its mission (ArduPilot's seq 0) nor answers with
    HOME_POSITION (e.g. MAVSDK's mission server, some companion autopilots) leaves the home
    unknown (NaN altitude), which neither file format can carry. The file then gets the first
    positioned item's latitude/longitude at 0 m AMSL: relative altitudes do not depend on it,
    and ArduPilot replaces seq 0 with its own home on upload.
    """
    if math.isfinite(mission.home.alt_amsl_m):
        return mission, None
    first = next((item for item in mission.items if item.is_global), None)
    lat_e7, lon_e7 = (first.lat_e7, first.lon_e7) if first is not None else (0, 0)
    where = "the first waypoint's position" if first is not None else "latitude 0, longitude 0"
    warning = (
        f"the vehicle did not report its home position: the file's home is {where} at 0 m AMSL"
    )
    extras = {**mission.extras, "home_source": "substituted (vehicle sent none)"}
    return replace(mission, home=HomePosition(lat_e7, lon_e7, 0.0), extras=extras), warning


def cancelled_upload_message(autopilot: int | str | Dialect) -> str:
    """What the vehicle holds after an upload cancelled before it ended, in words."""
    return dialect_for(autopilot).after_cancelled_upload()


def _check_arguments(method, what: str, *args: Any, **kwargs: Any) -> None:
    """Refuse arguments ``method`` would not take (``forse=True``) before connecting, as an
    InputError naming them: a typo must not cost a connection and a time-out first."""
    try:
        inspect.signature(method).bind(None, *args, **kwargs)
    except TypeError as exc:
        raise InputError(what, "", f"{exc}; see help({what})") from None


def upload_mission(
    url: str, mission: Mission, *, connect_kwargs: dict | None = None, **kwargs: Any
) -> UploadReport:
    """Connect to ``url``, upload ``mission`` (see :meth:`VehicleLink.upload`, whose keyword
    arguments this takes), disconnect. Blocking.

    Raises:
        InputError: an argument :meth:`VehicleLink.upload` or :func:`connect` does not take
            (checked before connecting), or a bad ``heartbeat_timeout_s``.
        LinkError, MissionRejectedError: as :meth:`VehicleLink.upload`.
    """
    _check_arguments(VehicleLink.upload, "upload_mission", mission, **kwargs)
    _check_connect_arguments(connect_kwargs)
    with connect(url, **(connect_kwargs or {})) as link:
        return link.upload(mission, **kwargs)


def download_mission(
    url: str, *, connect_kwargs: dict | None = None, **kwargs: Any
) -> Mission:
    """Connect to ``url``, download its mission (see :meth:`VehicleLink.download`, whose
    keyword arguments this takes), disconnect. Blocking.

    Raises:
        InputError: an argument :meth:`VehicleLink.download` or :func:`connect` does not take.
        LinkError, MissionRejectedError: as :meth:`VehicleLink.download`.
    """
    _check_arguments(VehicleLink.download, "download_mission", **kwargs)
    _check_connect_arguments(connect_kwargs)
    with connect(url, **(connect_kwargs or {})) as link:
        return link.download(**kwargs)


def _check_connect_arguments(connect_kwargs: dict | None) -> None:
    try:
        inspect.signature(connect).bind("url", **(connect_kwargs or {}))
    except TypeError as exc:
        raise InputError("connect_kwargs", "", f"{exc}; see help(connect)") from None


__all__ = [
    "HOME_HORIZONTAL_TOLERANCE_M",
    "HOME_REFUSE_DISTANCE_M",
    "HOME_VERTICAL_TOLERANCE_M",
    "PARTS",
    "PART_OF_TYPE",
    "PART_TYPES",
    "FenceCheck",
    "PartReport",
    "UploadReport",
    "VehicleLink",
    "airspace_counts",
    "cancelled_upload_message",
    "connect",
    "download_mission",
    "mission_speed_m_s",
    "substitute_missing_home",
    "upload_mission",
]
