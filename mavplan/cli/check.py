"""``mavplan check FILE --connect URL``: the pre-flight checklist of contract section 10."""

from __future__ import annotations

import argparse

from mavplan.cli.common import (
    _flag_names,
    _link_options,
    _mission_from_file,
    _timeouts,
    requirements_of,
)
from mavplan.errors import InputError


def battery_need_pct(plan_summary: dict | None) -> float | None:
    """The battery share the estimate needs at takeoff, reserve included, percent."""
    estimate = (plan_summary or {}).get("estimate") or {}
    fraction, reserve = estimate.get("battery_fraction"), estimate.get("reserve")
    if fraction is None or reserve is None:
        return None
    return round(100.0 * (float(fraction) + float(reserve)), 1)


def cmd_check(args: argparse.Namespace) -> dict:
    from mavplan.link import connect
    from mavplan.link.checklist import checklist_exit_status, preflight_checklist

    if not args.connect:
        raise InputError("--connect", "", "a connection string is required")
    mission, plan_summary = _mission_from_file(args)
    requirements = requirements_of(mission, plan_summary)
    with _flag_names(file=str(args.file)):
        link = connect(args.connect, **_link_options(args))
    try:
        rows = preflight_checklist(
            link,
            mission,
            requirements,
            battery_need_pct=battery_need_pct(plan_summary),
            timeouts=_timeouts(args),
        )
    finally:
        link.close()
    status = checklist_exit_status(rows)
    args.exit_status = status
    if not args.json:
        for row in rows:
            print(row.line())
        failed = sum(1 for r in rows if r.status == "FAIL")
        unknown = sum(1 for r in rows if r.status == "unknown")
        print(
            f"{len(rows) - failed - unknown} ok, {failed} FAIL, {unknown} unknown"
            + ("" if not failed else " (exit " + str(status) + ")")
        )
    return {
        "status": "ok" if status == 0 else ("on_board_differs" if status == 5 else "not_set_up"),
        "connect": args.connect,
        "checks": [row.as_json() for row in rows],
        "exit_status": status,
    }


def add_check_parser(sub, link_args, *, frames: list[str], autopilots: list[str]) -> None:
    """The ``check`` sub-command (``link_args`` adds --connect and the link options)."""
    p = sub.add_parser(
        "check",
        help="the pre-flight checklist: the vehicle's parameters, home, what is on board, "
        "GPS, battery and armed state against a .plan, .waypoints or scenario file",
    )
    p.add_argument("file", help=".plan, .waypoints, or a scenario (planned first)")
    link_args(p, connect_required=False)
    p.add_argument("--seed", type=int, help="RRT seed when FILE is a scenario")
    p.add_argument("--frame", choices=frames, help="frame of a .waypoints file (it has none)")
    p.add_argument("--autopilot", choices=autopilots, help="autopilot of a .waypoints file")
    p.set_defaults(func=cmd_check, output=None)
