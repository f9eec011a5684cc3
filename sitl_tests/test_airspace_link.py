"""A mission with its fence and rally points goes to the simulated vehicle and comes back whole.

``VehicleLink.upload(mission)`` sends the mission, then the fence, then the rally points (each
read back and compared); ``download()`` reads all three into one ``Mission``. Real UDP sockets,
both autopilots, clean and lossy links; what a failure in one part says about the others; the
fence parameters (ArduPilot ``FENCE_ENABLE``/``FENCE_TYPE``, PX4 ``GF_ACTION``).
"""

from __future__ import annotations

import socket
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import InputError, LinkError, MissionRejectedError
from mavplan.link import Timeouts, connect
from mavplan.mission.airspace import (
    Airspace,
    FencePolygon,
    RallyPoint,
)
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.vehicles import AUTOPILOTS, FRAMES
from tests.test_airspace import scene_airspace  # the contract's scene fence

SimVehicle = pytest.importorskip("mavplan.sim.vehicle").SimVehicle
FaultConfig = pytest.importorskip("mavplan.sim.faults").FaultConfig
ScriptedFailure = pytest.importorskip("mavplan.sim.faults").ScriptedFailure

FAST = Timeouts(handshake_s=0.5, item_s=0.1, retries=8)
#: The simulated PX4's transfer time-out (the real one is 5 s), short to keep the test short.
TRANSFER_TIMEOUT_S = 1.0
HOME = HomePosition(473977419, 85455938, 488.0)
FENCE, RALLY = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scene_mission(autopilot: str, airspace: Airspace | None = None) -> Mission:
    takeoff = MissionItem(22, 3, (0, 0, 0, float("nan")), HOME.lat_e7, HOME.lon_e7, 20.0)
    legs = [
        MissionItem(16, 3, (0, 0, 0, float("nan")), HOME.lat_e7 + 900 * i, HOME.lon_e7, 20.0)
        for i in range(1, 8)
    ]
    land = MissionItem(21, 3, (0, 0, 0, float("nan")), HOME.lat_e7 + 6300, HOME.lon_e7, 0.0)
    return Mission(
        (takeoff, *legs, land),
        HOME,
        AUTOPILOTS[autopilot].mav_autopilot,
        FRAMES["quad"].mav_type,
        airspace=scene_airspace() if airspace is None else airspace,
    )


def sim(autopilot: str, port: int, **kw) -> SimVehicle:
    kw.setdefault("transfer_timeout_s", TRANSFER_TIMEOUT_S if autopilot == "px4" else None)
    return SimVehicle(
        f"udpout:127.0.0.1:{port}", frame="quad", autopilot=autopilot, home=HOME, **kw
    )


def link_to(port: int):
    link = connect(f"udpin:127.0.0.1:{port}", heartbeat_timeout_s=5.0)
    link.busy_wait_s = TRANSFER_TIMEOUT_S + 0.3
    return link


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mission_fence_and_rally_upload_in_order_and_download_as_the_same_mission(autopilot):
    mission = scene_mission(autopilot)
    port = free_port()
    with sim(autopilot, port) as vehicle, link_to(port) as link:
        report = link.upload(mission, timeouts=FAST)
        back = link.download(timeouts=FAST)
        held_fence, held_rally = vehicle.mission(FENCE), vehicle.mission(RALLY)
    assert [p.part for p in report.parts] == ["mission", "fence", "rally"]
    assert report.verified and report.left_alone == ()
    fence_items = 4 + 3 + 1
    assert [p.items for p in report.parts] == [len(mission.link_items()), fence_items, 2]
    assert all(p.elapsed_s > 0 and p.verify_s > 0 for p in report.parts)
    assert len(held_fence) == fence_items and len(held_rally) == 2
    assert back.airspace == scene_airspace()
    assert [i.lat_e7 for i in back.items] == [i.lat_e7 for i in mission.items]
    assert back.extras["warnings"] == []


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("seed", [5, 6])
def test_three_parts_survive_a_lossy_link(autopilot, seed):
    faults = FaultConfig(loss_up=0.2, loss_down=0.2)
    port = free_port()
    with sim(autopilot, port, faults=faults, seed=seed), link_to(port) as link:
        report = link.upload(scene_mission(autopilot), timeouts=FAST)
        back = link.download(timeouts=FAST)
    assert report.verified and [p.part for p in report.parts] == ["mission", "fence", "rally"]
    assert back.airspace == scene_airspace()


