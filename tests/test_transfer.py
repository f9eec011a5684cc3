"""The mission-protocol state machines, driven by hand-built messages and a fake clock."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import InputError
from mavplan.link.transfer import (
    ClearTransfer,
    DownloadTransfer,
    MissionType,
    Outcome,
    SetCurrentTransfer,
    Timeouts,
    UploadTransfer,
    VehicleHolds,
    item_to_message,
)
from mavplan.mission.items import MissionItem
from tests.clock import FakeClock

PX4 = mavlink.MAV_AUTOPILOT_PX4
ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def from_vehicle(msg, sysid: int = 1, compid: int = 1):
    """Encode ``msg`` as vehicle ``sysid``/``compid`` sends it, and decode it as we receive it."""
    wire = msg.pack(mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid))
    return mavlink.MAVLink(None, srcSystem=255, srcComponent=190).decode(bytearray(wire))


def request(seq, mtype=0, legacy=False, **kw):
    cls = (
        mavlink.MAVLink_mission_request_message
        if legacy
        else mavlink.MAVLink_mission_request_int_message
    )
    return from_vehicle(cls(255, 190, seq, mtype), **kw)


def ack(result, mtype=0, **kw):
    return from_vehicle(mavlink.MAVLink_mission_ack_message(255, 190, result, mtype), **kw)


def waypoint(i: int) -> MissionItem:
    return MissionItem(
        command=mavlink.MAV_CMD_NAV_WAYPOINT,
        frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        params=(0.0, 2.0, 0.0, float(i)),
        lat_e7=241203000 + i * 100,
        lon_e7=1206736000 + i * 100,
        alt_m=30.0 + i,
    )


def make_upload(n=3, *, autopilot=PX4, timeouts=None, progress=None):
    sent, clock = [], FakeClock()
    up = UploadTransfer(
        [waypoint(i) for i in range(n)],
        target_system=1,
        target_component=1,
        send=sent.append,
        now=clock,
        autopilot=autopilot,
        timeouts=timeouts or Timeouts(),
        progress=progress,
    )
    up.start()
    return up, sent, clock


def types(sent):
    return [m.get_type() for m in sent]


def test_upload_sends_each_requested_item_and_succeeds_on_accepted_ack():
    progress = []
    up, sent, _ = make_upload(3, progress=lambda d, t: progress.append((d, t)))
    for seq in range(3):
        up.handle(request(seq))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert types(sent) == ["MISSION_COUNT"] + ["MISSION_ITEM_INT"] * 3
    assert sent[0].count == 3
    assert [m.seq for m in sent[1:]] == [0, 1, 2]
    assert sent[1].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert sent[2].x == waypoint(1).lat_e7 and sent[2].param4 == 1.0
    assert up.result.ok and up.result.vehicle_holds is VehicleHolds.NEW
    assert progress[-1] == (3, 3)


def test_upload_resends_count_after_timeout():
    up, sent, clock = make_upload(2)
    clock.advance(1.4)
    up.tick()
    assert types(sent) == ["MISSION_COUNT"]
    clock.advance(0.2)
    up.tick()
    assert types(sent) == ["MISSION_COUNT", "MISSION_COUNT"]
    assert not up.done


def test_upload_answers_duplicate_requests_again():
    up, sent, _ = make_upload(3)
    up.handle(request(0))
    up.handle(request(1))
    up.handle(request(1))  # our item 1 was lost
    up.handle(request(0))  # backwards: also answered
    assert [m.seq for m in sent[1:]] == [0, 1, 1, 0]
    assert up.result is None
    up.handle(request(1))
    up.handle(request(2))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert up.result.ok and up.result.resends == 3


def test_upload_answers_legacy_mission_request_with_mission_item_int():
    up, sent, _ = make_upload(2, autopilot=ARDUPILOT)
    up.handle(request(0, legacy=True))
    up.handle(request(1, legacy=True))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert types(sent)[1:] == ["MISSION_ITEM_INT", "MISSION_ITEM_INT"]
    assert up.result.ok


def test_upload_ignores_a_request_beyond_the_count():
    up, sent, _ = make_upload(2)
    up.handle(request(2))
    up.handle(request(7))
    assert types(sent) == ["MISSION_COUNT"]
    assert not up.done


def test_upload_ignores_other_systems_components_and_unrelated_traffic():
    up, sent, _ = make_upload(2)
    up.handle(request(0, sysid=2))
    up.handle(request(0, compid=191))
    up.handle(ack(mavlink.MAV_MISSION_NO_SPACE, sysid=42))
    up.handle(request(0, mtype=MissionType.FENCE))
    up.handle(from_vehicle(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)))
    # addressed to another ground station
    up.handle(from_vehicle(mavlink.MAVLink_mission_request_int_message(254, 190, 0, 0)))
    assert types(sent) == ["MISSION_COUNT"]
    assert not up.done


def test_upload_nack_names_the_mission_result_and_px4_keeps_its_old_mission():
    up, _, _ = make_upload(3)
    up.handle(request(0))
    up.handle(ack(mavlink.MAV_MISSION_NO_SPACE))
    r = up.result
    assert r.outcome is Outcome.REJECTED
    assert r.ack_name == "MAV_MISSION_NO_SPACE"
    assert "MAV_MISSION_NO_SPACE" in r.message
    assert r.vehicle_holds is VehicleHolds.OLD
    assert "previous items, unchanged" in r.message


def test_upload_nack_on_ardupilot_reports_a_partly_overwritten_mission():
    up, _, _ = make_upload(3, autopilot=ARDUPILOT)
    up.handle(request(0))
    up.handle(request(1))
    up.handle(ack(mavlink.MAV_MISSION_INVALID_PARAM1))
    assert up.result.outcome is Outcome.REJECTED
    assert up.result.vehicle_holds is VehicleHolds.PARTIAL


def test_upload_gives_up_after_retries_and_says_what_the_vehicle_holds():
    up, sent, clock = make_upload(3, timeouts=Timeouts(handshake_s=1.5, retries=5))
    up.handle(request(0))
    up.handle(request(1))
    for _ in range(6):
        clock.advance(1.5)
        up.tick()
    r = up.result
    assert r.outcome is Outcome.TIMEOUT
    # the last item was re-sent on each of the 5 time-outs
    assert [m.seq for m in sent[1:]] == [0, 1, 1, 1, 1, 1, 1]
    assert r.vehicle_holds is VehicleHolds.OLD
    assert "2 of 3 items" in r.message and "previous items" in r.message


def test_upload_timeout_after_last_item_says_the_vehicle_state_is_unknown():
    up, _, clock = make_upload(2, timeouts=Timeouts(retries=1))
    up.handle(request(0))
    up.handle(request(1))
    for _ in range(2):
        clock.advance(1.5)
        up.tick()
    assert up.result.outcome is Outcome.TIMEOUT
    assert up.result.vehicle_holds is VehicleHolds.UNKNOWN
    assert "no MISSION_ACK" in up.result.message


def test_ardupilot_invalid_sequence_nack_is_tolerated_and_the_upload_continues():
    up, _, _ = make_upload(3, autopilot=ARDUPILOT)
    up.handle(request(0))
    up.handle(request(1))
    up.handle(ack(mavlink.MAV_MISSION_INVALID_SEQUENCE))  # it got a late duplicate of item 0
    assert not up.done
    up.handle(request(1))  # ArduPilot re-requests a second later
    up.handle(request(2))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert up.result.ok


def test_invalid_sequence_nack_ends_a_px4_upload():
    up, _, _ = make_upload(3, autopilot=PX4)
    up.handle(request(0))
    up.handle(ack(mavlink.MAV_MISSION_INVALID_SEQUENCE))
    assert up.result.outcome is Outcome.REJECTED
    assert up.result.ack_name == "MAV_MISSION_INVALID_SEQUENCE"


def test_cancel_sends_operation_cancelled_ack():
    up, sent, _ = make_upload(3)
    up.handle(request(0))
    up.cancel()
    assert sent[-1].get_type() == "MISSION_ACK"
    assert sent[-1].type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert up.result.outcome is Outcome.CANCELLED
    up.handle(request(1))  # nothing more after the end
    assert sent[-1].get_type() == "MISSION_ACK"


def test_upload_refuses_items_of_another_mission_type_before_sending():
    fence = MissionItem(command=mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, frame=0)
    sent = []
    with pytest.raises(InputError, match="seq 1.*fence"):
        UploadTransfer(
            [waypoint(0), fence],
            target_system=1,
            target_component=1,
            send=sent.append,
            now=FakeClock(),
        )
    with pytest.raises(InputError, match="seq 0.*not a geofence"):
        UploadTransfer(
            [waypoint(0)],
            target_system=1,
            target_component=1,
            send=sent.append,
            now=FakeClock(),
            mission_type=MissionType.FENCE,
        )
    assert sent == []


def test_upload_refuses_a_latitude_out_of_range():
    bad = MissionItem(command=16, frame=3, lat_e7=950_000_000, lon_e7=0, alt_m=10)
    with pytest.raises(InputError, match="seq 0: latitude 95.0"):
        UploadTransfer([bad], target_system=1, target_component=1, send=print, now=FakeClock())


def make_download(*, autopilot=PX4, timeouts=None):
    sent, clock = [], FakeClock()
    dl = DownloadTransfer(
        target_system=1,
        target_component=1,
        send=sent.append,
        now=clock,
        autopilot=autopilot,
        timeouts=timeouts or Timeouts(),
    )
    dl.start()
    return dl, sent, clock


def item_msg(i, seq=None):
    return from_vehicle(
        item_to_message(
            waypoint(i),
            i if seq is None else seq,
            target_system=255,
            target_component=190,
            mission_type=0,
        )
    )


def test_download_requests_each_item_and_acks_at_the_end():
    dl, sent, _ = make_download()
    dl.handle(from_vehicle(mavlink.MAVLink_mission_count_message(255, 190, 2, 0)))
    dl.handle(item_msg(0))
    dl.handle(item_msg(1))
    assert types(sent) == [
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST_INT",
        "MISSION_ACK",
    ]
    assert sent[-1].type == mavlink.MAV_MISSION_ACCEPTED
    assert dl.result.ok
    assert [it.same_as(waypoint(i)) for i, it in enumerate(dl.result.items)] == [True, True]


def test_download_re_requests_a_lost_item_after_the_item_timeout():
    dl, sent, clock = make_download()
    dl.handle(from_vehicle(mavlink.MAVLink_mission_count_message(255, 190, 3, 0)))
    dl.handle(item_msg(0))
    clock.advance(0.26)  # item 1 lost
    dl.tick()
    assert [m.seq for m in sent if m.get_type() == "MISSION_REQUEST_INT"] == [0, 1, 1]
    dl.handle(item_msg(0))  # a late duplicate is dropped
    dl.handle(item_msg(1))
    dl.handle(item_msg(2))
    assert dl.result.ok and len(dl.result.items) == 3 and dl.result.resends == 1


def test_download_resends_request_list_then_times_out():
    dl, sent, clock = make_download(timeouts=Timeouts(retries=2))
    for _ in range(3):
        clock.advance(1.5)
        dl.tick()
    assert types(sent) == ["MISSION_REQUEST_LIST"] * 3
    assert dl.result.outcome is Outcome.TIMEOUT
    assert "no MISSION_COUNT" in dl.result.message


def test_download_of_an_empty_mission_acks_and_returns_no_items():
    dl, sent, _ = make_download()
    dl.handle(from_vehicle(mavlink.MAVLink_mission_count_message(255, 190, 0, 0)))
    assert dl.result.ok and dl.result.items == ()
    assert sent[-1].get_type() == "MISSION_ACK"


def test_clear_succeeds_on_ack_and_names_a_refusal():
    sent, clock = [], FakeClock()
    kw = dict(target_system=1, target_component=1, send=sent.append, now=clock)
    c = ClearTransfer(**kw)
    c.start()
    c.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert c.result.ok and c.result.vehicle_holds is VehicleHolds.EMPTY
    c2 = ClearTransfer(**kw)
    c2.start()
    c2.handle(ack(mavlink.MAV_MISSION_DENIED))
    assert c2.result.outcome is Outcome.REJECTED and "MAV_MISSION_DENIED" in c2.result.message


def test_set_current_waits_for_mission_current_with_the_requested_seq():
    sent, clock = [], FakeClock()
    s = SetCurrentTransfer(4, target_system=1, target_component=1, send=sent.append, now=clock)
    s.start()
    s.handle(from_vehicle(mavlink.MAVLink_mission_current_message(2)))  # streamed, stale
    assert not s.done
    clock.advance(1.5)
    s.tick()
    assert types(sent) == ["MISSION_SET_CURRENT", "MISSION_SET_CURRENT"]
    s.handle(from_vehicle(mavlink.MAVLink_mission_current_message(4)))
    assert s.result.ok


# ------------------------------------------------------------------ misbehaving vehicles


def test_upload_ignores_a_request_ahead_of_the_items_sent_and_gives_up_after_its_patience():
    up, sent, clock = make_upload(3, timeouts=Timeouts(handshake_s=0.5, retries=2))
    for _ in range(40):  # a vehicle asking for item 1 before item 0, ten times a second
        clock.advance(0.1)
        up.handle(request(1))
        up.tick()
        if up.done:
            break
    assert set(item_seqs(sent)) <= {0}  # item 1 never goes out before item 0
    r = up.result
    assert r is not None and r.outcome is Outcome.TIMEOUT
    assert clock.t - 100.0 == pytest.approx(1.5, abs=0.11)  # (retries + 1) x 0.5 s
    assert "kept requesting item 1 where item 0 was due" in r.message
    assert r.vehicle_holds is VehicleHolds.OLD


def test_upload_does_not_renew_its_patience_for_a_vehicle_stuck_repeating_one_request():
    up, sent, clock = make_upload(3, timeouts=Timeouts(handshake_s=0.5, retries=2))
    up.handle(request(0))
    up.handle(request(1))
    while not up.done and clock.t < 110:
        clock.advance(0.1)
        up.handle(request(1))  # it never takes our item 1
        up.tick()
    assert up.result.outcome is Outcome.TIMEOUT
    assert clock.t - 100.0 == pytest.approx(1.5, abs=0.11)
    assert up.result.resends >= 14  # each repeat was answered


def test_upload_renews_its_patience_while_the_vehicle_advances_even_over_resent_items():
    """ArduPilot restarts an upload after a late duplicate MISSION_COUNT: it asks for 0, 1, ...
    again; each step forward is progress although those items went out before."""
    up, _, clock = make_upload(
        40, timeouts=Timeouts(handshake_s=0.5, retries=2), autopilot=ARDUPILOT
    )
    for seq in range(30):
        up.handle(request(seq))
    for seq in range(40):
        clock.advance(0.1)  # slower than the patience would allow without progress
        up.handle(request(seq))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert up.result.ok


def test_px4_error_ack_after_every_item_says_the_old_mission_is_kept():
    up, _, clock = make_upload(2)
    up.handle(request(0))
    up.handle(request(1))
    up.handle(ack(mavlink.MAV_MISSION_ERROR))  # may be a late duplicate COUNT's "busy"
    assert not up.done
    clock.advance(1.5)
    up.tick()  # the last item again: PX4, idle now, answers "No transfer"
    up.handle(ack(mavlink.MAV_MISSION_ERROR))
    r = up.result
    assert r.outcome is Outcome.REJECTED and r.vehicle_holds is VehicleHolds.OLD
    assert "MAV_MISSION_ERROR after 2 of 2 items were sent" in r.message
    assert "previous items, unchanged" in r.message


def test_px4_error_ack_mid_upload_then_a_request_continues_the_upload():
    up, _, _ = make_upload(3)
    up.handle(request(0))
    up.handle(ack(mavlink.MAV_MISSION_ERROR))  # "Busy": a late copy of our COUNT
    up.handle(request(1))
    up.handle(request(2))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    assert up.result.ok


def test_px4_refusal_other_than_error_after_every_item_is_final_and_old_mission_kept():
    up, _, _ = make_upload(2)
    up.handle(request(0))
    up.handle(request(1))
    up.handle(ack(mavlink.MAV_MISSION_DENIED))
    assert up.result.outcome is Outcome.REJECTED
    assert up.result.vehicle_holds is VehicleHolds.OLD


def test_upload_without_final_ack_ends_after_silent_resends_well_before_the_full_patience():
    up, sent, clock = make_upload(2, timeouts=Timeouts(handshake_s=1.5, retries=5))
    clock.advance(0.002)
    up.handle(request(0))
    clock.advance(0.002)
    up.handle(request(1))
    while not up.done:
        clock.advance(0.001)
        up.tick()
    r = up.result
    assert r.outcome is Outcome.TIMEOUT and r.vehicle_holds is VehicleHolds.UNKNOWN
    assert "sent all 2 items but no MISSION_ACK came" in r.message
    assert clock.t - 100.0 < 3.0  # not (retries + 1) x 1.5 s = 9 s
    assert item_seqs(sent).count(1) == 1 + UploadTransfer.FINAL_ACK_PROBES


def item_seqs(sent):
    return [m.seq for m in sent if m.get_type() == "MISSION_ITEM_INT"]


def test_upload_accepted_before_every_item_says_the_vehicle_holds_another_mission():
    up, _, _ = make_upload(5)
    for seq in range(3):
        up.handle(request(seq))
    up.handle(ack(mavlink.MAV_MISSION_ACCEPTED))
    r = up.result
    assert r.outcome is Outcome.PROTOCOL_ERROR
    assert "accepted the upload after only 3 of 5 items" in r.message
    assert "holds a mission other than the one sent" in r.message


def test_download_ignores_a_stale_operation_cancelled_ack_from_an_abandoned_upload():
    dl, _, _ = make_download(autopilot=ARDUPILOT)
    dl.handle(ack(mavlink.MAV_MISSION_OPERATION_CANCELLED))
    assert not dl.done
    dl.handle(from_vehicle(mavlink.MAVLink_mission_count_message(255, 190, 1, 0)))
    dl.handle(item_msg(0))
    assert dl.result.ok


def test_download_refused_instead_of_the_count_says_so_not_after_0_of_unknown_items():
    dl, _, _ = make_download()
    dl.handle(ack(mavlink.MAV_MISSION_DENIED))
    assert dl.result.outcome is Outcome.REJECTED
    assert "MAV_MISSION_DENIED instead of the item count" in dl.result.message
    assert "?" not in dl.result.message


def test_download_ignores_a_stale_invalid_sequence_nack_before_the_count():
    dl, _, _ = make_download(autopilot=ARDUPILOT)
    dl.handle(ack(mavlink.MAV_MISSION_INVALID_SEQUENCE))  # for a late duplicate upload item
    assert not dl.done
    dl.handle(from_vehicle(mavlink.MAVLink_mission_count_message(255, 190, 1, 0)))
    dl.handle(item_msg(0))
    assert dl.result.ok


# ------------------------------------------------------------------ values checked both ways


def _wp(params=(0.0, 2.0, 0.0, float("nan")), alt_m=30.0, lat_e7=241203000):
    return MissionItem(16, 3, params, lat_e7, 1206736000, alt_m)


@pytest.mark.parametrize(
    ("item", "said"),
    [
        (_wp(params=(0.0, 1e39, 0.0, 0.0)), "param2 1e+39 does not fit a MAVLink float32"),
        (_wp(params=(0.0, float("inf"), 0.0, 0.0)), "param2 inf"),
        (_wp(alt_m=1e39), "altitude 1e+39 m is not a finite float32"),
        (_wp(alt_m=float("nan")), "altitude nan m"),
        (_wp(lat_e7=2**31), "does not fit int32"),
    ],
)
def test_validate_items_refuses_values_their_mavlink_field_cannot_carry(item, said):
    from mavplan.link.wire import validate_items

    with pytest.raises(InputError, match="seq 1") as exc:
        validate_items([_wp(), item], 0)
    assert said in str(exc.value)


def test_a_nan_param_is_mavlinks_unset_and_passes():
    from mavplan.link.wire import validate_items

    validate_items([_wp(params=(0.0, 2.0, 0.0, float("nan")))], 0)


def test_an_upload_of_an_impossible_value_sends_nothing():
    sent = []
    with pytest.raises(InputError):
        UploadTransfer(
            [_wp(), _wp(alt_m=1e39)],
            target_system=1,
            target_component=1,
            send=sent.append,
            now=lambda: 0.0,
        )
    assert sent == []


def _vehicle_item(seq, *, x=241203000, y=1206736000, z=30.0, frame=6, p4=0.0):
    msg = mavlink.MAVLink_mission_item_int_message(
        255, 190, seq, frame, 16, 0, 1, 0.0, 2.0, 0.0, p4, x, y, z, 0
    )
    wire = msg.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
    return mavlink.MAVLink(None, srcSystem=255, srcComponent=190).decode(bytearray(wire))


@pytest.mark.parametrize(
    ("kwargs", "said"),
    [
        ({"x": 2**31 - 1}, "latitude 2147483647"),
        ({"y": -(2**31)}, "longitude -2147483648"),
        ({"z": float("inf")}, "altitude inf"),
        ({"p4": float("-inf")}, "param4 is -inf"),
        ({"frame": 1}, "frame 1 is not a mission frame"),
    ],
)
def test_a_download_of_an_impossible_item_ends_as_a_protocol_error_naming_it(kwargs, said):
    from mavplan.link.transfer import DownloadTransfer, Outcome

    sent = []
    dl = DownloadTransfer(target_system=1, target_component=1, send=sent.append, now=lambda: 0.0)
    dl.start()
    count = mavlink.MAVLink_mission_count_message(255, 190, 3, 0)
    wire = count.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
    dl.handle(mavlink.MAVLink(None, srcSystem=255, srcComponent=190).decode(bytearray(wire)))
    dl.handle(_vehicle_item(0))
    dl.handle(_vehicle_item(1, **kwargs))
    assert dl.done and dl.result.outcome is Outcome.PROTOCOL_ERROR
    assert "seq 1" in dl.result.message and said in dl.result.message
    assert dl.result.items == ()  # nothing to write
    assert sent[-1].get_type() == "MISSION_ACK"


def test_a_nan_param_received_is_unset_not_impossible():
    from mavplan.link.wire import received_item_problem

    assert received_item_problem(_vehicle_item(0, p4=float("nan"))) is None


def fence_circle(i: int) -> MissionItem:
    return MissionItem(
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 0, (50.0, 0, 0, 0), 241203000 + i, 1206736000
    )


def rally_point(i: int) -> MissionItem:
    return MissionItem(mavlink.MAV_CMD_NAV_RALLY_POINT, 3, (0, 0, 0, 0), 241203000 + i, 1206736000)


def test_px4_busy_on_count_resends_the_final_ack_of_our_previous_download_with_its_type():
    """PX4 takes a download's final ACK only with the type it is sending (handle_mission_ack):
    the fence upload after a mission read-back must end that read-back with type MISSION."""
    sent, clock = [], FakeClock()
    up = UploadTransfer(
        [fence_circle(i) for i in range(2)],
        target_system=1,
        target_component=1,
        send=sent.append,
        now=clock,
        autopilot=PX4,
        mission_type=MissionType.FENCE,
        stale_download_type=MissionType.MISSION,
    )
    up.start()
    up.handle(ack(mavlink.MAV_MISSION_ERROR, mtype=MissionType.FENCE))  # "IGN MISSION_COUNT: Busy"
    assert types(sent) == ["MISSION_COUNT", "MISSION_ACK", "MISSION_COUNT"]
    assert sent[1].mission_type == MissionType.MISSION and sent[1].type == 0
    assert sent[2].mission_type == MissionType.FENCE and not up.done


def test_ardupilot_fence_upload_refused_keeps_the_old_fence_and_its_rally_upload_does_not():
    for mission_type, holds in ((MissionType.FENCE, VehicleHolds.OLD), (2, VehicleHolds.UNKNOWN)):
        sent, clock = [], FakeClock()
        make = fence_circle if mission_type == MissionType.FENCE else rally_point
        up = UploadTransfer(
            [make(i) for i in range(2)],
            target_system=1,
            target_component=1,
            send=sent.append,
            now=clock,
            autopilot=ARDUPILOT,
            mission_type=mission_type,
        )
        up.start()
        up.handle(request(0, mtype=mission_type, legacy=True))
        up.handle(request(1, mtype=mission_type, legacy=True))
        up.handle(ack(mavlink.MAV_MISSION_ERROR, mtype=mission_type))  # validate_fence failed
        assert up.result.vehicle_holds is holds


def test_a_request_as_late_as_the_vehicles_own_re_request_timer_is_no_rtt_sample():
    """ArduPilot re-requests a lost request after 1 s: an item -> request exchange that long
    times the vehicle's timer, not the link, and would inflate the next read-back's RTO."""
    from mavplan.link.timing import RttEstimator

    sent, clock, rtt = [], FakeClock(), RttEstimator()
    up = UploadTransfer(
        [waypoint(i) for i in range(3)],
        target_system=1,
        target_component=1,
        send=sent.append,
        now=clock,
        autopilot=ARDUPILOT,
        rtt=rtt,
    )
    up.start()
    clock.advance(0.01)
    up.handle(request(0, legacy=True))  # COUNT -> request 0: 10 ms
    clock.advance(1.0)
    up.handle(request(1, legacy=True))  # the vehicle's repeat after its 1 s timer
    clock.advance(0.02)
    up.handle(request(2, legacy=True))  # 20 ms
    assert rtt.samples == 2 and rtt.srtt_s < 0.02
