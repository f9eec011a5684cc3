"""Uploads that stay fast on lossy links: the adaptive time-outs (fake clock) and a lossy soak.

The first part drives the pure state machines (:mod:`mavplan.link.transfer`) and the vehicle's
:class:`~mavplan.sim.protocol.MissionServer` with a fake clock: re-sends come after the
measured RTO (RFC 6298), not after the protocol's fixed 1.5 s / 250 ms. The second part is a
small soak: seeded uploads of a 300-item mission over real loopback UDP with 20 % loss each way,
duplication and reordering, each read back and compared, on one vehicle and one connection
(the 200-upload soak runs on a simulated clock: ``tests/test_link_soak.py``).
"""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import LinkError, MissionRejectedError
from mavplan.link import connect
from mavplan.link.transfer import (
    DownloadTransfer,
    RttEstimator,
    Timeouts,
    UploadTransfer,
    item_to_message,
)
from mavplan.mission.compare import compare_items
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.sim import FaultConfig, SimVehicle, free_udp_port, mission_server
from mavplan.sim.protocol import ProtocolTimings
from tests.clock import FakeClock

M = mavlink
HOME = HomePosition(241203000, 1206736000, 80.0)


def from_vehicle(msg):
    wire = msg.pack(M.MAVLink(None, srcSystem=1, srcComponent=1))
    return M.MAVLink(None, srcSystem=255, srcComponent=190).decode(bytearray(wire))


def request(seq):
    return from_vehicle(M.MAVLink_mission_request_int_message(255, 190, seq, 0))


def ack(result):
    return from_vehicle(M.MAVLink_mission_ack_message(255, 190, result, 0))


def waypoint(i: int) -> MissionItem:
    return MissionItem(16, 3, (0.0, 2.0, 0.0, 0.0), HOME.lat_e7 + 100 * i, HOME.lon_e7, 30.0 + i)


def make_upload(n=4, timeouts=None, rtt=None, autopilot=M.MAV_AUTOPILOT_PX4):
    sent, clock = [], FakeClock()
    up = UploadTransfer(
        [waypoint(i) for i in range(n)],
        target_system=1,
        target_component=1,
        send=sent.append,
        now=clock,
        timeouts=timeouts or Timeouts(),
        rtt=rtt,
        autopilot=autopilot,
    )
    up.start()
    return up, sent, clock


def item_seqs(sent):
    return [m.seq for m in sent if m.get_type() == "MISSION_ITEM_INT"]


# ------------------------------------------------------------------ the RTO (fake clock)


def test_rto_is_the_fixed_timeout_before_any_sample_then_srtt_plus_four_rttvar():
    rtt = RttEstimator(min_rto_s=0.001, granularity_s=0.001)
    assert rtt.rto_s(1.5) == 1.5
    rtt.observe(0.020)  # first sample: SRTT = R, RTTVAR = R/2
    assert rtt.rto_s(1.5) == pytest.approx(0.020 + 4 * 0.010)
    rtt.observe(0.020)  # RTTVAR = 3/4 * 0.010, SRTT stays
    assert rtt.rto_s(1.5) == pytest.approx(0.020 + 4 * 0.0075)
    assert rtt.rto_s(0.03) == 0.03  # never above the protocol's time-out


def test_rto_never_drops_below_the_floor_on_a_very_fast_link():
    rtt = RttEstimator(min_rto_s=0.005, granularity_s=0.0001)
    for _ in range(50):
        rtt.observe(0.0001)
    assert rtt.rto_s(1.5) == 0.005


def test_upload_resends_the_last_item_after_the_measured_rto_not_after_1_5_s():
    up, sent, clock = make_upload()
    clock.advance(0.010)
    up.handle(request(0))  # COUNT -> request: a 10 ms sample, RTO = 10 + 4 * 5 = 30 ms
    clock.advance(0.029)
    up.tick()
    assert item_seqs(sent) == [0]
    clock.advance(0.002)
    up.tick()
    assert item_seqs(sent) == [0, 0]  # item 0 (or the request for 1) was lost: re-sent at 30 ms
    assert not up.done


def test_first_count_waits_the_fixed_timeout_when_nothing_was_measured_yet():
    up, sent, clock = make_upload()
    clock.advance(1.49)
    up.tick()
    assert [m.get_type() for m in sent] == ["MISSION_COUNT"]
    clock.advance(0.02)
    up.tick()
    assert [m.get_type() for m in sent] == ["MISSION_COUNT", "MISSION_COUNT"]


def test_a_second_upload_on_the_same_link_resends_a_lost_count_after_the_rto():
    rtt = RttEstimator(min_rto_s=0.001)
    first, _, clock = make_upload(2, rtt=rtt)
    for seq in range(2):
        clock.advance(0.010)
        first.handle(request(seq))
    clock.advance(0.010)
    first.handle(ack(M.MAV_MISSION_ACCEPTED))
    assert first.result.ok and rtt.samples == 3
    second, sent, clock = make_upload(2, rtt=rtt)
    clock.advance(0.05)
    second.tick()
    assert [m.get_type() for m in sent] == ["MISSION_COUNT", "MISSION_COUNT"]


