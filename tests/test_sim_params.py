"""The simulated vehicle's parameter store answers as each autopilot does (contract section 10):
the SITL defaults of the dialects' tables, ArduPilot's C-cast encoding and index -1 echoes,
PX4's bytewise integers and its silence towards a PARAM_SET of the wrong type, reboot-only
parameters, and ``mavplan sim --param`` refusals."""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, PX4
from mavplan.sim.params import NO_INDEX, ParamServer, parameter_facts, parameter_problem


class _Encoder:
    def __init__(self):
        self.mav = M.MAVLink(None, srcSystem=1, srcComponent=1)

    def __getattr__(self, name):
        return getattr(self.mav, name)


def store(dialect, **values):
    sent = []
    server = ParamServer(dialect, _Encoder(), sent.append, system_id=1, component_id=1, values=values)
    return server, sent


def read_by_name(name):
    return M.MAVLink_param_request_read_message(1, 1, name.encode(), -1)


def param_set(name, value, param_type):
    return M.MAVLink_param_set_message(1, 1, name.encode(), value, param_type)


@pytest.mark.parametrize("dialect", [ARDUPILOT, PX4])
def test_the_store_holds_every_row_of_the_dialects_table_at_its_sitl_default(dialect):
    server, _ = store(dialect)
    assert set(dialect.parameters) <= set(server.values)
    for name, spec in dialect.parameters.items():
        assert server.values[name] == pytest.approx(spec.default, rel=1e-6)


def test_stock_values_that_decide_a_mission_are_the_sitls():
    ac, _ = store(ARDUPILOT)
    px4, _ = store(PX4)
    assert (ac.get("MIS_OPTIONS"), ac.get("GRIP_ENABLE"), ac.get("FENCE_RADIUS")) == (0, 0, 150)
    assert (px4.get("PD_GRIPPER_EN"), px4.get("MIS_PD_TO"), px4.get("RTL_RETURN_ALT")) == (0, 5, 30)


def test_arducopter_answers_a_read_by_name_with_index_minus_1_and_by_index_with_the_index():
    server, sent = store(ARDUPILOT)
    server.handle(read_by_name("MIS_OPTIONS"))
    index = [s.name for s in parameter_facts(ARDUPILOT)].index("MIS_OPTIONS")
    server.handle(M.MAVLink_param_request_read_message(1, 1, b"", index))
    by_name, by_index = sent
    assert (by_name.param_id, by_name.param_value, by_name.param_index) == ("MIS_OPTIONS", 0.0, NO_INDEX)
    assert (by_index.param_id, by_index.param_index) == ("MIS_OPTIONS", index)
    assert by_name.param_type == ARDUPILOT.parameters["MIS_OPTIONS"].param_type


def test_arducopter_takes_a_set_of_any_type_as_a_float_and_echoes_it_with_index_minus_1():
    server, sent = store(ARDUPILOT)
    server.handle(param_set("MIS_OPTIONS", 4.0, M.MAV_PARAM_TYPE_REAL32))  # type ignored
    (echo,) = sent
    assert server.get("MIS_OPTIONS") == 4.0
    assert (echo.param_value, echo.param_index) == (4.0, NO_INDEX)
    server.handle(param_set("MIS_OPTIONS", 3.999, M.MAV_PARAM_TYPE_INT16))  # + 0.01, truncated
    assert server.get("MIS_OPTIONS") == 4.0


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_arducopter_gives_no_answer_to_a_nan_or_an_unknown_name(value):
    server, sent = store(ARDUPILOT)
    server.handle(param_set("MIS_OPTIONS", value, M.MAV_PARAM_TYPE_INT16))
    server.handle(param_set("NO_SUCH", 1.0, M.MAV_PARAM_TYPE_INT16))
    server.handle(read_by_name("NO_SUCH"))
    assert sent == [] and server.get("MIS_OPTIONS") == 0.0


def test_px4_sends_integers_bytewise_and_answers_a_read_by_name_with_the_index():
    server, sent = store(PX4)
    server.handle(read_by_name("GF_ACTION"))
    (value,) = sent
    assert value.param_type == M.MAV_PARAM_TYPE_INT32
    assert struct.pack("<f", value.param_value) == struct.pack("<i", 2)  # 2.8e-45
    assert value.param_index == [s.name for s in parameter_facts(PX4)].index("GF_ACTION")


def test_px4_drops_a_set_of_the_wrong_type_without_an_answer():
    server, sent = store(PX4)
    server.handle(param_set("PD_GRIPPER_EN", 1.0, M.MAV_PARAM_TYPE_REAL32))  # an INT32 sent as 1.0f
    assert sent == [] and server.get("PD_GRIPPER_EN") == 0.0 and server.ignored_sets == 1
    right = PX4.encode_param(1, M.MAV_PARAM_TYPE_INT32)
    server.handle(param_set("PD_GRIPPER_EN", right, M.MAV_PARAM_TYPE_INT32))
    assert server.get("PD_GRIPPER_EN") == 1.0
    assert PX4.decode_param(sent[-1].param_value, sent[-1].param_type) == 1.0
    server.handle(param_set("MIS_PD_TO", 2.5, M.MAV_PARAM_TYPE_INT32))  # a float typed INT32
    assert server.get("MIS_PD_TO") == 5.0 and len(sent) == 1


@pytest.mark.parametrize("dialect", [ARDUPILOT, PX4])
def test_a_list_request_sends_every_parameter_once_with_its_index_and_the_count(dialect):
    server, sent = store(dialect)
    server.handle(M.MAVLink_param_request_list_message(1, 1))
    assert [m.param_index for m in sent] == list(range(len(sent)))
    assert {m.param_count for m in sent} == {len(sent)}
    assert {m.param_id for m in sent} == set(server.values)


@pytest.mark.parametrize(("dialect", "name"), [(ARDUPILOT, "GRIP_ENABLE"), (PX4, "PD_GRIPPER_EN")])
def test_a_gripper_enabled_by_param_set_acts_only_after_a_reboot(dialect, name):
    server, _ = store(dialect)
    assert name in server.reboot_names
    server.values[name] = 1.0
    assert server.get_at_boot(name) == 0.0
    server.reboot()
    assert server.get_at_boot(name) == 1.0


@pytest.mark.parametrize(
    ("dialect", "name", "value", "problem"),
    [
        (ARDUPILOT, "NO_SUCH", 1, "ardupilot simulates no parameter 'NO_SUCH'"),
        (ARDUPILOT, "FENCE_TYPE", 300, "FENCE_TYPE is an integer in [-128, 127], not 300"),
        (PX4, "GF_ACTION", 1.5, "GF_ACTION is an integer"),
        (PX4, "MIS_OPTIONS", 4, "px4 simulates no parameter 'MIS_OPTIONS'"),
    ],
)
def test_bad_start_values_are_refused_naming_the_parameter(dialect, name, value, problem):
    assert problem in parameter_problem(dialect, name, value)
    with pytest.raises(ValueError, match=name):
        store(dialect, **{name: value})
