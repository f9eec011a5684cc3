"""``mavplan show``: draw a .plan or .waypoints file."""

from __future__ import annotations

import argparse
from pathlib import Path

from mavplan.errors import InputError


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
    if getattr(args, "items", False):
        return _show_items(args, source, mission, first_seq)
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


def _show_items(args: argparse.Namespace, source: Path, mission, first_seq) -> dict:
    """``show FILE --items``: the items a pilot checks before flight, nothing drawn (unless
    ``-o`` asks for a picture too, which the caller then draws)."""
    from mavplan.mission.describe import format_items_table, items_table

    rows = items_table(mission, first_seq)
    if not args.json:
        home = mission.home
        print(
            f"{source}: {len(rows)} items; home {home.lat_deg:.7f}, {home.lon_deg:.7f}, "
            f"{home.alt_amsl_m:.2f} m AMSL (relative altitudes are above it)"
        )
        for line in format_items_table(rows):
            print(f"  {line}")
    return {"status": "ok", "files": [], "items": rows}
