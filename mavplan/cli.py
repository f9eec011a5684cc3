"""The ``mavplan`` command: a thin shell over the Python API, and the only place that prints.

Exit statuses (``README.md``, "Commands"): 0 done; 2 invalid input; 3 no collision-free path within
the limits; 4 link failure; 5 the vehicle refused the mission; 1 anything else.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import logging
import os
import sys
from collections.abc import Callable
from pathlib import Path

from mavplan import __version__
from mavplan.errors import InputError, MavplanError, status_name

log = logging.getLogger("mavplan")


SCENARIO_SUFFIXES = (".yaml", ".yml", ".json")


_status_name = status_name  # the ``status`` of the ``--json`` object for each error class


def _emit_json(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False, default=str) + "\n")
    sys.stdout.flush()


# ---------------------------------------------------------------- plan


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
    from mavplan.estimate import estimate_mission, require_within_battery
    from mavplan.pipeline import plan_mission
    from mavplan.scenario import load_scenario

    scenario = load_scenario(path)
    planned = plan_mission(scenario, seed=seed, algorithm=algorithm, quality=quality)
    scenario = planned.plan.scenario  # with mission.rtl_altitude: auto resolved
    estimate = estimate_mission(scenario, planned.mission)
    require_within_battery(estimate, scenario.source)
    return scenario, planned, estimate


def _check_outdir(text: str) -> Path:
    """``-o``: a directory, or a path where one can be made (nothing on the way is a file)."""
    outdir = Path(text)
    for place in (outdir, *outdir.parents):
        if place.exists():
            if not place.is_dir():
                what = "names an existing file" if place == outdir else f"is under the file {place}"
                raise InputError("-o", "", f"{text!r} {what}; -o takes a directory")
            break
    return outdir


def _check_seed(seed: int | None) -> int | None:
    from mavplan.scenario.schema import MAX_SEED

    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise InputError("--seed", "", f"must be a whole number from 0 to 2**64 - 1, got {seed}")
    return seed


def cmd_plan(args: argparse.Namespace) -> dict:
    from mavplan.outputs import parse_formats, render_outputs, write_files_atomic
    from mavplan.summary import summarize

    try:
        formats = parse_formats(args.formats)
    except ValueError as exc:
        raise InputError("--formats", "", str(exc)) from None
    outdir = _check_outdir(args.output)
    seed = _check_seed(args.seed)
    scenario, planned, estimate = _load_and_plan(args.scenario, seed, args.algorithm, args.quality)
    try:
        files = write_files_atomic(outdir, render_outputs(planned, scenario.name, formats))
    except OSError as exc:
        raise InputError(
            "-o", "", f"cannot write into {args.output!r}: {exc.strerror or exc}"
        ) from None
    summary = summarize(planned, files, estimate)
    if not args.json:
        print(summary.text(verbose=args.verbose))
    return summary.as_json()


# ---------------------------------------------------------------- link commands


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

    if Path(value).is_file():
        return load_signing_key(value)
    if Path(value).is_dir():
        raise InputError(value, "--signing-key", "is a directory, not a key file")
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


def _held_airspace_lines(report) -> list[str]:
    """The fence and rally points the vehicle gave back after the upload, compactly."""
    from mavplan.mission.airspace import airspace_from_items

    lines = []
    for name in ("fence", "rally"):
        part = report.part(name)
        if part is None or part.read_back is None:
            continue
        items = part.read_back
        try:
            airspace = airspace_from_items(
                items if name == "fence" else (), items if name == "rally" else ()
            )
        except InputError:  # read back identical to what was sent: cannot happen, but say so
            lines.append(f"the vehicle now holds {len(items)} {name} items")
            continue
        lines.extend(_airspace_listing(airspace, name, len(items), "now holds"))
    return lines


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


def _start_embedded_sim(mission, signing_key=None, source: str = "mission"):
    """The simulated vehicle of ``upload --sim`` (see :func:`mavplan.sim.start_sim_for`)."""
    from mavplan.sim import start_sim_for

    return start_sim_for(mission, signing_key=signing_key, source=source)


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


_PART_WORDS = {"mission": "mission", "fence": "fence", "rally": "rally points"}


def _and(words: list[str]) -> str:
    return " and ".join(words) if len(words) < 3 else ", ".join(words[:-1]) + " and " + words[-1]


def _fence_json(fence) -> dict | None:
    if fence is None:
        return None
    return {
        "active": fence.active,
        "parameters": fence.parameters,
        "problems": list(fence.problems),
        "changed": {k: list(v) for k, v in fence.changed.items()},
        "unread": list(fence.unread),
    }


def _fence_lines(fence) -> list[str]:
    """What a person is told about whether the vehicle will act on the fence."""
    if fence is None:
        return []
    lines = [
        f"fence: set {name} {old:g} -> {new:g} (the vehicle confirmed it)"
        for name, (old, new) in fence.changed.items()
    ]
    values = ", ".join(f"{k} {v:g}" for k, v in fence.parameters.items())
    if fence.active:
        lines.append(f"fence: the vehicle will act on it ({values})")
    else:
        lines.extend(f"fence: {p.removeprefix('fence ')}" for p in fence.problems)
        if fence.problems:
            lines.append("fence: --enable-fence sets the parameters so that it does")
        lines.extend(
            f"fence: could not read {name}: whether the vehicle acts on it is unknown"
            for name in fence.unread
        )
    return lines


def cmd_upload(args: argparse.Namespace) -> dict:
    from mavplan.link import connect

    mission, plan_summary = _mission_from_file(args)
    options = _link_options(args)
    if args.sim:
        if args.connect:
            raise InputError("--connect", "", "give either --connect or --sim, not both")
        sim, link_url = _start_embedded_sim(mission, options["signing_key"], str(args.file))
    else:
        if not args.connect:
            raise InputError("--connect", "", "a connection string is required (or --sim)")
        sim, link_url = None, args.connect
    progress = _progress_printer(not args.json, "upload")
    try:
        with _flag_names(file=str(args.file)):
            link = connect(link_url, **options)
        try:
            with _flag_names(file=str(args.file)):
                report = link.upload(
                    mission,
                    only=args.only,
                    verify=not args.no_verify,
                    force=args.force,
                    progress=progress,
                    timeouts=_timeouts(args),
                    enable_fence=args.enable_fence,
                )
        except KeyboardInterrupt:
            raise _Interrupted(
                _cancelled_message("upload", link_url, link.info.autopilot)
            ) from None
        finally:
            if progress is not None:
                progress.close()
            autopilot = link.info.autopilot
            link.close()
    finally:
        if sim is not None:
            sim.stop()
    held = list(report.read_back) if report.read_back is not None else None
    fence_problems = set(report.fence.problems) if report.fence is not None else set()
    summary = {
        # A scenario FILE was planned here: its plan summary (as ``plan --json``) comes first.
        **(plan_summary or {}),
        "status": "ok",
        "connect": "sim" if args.sim else link_url,
        "mission_items": report.items,
        "verified": report.verified,
        "upload_time_s": round(report.elapsed_s, 3),
        "resends": report.resends,
        "parts": [
            {
                "part": part.part,
                "items": part.items,
                "upload_time_s": round(part.elapsed_s, 4),
                "verify_time_s": round(part.verify_s, 4),
                "resends": part.resends,
                "verified": part.verified,
                "warnings": list(part.warnings),
            }
            for part in report.parts
        ],
        "left_alone": list(report.left_alone),
        "fence": _fence_json(report.fence),
    }
    if held is not None:
        summary["vehicle_holds"] = _describe_items(held, autopilot)
    link_warnings = list(report.warnings)
    if link_warnings:
        summary["warnings"] = [*summary.get("warnings", []), *link_warnings]
    for warning in link_warnings:
        if warning not in fence_problems:  # said on stdout, with the fence's state
            log.warning("%s", warning)
    if not args.json:
        sent = _and([_PART_WORDS[p.part] for p in report.parts])
        them = "them" if len(report.parts) > 1 else "it"
        checked = f" and read {them} back: identical" if not args.no_verify else " (not read back)"
        print(f"uploaded the {sent} to {summary['connect']}{checked}")
        for part in report.parts:
            times = f"upload {part.elapsed_s:.3f} s"
            if part.verified:
                times += f", read-back {part.verify_s:.3f} s"
            print(f"  {part.part:8s} {part.items:4d} items   {times}")
        if report.left_alone:
            words = [_PART_WORDS[p] for p in report.left_alone]
            why = (
                f"--only {args.only}"
                if args.only
                else f"the file has no {_and(words).replace(' and ', ' or ')}"
            )
            verb = (
                "were left as they are"
                if len(words) > 1 or words == ["rally points"]
                else ("was left as it is")
            )
            print(f"the vehicle's {_and(words)} {verb} ({why})")
        for line in _fence_lines(report.fence):
            print(line)
        if held is not None and report.part("mission") is not None:
            print(f"the vehicle now holds {len(held)} mission items:")
            for row in summary["vehicle_holds"]:
                print(f"  {row['seq']:4d} {row['command']:22s} {row['summary']}")
        for line in _held_airspace_lines(report):
            print(line)
    return summary


def cmd_download(args: argparse.Namespace) -> dict:
    from mavplan.link import connect
    from mavplan.link.client import airspace_counts
    from mavplan.mission.airspace import Airspace
    from mavplan.mission.files import write_mission_file

    output = Path(args.output)
    if output.suffix.lower() not in (".plan", ".waypoints", ".txt"):
        raise InputError(str(output), "-o", "the output must be a .plan or .waypoints file")
    with _flag_names():
        link = connect(args.connect, **_link_options(args))
    progress = _progress_printer(not args.json, "download")
    try:
        mission = link.download(progress=progress, timeouts=_timeouts(args))
    except KeyboardInterrupt:
        raise _Interrupted(_cancelled_message("download", args.connect)) from None
    finally:
        if progress is not None:
            progress.close()
        link.close()
    from dataclasses import replace

    from mavplan.link import substitute_missing_home

    mission, warning = substitute_missing_home(mission)
    warnings = list(mission.extras.get("warnings", []))
    if warning:
        warnings.append(warning)
    fence_items, rally_points = airspace_counts(mission.airspace)
    held_airspace = mission.airspace
    is_plan = output.suffix.lower() == ".plan"
    if not is_plan and not mission.airspace.is_empty:
        warnings.append(
            f"the vehicle's fence ({fence_items} items) and rally points ({rally_points}) were "
            f"not written: a {output.suffix} file cannot hold them (download to a .plan)"
        )
        mission = replace(mission, airspace=Airspace())
    for w in warnings:
        log.warning("%s", w)
    path = write_mission_file(mission, output)
    if not args.json:
        what = f"{len(mission.link_items())} mission items"
        if is_plan:
            what += f", {fence_items} fence items and {rally_points} rally points"
        print(f"downloaded {what} into {path}")
    rows = _describe_items(mission.link_items(), mission.autopilot)
    if not args.json:
        print(f"the vehicle holds {len(rows)} mission items" + (":" if rows else ""))
        for row in rows:
            print(f"  {row['seq']:4d} {row['command']:22s} {row['summary']}")
        for part, count in (("fence", fence_items), ("rally", rally_points)):
            for line in _airspace_listing(held_airspace, part, count, "holds"):
                print(line)
    return {
        "status": "ok",
        "files": [str(path)],
        "mission_items": len(mission.link_items()),
        "fence_items": fence_items,
        "rally_points": rally_points,
        "airspace_written": is_plan,
        "home_source": mission.extras.get("home_source", "unknown"),
        "vehicle_holds": rows,
        **({"warnings": warnings} if warnings else {}),
    }


def cmd_sim(args: argparse.Namespace) -> dict:
    from mavplan.dialects import BY_NAME
    from mavplan.link.connection import check_url
    from mavplan.sim import DEFAULT_HOME, SimVehicle
    from mavplan.sim.params import parameter_problem

    with _flag_names():
        check_url(args.connect)
    key = _read_signing_key(args)
    parameters: dict[str, float] = {}
    for name, value in args.param:
        problem = parameter_problem(BY_NAME[args.autopilot], name, value)
        if problem is None and name in parameters:
            problem = "given twice"
        if problem is not None:
            raise InputError("--param", "", f"{name}={value:g}: {problem}")
        parameters[name] = value
    mission_only = args.no_fence_support or args.ignore_fence_requests

    def on_upload(mission_type: int, held: int) -> None:
        kind = {0: "mission", 1: "geofence", 2: "rally points"}.get(mission_type, "items")
        log.info("received a %s: the vehicle now holds %d items", kind, held)

    try:
        sim = SimVehicle(
            args.connect,
            frame=args.frame,
            autopilot=args.autopilot,
            capacity=args.capacity,
            faults=args.faults,
            seed=args.seed,
            signing_key=key,
            require_signing=key is not None,
            baud=args.baud,
            home=args.home,
            on_upload=on_upload,
            parameters=parameters,
            mission_types=(0,) if mission_only else (0, 1, 2),
            ignore_unsupported_types=args.ignore_fence_requests,
        )
    except ValueError as exc:
        raise InputError("mavplan sim", "", str(exc)) from None
    home = sim.home if args.home is None else args.home
    where = "ArduPilot SITL's default field" if home == DEFAULT_HOME else "--home"
    print(
        f"simulated {args.autopilot} {args.frame} on {args.connect}, home "
        f"{home.lat_deg:.7f}, {home.lon_deg:.7f}, {home.alt_amsl_m:g} m AMSL ({where}); "
        "Ctrl-C stops it",
        file=sys.stderr,
    )
    if mission_only:
        answer = "no answer" if args.ignore_fence_requests else "MAV_MISSION_UNSUPPORTED"
        print(f"it keeps the mission only: fence and rally get {answer}", file=sys.stderr)
    if parameters:
        values = ", ".join(f"{k} {v:g}" for k, v in sim.parameters.items())
        print(f"its fence parameters: {values}", file=sys.stderr)
    try:
        sim.run_forever()
    except OSError as exc:
        raise InputError("--connect", "", f"{args.connect!r}: cannot open: {exc}") from None
    except KeyboardInterrupt:
        pass
    return {"status": "ok"}


def _positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite number of seconds > 0")
    return value


def _item_count(text: str) -> int:
    """argparse type: a number of mission items >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of items") from None
    if not 0 <= value <= 0xFFFF:
        raise argparse.ArgumentTypeError(f"{value}: give a number of items from 0 to 65535")
    return value