def drop_final_acks(link, mission_type: int, count: int | None) -> list[int]:
    """Make the GCS lose its own MISSION_ACKs of ``mission_type`` (the first ``count``, or all)."""
    send, dropped = link.connection.send, []

    def lossy_send(msg):
        ours = msg.get_type() == "MISSION_ACK" and msg.mission_type == mission_type
        if ours and (count is None or len(dropped) < count):
            dropped.append(msg.mission_type)
            return
        send(msg)

    link.connection.send = lossy_send
    return dropped


@pytest.mark.parametrize("lost", [1, None])
def test_px4_busy_after_a_lost_read_back_ack_is_retried_not_a_failure(lost):
    """The final ACK of the mission read-back is lost: PX4 still serves that download and
    refuses the fence's MISSION_COUNT with MAV_MISSION_ERROR. The link sends that ACK again
    (with the mission's type, as PX4 wants it); if every copy is lost too, it waits out the
    vehicle's transfer time-out and sends the fence again."""
    port = free_port()
    with sim("px4", port) as vehicle, link_to(port) as link:
        dropped = drop_final_acks(link, mavlink.MAV_MISSION_TYPE_MISSION, lost)
        report = link.upload(scene_mission("px4"), timeouts=FAST)
        assert len(vehicle.mission(FENCE)) == 8 and len(vehicle.mission(RALLY)) == 2
    assert report.verified and [p.part for p in report.parts] == ["mission", "fence", "rally"]
    waited = [w for w in report.warnings if "still busy with the previous read-back" in w]
    if lost == 1:
        assert dropped == [0] and waited == []
        assert report.part("fence").resends >= 1  # the ACK and COUNT sent again
    else:
        assert len(dropped) > 1 and len(waited) == 1


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_only_fence_sends_the_fence_alone_and_leaves_the_rest(autopilot):
    port = free_port()
    with sim(autopilot, port) as vehicle, link_to(port) as link:
        report = link.upload(scene_mission(autopilot), only="fence", timeouts=FAST)
        mission_held = vehicle.mission()
        rally_held = vehicle.mission(RALLY)
    assert [p.part for p in report.parts] == ["fence"]
    assert report.left_alone == ("mission", "rally")
    assert rally_held == [] and len(mission_held) == (1 if autopilot == "ardupilot" else 0)


def test_only_a_part_the_mission_has_not_is_refused_before_anything_is_sent():
    port = free_port()
    with sim("px4", port) as vehicle, link_to(port) as link:
        with pytest.raises(InputError, match="no rally points to upload"):
            link.upload(scene_mission("px4", Airspace()), only="rally", timeouts=FAST)
        assert vehicle.completed_uploads == 0


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_mission_without_airspace_uploads_alone_and_leaves_fence_and_rally(autopilot):
    port = free_port()
    old_fence = scene_mission(autopilot)
    with sim(autopilot, port) as vehicle, link_to(port) as link:
        link.upload(old_fence, only="fence", timeouts=FAST)
        report = link.upload(scene_mission(autopilot, Airspace()), timeouts=FAST)
        assert len(vehicle.mission(FENCE)) == 8  # the fence uploaded before is still there
    assert [p.part for p in report.parts] == ["mission"]
    assert report.left_alone == ("fence", "rally") and report.fence is None


def big_fence(vertices: int) -> Airspace:
    ring = [
        (47.39 + 0.01 * __import__("math").cos(k * 6.283 / vertices),
         8.54 + 0.01 * __import__("math").sin(-k * 6.283 / vertices))
        for k in range(vertices)
    ]  # fmt: skip
    return Airspace(polygons=(FencePolygon(tuple(ring), True),))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_refused_fence_names_the_part_and_says_the_mission_is_already_on_the_vehicle(autopilot):
    airspace = replace(big_fence(80), rally_points=scene_airspace().rally_points)
    mission = scene_mission(autopilot, airspace)  # 80 fence items: beyond 64 (PX4), 70 (ArduCopter)
    port = free_port()
    with sim(autopilot, port) as vehicle, link_to(port) as link:
        with pytest.raises(MissionRejectedError) as caught:
            link.upload(mission, timeouts=FAST)
        assert vehicle.mission(FENCE) == []
    message = str(caught.value)
    assert message.startswith("the fence upload failed")
    assert "MAV_MISSION_NO_SPACE" in message
    assert f"mission: sent and verified ({len(mission.link_items())} items)" in message
    assert "fence: its previous fence, unchanged" in message
    assert "rally: not sent, its previous rally points kept" in message


