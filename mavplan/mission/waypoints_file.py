"""Mission Planner / QGroundControl ``.waypoints`` files (``QGC WPL 110``), strings in and out.

The format, as its readers enforce it:

* first line ``QGC WPL 110``;
* then one line per item: ``index current frame command p1 p2 p3 p4 lat lon alt
  autocontinue``, exactly 12 fields separated by **tabs** (QGroundControl's
  ``MissionItem::load`` and MAVSDK's ``parse_mission_planner_line`` split on tabs only and
  refuse any other count; pymavlink's ``mavwp`` splits on any whitespace);
* line 0 is home, ``MAV_FRAME_GLOBAL`` with its altitude AMSL, ``current`` 1. QGroundControl
  turns line 0 into the planned home for every firmware (PX4 too) and ArduPilot stores it as
  seq 0, so home is :attr:`Mission.home` here and never one of the items.

Choices made for the readers:

* latitude and longitude are written from the 1e-7 degree integers with 8 decimals (6
  decimals would be 0.1 m of error), digit for digit, no float rounding;
* other numbers are written in the shortest positional form that reads back to the same
  double (``2``, ``46.958``, ``-1``): no exponents, no locale;
* NaN is written ``NaN``: Mission Planner (.NET's ``double.Parse``) and Java readers
  (``Double.parseDouble``) accept that spelling only and refuse the line with ``nan``
  (pymavlink issue 1096), while QGroundControl (``QString::toDouble``), MAVSDK (``strtod``)
  and ``mavwp`` (``float``) read any case. Only PX4 missions hold NaN (a yaw that keeps the
  heading mode); the builder writes 0 for ArduPilot. Both spellings are read;
* lines end with ``\\n`` alone: MAVSDK's reader would keep a ``\\r`` in the autocontinue field
  and refuse the line.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from decimal import ROUND_HALF_UP, Decimal
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import dialect_for, named_dialect
from mavplan.errors import MissionFileError
from mavplan.mission.commands import mission_command_problem
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.mission.plan_file import (
    SUPPORTED_FILE_FRAMES,
    altitude_problem,
    check_item_writable,
    check_mission_writable,
    command_param_problem,
    frame_name,
    param_problem,
)
from mavplan.validation import INT32_MAX, MAX_NUMBER_CHARS, UINT16_MAX, Problem
from mavplan.validation import number_text as check_number_text
from mavplan.vehicles import frame_profile

HEADER = "QGC WPL 110"
FIELD_COUNT = 12
#: Largest .waypoints text, in characters (65,535 lines of about 120).
MAX_WAYPOINTS_CHARS = 16 * 1024 * 1024
#: Item lines after home: MISSION_COUNT is a uint16 and ArduPilot counts home in it.
MAX_ITEM_LINES = UINT16_MAX - 1


def e7_text(value_e7: int) -> str:
    """Degrees with 8 decimals from 1e-7 degree integers, exactly (no float rounding).

    >>> e7_text(241203000), e7_text(-1206736001), e7_text(-5)
    ('24.12030000', '-120.67360010', '-0.00000050')
    """
    sign = "-" if value_e7 < 0 else ""
    whole, fraction = divmod(abs(int(value_e7)), 10**7)
    return f"{sign}{whole}.{fraction:07d}0"


def number_text(value: float) -> str:
    """The shortest positional text that reads back to the same double; ``nan`` for NaN.

    >>> number_text(2.0), number_text(46.958), number_text(-1.0), number_text(1e-05), number_text(float("nan"))
    ('2', '46.958', '-1', '0.00001', 'NaN')
    """
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        raise ValueError(f"{value} cannot be written to a .waypoints file")
    if value == 0:
        return "0"  # also for -0.0
    return np.format_float_positional(float(value), trim="-")


def _line(index: int, current: int, item: MissionItem) -> str:
    if item.is_global:
        x, y = e7_text(item.lat_e7), e7_text(item.lon_e7)
    else:
        # MAV_FRAME_MISSION: x and y are raw integer params (MISSION_ITEM_INT carries them so);
        # written with 8 decimals like every other line's lat/lon, as Mission Planner does.
        x, y = f"{int(item.lat_e7)}.00000000", f"{int(item.lon_e7)}.00000000"
    fields = [
        str(index),
        str(current),
        str(int(item.frame)),
        str(int(item.command)),
        *(number_text(p) for p in item.params),
        x,
        y,
        number_text(item.alt_m),
        "1" if item.autocontinue else "0",
    ]
    return "\t".join(fields)


def format_waypoints(mission: Mission) -> str:
    """The ``QGC WPL 110`` text of a mission: header, home as line 0, then the items.

    Args:
        mission: a flight mission (``mission_type`` ``MAV_MISSION_TYPE_MISSION``).

    Returns:
        The text, one ``\\n``-terminated line each; the same mission gives the same text.

    Raises:
        ValueError: an item no file can hold (infinite param, unsupported frame), or a
            fence/rally mission.
    """
    check_mission_writable(mission, "to a .waypoints file")
    lines = [HEADER, _line(0, 1, mission.home.as_item())]
    for seq, item in enumerate(mission.items, start=1):
        check_item_writable(item, f"item {seq - 1}")
        lines.append(_line(seq, 0, item))
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- parsing


def _enum_number(value: int | str | None, generic: int, number_of: Callable[[str], int]) -> int:
    """A MAV_AUTOPILOT / MAV_TYPE given as a number or a name (``number_of`` looks it up; its
    KeyError, which names the choices, becomes a ValueError); None is ``generic``."""
    if value is None:
        return generic
    if isinstance(value, str):
        try:
            return number_of(value)
        except KeyError as exc:
            raise ValueError(exc.args[0]) from None
    return int(value)


def _autopilot_number(autopilot: int | str | None) -> int:
    return _enum_number(
        autopilot, mavlink.MAV_AUTOPILOT_GENERIC, lambda name: dialect_for(name).mav_autopilot
    )


def _vehicle_type_number(vehicle_type: int | str | None) -> int:
    return _enum_number(
        vehicle_type, mavlink.MAV_TYPE_GENERIC, lambda name: frame_profile(name).mav_type
    )


class _LineReader:
    """The fields of one line, each checked by :mod:`mavplan.validation`'s rules: its text's
    shape (ASCII digits, at most ``MAX_NUMBER_CHARS`` characters) first, so a 5000-digit index or a latitude of
    ``1e999990`` is refused before any conversion."""

    def __init__(self, source: str, line_number: int, fields: list[str]):
        self.source = source
        self.where = f"line {line_number}"
        self.fields = fields

    def fail(self, problem: str) -> MissionFileError:
        return MissionFileError(self.source, self.where, problem)

    def integer(self, i: int, name: str, *, lo: int, hi: int) -> int:
        text = self.fields[i]
        try:
            value = int(check_number_text(text, integer=True))
        except Problem:
            value = None
        if value is None or not lo <= value <= hi:
            raise self.fail(
                f"field {i + 1} ({name}) must be a whole number from {lo} to {hi}, not {text[:40]!r}"
            )
        return value

    def number(self, i: int, name: str, *, nan_ok: bool = True) -> float:
        text = self.fields[i]
        if nan_ok and text.lower() == "nan":
            return math.nan
        if not text.isascii() or len(text) > MAX_NUMBER_CHARS or not _shape_ok(text):
            allowed = "a number or NaN" if nan_ok else "a number"
            hint = " (write a decimal point, not a comma)" if "," in text else ""
            raise self.fail(f"field {i + 1} ({name}) must be {allowed}, not {text[:40]!r}{hint}")
        value = float(text)
        if math.isinf(value):
            raise self.fail(f"field {i + 1} ({name}) {text} is too large (beyond 1.8e308)")
        return value

    def param(self, i: int, name: str) -> float:
        value = self.number(i, name)
        problem = param_problem(value)
        if problem:
            raise self.fail(f"field {i + 1} ({name}) {problem}")
        return value

    def altitude(self, i: int) -> float:
        value = self.number(i, "altitude", nan_ok=False)
        problem = altitude_problem(value)
        if problem:
            raise self.fail(f"field {i + 1} {problem}")
        return value

    def degrees_e7(self, i: int, name: str, limit_deg: int) -> int:
        text = self.fields[i]
        if not text.isascii() or len(text) > MAX_NUMBER_CHARS or not _shape_ok(text):
            raise self.fail(
                f"field {i + 1} ({name}) must be a number of degrees, not {text[:40]!r}"
            )
        value = Decimal(text)
        # Compared before scaling: 1e999990 would otherwise become a million-digit integer.
        if abs(value) > limit_deg:
            raise self.fail(f"field {i + 1} ({name}) {text} is outside [-{limit_deg}, {limit_deg}]")
        # Decimal: the text's digits become 1e-7 degrees exactly, rounded half away from
        # zero as MAVSDK's std::round does.
        return int((value * 10**7).to_integral_value(rounding=ROUND_HALF_UP))

    def raw_integer_param(self, i: int, name: str, frame: int) -> int:
        value = self.number(i, name, nan_ok=False)
        if value != int(value) or abs(value) > INT32_MAX:
            raise self.fail(
                f"field {i + 1} ({name}) is {self.fields[i]}; in {frame_name(frame)} it travels as a "
                "32-bit integer, so it must be a whole number"
            )
        return int(value)


def _shape_ok(text: str) -> bool:
    try:
        check_number_text(text)
    except Problem:
        return False
    return True


def _parse_item_line(source: str, line_number: int, text: str, expected_index: int) -> MissionItem:
    fields = text.split("\t")
    r = _LineReader(source, line_number, fields)
    if len(fields) != FIELD_COUNT:
        plural = "" if len(fields) == 1 else "s"
        problem = f"has {len(fields)} tab-separated field{plural}; expected {FIELD_COUNT}"
        if len(text.split()) == FIELD_COUNT:
            problem += (
                " (they are separated by spaces; QGroundControl and MAVSDK split on tabs only)"
            )
        raise r.fail(problem)
    index = r.integer(0, "index", lo=0, hi=65535)
    if index != expected_index:
        raise r.fail(
            f"index is {index}; expected {expected_index} (indexes count up from 0, home first)"
        )
    r.integer(1, "current", lo=0, hi=1)
    frame = r.integer(2, "frame", lo=0, hi=255)
    if frame not in SUPPORTED_FILE_FRAMES:
        raise r.fail(
            f"frame {frame} ({frame_name(frame)}) is not supported; expected a global frame "
            "(0, 3, 10 or their _INT twins) or 2 (MAV_FRAME_MISSION)"
        )
    command = r.integer(3, "command", lo=0, hi=UINT16_MAX)
    not_mission = mission_command_problem(command)
    if not_mission and expected_index > 0:  # line 0 is home, whatever command it names
        raise r.fail(f"field 4 (command) {not_mission}")
    params = (
        r.param(4, "param1"),
        r.param(5, "param2"),
        r.param(6, "param3"),
        r.param(7, "param4"),
    )
    bad_param = command_param_problem(command, params)
    if bad_param:
        raise r.fail(f"field {5 + bad_param[0]} (param{1 + bad_param[0]}) {bad_param[1]}")
    probe = MissionItem(command=command, frame=frame)
    if probe.is_global:
        lat_e7 = r.degrees_e7(8, "latitude", 90)
        lon_e7 = r.degrees_e7(9, "longitude", 180)
        alt_m = r.altitude(10)
    else:
        lat_e7 = r.raw_integer_param(8, "param5", frame)
        lon_e7 = r.raw_integer_param(9, "param6", frame)
        alt_m = r.param(10, "param7")
    autocontinue = r.integer(11, "autocontinue", lo=0, hi=1)
    return MissionItem(
        command=command,
        frame=frame,
        params=params,
        lat_e7=lat_e7,
        lon_e7=lon_e7,
        alt_m=alt_m,
        autocontinue=bool(autocontinue),
    )


def parse_waypoints(
    text: str,
    source: str,
    *,
    autopilot: int | str | None = None,
    vehicle_type: int | str | None = None,
) -> Mission:
    """Read a ``QGC WPL 110`` text into a :class:`Mission`.

    Blank lines and ``#`` comment lines (``mavwp`` writes those) are skipped.

    Args:
        text: the file's content.
        source: where it came from (a path or ``<string>``), for error messages.
        autopilot: the vehicle's autopilot, ``MAV_AUTOPILOT`` number or ``px4``/``ardupilot``;
            the file does not say. None gives ``MAV_AUTOPILOT_GENERIC`` (unknown: the caller
            must decide, e.g. from the vehicle's HEARTBEAT, before uploading).
        vehicle_type: ``MAV_TYPE`` number or ``quad``/``hexa``/``octo``; None gives
            ``MAV_TYPE_GENERIC``.

    Returns:
        The mission: line 0 as :attr:`Mission.home`, the other lines as items. Its speeds are
        the first ``DO_CHANGE_SPEED``'s, else the autopilot's default mission speed.

    Raises:
        MissionFileError: the text is not a file QGroundControl and MAVSDK would load; the
            message names the line and what is wrong.
        ValueError: an unknown ``autopilot`` or ``vehicle_type`` name.
    """
    source = str(source)
    autopilot_number = _autopilot_number(autopilot)
    vehicle_number = _vehicle_type_number(vehicle_type)
    if not text.strip():
        raise MissionFileError(source, "", f"the file is empty; expected a first line {HEADER!r}")
    if len(text) > MAX_WAYPOINTS_CHARS:
        raise MissionFileError(
            source,
            "",
            f"is {len(text):,} characters long; a .waypoints file has at most "
            f"{MAX_WAYPOINTS_CHARS:,}",
        )
    lines = text.split("\n")
    header = lines[0].removesuffix("\r").removeprefix("\ufeff")
    if header != HEADER:
        raise MissionFileError(source, "line 1", f"must be {HEADER!r}, not {header[:40]!r}")

    home: HomePosition | None = None
    items: list[MissionItem] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.removesuffix("\r")
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        expected_index = 0 if home is None else len(items) + 1
        item = _parse_item_line(source, number, line, expected_index)
        if home is None:
            if item.frame != mavlink.MAV_FRAME_GLOBAL:
                raise MissionFileError(
                    source,
                    f"line {number}",
                    f"home (index 0) must be in frame {mavlink.MAV_FRAME_GLOBAL} (MAV_FRAME_GLOBAL, "
                    f"altitude AMSL), not {item.frame} ({frame_name(item.frame)})",
                )
            home = HomePosition(lat_e7=item.lat_e7, lon_e7=item.lon_e7, alt_amsl_m=item.alt_m)
        else:
            if len(items) >= MAX_ITEM_LINES:
                raise MissionFileError(
                    source,
                    f"line {number}",
                    f"more than {MAX_ITEM_LINES:,} items; MISSION_COUNT (home included) is 16 bits",
                )
            items.append(item)
    if home is None:
        raise MissionFileError(source, "", "no home line (index 0) after the header")

    dialect = named_dialect(autopilot_number)
    speed_m_s = next(
        (
            item.params[1]
            for item in items
            if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and item.params[1] > 0
        ),
        dialect.default_mission_speed_m_s if dialect is not None else None,
    )
    speeds: dict[str, Any] = (
        {} if speed_m_s is None else {"cruise_speed_m_s": speed_m_s, "hover_speed_m_s": speed_m_s}
    )
    return Mission(
        items=tuple(items),
        home=home,
        autopilot=autopilot_number,
        vehicle_type=vehicle_number,
        **speeds,
    )
