"""mavplan: obstacle-avoiding 3D MAVLink missions for PX4 and ArduPilot multirotors.

The public API is re-exported here lazily (PEP 562), so ``import mavplan.planning`` does not
load pyproj or pymavlink, and importing the package has no side effects::

    from mavplan import load_scenario, plan_path, mission_for_plan, check_mission, write_mission_files
    from mavplan import plan_mission, summarize, estimate_mission   # the pilot's summary, the battery
"""

from __future__ import annotations

import importlib

#: The version, written only here (pyproject.toml reads it: ``[tool.setuptools.dynamic]``).
__version__ = "0.1.0"

_EXPORTS = {
    "load_scenario": "mavplan.scenario",
    "parse_scenario": "mavplan.scenario",
    "Scenario": "mavplan.scenario",
    "plan_path": "mavplan.pipeline",
    "plan_mission": "mavplan.pipeline",
    "mission_for_plan": "mavplan.pipeline",
    "check_mission": "mavplan.pipeline",
    "PlanResult": "mavplan.pipeline",
    "MissionCheck": "mavplan.pipeline",
    "estimate_mission": "mavplan.estimate",
    "require_within_battery": "mavplan.estimate",
    "FlightEstimate": "mavplan.estimate",
    "EnergyProfile": "mavplan.estimate",
    "ENERGY_PROFILES": "mavplan.estimate",
    "summarize": "mavplan.summary",
    "PlanSummary": "mavplan.summary",
    "write_mission_files": "mavplan.mission.files",
    "read_mission_file": "mavplan.mission.files",
    "Mission": "mavplan.mission.items",
    "MissionItem": "mavplan.mission.items",
    "World": "mavplan.geometry",
    "LocalFrame": "mavplan.geodesy",
    "MavplanError": "mavplan.errors",
    "InputError": "mavplan.errors",
    "ScenarioError": "mavplan.errors",
    "MissionFileError": "mavplan.errors",
    "PlanningError": "mavplan.errors",
    "LinkError": "mavplan.errors",
    "MissionRejectedError": "mavplan.errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mavplan' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