def test_ardupilot_validate_fence_refuses_a_fence_beyond_its_storage_and_keeps_the_old_one():
    # 66 vertices and 3 circles fit the item count (70), not the 560 bytes (574 needed).
    airspace = replace(big_fence(66), circles=scene_airspace().circles * 3)
    port = free_port()
    with sim("ardupilot", port) as vehicle, link_to(port) as link:
        link.upload(scene_mission("ardupilot"), only="fence", timeouts=FAST)
        before = vehicle.mission(FENCE)
        with pytest.raises(MissionRejectedError, match="fence upload failed.*MAV_MISSION_ERROR"):
            link.upload(scene_mission("ardupilot", airspace), only="fence", timeouts=FAST)
        assert vehicle.mission(FENCE) == before


def test_a_scripted_failure_hits_the_fence_transfer_too():
    faults = FaultConfig(script=ScriptedFailure.WRITE_REQUEST_1_NO_RESPONSE)
    port = free_port()
    quick = Timeouts(handshake_s=0.2, item_s=0.1, retries=2)
    with sim("px4", port, faults=faults) as vehicle, link_to(port) as link:
        with pytest.raises(LinkError) as caught:
            link.upload(scene_mission("px4"), only="fence", timeouts=quick)
        assert vehicle.mission(FENCE) == []
    assert str(caught.value).startswith("the fence upload failed")
    assert "no request after item 0" in str(caught.value)
    assert "mission: not part of this upload" in str(caught.value)


def test_ardupilot_fence_is_reported_not_enabled_and_enable_fence_turns_it_on():
    port = free_port()
    with sim("ardupilot", port, parameters={"FENCE_TYPE": 3}) as vehicle, link_to(port) as link:
        report = link.upload(scene_mission("ardupilot"), timeouts=FAST)
        assert report.fence.active is False
        assert "fence uploaded but not enabled (FENCE_ENABLE 0)" in report.warnings
        assert any("FENCE_TYPE 3 has no polygon bit (4)" in w for w in report.warnings)
        enabled = link.upload(scene_mission("ardupilot"), enable_fence=True, timeouts=FAST)
        assert fence_values(vehicle) == {"FENCE_ENABLE": 1.0, "FENCE_TYPE": 7.0}
    assert enabled.fence.active is True and enabled.fence.problems == ()
    assert enabled.fence.changed == {"FENCE_ENABLE": (0.0, 1.0), "FENCE_TYPE": (3.0, 7.0)}


@pytest.mark.parametrize("seed", [1, 2])
def test_px4_gf_action_0_is_reported_and_enable_fence_sets_hold_bytewise_over_a_lossy_link(seed):
    faults = FaultConfig(loss_up=0.2, loss_down=0.2)
    port = free_port()
    with (
        sim("px4", port, parameters={"GF_ACTION": 0}, faults=faults, seed=seed) as vehicle,
        link_to(port) as link,
    ):
        report = link.upload(scene_mission("px4"), timeouts=FAST)
        assert any("PX4 will not act on a breach" in w for w in report.warnings)
        enabled = link.upload(scene_mission("px4"), enable_fence=True, timeouts=FAST)
        # Bytewise: a C-cast 2.0 would have landed as 1073741824.
        assert vehicle.parameter("GF_ACTION") == 2.0
    assert enabled.fence.changed == {"GF_ACTION": (0.0, 2.0)} and enabled.fence.active


def test_px4_default_gf_action_acts_on_the_fence_and_enable_fence_changes_nothing():
    port = free_port()
    with sim("px4", port) as vehicle, link_to(port) as link:
        report = link.upload(scene_mission("px4"), enable_fence=True, timeouts=FAST)
        assert vehicle.parameter("GF_ACTION") == 2.0
    assert report.fence.active and report.fence.changed == {} and report.notes == ()


def test_ardupilot_gives_back_rally_altitudes_in_whole_metres():
    airspace = Airspace(rally_points=(RallyPoint(47.3980, 8.5460, 30.6),))
    port = free_port()
    with sim("ardupilot", port) as _, link_to(port) as link:
        link.upload(scene_mission("ardupilot", airspace), timeouts=FAST)
        back = link.download(timeouts=FAST)
    assert back.airspace.rally_points == (RallyPoint(47.3980, 8.5460, 31.0),)


