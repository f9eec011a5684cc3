"""The pre-flight checklist of contract section 10 (``mavplan check``): one row per check, each
``ok`` / ``FAIL`` / ``unknown`` with what was expected, what was found and why, as
QGroundControl's checklist shows them (STYLE.md item 12).

The rows: every parameter requirement (:mod:`mavplan.link.param_setup`); the vehicle's home
against the plan's (distance); the mission, fence and rally points on board against the file's,
read back and compared as ``upload`` does (:func:`mavplan.mission.compare.compare_items` on the
dialect's read-back model); GPS fix and satellites; battery remaining against the estimate's
need; armed state. Nothing is sent to the vehicle but requests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import LinkError, MissionRejectedError
from mavplan.link.param_setup import check_requirements
from mavplan.link.preflight import HOME_HORIZONTAL_TOLERANCE_M, HOME_VERTICAL_TOLERANCE_M
from mavplan.link.timing import Timeouts
from mavplan.mission.compare import compare_items
from mavplan.mission.items import Mission
from mavplan.mission.requirements import VehicleRequirement

__all__ = [
    "GPS_MIN_SATELLITES",
    "CheckRow",
    "checklist_exit_status",
    "preflight_checklist",
]

Status = Literal["ok", "FAIL", "unknown"]

#: Satellites a 3D fix should have before a mission (ArduPilot's pre-arm GPS check asks 6).
GPS_MIN_SATELLITES = 6
_EARTH_RADIUS_M = 6_371_008.8
_POLL_S = 0.05
_PART_WORDS = {"mission": "mission items", "fence": "fence items", "rally": "rally points"}


@dataclass(frozen=True)
class CheckRow:
    """One line of the checklist.

    Attributes:
        check: what is checked (``parameter MIS_OPTIONS``, ``home``, ``mission on board``).
        status: ``ok``, ``FAIL`` or ``unknown``.
        expected: what it should be, in words or a number.
        found: what the vehicle reported (None: nothing).
        why: why it matters, or what was seen.
        kind: ``requirement``, ``on board`` or ``vehicle`` (decides the exit status).
    """

    check: str
    status: Status
    expected: object
    found: object
    why: str
    kind: str = "vehicle"

    def as_json(self) -> dict[str, object]:
        return {
            "check": self.check,
            "status": self.status,
            "expected": self.expected,
            "found": self.found,
            "why": self.why,
        }

    def line(self) -> str:
        found = "-" if self.found is None else _shown(self.found)
        return f"{self.status:7s} {self.check}: expected {self.expected}, found {found} ({self.why})"


def _shown(value: object) -> str:
    """A found value in words: floats as the vehicle's float32 shows them (0.3, not
    0.30000001192092896), integers without a point."""
    if isinstance(value, float):
        return str(int(value)) if value.is_integer() else f"{value:.7g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_shown(v)}" for k, v in value.items())
    return str(value)


def checklist_exit_status(rows: Sequence[CheckRow]) -> int:
    """0 all pass; 5 what is on board differs from the file; 6 a requirement or the vehicle's
    state fails (contract section 10)."""
    failed = [r for r in rows if r.status == "FAIL"]
    if any(r.kind == "on board" for r in failed):
        return 5
    return 6 if failed else 0


def _distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * _EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def _home_row(link, mission: Mission, timeouts: Timeouts) -> CheckRow:
    planned = mission.home
    expected = f"{planned.lat_deg:.7f}, {planned.lon_deg:.7f}, {planned.alt_amsl_m:.1f} m AMSL"
    home = link._home_position(timeouts)
    if home is None:
        return CheckRow("home", "unknown", expected, None, "the vehicle reports no home yet")
    lat, lon, alt = home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1e3
    horizontal_m = _distance_m(planned.lat_deg, planned.lon_deg, lat, lon)
    vertical_m = alt - planned.alt_amsl_m
    ok = horizontal_m <= HOME_HORIZONTAL_TOLERANCE_M and abs(vertical_m) <= (
        HOME_VERTICAL_TOLERANCE_M
    )
    return CheckRow(
        "home",
        "ok" if ok else "FAIL",
        expected,
        f"{lat:.7f}, {lon:.7f}, {alt:.1f} m AMSL",
        f"{horizontal_m:.1f} m from the plan's home, {vertical_m:+.1f} m "
        f"(within {HOME_HORIZONTAL_TOLERANCE_M:g} m / {HOME_VERTICAL_TOLERANCE_M:g} m)",
    )


def _on_board_rows(link, mission: Mission, timeouts: Timeouts) -> list[CheckRow]:
    parts, absent = link._parts_to_send(mission, None, None)
    rows = []
    for name, part in parts:
        items = replace(part, autopilot=link.info.autopilot).link_items()
        check = f"{name} on board"
        expected = f"the file's {len(items)} {_PART_WORDS[name]}"
        try:
            received = link._download_items(int(part.mission_type), timeouts, None)
        except (LinkError, MissionRejectedError) as exc:
            if isinstance(exc, LinkError) and name == "mission":
                raise
            rows.append(CheckRow(check, "unknown", expected, None, str(exc), "on board"))
            continue
        diffs = compare_items(
            items, received.items, link.dialect, mission_type=int(part.mission_type)
        )
        if diffs:
            shown = "; ".join(str(d) for d in diffs[:3])
            rows.append(
                CheckRow(
                    check,
                    "FAIL",
                    expected,
                    f"{len(received.items)} items",
                    f"read back, {len(diffs)} differences: {shown}",
                    "on board",
                )
            )
        else:
            rows.append(
                CheckRow(
                    check,
                    "ok",
                    expected,
                    f"{len(received.items)} items",
                    "read back and compared as upload does: identical",
                    "on board",
                )
            )
    for name in absent:
        kind = mavlink.MAV_MISSION_TYPE_FENCE if name == "fence" else mavlink.MAV_MISSION_TYPE_RALLY
        check = f"{name} on board"
        try:
            received = link._download_items(kind, timeouts, None)
        except (LinkError, MissionRejectedError) as exc:
            rows.append(CheckRow(check, "unknown", "none", None, str(exc), "on board"))
            continue
        held = len(received.items)
        rows.append(
            CheckRow(
                check,
                "ok" if held == 0 else "FAIL",
                "none",
                f"{held} items",
                "the file has none"
                + ("" if held == 0 else f"; the vehicle still holds {held} from before"),
                "on board",
            )
        )
    return rows


def _request(link, message_id: int, wanted: str, timeouts: Timeouts):
    """Ask for one message (MAV_CMD_REQUEST_MESSAGE) until it comes; None when the vehicle
    refuses the request or the patience runs out (a streamed copy counts too)."""
    conn, clock = link.connection, link._clock
    request = mavlink.MAVLink_command_long_message(
        link.info.system_id,
        link.info.component_id,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        0,
        message_id,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    deadline = clock() + timeouts.handshake_s * (timeouts.retries + 1)
    next_send = clock()
    while clock() < deadline:
        if clock() >= next_send:
            conn.send(request)
            next_send = clock() + timeouts.handshake_s
        msg = conn.recv(_POLL_S)
        if msg is None or msg.get_srcSystem() != link.info.system_id:
            continue
        if msg.get_type() == wanted:
            return msg
        if (
            msg.get_type() == "COMMAND_ACK"
            and msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE
            and msg.result
            in (mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED)
        ):
            return None
    return None


def _gps_row(link, timeouts: Timeouts) -> CheckRow:
    expected = f"3D fix, >= {GPS_MIN_SATELLITES} satellites"
    gps = _request(link, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, "GPS_RAW_INT", timeouts)
    if gps is None:
        return CheckRow("GPS", "unknown", expected, None, "the vehicle sent no GPS_RAW_INT")
    fix = mavlink.enums["GPS_FIX_TYPE"].get(gps.fix_type)
    fix_name = fix.name.removeprefix("GPS_FIX_TYPE_") if fix is not None else str(gps.fix_type)
    sats = gps.satellites_visible
    ok = gps.fix_type >= mavlink.GPS_FIX_TYPE_3D_FIX and sats >= GPS_MIN_SATELLITES
    return CheckRow(
        "GPS",
        "ok" if ok else "FAIL",
        expected,
        f"{fix_name}, {sats} satellites",
        "the mission's positions need a 3D fix" if not ok else "GPS_RAW_INT",
    )


def _battery_row(link, need_pct: float | None, timeouts: Timeouts) -> CheckRow:
    expected: object = f">= {need_pct:.0f} %" if need_pct is not None else "the estimate's need"
    status = _request(link, mavlink.MAVLINK_MSG_ID_SYS_STATUS, "SYS_STATUS", timeouts)
    remaining = None if status is None else int(status.battery_remaining)
    if remaining is None or remaining < 0:
        return CheckRow(
            "battery", "unknown", expected, None, "the vehicle reports no battery remaining"
        )
    found = f"{remaining} %"
    if need_pct is None:
        return CheckRow(
            "battery", "unknown", expected, found, "no estimate for a mission file (plan a scenario)"
        )
    ok = remaining >= need_pct
    return CheckRow(
        "battery",
        "ok" if ok else "FAIL",
        expected,
        found,
        "the estimate's energy plus the reserve, as a share of the battery",
    )


def _armed_row(link) -> CheckRow:
    armed = link.info.armed
    return CheckRow(
        "armed",
        "FAIL" if armed else "ok",
        "disarmed",
        "armed" if armed else "disarmed",
        "a pre-flight check is for a vehicle on the ground"
        if armed
        else "from its HEARTBEAT",
    )


def preflight_checklist(
    link,
    mission: Mission,
    requirements: Sequence[VehicleRequirement],
    *,
    battery_need_pct: float | None = None,
    timeouts: Timeouts | None = None,
) -> tuple[CheckRow, ...]:
    """Read the vehicle and check it against ``mission`` and its ``requirements``.

    Args:
        link: a connected :class:`~mavplan.link.client.VehicleLink`.
        battery_need_pct: the battery share the estimate needs, reserve included (None: a
            mission file without an estimate).

    Raises:
        LinkError: the vehicle stops answering (exit 4).
    """
    timeouts = timeouts or link.timeouts
    rows: list[CheckRow] = []
    for check in check_requirements(link, requirements, timeouts=timeouts):
        row = check.as_row()
        rows.append(
            CheckRow(
                str(row["check"]),
                check.status,
                row["expected"],
                row["found"],
                str(row["why"])
                + (" (the vehicle has no such parameter)" if check.status == "unknown" else ""),
                "requirement",
            )
        )
    rows.append(_home_row(link, mission, timeouts))
    rows.extend(_on_board_rows(link, mission, timeouts))
    rows.append(_gps_row(link, timeouts))
    rows.append(_battery_row(link, battery_need_pct, timeouts))
    rows.append(_armed_row(link))
    return tuple(rows)
