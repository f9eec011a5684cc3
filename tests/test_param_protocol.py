"""The parameter-protocol state machines (mavplan.link.params), driven by hand-built messages
and a fake clock, in each autopilot's encoding."""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, PX4
from mavplan.link.params import ParamList, ParamOutcome, ParamRead, ParamSet
from mavplan.link.timing import Timeouts

INT8, INT16, INT32, REAL32 = (
    M.MAV_PARAM_TYPE_INT8,
    M.MAV_PARAM_TYPE_INT16,
    M.MAV_PARAM_TYPE_INT32,
    M.MAV_PARAM_TYPE_REAL32,
)
FIXED = Timeouts(handshake_s=1.0, item_s=0.25, retries=2, adaptive=False)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def advance(self, dt_s: float) -> None:
        self.t += dt_s


def from_vehicle(msg, sysid: int = 1, compid: int = 1):
    """``msg`` encoded as the vehicle sends it and decoded as we receive it."""
    wire = msg.pack(M.MAVLink(None, srcSystem=sysid, srcComponent=compid))
    return M.MAVLink(None, srcSystem=255, srcComponent=190).decode(bytearray(wire))


def value_msg(name, raw, param_type, *, index=-1, count=100, **kw):
    index = index & 0xFFFF  # a uint16: ArduPilot's -1 travels as 65535
    return from_vehicle(
        M.MAVLink_param_value_message(name.encode(), raw, param_type, count, index), **kw
    )


def heartbeat(**kw):
    return from_vehicle(M.MAVLink_heartbeat_message(2, 3, 0, 0, 3, 3), **kw)


def machine(cls, *args, dialect=ARDUPILOT, timeouts=FIXED):
    sent, clock = [], FakeClock()
    m = cls(
        *args,
        target_system=1,
        target_component=1,
        send=sent.append,
        now=clock,
        timeouts=timeouts,
        autopilot=dialect,
    )
    m.start()
    return m, sent, clock


def run_out(m, clock, step_s=0.1, limit_s=30.0, beats=False):
    """Let time pass (the vehicle beating its heart if ``beats``) until the machine ends."""
    t = 0.0
    while not m.done and t < limit_s:
        clock.advance(step_s)
        t += step_s
        if beats:
            m.handle(heartbeat())
        m.tick()


# -- read --------------------------------------------------------------------------------------
def test_a_read_asks_by_name_with_index_minus_one_and_ends_on_its_param_value():
    m, sent, _ = machine(ParamRead, "RTL_ALT")
    (req,) = sent
    assert req.get_type() == "PARAM_REQUEST_READ"
    assert (req.param_id, req.param_index) == ("RTL_ALT", -1)
    m.handle(value_msg("RTL_ALT", 1500.0, INT32))
    assert m.result.ok and m.result.value.value == 1500.0 and m.result.value.param_type == INT32


def test_a_read_ignores_param_values_of_other_names_and_other_vehicles():
    m, _, _ = machine(ParamRead, "RTL_ALT")
    m.handle(value_msg("RTL_ALT_FINAL", 0.0, INT16))
    m.handle(value_msg("RTL_ALT", 9.0, INT32, sysid=2))
    m.handle(value_msg("RTL_ALT", 9.0, INT32, compid=154))
    assert not m.done
    m.handle(value_msg("RTL_ALT", 1500.0, INT32))
    assert m.result.value.value == 1500.0


def test_a_read_whose_request_is_lost_asks_again_after_the_timeout():
    m, sent, clock = machine(ParamRead, "RTL_ALT")
    clock.advance(1.0)
    m.tick()
    assert len(sent) == 2 and sent[1].param_id == "RTL_ALT"
    m.handle(value_msg("RTL_ALT", 1500.0, INT32))
    assert m.result.ok and m.result.resends == 1


def test_a_duplicate_param_value_after_the_answer_changes_nothing():
    m, _, _ = machine(ParamRead, "RTL_ALT")
    m.handle(value_msg("RTL_ALT", 1500.0, INT32))
    first = m.result
    m.handle(value_msg("RTL_ALT", 2000.0, INT32))
    assert m.result is first