def test_the_single_part_call_still_works():
    mission = scene_mission("px4")
    port = free_port()
    with sim("px4", port) as vehicle, link_to(port) as link:
        from mavplan.mission.airspace import airspace_items

        fence, _ = airspace_items(mission.airspace, "px4")
        part = replace(mission, items=fence, airspace=Airspace())
        report = link.upload(part, mission_type=FENCE, timeouts=FAST)
        assert report.verified and report.items == 8 and len(vehicle.mission(FENCE)) == 8
        assert link.download(FENCE, timeouts=FAST).items == tuple(report.read_back)


def test_a_vehicle_without_fence_or_rally_downloads_an_empty_airspace_with_a_warning():
    port = free_port()
    with sim("px4", port, mission_types=(0,)) as _, link_to(port) as link:
        with pytest.raises(MissionRejectedError) as caught:
            link.upload(scene_mission("px4"), timeouts=FAST)
        back = link.download(timeouts=FAST)
    assert str(caught.value).startswith("the fence upload failed")
    assert "MAV_MISSION_UNSUPPORTED" in str(caught.value)
    assert "mission: sent and verified" in str(caught.value)
    assert back.airspace == Airspace() and len(back.items) == 9
    assert back.extras["warnings"] == [
        "the vehicle does not give out its fence (MAV_MISSION_UNSUPPORTED): the file has none",
        "the vehicle does not give out its rally points (MAV_MISSION_UNSUPPORTED): the file has "
        "none",
    ]


def test_px4_download_after_a_lost_mission_read_back_ack_ends_it_before_the_fence_list():
    """PX4 ignores a fence MISSION_REQUEST_LIST while it still sends the mission (our final
    ACK lost): the link sends that ACK again first, so the fence list is not ignored."""
    port = free_port()
    with sim("px4", port) as _, link_to(port) as link:
        link.upload(scene_mission("px4"), timeouts=FAST)
        texts = []
        recv = link.connection.recv

        def watching_recv(timeout_s):
            msg = recv(timeout_s)
            if msg is not None and msg.get_type() == "STATUSTEXT":
                texts.append(msg.text)
            return msg

        link.connection.recv = watching_recv
        dropped = drop_final_acks(link, mavlink.MAV_MISSION_TYPE_MISSION, 1)
        back = link.download(timeouts=FAST)
    assert dropped == [0] and back.airspace == scene_airspace()
    assert not any("already active" in t for t in texts), texts


def test_values_of_every_part_are_checked_before_anything_is_sent():
    # A rally altitude beyond float32 cannot travel: refused before the mission goes out.
    airspace = replace(scene_airspace(), rally_points=(RallyPoint(47.39, 8.54, 1e39),))
    port = free_port()
    with sim("px4", port) as vehicle, link_to(port) as link:
        with pytest.raises(InputError, match="rally seq 0: altitude 1e"):
            link.upload(scene_mission("px4", airspace), timeouts=FAST)
        assert vehicle.completed_uploads == 0


def test_a_fence_on_the_vehicle_that_is_no_fence_fails_the_download_with_the_seq():
    # Three vertices that each say "a polygon of 4": PX4 stores them, nobody can read them.
    vertex = MissionItem(5001, 0, (4.0, 0, 0, 0), HOME.lat_e7, HOME.lon_e7, 0.0, False)
    cut_short = (vertex, replace(vertex, lat_e7=HOME.lat_e7 + 900), replace(vertex, lon_e7=1))
    port = free_port()
    with sim("px4", port) as _, link_to(port) as link:
        part = replace(scene_mission("px4", Airspace()), items=cut_short)
        link.upload(part, mission_type=FENCE, timeouts=FAST)
        with pytest.raises(LinkError, match="fence seq 0: the polygon of 4 vertices has only 3"):
            link.download(timeouts=FAST)


def test_a_parameter_that_does_not_take_its_value_or_does_not_answer_is_an_error_naming_it():
    quick = Timeouts(handshake_s=0.2, item_s=0.1, retries=2)
    port = free_port()
    with sim("ardupilot", port) as vehicle, link_to(port) as link:
        # An AP_Int8 constrains 300 to 127 and echoes that.
        with pytest.raises(MissionRejectedError, match="set FENCE_TYPE to 300, but the vehicle "):
            link.set_parameter("FENCE_TYPE", 300, timeouts=quick)
        assert vehicle.parameter("FENCE_TYPE") == 127.0
        with pytest.raises(LinkError, match="no PARAM_VALUE for NO_SUCH_PARAM after 3 requests"):
            link.read_parameter("NO_SUCH_PARAM", timeouts=quick)
        assert link.read_parameter("FENCE_ENABLE", timeouts=quick) == (0.0, 2)  # INT8