def _library_type(parse):
    """An argparse type from a library parser: its ValueError becomes argparse's message."""

    def convert(text: str):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = parse.__name__
    return convert


def cmd_show(args: argparse.Namespace) -> dict:
    from mavplan.mission.files import WAYPOINTS_SUFFIXES, read_mission_file
    from mavplan.outputs import write_files_atomic
    from mavplan.views.build import view_of_mission
    from mavplan.views.show import RENDERERS, default_output, render_view

    source = Path(args.file)
    output = Path(args.output) if args.output else default_output(source)
    if output.suffix.lower() not in RENDERERS:
        raise InputError(str(output), "-o", f"the output must be one of {', '.join(RENDERERS)}")
    mission = read_mission_file(source)
    # A .waypoints file numbers its items by line, home being line 0.
    first_seq = 1 if source.suffix.lower() in WAYPOINTS_SUFFIXES else None
    try:
        view = view_of_mission(mission, source.name, first_seq)
    except ValueError as exc:
        raise InputError(str(source), "", str(exc)) from None
    written = write_files_atomic(output.parent, {output.name: render_view(view, output)})
    if not args.json:
        print(f"{source}: {view.subtitle}")
        print(f"  wrote {written[0]}")
    return {
        "status": "ok",
        "files": [str(p) for p in written],
        "positioned_items": len(view.waypoints),
    }


