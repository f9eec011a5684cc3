"""``mavplan download``: read the vehicle's mission, fence and rally points into a file."""

from __future__ import annotations

import argparse
from pathlib import Path

from mavplan.cli.common import (
    _airspace_listing,
    _cancelled_message,
    _describe_items,
    _flag_names,
    _Interrupted,
    _link_options,
    _progress_printer,
    _timeouts,
    log,
)
from mavplan.errors import InputError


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
