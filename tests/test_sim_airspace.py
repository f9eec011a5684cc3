"""What the simulated autopilots keep of fence and rally items, and their fence parameters.

The read-back habits are those of ``docs/airspace.md`` sections 3 and 4 (PX4: fence items
come back in frame GLOBAL_INT with autocontinue 0; ArduPilot: autocontinue 0, rally frame 3
only, the whole fence refused at the end by validate_fence, fence uploads atomic) and the
parameter encodings of its "Parameters" section (PX4 bytewise INT32, ArduPilot C cast).
"""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, PX4, WireItem, decode_param_value, encode_param_value
from mavplan.dialects.ardupilot import fence_problem
from mavplan.mission.items import MissionItem
from mavplan.sim.params import ParamServer

FENCE, RALLY = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY
VERTEX_IN = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
CIRCLE_OUT = M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RETURN_POINT = M.MAV_CMD_NAV_FENCE_RETURN_POINT


def wire(command, frame, param1=0.0, z=0.0, mission_type=FENCE, autocontinue=1, seq=0):
    return WireItem(
        seq, frame, command, 0, autocontinue, (param1, 0, 0, 0), 473977419, 85455938, z,
        mission_type, True,
    )  # fmt: skip


def test_px4_sends_every_fence_item_back_in_frame_global_with_autocontinue_0():
    for command, frame in ((VERTEX_IN, 6), (CIRCLE_OUT, 5), (RETURN_POINT, 6)):
        result, stored = PX4.store(wire(command, frame, 4.0 if command == VERTEX_IN else 50.0, 30))
        assert result == M.MAV_MISSION_ACCEPTED
        assert (stored.frame, stored.autocontinue, stored.alt_m) == (0, False, 30.0)


def test_px4_keeps_a_rally_point_as_sent():
    result, stored = PX4.store(wire(M.MAV_CMD_NAV_RALLY_POINT, 6, z=30.5, mission_type=RALLY))
    assert result == M.MAV_MISSION_ACCEPTED
    assert (stored.frame, stored.alt_m, stored.autocontinue) == (3, 30.5, True)


def test_ardupilot_fence_and_rally_come_back_with_autocontinue_0():
    _, fence = ARDUPILOT.store(wire(VERTEX_IN, 5, 4.0, z=12.0))
    assert (fence.frame, fence.alt_m, fence.autocontinue, fence.params) == (
        0,
        0.0,
        False,
        (4, 0, 0, 0),
    )
    _, rally = ARDUPILOT.store(wire(M.MAV_CMD_NAV_RALLY_POINT, 6, z=30.7, mission_type=RALLY))
    assert (rally.frame, rally.alt_m, rally.autocontinue) == (3, 30.0, False)


@pytest.mark.parametrize("frame", [5, 0, 11])
def test_ardupilot_refuses_a_rally_point_that_is_not_relative_to_home(frame):
    result, _ = ARDUPILOT.store(wire(M.MAV_CMD_NAV_RALLY_POINT, frame, mission_type=RALLY))
    assert result == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_ardupilot_refuses_a_vertex_count_beyond_its_uint8():
    assert ARDUPILOT.store(wire(VERTEX_IN, 5, 256.0))[0] == M.MAV_MISSION_INVALID_PARAM1


def item(command, param1):
    return MissionItem(command, 0, (param1, 0, 0, 0), 473977419, 85455938, 0.0, False)


def test_ardupilot_validate_fence_takes_a_good_fence_and_names_what_is_wrong():
    square = [item(VERTEX_IN, 4)] * 4
    assert fence_problem([*square, item(CIRCLE_OUT, 50.0)]) is None
    assert "incomplete" in fence_problem(square[:3])
    assert "inside an incomplete polygon" in fence_problem([*square[:2], item(CIRCLE_OUT, 50)])
    assert "radius" in fence_problem([item(CIRCLE_OUT, 0.0)])
    assert "second return point" in fence_problem([item(RETURN_POINT, 0)] * 2)
    assert "mid-polygon" in fence_problem([item(VERTEX_IN, 4), item(VERTEX_IN, 5)])
    # 560 bytes of storage: 5 + 2 + 8 * 70 > 560.
    assert fence_problem([item(VERTEX_IN, 70)] * 70) == "Fence exceeds storage size"
    assert fence_problem([item(VERTEX_IN, 60)] * 60) is None


def test_ardupilot_fence_uploads_are_atomic_and_its_mission_and_rally_are_not():
    assert ARDUPILOT.upload_is_atomic(FENCE)
    assert not ARDUPILOT.upload_is_atomic(RALLY)
    assert not ARDUPILOT.upload_is_atomic(M.MAV_MISSION_TYPE_MISSION)
    assert PX4.upload_is_atomic(RALLY)