def test_a_name_the_vehicle_lacks_while_it_keeps_beating_is_no_such_parameter():
    m, sent, clock = machine(ParamRead, "GRIP_TYPE")
    run_out(m, clock, beats=True)
    assert m.result.outcome is ParamOutcome.UNKNOWN
    assert m.result.message.startswith("the vehicle has no parameter GRIP_TYPE")
    assert len(sent) == FIXED.retries + 1


def test_a_silent_link_is_a_timeout_not_a_missing_parameter():
    m, sent, clock = machine(ParamRead, "RTL_ALT")
    run_out(m, clock)
    assert m.result.outcome is ParamOutcome.TIMEOUT
    assert "no answer from the vehicle" in m.result.message
    assert len(sent) == FIXED.retries + 1


def test_a_name_longer_than_sixteen_characters_is_refused_before_sending():
    with pytest.raises(ValueError, match="1 to 16 ASCII characters"):
        machine(ParamRead, "A_NAME_OF_SEVENTEEN")


def test_px4_integers_are_read_bytewise():
    m, _, _ = machine(ParamRead, "GF_ACTION", dialect=PX4)
    raw = struct.unpack("<f", struct.pack("<i", 2))[0]  # 2.8e-45, as PX4 sends it
    m.handle(value_msg("GF_ACTION", raw, INT32, index=470))
    assert m.result.value.value == 2.0 and m.result.value.raw == raw


# -- set ---------------------------------------------------------------------------------------
def test_ardupilot_set_sends_the_value_cast_to_float_and_ends_on_the_echo():
    m, sent, _ = machine(ParamSet, "MIS_OPTIONS", 4, INT16)
    (msg,) = sent
    assert msg.get_type() == "PARAM_SET"
    assert (msg.param_id, msg.param_value, msg.param_type) == ("MIS_OPTIONS", 4.0, INT16)
    m.handle(value_msg("MIS_OPTIONS", 4.0, INT16))
    assert m.result.ok and m.result.value.value == 4.0


def test_px4_set_of_an_int32_sends_its_bytes_in_the_float_with_the_int32_type():
    m, sent, _ = machine(ParamSet, "GF_ACTION", 3, INT32, dialect=PX4)
    (msg,) = sent
    assert struct.pack("<f", msg.param_value) == struct.pack("<i", 3)
    assert msg.param_type == INT32
    m.handle(value_msg("GF_ACTION", msg.param_value, INT32, index=470))
    assert m.result.ok and m.result.value.value == 3.0


def test_px4_set_of_a_float_sends_the_float():
    m, sent, _ = machine(ParamSet, "RTL_RETURN_ALT", 40.5, REAL32, dialect=PX4)
    assert (sent[0].param_value, sent[0].param_type) == (40.5, REAL32)
    m.handle(value_msg("RTL_RETURN_ALT", 40.5, REAL32, index=814))
    assert m.result.ok


def test_an_echo_compares_as_the_vehicle_stores_a_float32():
    m, _, _ = machine(ParamSet, "RALLY_LIMIT_KM", 0.3, REAL32)
    m.handle(value_msg("RALLY_LIMIT_KM", 0.3, REAL32))  # 0.30000001192092896 on the wire
    assert m.result.ok


def test_a_lost_set_is_sent_again_and_the_late_echo_ends_it():
    m, sent, clock = machine(ParamSet, "MIS_OPTIONS", 4, INT16)
    clock.advance(1.0)
    m.tick()
    assert [s.get_type() for s in sent] == ["PARAM_SET", "PARAM_SET"]
    m.handle(value_msg("MIS_OPTIONS", 4.0, INT16))
    assert m.result.ok and m.result.resends == 1


def test_a_stale_echo_of_the_old_value_is_not_the_answer():
    m, sent, _ = machine(ParamSet, "MIS_OPTIONS", 4, INT16)
    m.handle(value_msg("MIS_OPTIONS", 0.0, INT16))  # a late answer to our earlier read
    assert not m.done
    m.handle(value_msg("MIS_OPTIONS", 4.0, INT16))
    assert m.result.ok and len(sent) == 1