def test_a_generic_vehicle_takes_the_fence_but_nothing_is_said_about_parameters_it_lacks():
    port = free_port()
    with sim("generic", port, transfer_timeout_s=None) as vehicle, link_to(port) as link:
        mission = replace(scene_mission("px4"), autopilot=mavlink.MAV_AUTOPILOT_GENERIC)
        report = link.upload(mission, timeouts=FAST)
        enabled = link.upload(mission, only="fence", enable_fence=True, timeouts=FAST)
        assert len(vehicle.mission(FENCE)) == 8
    assert report.verified and report.fence is None
    assert enabled.fence is None and "knows no fence parameters" in enabled.notes[0]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_vehicle_that_never_answers_fence_or_rally_lists_downloads_its_mission_with_a_warning(
    autopilot,
):
    """An old mission-only vehicle ignores the fence and rally MISSION_REQUEST_LIST (no
    MAV_MISSION_UNSUPPORTED): its mission downloads, the airspace is empty, the silence is
    said, and the rally points are not asked for after it (no second round of retries)."""
    port = free_port()
    mission = scene_mission(autopilot, Airspace())
    with (
        sim(autopilot, port, mission_types=(0,), ignore_unsupported_types=True) as vehicle,
        link_to(port) as link,
    ):
        link.upload(mission, timeouts=FAST)
        heard = []  # what reaches the vehicle, as a capture on its side would show
        handle = vehicle._handle
        vehicle._handle = lambda msg, now: (heard.append(msg), handle(msg, now))[1]
        back = link.download(timeouts=FAST)
        assert vehicle.mission(FENCE) == []
    list_requests = [m.mission_type for m in heard if m.get_type() == "MISSION_REQUEST_LIST"]
    assert 0 in list_requests and FENCE in list_requests and RALLY not in list_requests
    assert back.airspace == Airspace() and len(back.items) == len(mission.items)
    fence_warning, rally_warning = back.extras["warnings"]
    assert fence_warning.startswith(
        "the vehicle did not answer the fence list request (MISSION_REQUEST_LIST of "
        "MAV_MISSION_TYPE_FENCE, no answer in "
    )
    assert " s) though its heartbeat went on" in fence_warning
    assert fence_warning.endswith("the file has no fence")
    assert rally_warning == (
        "the rally points were not asked for after the unanswered fence request (a vehicle "
        "that keeps the mission only): the file has no rally points"
    )


def test_a_silent_fence_list_on_a_link_that_died_is_still_a_link_failure():
    """No heartbeat during the fence request either: the link is gone, not the fence support."""
    port = free_port()
    vehicle = sim("px4", port, mission_types=(0,), ignore_unsupported_types=True).start()
    try:
        assert vehicle.wait_ready()
        link = link_to(port)
        link.upload(scene_mission("px4", Airspace()), timeouts=FAST)
        mission_part = link._download_part

        def then_die(*args):  # noqa: E306 - the vehicle goes quiet after the mission part
            got = mission_part(*args)
            vehicle.stop()
            return got

        link._download_part = then_die
        with pytest.raises(LinkError, match="no MISSION_COUNT after MISSION_REQUEST_LIST"):
            link.download(timeouts=FAST)
        link.close()
    finally:
        vehicle.stop()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_an_upload_whose_fence_gets_no_answer_fails_naming_the_part_with_the_mission_on_board(
    autopilot,
):
    port = free_port()
    mission = scene_mission(autopilot)
    with (
        sim(autopilot, port, mission_types=(0,), ignore_unsupported_types=True) as vehicle,
        link_to(port) as link,
    ):
        with pytest.raises(LinkError) as caught:
            link.upload(mission, timeouts=FAST)
        assert len(vehicle.mission()) == len(mission.link_items())
    message = str(caught.value)
    assert message.startswith("the fence upload failed")
    assert "timed out" in message and "its heartbeat went on meanwhile" in message
    assert "it may keep the mission only" in message
    assert f"mission: sent and verified ({len(mission.link_items())} items)" in message
    assert "rally: not sent, its previous rally points kept" in message


def fence_values(vehicle) -> dict[str, float]:
    """The simulated vehicle's fence parameters (its store holds the whole parameter table)."""
    return {k: v for k, v in vehicle.parameters.items() if k in ("FENCE_ENABLE", "FENCE_TYPE")}
