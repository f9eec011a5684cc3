"""What the commands share: loading and planning a scenario file, the link flags, progress
bars on stderr, the rows a person reads for link items, argparse types from library parsers."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from mavplan.errors import InputError, status_name

if TYPE_CHECKING:
    from mavplan.mission.requirements import VehicleRequirement

log = logging.getLogger("mavplan")


SCENARIO_SUFFIXES = (".yaml", ".yml", ".json")


_status_name = status_name  # the ``status`` of the ``--json`` object for each error class


def _emit_json(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False, default=str) + "\n")
    sys.stdout.flush()


def _plan_summary(planned, files: list[Path], estimate=None) -> dict:
    """The ``--json`` object of a plan (contract keys plus ``estimate``, ``waypoints``...)."""
    from mavplan.summary import summarize

    return summarize(planned, files, estimate).as_json()


def _load_and_plan(path: str, seed: int | None, algorithm: str | None, quality: str | None = None):
    """Load, plan, and refuse a mission the battery cannot fly (exit 3, nothing written).

    ``quality`` (``--quality``) replaces the scenario's ``planner.quality`` when given.

    Returns:
        (scenario, planned mission, flight estimate).
    """
    from mavplan.pipeline import plan_mission
    from mavplan.scenario import load_scenario

    scenario = load_scenario(path)
    planned = plan_mission(scenario, seed=seed, algorithm=algorithm, quality=quality)
    assert planned.estimate is not None  # plan_mission estimates (and refuses past the battery)
    return planned.plan.scenario, planned, planned.estimate  # rtl_altitude: auto resolved


def _read_signing_key(args):
    """``--signing-key``: a file holding the key, or else a passphrase (hashed as MAVProxy does).

    An argument that looks like a path but names no file is an error, not a passphrase, so a
    mistyped key file cannot silently become a different key.
    """
    value = getattr(args, "signing_key", None)
    if value is None:
        return None
    if not value.strip():
        raise InputError("--signing-key", "", "empty key: give a key file or a passphrase")
    from mavplan.link.signing import load_signing_key, passphrase_to_key

    if Path(value).is_dir():
        raise InputError(value, "--signing-key", "is a directory, not a key file")
    if Path(value).exists():  # a FIFO or a device is refused by the reader, by name
        return load_signing_key(value)
    if "/" in value or "\\" in value or Path(value).suffix:
        raise InputError(value, "--signing-key", "no such key file")
    log.info("--signing-key is not a file: using it as a passphrase")
    return passphrase_to_key(value)


def _mission_from_file(args):
    """A Mission from a .plan, .waypoints or scenario file (planned on the spot).

    Returns:
        (mission, plan summary): the summary (as ``mavplan plan --json`` has it) when FILE is
        a scenario, else None.
    """
    from mavplan.mission.files import read_mission_file, write_mission_files
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    path = Path(args.file)
    if path.suffix.lower() in SCENARIO_SUFFIXES:
        scenario, planned, estimate = _load_and_plan(str(path), args.seed, None)
        if planned.parts:
            # One mission per landing (PX4 takes no takeoff after a landing): each is flown
            # from where the previous one landed, so they go up one at a time.
            raise InputError(
                str(path),
                "mission.split_at_landings",
                f"the scenario is {len(planned.parts)} missions, one per landing: write them "
                f"with mavplan plan, then upload {scenario.name}.1.plan, {scenario.name}.2.plan, "
                "... one at a time, each once the vehicle has landed from the previous one",
            )
        files = []
        if args.output:
            files = write_mission_files(planned.mission, Path(args.output), scenario.name)
            for f in files:
                log.info("wrote %s", f)
        return planned.mission, _plan_summary(planned, files, estimate)
    autopilot = AUTOPILOTS[args.autopilot].mav_autopilot if args.autopilot else None
    vehicle_type = FRAMES[args.frame].mav_type if args.frame else None
    return read_mission_file(path, autopilot=autopilot, vehicle_type=vehicle_type), None


class _ProgressBar:
    """A progress bar on stderr (``label [#####.....] done/total``), redrawn in place.

    Call it with (done, total); :meth:`close` ends a bar left unfinished (an error or Ctrl-C)
    so that the next message starts on its own line.
    """

    WIDTH = 30

    def __init__(self, label: str):
        self.label = label
        self._open = False

    def __call__(self, done: int, total: int) -> None:
        filled = int(self.WIDTH * done / total) if total else self.WIDTH
        bar = "#" * filled + "." * (self.WIDTH - filled)
        sys.stderr.write(f"\r{self.label} [{bar}] {done}/{total}")
        self._open = done < total
        if not self._open:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self._open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._open = False


def _progress_printer(enabled: bool, label: str) -> _ProgressBar | None:
    """A progress bar on stderr when it is a terminal; nothing in a pipe or with --json."""
    if not enabled or not sys.stderr.isatty():
        return None
    return _ProgressBar(label)


class _Interrupted(Exception):
    """Ctrl-C during a transfer, with what it means for the vehicle (exit 1)."""


def _cancelled_message(operation: str, url: str, autopilot=None) -> str:
    if operation == "upload":
        from mavplan.link import cancelled_upload_message

        return (
            f"interrupted: the upload to {url} (or its read-back) was cancelled on the vehicle "
            f"with MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED); if the upload was not finished, "
            f"{cancelled_upload_message(autopilot or 0)}: check with mavplan download"
        )
    return (
        f"interrupted: the download from {url} was cancelled with "
        f"MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED); nothing was written"
    )


def _timeouts(args):
    """The mission protocol's time-outs: the defaults, or the slow-radio preset."""
    if not getattr(args, "slow_link", False):
        return None
    from mavplan.link import SLOW_LINK_TIMEOUTS

    return SLOW_LINK_TIMEOUTS


def _link_options(args) -> dict:
    return dict(
        baud=args.baud,
        source_system=args.source_system,
        source_component=args.source_component,
        signing_key=_read_signing_key(args),
        heartbeat_timeout_s=args.heartbeat_timeout,
    )


def _describe_items(items, autopilot: int | None = None) -> list[dict]:
    """Link items (seq order) as rows a person or a script can read: ``summary`` is what the
    item means (``lat lon alt`` for a position, ``speed 10 m/s`` for a DO_CHANGE_SPEED)."""
    from mavplan.dialects import dialect_for
    from mavplan.mission.commands import command_name
    from mavplan.mission.describe import has_position, item_summary

    # ArduPilot's seq 0 is its home (AMSL), not a place it flies to.
    home_at_0 = autopilot is not None and dialect_for(autopilot).home_in_mission
    rows = []
    for seq, item in enumerate(items):
        summary = item_summary(item)
        if home_at_0 and seq == 0:
            summary += " (home, AMSL)"
        # ArduPilot's own commands too (the ardupilotmega names, a superset of common's).
        name = command_name(item.command)
        if name.startswith("unknown"):
            name = str(item.command)
        rows.append(
            {
                "seq": seq,
                "command": name.removeprefix("MAV_CMD_"),
                "frame": item.frame,
                "params": [None if p != p else p for p in item.params],
                "lat_deg": item.lat_deg,
                "lon_deg": item.lon_deg,
                "alt_m": item.alt_m,
                "position": has_position(item),
                "summary": summary,
            }
        )
    return rows


def _airspace_listing(airspace, part: str, count: int, verb: str) -> list[str]:
    """``the vehicle VERB N fence items:`` and one indented line per zone (or rally point)."""
    from mavplan.mission.describe import airspace_lines

    words = "fence items" if part == "fence" else "rally points"
    shown = airspace_lines(airspace, fence=part == "fence", rally=part == "rally")
    return [f"the vehicle {verb} {count} {words}" + (":" if shown else "")] + [
        f"  {line}" for line in shown
    ]


def _free_udp_port() -> int:
    from mavplan.sim import free_udp_port

    return free_udp_port()


@contextlib.contextmanager
def _flag_names(url_flag: str = "--connect", file: str | None = None):
    """Errors of the library about a value the user gave by a flag or a file: name them."""
    from mavplan.link.connection import ConnectionUrlError, SourceAddressError

    try:
        yield
    except ConnectionUrlError as exc:
        raise InputError(url_flag, "", f"{exc.url!r}: {exc.problem}") from None
    except SourceAddressError as exc:
        raise InputError(
            "--source-system/--source-component", "", f"{exc.address}: {exc.problem}"
        ) from None
    except InputError as exc:
        if file is not None and exc.source == "mission":
            raise InputError(file, exc.key_path, exc.problem) from None
        raise


def _library_type(parse):
    """An argparse type from a library parser: its ValueError becomes argparse's message."""

    def convert(text: str):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = parse.__name__
    return convert


# -- the vehicle's parameters (contract section 10): upload and check share these --------
def add_param_options(p: argparse.ArgumentParser) -> None:
    """``--set-params``, ``--reboot``, ``--ignore-params`` (``upload``)."""
    p.add_argument(
        "--set-params",
        action="store_true",
        help="before the upload, set the vehicle's parameters the mission needs (each "
        "confirmed and read again); prints NAME old -> new",
    )
    p.add_argument(
        "--reboot",
        action="store_true",
        help="with --set-params: reboot the vehicle when a parameter set needs it "
        "(GRIP_ENABLE, PD_GRIPPER_EN), wait for it, read again, then upload",
    )
    p.add_argument(
        "--ignore-params",
        action="store_true",
        help="upload even when the vehicle's parameters are not as the mission needs (warns)",
    )


def check_param_options(args: argparse.Namespace) -> None:
    """Refuse option combinations that mean nothing (exit 2)."""
    if getattr(args, "reboot", False) and not getattr(args, "set_params", False):
        raise InputError("--reboot", "", "--reboot reboots after --set-params; give both")
    if getattr(args, "ignore_params", False) and getattr(args, "set_params", False):
        raise InputError(
            "--ignore-params", "", "give either --set-params or --ignore-params, not both"
        )


def requirement_from_json(row: dict) -> VehicleRequirement:
    """A requirement from its ``--json`` ``vehicle_requirements`` entry."""
    from mavplan.mission.requirements import VehicleRequirement

    return VehicleRequirement(
        param=str(row["param"]),
        need=row["need"],
        value=float(row["value"]),
        set_to=float(row["set_to"]),
        why=str(row["why"]),
        reboot=bool(row.get("reboot", False)),
        any_of=tuple(row.get("any_of", ())),
    )


def requirements_of(mission, plan_summary: dict | None) -> tuple[VehicleRequirement, ...]:
    """The FILE's requirements: a scenario's from its plan (naming its keys), a mission file's
    from its items, fence and rally points."""
    if plan_summary is not None and "vehicle_requirements" in plan_summary:
        return tuple(requirement_from_json(r) for r in plan_summary["vehicle_requirements"])
    from mavplan.mission.setup import requirements_from_items

    return tuple(requirements_from_items(mission))


def setup_lines(report) -> list[str]:
    """What the set-up step says on stdout."""
    lines = [f"set {line} (the vehicle confirmed it)" for line in report.changed_lines()]
    if report.rebooted:
        lines.append("rebooted the vehicle; it came back and was read again")
    met = sum(1 for c in report.checks if c.status == "ok")
    if report.checks:
        lines.append(
            f"vehicle parameters: {met} of {len(report.checks)} as the mission needs"
            + ("" if met == len(report.checks) else " (see the warnings)")
        )
    return lines


def setup_json(report) -> dict | None:
    return None if report is None else report.as_json()