# ---------------------------------------------------------------- batch


class _BatchBar:
    """The batch progress line on stderr, redrawn in place at most ten times a second."""

    def __init__(self) -> None:
        self._drawn_at = 0.0
        self._width = 0

    def __call__(self, progress) -> None:
        import os
        import time

        from mavplan.batch import format_progress

        now = time.monotonic()
        if progress.done < progress.total and now - self._drawn_at < 0.1:
            return
        self._drawn_at = now
        line = format_progress(progress)
        # A line longer than the terminal would wrap, and "\r" would then redraw only its tail.
        try:
            columns = os.get_terminal_size(sys.stderr.fileno()).columns
        except OSError:
            columns = 0  # not known: draw it whole
        if columns > 20:
            line = line[: columns - 1]
        sys.stderr.write("\r" + line.ljust(self._width))
        sys.stderr.flush()
        self._width = len(line)

    def close(self) -> None:
        if self._width:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._width = 0


def cmd_batch(args: argparse.Namespace) -> dict:
    from mavplan.batch import Batch

    if args.scheduler and args.workers is not None:
        raise InputError(
            "--workers",
            "",
            "applies to the local cluster; with --scheduler the cluster's workers plan",
        )
    bar = _BatchBar() if not args.json and sys.stderr.isatty() else None
    batch = Batch(
        args.manifest,
        args.output,
        workers=args.workers,
        scheduler=args.scheduler,
        formats=args.formats,
        retry_failed=args.retry_failed,
        progress=bar,
    )
    try:
        for result in batch:
            if not result.ok:
                log.debug("%s: exit %d: %s", result.name, result.exit, result.record.get("error"))
    except KeyboardInterrupt:
        raise _Interrupted(
            f"interrupted: {batch.report.planned} mission(s) planned and recorded in "
            f"{batch.report.results_path}; run the same command again to plan the rest"
        ) from None
    finally:
        if bar is not None:
            bar.close()
    report = batch.report
    args.exit_status = report.exit_status
    if not args.json:
        exits = ", ".join(f"{n} exit {code}" for code, n in sorted(report.exits.items()))
        print(
            f"batch: {report.missions} missions ({exits}); planned {report.planned} now, "
            f"skipped {report.skipped} already done; {report.missions_per_s:.1f} missions/s on "
            f"{report.workers or 'no'} worker(s); results in {report.results_path}"
        )
        for failure in report.failures[:10]:
            print(f"  {failure['name']}: exit {failure['exit']}: {failure['error']}")
        if report.failed > 10:
            print(f"  ... {report.failed - 10} more failed: see {report.results_path}")
    return report.as_json()


