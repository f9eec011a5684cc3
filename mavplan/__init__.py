"""mavplan: obstacle-avoiding 3D MAVLink missions for PX4 and ArduPilot multirotors.

The public API is re-exported here lazily (PEP 562), so ``import mavplan.planning`` does not
load pyproj or pymavlink, and importing the package has no side effects::

    from mavplan import load_scenario, plan_path, mission_for_plan, check_mission, write_mission_files
    from mavplan import plan_mission, summarize, estimate_mission   # the pilot's summary, the battery
    from mavplan import connect, upload_mission, run_batch          # the vehicle, many missions

Every name is typed for a type checker (the ``TYPE_CHECKING`` imports below), and every
error derives from :class:`MavplanError` with machine-readable fields.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: The version, written only here (pyproject.toml reads it: ``[tool.setuptools.dynamic]``).
__version__ = "0.1.0"

# The names below, typed for a type checker (mypy, pyright, an IDE) without loading anything
# at run time: there the lazy ``__getattr__`` imports each module on first use. The two lists
# must agree (tests/test_api.py checks it).
if TYPE_CHECKING:
    from mavplan.batch import iter_results as iter_batch_results
    from mavplan.batch import run as run_batch
    from mavplan.errors import (
        InputError,
        LinkError,
        MavplanError,
        MissionFileError,
        MissionRejectedError,
        PlanningError,
        ScenarioError,
    )
    from mavplan.estimate import (
        ENERGY_PROFILES,
        EnergyProfile,
        FlightEstimate,
        estimate_mission,
        require_within_battery,
    )
    from mavplan.geodesy import LocalFrame
    from mavplan.geometry import World
    from mavplan.link.client import connect, download_mission, upload_mission
    from mavplan.mission.files import read_mission_file, write_mission_files
    from mavplan.mission.items import Mission, MissionItem
    from mavplan.mission.requirements import VehicleRequirement
    from mavplan.pipeline import (
        MissionCheck,
        PlannedMission,
        PlanResult,
        check_mission,
        mission_for_plan,
        plan_mission,
        plan_path,
    )
    from mavplan.scenario import Scenario, load_scenario, parse_scenario, parse_scenario_data
    from mavplan.summary import PlanSummary, summarize

#: name -> (module, attribute there), imported on first use
_EXPORTS: dict[str, tuple[str, str]] = {
    "load_scenario": ("mavplan.scenario", "load_scenario"),
    "parse_scenario": ("mavplan.scenario", "parse_scenario"),
    "parse_scenario_data": ("mavplan.scenario", "parse_scenario_data"),
    "Scenario": ("mavplan.scenario", "Scenario"),
    "plan_path": ("mavplan.pipeline", "plan_path"),
    "plan_mission": ("mavplan.pipeline", "plan_mission"),
    "mission_for_plan": ("mavplan.pipeline", "mission_for_plan"),
    "check_mission": ("mavplan.pipeline", "check_mission"),
    "PlanResult": ("mavplan.pipeline", "PlanResult"),
    "MissionCheck": ("mavplan.pipeline", "MissionCheck"),
    "PlannedMission": ("mavplan.pipeline", "PlannedMission"),
    "estimate_mission": ("mavplan.estimate", "estimate_mission"),
    "require_within_battery": ("mavplan.estimate", "require_within_battery"),
    "FlightEstimate": ("mavplan.estimate", "FlightEstimate"),
    "EnergyProfile": ("mavplan.estimate", "EnergyProfile"),
    "ENERGY_PROFILES": ("mavplan.estimate", "ENERGY_PROFILES"),
    "summarize": ("mavplan.summary", "summarize"),
    "PlanSummary": ("mavplan.summary", "PlanSummary"),
    "write_mission_files": ("mavplan.mission.files", "write_mission_files"),
    "read_mission_file": ("mavplan.mission.files", "read_mission_file"),
    "Mission": ("mavplan.mission.items", "Mission"),
    "MissionItem": ("mavplan.mission.items", "MissionItem"),
    "VehicleRequirement": ("mavplan.mission.requirements", "VehicleRequirement"),
    "World": ("mavplan.geometry", "World"),
    "LocalFrame": ("mavplan.geodesy", "LocalFrame"),
    "connect": ("mavplan.link.client", "connect"),
    "upload_mission": ("mavplan.link.client", "upload_mission"),
    "download_mission": ("mavplan.link.client", "download_mission"),
    "MavplanError": ("mavplan.errors", "MavplanError"),
    "InputError": ("mavplan.errors", "InputError"),
    "ScenarioError": ("mavplan.errors", "ScenarioError"),
    "MissionFileError": ("mavplan.errors", "MissionFileError"),
    "PlanningError": ("mavplan.errors", "PlanningError"),
    "LinkError": ("mavplan.errors", "LinkError"),
    "MissionRejectedError": ("mavplan.errors", "MissionRejectedError"),
    "run_batch": ("mavplan.batch", "run"),
    "iter_batch_results": ("mavplan.batch", "iter_results"),
}

__all__ = [
    "__version__",
    "load_scenario",
    "parse_scenario",
    "parse_scenario_data",
    "Scenario",
    "plan_path",
    "plan_mission",
    "mission_for_plan",
    "check_mission",
    "PlanResult",
    "MissionCheck",
    "PlannedMission",
    "estimate_mission",
    "require_within_battery",
    "FlightEstimate",
    "EnergyProfile",
    "ENERGY_PROFILES",
    "summarize",
    "PlanSummary",
    "write_mission_files",
    "read_mission_file",
    "Mission",
    "MissionItem",
    "VehicleRequirement",
    "World",
    "LocalFrame",
    "connect",
    "upload_mission",
    "download_mission",
    "MavplanError",
    "InputError",
    "ScenarioError",
    "MissionFileError",
    "PlanningError",
    "LinkError",
    "MissionRejectedError",
    "run_batch",
    "iter_batch_results",
]


# Defined for the interpreter only: a type checker that saw a module ``__getattr__`` would
# take every unknown name (``mavplan.no_such_function``) for Any instead of an error.
if not TYPE_CHECKING:

    def __getattr__(name: str):
        found = _EXPORTS.get(name)
        if found is None:
            raise AttributeError(f"module 'mavplan' has no attribute {name!r}")
        module, attribute = found
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value
        return value

    def __dir__():
        return sorted(__all__)