def test_repeated_timeouts_double_the_rto_up_to_the_fixed_timeout():
    up, sent, clock = make_upload(timeouts=Timeouts(handshake_s=0.1, retries=50))
    clock.advance(0.010)
    up.handle(request(0))
    resent_at = []
    for _ in range(400):
        clock.advance(0.001)
        before = len(sent)
        up.tick()
        if len(sent) > before:
            resent_at.append(clock.t)
    gaps = [b - a for a, b in zip(resent_at, resent_at[1:], strict=False)]
    assert gaps[0] == pytest.approx(0.060, abs=0.0015)  # 30 ms, then 60 ms
    assert gaps[1] == pytest.approx(0.100, abs=0.0015)  # 120 ms capped at the 100 ms time-out
    assert all(g == pytest.approx(0.100, abs=0.0015) for g in gaps[1:])


def test_the_answer_to_a_resent_item_is_no_rtt_sample():
    up, _, clock = make_upload()
    clock.advance(0.010)
    up.handle(request(0))
    samples = up.rtt.samples
    clock.advance(0.031)
    up.tick()  # item 0 re-sent
    clock.advance(0.001)
    up.handle(request(1))  # the answer to the first or to the second item 0? (Karn)
    assert up.rtt.samples == samples
    clock.advance(0.010)
    up.handle(request(2))  # item 1 went once: a sample again
    assert up.rtt.samples == samples + 1


def test_adaptive_resends_do_not_shorten_the_patience_before_giving_up():
    up, sent, clock = make_upload(3, timeouts=Timeouts(handshake_s=1.5, retries=5))
    clock.advance(0.010)
    up.handle(request(0))
    start = clock.t
    while not up.done:
        clock.advance(0.01)
        up.tick()
    assert clock.t - start == pytest.approx(1.5 * 6, abs=0.011)
    assert len(item_seqs(sent)) > 6  # more, earlier re-sends than the fixed schedule's five
    assert "1 of 3 items sent" in up.result.message


def test_fixed_timeouts_when_adaptive_is_off():
    up, sent, clock = make_upload(timeouts=Timeouts(adaptive=False))
    clock.advance(0.010)
    up.handle(request(0))
    clock.advance(1.49)
    up.tick()
    assert item_seqs(sent) == [0]
    clock.advance(0.02)
    up.tick()
    assert item_seqs(sent) == [0, 0]


def test_download_re_requests_a_lost_item_after_the_measured_rto():
    sent, clock = [], FakeClock()
    dl = DownloadTransfer(target_system=1, target_component=1, send=sent.append, now=clock)
    dl.start()
    clock.advance(0.010)
    dl.handle(from_vehicle(M.MAVLink_mission_count_message(255, 190, 2, 0)))
    clock.advance(0.031)
    dl.tick()
    requests = [m.seq for m in sent if m.get_type() == "MISSION_REQUEST_INT"]
    assert requests == [0, 0]
    clock.advance(0.002)
    dl.handle(
        from_vehicle(
            item_to_message(waypoint(0), 0, target_system=255, target_component=190, mission_type=0)
        )
    )
    dl.handle(
        from_vehicle(
            item_to_message(waypoint(1), 1, target_system=255, target_component=190, mission_type=0)
        )
    )
    assert dl.result.ok and dl.result.resends == 1


def test_px4_busy_error_on_count_ends_a_stale_download_and_retries_up_to_the_retries():
    up, sent, clock = make_upload(timeouts=Timeouts(retries=2))
    up.handle(ack(M.MAV_MISSION_ERROR))  # still serving our download whose final ACK was lost
    assert not up.done
    assert [m.get_type() for m in sent] == ["MISSION_COUNT", "MISSION_ACK", "MISSION_COUNT"]
    assert sent[1].type == M.MAV_MISSION_ACCEPTED
    up.handle(ack(M.MAV_MISSION_ERROR))  # that ACK was lost as well
    assert not up.done
    up.handle(ack(M.MAV_MISSION_ERROR))  # a third refusal is a refusal
    assert up.result is not None and "MAV_MISSION_ERROR" in up.result.message


def px4_server(adaptive: bool):
    out: list = []
    encoder = M.MAVLink(None, srcSystem=1, srcComponent=1)
    server = mission_server(
        "px4",
        encoder,
        out.append,
        system_id=1,
        component_id=1,
        home=HOME,
        timings=ProtocolTimings(0.25, 5.0, adaptive=adaptive, min_rto_s=0.001),
    )
    return server, out


def gcs_msg(msg):
    wire = msg.pack(M.MAVLink(None, srcSystem=255, srcComponent=190))
    return M.MAVLink(None, srcSystem=1, srcComponent=1).decode(bytearray(wire))


def gcs_item(seq):
    return gcs_msg(
        item_to_message(waypoint(seq), seq, target_system=1, target_component=1, mission_type=0)
    )