# ---------------------------------------------------------------- parser


def _lazy_choice(module: str, table: str) -> Callable[[str], str]:
    """An argparse ``type`` accepting the names of ``module.table``, imported when a value is
    given (so that ``--help`` does not import the planner to list them): ``--algorithm``
    (:data:`mavplan.pipeline.ALGORITHMS`), ``--quality``
    (:data:`mavplan.planning.anytime.QUALITIES`)."""

    def check(value: str) -> str:
        names = getattr(importlib.import_module(module), table)
        if value not in names:
            listed = ", ".join(repr(name) for name in names)
            raise argparse.ArgumentTypeError(f"invalid choice: {value!r} (choose from {listed})")
        return value

    return check


class _LazyArgumentsParser(argparse.ArgumentParser):
    """A subcommand's parser whose options are added on first use (parsing or help), so that
    ``mavplan plan --help`` does not import what ``mavplan sim`` needs."""

    def __init__(self, *args, populate=None, **kwargs):
        super().__init__(*args, **kwargs)
        self._populate = populate

    def _ensure_arguments(self) -> None:
        if self._populate is not None:
            populate, self._populate = self._populate, None
            populate(self)

    def parse_known_args(self, args=None, namespace=None):
        self._ensure_arguments()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self._ensure_arguments()
        return super().format_help()

    def format_usage(self) -> str:
        self._ensure_arguments()
        return super().format_usage()


