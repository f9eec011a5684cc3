"""``mavplan upload``: send a mission (its fence and rally points) to a vehicle, read it back."""

from __future__ import annotations

import argparse

from mavplan.cli.common import (
    _airspace_listing,
    _cancelled_message,
    _describe_items,
    _flag_names,
    _Interrupted,
    _link_options,
    _mission_from_file,
    _progress_printer,
    _timeouts,
    check_param_options,
    log,
    requirements_of,
    setup_json,
    setup_lines,
)
from mavplan.errors import InputError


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


def _start_embedded_sim(mission, signing_key=None, source: str = "mission"):
    """The simulated vehicle of ``upload --sim`` (see :func:`mavplan.sim.start_sim_for`)."""
    from mavplan.sim import start_sim_for

    return start_sim_for(mission, signing_key=signing_key, source=source)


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


def _set_up(link, mission, requirements, args):
    """Check (and with ``--set-params`` set) the vehicle's parameters before anything is sent
    (contract section 10); None when the FILE needs none. ``--enable-fence`` keeps setting the
    fence's own switches after the fence upload, so they are not asked for first."""
    from mavplan.link.param_setup import meet_requirements

    if args.enable_fence:
        switches = {spec.name for spec in link.dialect.fence_parameters}
        requirements = tuple(r for r in requirements if r.param not in switches)
    if not requirements:
        return None
    if args.set_params:
        # Refuse a mission made for another vehicle before changing anything on it.
        with _flag_names(file=str(args.file)):
            link.check_mission_fits(
                mission, force=args.force, flight_items=args.only in (None, "mission")
            )
    return meet_requirements(
        link,
        requirements,
        set_params=args.set_params,
        reboot=args.reboot,
        ignore=args.ignore_params,
        timeouts=_timeouts(args),
    )


def cmd_upload(args: argparse.Namespace) -> dict:
    from mavplan.link import connect

    check_param_options(args)
    mission, plan_summary = _mission_from_file(args)
    requirements = requirements_of(mission, plan_summary)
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
            setup = _set_up(link, mission, requirements, args)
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
        "vehicle_setup": setup_json(setup),
    }
    if held is not None:
        summary["vehicle_holds"] = _describe_items(held, autopilot)
    link_warnings = list(setup.warnings if setup is not None else ()) + list(report.warnings)
    if link_warnings:
        summary["warnings"] = [*summary.get("warnings", []), *link_warnings]
    for warning in link_warnings:
        if warning not in fence_problems:  # said on stdout, with the fence's state
            log.warning("%s", warning)
    if not args.json:
        for line in setup_lines(setup) if setup is not None else ():
            print(line)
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