@pytest.mark.parametrize(("adaptive", "rerequest_after_s"), [(True, 0.030), (False, 0.25)])
def test_vehicle_rerequests_after_its_own_rto_or_its_fixed_timer(adaptive, rerequest_after_s):
    server, out = px4_server(adaptive)
    t = 0.0
    server.handle(gcs_msg(M.MAVLink_mission_count_message(1, 1, 3, 0)), t)
    t += 0.010
    server.handle(gcs_item(0), t)  # request 0 -> item 0: a 10 ms sample
    requests = lambda: [m.seq for m in out if m.get_type() == "MISSION_REQUEST_INT"]  # noqa: E731
    assert requests() == [0, 1]
    server.tick(t + rerequest_after_s - 0.002)
    assert requests() == [0, 1]
    server.tick(t + rerequest_after_s + 0.002)
    assert requests() == [0, 1, 1]
    assert server.next_timer_s() is not None


def test_px4_ignores_a_repeated_last_item_during_the_upload_and_does_not_rerequest():
    server, out = px4_server(True)
    server.handle(gcs_msg(M.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    server.handle(gcs_item(0), 0.01)
    n = len(out)
    server.handle(gcs_item(0), 0.012)  # our re-send after the request for 1 was lost
    assert len(out) == n  # PX4's handle_mission_item_both: "seq not expected, ignore item"


# ------------------------------------------------------------------ the soak (real UDP)


def mission(n: int, variant: int, autopilot: int = M.MAV_AUTOPILOT_PX4) -> Mission:
    """``n`` waypoints, different for every ``variant`` (a stale mission cannot pass for it)."""
    items = tuple(
        MissionItem(
            16,
            3,
            (0.0, 2.0, 0.0, float(variant % 360)),
            HOME.lat_e7 + 100 * i + 7 * variant,
            HOME.lon_e7 + 50 * i - 3 * variant,
            20.0 + (i + variant) % 97,
        )
        for i in range(n)
    )
    return Mission(items, HOME, autopilot, M.MAV_TYPE_QUADROTOR)


#: Uploads per autopilot over real sockets. The 200-upload soak runs over an in-memory link
#: on a simulated clock (tests/test_link_soak.py): the same client and vehicle code, and a run
#: that does not depend on how busy the machine is.
SOAK_UPLOADS = 5
SOAK_ITEMS = 300
SOAK_FAULTS = FaultConfig(loss_up=0.2, loss_down=0.2, duplicate=0.05, reorder=0.05)
AUTOPILOT_NUMBER = {"px4": M.MAV_AUTOPILOT_PX4, "ardupilot": M.MAV_AUTOPILOT_ARDUPILOTMEGA}


@pytest.mark.slow  # one of the suite's four slowest (--durations)
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_seeded_lossy_uploads_of_300_items_over_udp_all_end_verified_and_identical(autopilot):
    """Every upload ends verified: the read-back and the vehicle's store are exactly what was
    sent. The link loses 20 % each way and duplicates and reorders 5 %, so the client meets
    what a real vehicle does on such a link: PX4 aborts about half of the 300-item read-backs
    (a late copy of an old request: ``Req. WP was unexpected``), and the client starts them
    again; ArduPilot does not answer a repeated last item, so a lost final ACK leaves only a
    read-back to prove the upload complete (reported as a warning)."""
    port = free_udp_port()
    number = AUTOPILOT_NUMBER[autopilot]
    failed, warned, resends = [], 0, 0
    with (
        SimVehicle(
            f"udpout:127.0.0.1:{port}",
            autopilot=autopilot,
            faults=SOAK_FAULTS,
            adaptive_timers=True,
            heartbeat_period_s=0.5,
            home=HOME,
        ) as vehicle,
        connect(f"udpin:127.0.0.1:{port}", heartbeat_timeout_s=10.0) as link,
    ):
        started = time.monotonic()
        for seed in range(SOAK_UPLOADS):
            vehicle.reset_faults(seed=seed)
            sent = mission(SOAK_ITEMS, seed, number)
            items = sent.link_items()
            try:
                report = link.upload(sent)
            except (MissionRejectedError, LinkError) as exc:
                failed.append((seed, str(exc)))
                continue
            resends += report.resends
            warned += bool(report.warnings)
            held = vehicle.mission()
            assert report.verified and report.items == len(items), f"seed {seed}"
            # The read-back is the store as the wire carries it (float32 as shortest decimals).
            assert len(report.read_back) == len(held) and all(
                r.same_as(h, alt_tol_m=0.0) for r, h in zip(report.read_back, held, strict=True)
            ), f"seed {seed}: the read-back differs from what the vehicle stores"
            assert compare_items(items, held, number) == [], f"seed {seed}"
        elapsed_s = time.monotonic() - started
        events = vehicle.fault_events
    print(
        f"\n{autopilot}: {SOAK_UPLOADS} uploads + read-backs of {SOAK_ITEMS} items: "
        f"{elapsed_s:.1f} s, {len(failed)} failed, {warned} with a lost final ACK, "
        f"{resends} upload re-sends"
    )
    assert failed == [], failed
    assert resends > SOAK_UPLOADS * 50, "the faults should have forced many re-sends"
    assert {e.action for e in events} == {"lost", "duplicated", "reordered"}