def _sim_arguments(p: argparse.ArgumentParser) -> None:
    """``mavplan sim``'s options. They need :mod:`mavplan.sim` (pymavlink's mavutil, numpy),
    so they are added only when ``sim`` is the command (see :class:`_LazyArgumentsParser`)."""
    from mavplan.sim import DEFAULT_HOME, FaultConfig, ScriptedFailure, parse_home
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    p.add_argument(
        "--connect",
        required=True,
        metavar="URL",
        help="where the vehicle talks, e.g. udpout:127.0.0.1:14550",
    )
    p.add_argument(
        "--frame", choices=sorted(FRAMES), default="quad", help="frame (default %(default)s)"
    )
    p.add_argument(
        "--autopilot",
        choices=sorted(AUTOPILOTS),
        default="px4",
        help="autopilot whose mission protocol it speaks (default %(default)s)",
    )
    p.add_argument(
        "--home",
        type=_library_type(parse_home),
        metavar="LAT,LON,ALT",
        help="its home, degrees and metres AMSL: use the planned home of the mission you will "
        f"upload (default {DEFAULT_HOME.lat_deg},{DEFAULT_HOME.lon_deg},"
        f"{DEFAULT_HOME.alt_amsl_m}, ArduPilot SITL's field)",
    )
    p.add_argument("--baud", type=int, default=57600, help="serial baud rate (default 57600)")
    p.add_argument(
        "--capacity",
        type=_item_count,
        metavar="N",
        help="mission capacity in items, NO_SPACE beyond (default: the autopilot's, px4 2000, "
        "ardupilot 700)",
    )
    p.add_argument(
        "--faults",
        type=_library_type(FaultConfig.from_spec),
        metavar="SPEC",
        help="comma-separated faults: loss=P, loss_up=P, loss_down=P, dup=P, reorder=P "
        "(probabilities 0-1), delay=S, script=NAME, ack=MAV_MISSION_RESULT; "
        "script names: " + ", ".join(f.value for f in ScriptedFailure),
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the injected faults (default %(default)s)"
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE_OR_PASSPHRASE",
        help="require MAVLink 2 signing with this key (a key file or a passphrase)",
    )
    p.add_argument(
        "--param",
        type=_parameter_setting,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="start with this fence parameter value (repeatable): ardupilot FENCE_ENABLE "
        "(default 0), FENCE_TYPE (7); px4 GF_ACTION (2)",
    )
    support = p.add_mutually_exclusive_group()
    support.add_argument(
        "--no-fence-support",
        action="store_true",
        help="keep the flight mission only: fence and rally transfers are refused with "
        "MAV_MISSION_UNSUPPORTED",
    )
    support.add_argument(
        "--ignore-fence-requests",
        action="store_true",
        help="keep the flight mission only and never answer fence or rally messages, as an "
        "old mission-only vehicle",
    )


