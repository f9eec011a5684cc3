"""The per-dialect parameter tables (contract section 10) against what the SITL builds reported.

``tests/fixtures/sitl_params/*.json`` were written by ``tools/sitl_param_snapshot.py`` against
ArduCopter 4.7.0-dev SITL (stock ``copter.parm``, ``--wipe``) and PX4 v1.15.4 SIH (airframe
10040); ``sitl_tests/test_params_sitl.py`` re-reads the real SITLs when they are available.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, BY_NAME, PX4
from mavplan.dialects.base import param_value_problem

FIXTURES = Path(__file__).parent / "fixtures" / "sitl_params"
SNAPSHOTS = {"ardupilot": "arducopter-4.7.0-dev.json", "px4": "px4-1.15.4-sih.json"}


def snapshot(name: str) -> dict:
    return json.loads((FIXTURES / SNAPSHOTS[name]).read_text())


@pytest.mark.parametrize("autopilot", sorted(SNAPSHOTS))
def test_every_default_and_type_is_what_the_sitl_reported(autopilot):
    dialect = BY_NAME[autopilot]
    taken = snapshot(autopilot)
    seen = taken["params"]
    assert set(seen) == set(dialect.parameters)
    for name, spec in dialect.parameters.items():
        got = seen[name]
        if got is None:  # hidden on a stock vehicle: the table says so
            assert "hidden" in spec.note, name
            continue
        assert got["param_type"] == spec.param_type, name
        expected = spec.default
        if "PX4_SIM_SPEED_FACTOR" in spec.note:  # the snapshot ran at a speed-up
            expected *= taken["sim_speed_factor"]
        assert math.isclose(got["value"], expected, rel_tol=1e-6, abs_tol=1e-9), name


@pytest.mark.parametrize("autopilot", sorted(SNAPSHOTS))
def test_every_row_cites_its_source_and_says_what_it_does(autopilot):
    for name, spec in BY_NAME[autopilot].parameters.items():
        assert len(name) <= 16 and name == name.upper()
        assert spec.source and spec.does and spec.units, name
        assert param_value_problem(spec, spec.default) is None, name


def test_px4_parameters_are_int32_or_float_only():
    types = {spec.param_type for spec in PX4.parameters.values()}
    assert types <= {M.MAV_PARAM_TYPE_INT32, M.MAV_PARAM_TYPE_REAL32}


def test_the_encoding_each_dialect_uses_is_the_capability_its_sitl_advertises():
    bytewise = M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    c_cast = M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    # The numbers vehicle-params.md gives, checked against pymavlink's common.xml.
    assert (bytewise, c_cast, M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT) == (16, 131072, 2)
    for dialect in (ARDUPILOT, PX4):
        capabilities = snapshot(dialect.name)["capabilities"]
        assert bool(capabilities & bytewise) == dialect.param_bytewise
        # Neither advertises C_CAST; ArduPilot casts all the same (GCS_Common.cpp:7270-7273).
        assert not capabilities & c_cast
        assert capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT


def test_fence_parameters_and_mission_speeds_come_from_the_tables():
    assert ARDUPILOT.fence_parameters == (
        ARDUPILOT.parameters["FENCE_ENABLE"],
        ARDUPILOT.parameters["FENCE_TYPE"],
    )
    assert PX4.fence_parameters == (PX4.parameters["GF_ACTION"],)
    assert ARDUPILOT.default_mission_speed_m_s == ARDUPILOT.parameters["WPNAV_SPEED"].default / 100
    assert PX4.default_mission_speed_m_s == PX4.parameters["MPC_XY_CRUISE"].default
    assert ARDUPILOT.rtl_altitude_m == ARDUPILOT.parameters["RTL_ALT"].default / 100


def test_the_parameters_that_need_a_reboot_are_the_gripper_ones_and_the_battery_monitor():
    assert {n for n, s in ARDUPILOT.parameters.items() if s.reboot} == {
        "GRIP_ENABLE",
        "GRIP_TYPE",
        "BATT_MONITOR",
    }
    assert {n for n, s in PX4.parameters.items() if s.reboot} == {"PD_GRIPPER_EN"}


@pytest.mark.parametrize(
    ("autopilot", "name", "value", "problem"),
    [
        ("ardupilot", "FENCE_TYPE", 300, "FENCE_TYPE is an integer in [-128, 127], not 300"),
        ("ardupilot", "MIS_OPTIONS", 4.5, "MIS_OPTIONS is an integer in [-32768, 32767], not 4.5"),
        ("ardupilot", "WPNAV_SPEED", math.inf, "WPNAV_SPEED must be a finite number, not inf"),
        ("px4", "GF_ACTION", 2**31, "GF_ACTION is an integer in [-2147483648, 2147483647], "
         "not 2147483648"),
        ("px4", "RTL_RETURN_ALT", 1e39, "RTL_RETURN_ALT 1e+39 does not fit a float32"),
    ],
)  # fmt: skip
def test_a_value_its_type_cannot_hold_is_named(autopilot, name, value, problem):
    spec = BY_NAME[autopilot].parameters[name]
    assert param_value_problem(spec, value) == problem