def test_a_vehicle_that_keeps_echoing_another_value_rejects_the_set_and_names_both():
    m, sent, clock = machine(ParamSet, "FENCE_TYPE", 300, INT8)
    for _ in range(ParamSet.REJECT_AFTER):
        m.handle(value_msg("FENCE_TYPE", 127.0, INT8))  # AP_Int8 constrains to 127
        clock.advance(FIXED.handshake_s)
        m.tick()
    assert m.result.outcome is ParamOutcome.REJECTED
    assert m.result.message == (
        "set FENCE_TYPE to 300, but the vehicle answers FENCE_TYPE = 127 (3 times)"
    )
    assert m.result.value.value == 127.0
    assert len(sent) == ParamSet.REJECT_AFTER


def test_several_copies_of_one_other_echo_count_once():
    m, sent, clock = machine(ParamSet, "FENCE_TYPE", 5, INT8)
    for _ in range(5):
        m.handle(value_msg("FENCE_TYPE", 7.0, INT8))  # a duplicating link
    clock.advance(FIXED.handshake_s)
    m.tick()
    m.handle(value_msg("FENCE_TYPE", 5.0, INT8))
    assert m.result.ok and len(sent) == 2


def test_px4_dropping_a_set_without_an_answer_ends_as_no_echo_naming_the_type():
    m, sent, clock = machine(ParamSet, "GF_ACTION", 3, INT32, dialect=PX4)
    run_out(m, clock, beats=True)
    assert m.result.outcome is ParamOutcome.UNKNOWN
    assert "never echoed it" in m.result.message and "its type 6" in m.result.message
    assert len(sent) == FIXED.retries + 1


def test_a_set_on_a_silent_link_is_a_timeout():
    m, _, clock = machine(ParamSet, "MIS_OPTIONS", 4, INT16)
    run_out(m, clock)
    assert m.result.outcome is ParamOutcome.TIMEOUT


def test_a_set_of_a_value_that_is_not_finite_is_refused_before_sending():
    with pytest.raises(ValueError, match="must be finite"):
        machine(ParamSet, "RTL_ALT", float("nan"), INT32)


# -- list --------------------------------------------------------------------------------------
def values(names, lost=(), **kw):
    return [
        value_msg(n, float(i), REAL32, index=i, count=len(names), **kw)
        for i, n in enumerate(names)
        if i not in lost
    ]


def test_a_list_collects_every_index_and_ends_when_all_came():
    m, sent, _ = machine(ParamList)
    assert sent[0].get_type() == "PARAM_REQUEST_LIST"
    for msg in values(["A", "B", "C"]):
        m.handle(msg)
    assert m.result.ok and sorted(m.result.values) == ["A", "B", "C"] and m.result.count == 3


def test_a_list_asks_for_the_lost_indexes_one_by_one_when_the_stream_pauses():
    m, sent, clock = machine(ParamList)
    names = [f"P{i}" for i in range(6)]
    for msg in values(names, lost={1, 4}):
        m.handle(msg)
    clock.advance(FIXED.item_s)
    m.tick()
    reads = [s for s in sent if s.get_type() == "PARAM_REQUEST_READ"]
    assert [(r.param_id, r.param_index) for r in reads] == [("", 1), ("", 4)]
    m.handle(value_msg("P1", 1.0, REAL32, index=1, count=6))
    m.handle(value_msg("P4", 4.0, REAL32, index=4, count=6))
    assert m.result.ok and len(m.result.values) == 6


def test_a_list_whose_request_is_lost_requests_the_list_again():
    m, sent, clock = machine(ParamList)
    clock.advance(FIXED.handshake_s)
    m.tick()
    assert [s.get_type() for s in sent] == ["PARAM_REQUEST_LIST"] * 2


def test_a_list_ignores_answers_to_reads_by_name_and_duplicates():
    m, _, _ = machine(ParamList)
    m.handle(value_msg("RTL_ALT", 1500.0, INT32, index=-1, count=2))
    first = values(["A", "B"])[0]
    m.handle(first)
    m.handle(first)
    assert not m.done
    m.handle(values(["A", "B"])[1])
    assert m.result.ok and m.result.count == 2


def test_a_list_that_stops_for_good_says_how_many_of_how_many_came():
    m, _, clock = machine(ParamList)
    for msg in values(["A", "B", "C", "D"], lost={3}):
        m.handle(msg)
    run_out(m, clock)
    assert m.result.outcome is ParamOutcome.TIMEOUT
    assert m.result.message.startswith("got 3 of 4 parameters")
    assert sorted(m.result.values) == ["A", "B", "C"]