def _parameter_setting(text: str) -> tuple[str, float]:
    """argparse type: ``NAME=VALUE`` (a parameter id and a number)."""
    import math

    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not name.strip() or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, e.g. FENCE_ENABLE=1")
    return name.strip(), number


def build_parser() -> argparse.ArgumentParser:
    from mavplan.outputs import FORMATS
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    parser = argparse.ArgumentParser(
        prog="mavplan",
        description="Obstacle-avoiding 3D MAVLink missions for PX4 and ArduPilot multirotors.",
    )
    parser.add_argument("--version", action="version", version=f"mavplan {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log details on stderr")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_LazyArgumentsParser)

    p = sub.add_parser("plan", help="plan a scenario and write OUTDIR/<name>.plan and .waypoints")
    p.add_argument("scenario", help="scenario file (.yaml, .yml or .json)")
    p.add_argument(
        "-o", "--output", required=True, metavar="OUTDIR", help="directory for the files"
    )
    p.add_argument("--seed", type=int, help="RRT seed (overrides planner.seed)")
    p.add_argument(
        "--algorithm",
        type=_lazy_choice("mavplan.pipeline", "ALGORITHMS"),
        metavar="NAME",
        help="search algorithm, e.g. multi-rrt (the paper's), rrt, rrt-dijkstra "
        "(default: planner.algorithm)",
    )
    p.add_argument(
        "--quality",
        type=_lazy_choice("mavplan.planning.anytime", "QUALITIES"),
        metavar="LEVEL",
        help="fast (one search), balanced or best (more searches, the shortest path kept; "
        "slower) (default: planner.quality)",
    )
    p.add_argument(
        "--formats",
        default="plan,waypoints",
        metavar="LIST",
        help="comma-separated files to write: " + ", ".join(FORMATS) + " (default: plan,waypoints)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("show", help="draw a .plan or .waypoints file (PNG, HTML, GeoJSON or KML)")
    p.add_argument("file", help="a .plan or .waypoints file, from mavplan or any ground station")
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="FILE.png, .html, .geojson or .kml (default: the mission file's name + .png)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_show)

    def link_args(p: argparse.ArgumentParser, connect_required: bool) -> None:
        p.add_argument(
            "--connect",
            required=connect_required,
            metavar="URL",
            help="pymavlink connection string: udpin:127.0.0.1:14550, udpout:HOST:PORT, "
            "tcp:127.0.0.1:5760, or a serial device such as /dev/ttyUSB0",
        )
        p.add_argument("--baud", type=int, default=57600, help="serial baud rate (default 57600)")
        p.add_argument("--source-system", type=int, default=255, help="our MAVLink system id (255)")
        p.add_argument(
            "--source-component",
            type=int,
            default=190,
            help="our component id (190, MISSIONPLANNER)",
        )
        p.add_argument(
            "--signing-key",
            metavar="FILE_OR_PASSPHRASE",
            help="MAVLink 2 signing: a file holding the 32-byte key (raw, hex or a passphrase line), "
            "or a passphrase hashed as MAVProxy does (visible in the process list: prefer a file)",
        )
        p.add_argument(
            "--heartbeat-timeout",
            type=_positive_seconds,
            default=10.0,
            metavar="S",
            help="seconds to wait for the vehicle (default %(default)s)",
        )
        p.add_argument(
            "--slow-link",
            action="store_true",
            help="longer time-outs and more retries, for slow or lossy telemetry radios",
        )
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    p = sub.add_parser(
        "upload",
        help="upload a .plan, .waypoints or scenario file (mission, fence, rally), then verify",
    )
    p.add_argument("file", help=".plan, .waypoints, or a scenario (planned first)")
    link_args(p, connect_required=False)
    p.add_argument(
        "--sim", action="store_true", help="upload to a simulated vehicle started in-process"
    )
    p.add_argument("--no-verify", action="store_true", help="skip reading the parts back")
    p.add_argument(
        "--only",
        choices=("mission", "fence", "rally"),
        help="send only this part (default: the mission, then its fence and rally points)",
    )
    p.add_argument(
        "--enable-fence",
        action="store_true",
        help="after the fence upload, set the parameters that make the vehicle act on it "
        "(ArduPilot FENCE_ENABLE=1 and FENCE_TYPE bit 4; PX4 GF_ACTION=2 Hold when it is 0)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="upload despite a frame/autopilot mismatch, a flying vehicle, a vehicle home more "
        "than 1 km from the planned home, or an empty mission (which clears the vehicle's)",
    )
    p.add_argument("--seed", type=int, help="RRT seed when FILE is a scenario")
    p.add_argument(
        "-o", "--output", metavar="OUTDIR", help="also write the planned files (scenario FILE)"
    )
    p.add_argument(
        "--frame", choices=sorted(FRAMES), help="frame of a .waypoints file (it has none)"
    )
    p.add_argument("--autopilot", choices=sorted(AUTOPILOTS), help="autopilot of a .waypoints file")
    p.set_defaults(func=cmd_upload)

    p = sub.add_parser(
        "download",
        help="read the vehicle's mission, fence and rally points into a .plan "
        "(a .waypoints holds the mission only)",
    )
    link_args(p, connect_required=True)
    p.add_argument("-o", "--output", required=True, metavar="FILE", help=".plan or .waypoints")
    p.set_defaults(func=cmd_download)

    p = sub.add_parser("batch", help="plan many missions on Dask, with resume")
    p.add_argument("manifest", help="a folder of scenario files, or a JSON Lines manifest")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUTDIR",
        help="OUTDIR/NAME/ and OUTDIR/batch.jsonl",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: the cores)"
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT"
    )
    p.add_argument(
        "--formats",
        default="plan,waypoints",
        metavar="LIST",
        help="comma-separated files to write: " + ", ".join(FORMATS) + " (default: plan,waypoints)",
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="plan again the missions whose exit was not 0"
    )
    p.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser(
        "sim",
        populate=_sim_arguments,
        help="run the simulated vehicle (for dry runs and tests)",
        description="A simulated PX4 or ArduPilot multirotor speaking the MAVLink mission "
        "protocol, with seeded link faults and scripted failures. Ctrl-C stops it.",
    )
    p.set_defaults(func=cmd_sim, json=False)
    for p in sub.choices.values():
        # -v after the subcommand too; SUPPRESS keeps a -v given before it.
        p.add_argument(
            "-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
            help="log details on stderr (and, for plan, print the planning stages)",
        )  # fmt: skip
    return parser