@pytest.mark.parametrize("value", [0, 1, 2, 5, -3, 127, 2**24])
def test_param_encodings_round_trip_and_differ_for_integers(value):
    for bytewise in (False, True):
        raw = encode_param_value(value, M.MAV_PARAM_TYPE_INT32, bytewise=bytewise)
        assert decode_param_value(raw, M.MAV_PARAM_TYPE_INT32, bytewise=bytewise) == float(value)
    # PX4 puts the integer's bytes in the float field.
    raw = encode_param_value(value, M.MAV_PARAM_TYPE_INT32, bytewise=True)
    assert struct.pack("<f", raw) == struct.pack("<i", value)


class _Encoder:
    """Builds messages as the vehicle's MAVLink instance would."""

    def __init__(self):
        self.mav = M.MAVLink(None, srcSystem=1, srcComponent=1)

    def __getattr__(self, name):
        return getattr(self.mav, name)


def params(dialect, **values):
    sent = []
    server = ParamServer(
        dialect, _Encoder(), sent.append, system_id=1, component_id=1, values=values
    )
    return server, sent


def test_sim_parameters_start_at_the_firmware_defaults():
    # (The store holds the dialects' whole parameter tables now; the fence ones among them.)
    assert {k: params(ARDUPILOT)[0].values[k] for k in ("FENCE_ENABLE", "FENCE_TYPE")} == {
        "FENCE_ENABLE": 0.0,
        "FENCE_TYPE": 7.0,
    }
    assert params(PX4)[0].values["GF_ACTION"] == 2.0


def test_ardupilot_param_set_takes_the_float_and_echoes_it_as_a_float():
    server, sent = params(ARDUPILOT)
    server.handle(M.MAVLink_param_set_message(1, 1, b"FENCE_ENABLE", 1.0, M.MAV_PARAM_TYPE_INT8))
    assert server.values["FENCE_ENABLE"] == 1.0
    (echo,) = sent
    assert (echo.param_id, echo.param_value, echo.param_type) == ("FENCE_ENABLE", 1.0, 2)


def test_px4_param_set_copies_the_bytes_so_a_float_sent_for_an_int32_lands_as_garbage():
    server, sent = params(PX4, GF_ACTION=0)
    right = PX4.encode_param(3, M.MAV_PARAM_TYPE_INT32)
    server.handle(M.MAVLink_param_set_message(1, 1, b"GF_ACTION", right, M.MAV_PARAM_TYPE_INT32))
    assert server.values["GF_ACTION"] == 3.0
    assert PX4.decode_param(sent[-1].param_value, sent[-1].param_type) == 3.0
    server.handle(M.MAVLink_param_set_message(1, 1, b"GF_ACTION", 3.0, M.MAV_PARAM_TYPE_INT32))
    assert server.values["GF_ACTION"] == float(struct.unpack("<i", struct.pack("<f", 3.0))[0])


def test_unknown_parameters_get_no_answer():
    server, sent = params(PX4)
    server.handle(M.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1))
    server.handle(M.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, M.MAV_PARAM_TYPE_INT32))
    assert sent == [] and server.ignored_sets == 1


def test_only_bytewise_carries_every_int32_exactly():
    big = 2**31 - 1  # a float32 has 24 bits of mantissa: the C cast rounds it
    c_cast = encode_param_value(big, M.MAV_PARAM_TYPE_INT32, bytewise=False)
    assert decode_param_value(c_cast, M.MAV_PARAM_TYPE_INT32, bytewise=False) != big
    bytewise = encode_param_value(big, M.MAV_PARAM_TYPE_INT32, bytewise=True)
    assert decode_param_value(bytewise, M.MAV_PARAM_TYPE_INT32, bytewise=True) == big


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_mission_only_vehicle_refuses_or_ignores_fence_and_rally_and_still_serves_its_mission(
    autopilot,
):
    from mavplan.mission.items import HomePosition
    from mavplan.sim.servers import mission_server

    def answers(ignore: bool) -> list[list[str]]:
        mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        sent: list = []
        server = mission_server(
            autopilot, mav, sent.append, system_id=1, component_id=1,
            home=HomePosition(473977419, 85455938, 488.0), mission_types=(0,),
            ignore_unsupported_types=ignore,
        )  # fmt: skip
        got = []
        for msg in (
            M.MAVLink_mission_request_list_message(1, 1, FENCE),
            M.MAVLink_mission_count_message(1, 1, 3, RALLY),
            M.MAVLink_mission_clear_all_message(1, 1, FENCE),
            M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_MISSION),
        ):
            msg._header = M.MAVLink_header(msg.id, srcSystem=255, srcComponent=190)
            sent.clear()
            server.handle(msg, 0.0)
            got.append(
                [
                    m.get_type() + (f" {m.type}" if m.get_type() == "MISSION_ACK" else "")
                    for m in sent
                ]
            )
        return got

    unsupported = [f"MISSION_ACK {M.MAV_MISSION_UNSUPPORTED}"]
    assert answers(False) == [unsupported, unsupported, unsupported, ["MISSION_COUNT"]]
    assert answers(True) == [[], [], [], ["MISSION_COUNT"]]
