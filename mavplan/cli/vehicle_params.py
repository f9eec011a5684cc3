"""What ``upload`` and ``check`` share about the vehicle's parameters (contract section 10):
the requirements of the FILE, the ``--set-params`` / ``--reboot`` / ``--ignore-params`` options,
and the lines a person is told."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from mavplan.errors import InputError

if TYPE_CHECKING:
    from mavplan.mission.requirements import VehicleRequirement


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