def _setup_logging(verbose: bool) -> None:
    """Logs of every mavplan module go to the current stderr, never to stdout."""
    root = logging.getLogger("mavplan")
    for handler in [h for h in root.handlers if getattr(h, "_mavplan_cli", False)]:
        root.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("mavplan: %(message)s"))
    handler._mavplan_cli = True  # type: ignore[attr-defined]  # marks the handler as ours
    root.addHandler(handler)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)
    root.propagate = False


#: Exit status when the reader of stdout went away (``mavplan plan ... | head -1``): 128 +
#: SIGPIPE (13), what the shell reports for cat, grep or ls stopped by the signal.
EXIT_BROKEN_PIPE = 128 + 13


def _stdout_broken() -> bool:
    """Whether stdout is a pipe whose reader has gone (poll reports POLLERR on its write end).

    A BrokenPipeError from a socket (the link) is not this: it is an error like any other.
    """
    import select

    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        events = poller.poll(0)
    except (AttributeError, ValueError, OSError):
        return False
    return any(event & select.POLLERR for _, event in events)


def main(argv: list[str] | None = None) -> int:
    """Run one command; the exit status of the contract (``EXIT_BROKEN_PIPE`` on EPIPE)."""
    try:
        status = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not as a traceback at interpreter exit
        return status
    except BrokenPipeError:
        if not _stdout_broken():
            raise
        # Quiet, as Unix tools are: point stdout at /dev/null so that the interpreter's own
        # flush at exit finds nothing to complain about.
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.verbose)
    try:
        summary = args.func(args)
    except MavplanError as error:
        log.error("%s", error)
        if getattr(args, "json", False):
            _emit_json(
                {
                    "status": _status_name(error),
                    "error": str(error),
                    "exit_status": error.exit_status,
                }
            )
        return error.exit_status
    except (KeyboardInterrupt, _Interrupted) as error:
        message = str(error) if isinstance(error, _Interrupted) else "interrupted"
        log.error("%s", message)
        if getattr(args, "json", False):
            _emit_json({"status": "interrupted", "error": message, "exit_status": 1})
        return 1
    except Exception as error:  # the contract's "anything else": exit 1, with the reason
        if isinstance(error, BrokenPipeError) and _stdout_broken():
            raise
        log.error("unexpected error: %s: %s", type(error).__name__, error)
        if args.verbose:
            raise
        if getattr(args, "json", False):
            _emit_json(
                {"status": "error", "error": f"{type(error).__name__}: {error}", "exit_status": 1}
            )
        return 1
    if getattr(args, "json", False):
        _emit_json(summary)
    return getattr(args, "exit_status", 0)  # batch: the largest exit among its missions


if __name__ == "__main__":
    sys.exit(main())
