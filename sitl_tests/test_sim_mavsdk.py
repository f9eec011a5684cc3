"""MAVSDK (the C library behind the ``mavsdk`` 4.x wheel, through ctypes) as the ground station
for SimVehicle: ``MissionRaw.upload_mission`` then ``download_mission`` over loopback UDP.

An independent, widely used implementation of the GCS side of the mission protocol checks that
the simulated vehicle speaks the protocol as real autopilots do.
"""

from __future__ import annotations

import math

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem as RawItem  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError, MissionRawResult  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from mavplan.mission.items import MissionItem  # noqa: E402
from mavplan.sim import FaultConfig  # noqa: E402

M = mavlink


class GroundStation:
    """One MAVSDK instance: ``connect(url)`` opens the link, ``mission_raw()`` waits for the vehicle."""

    def __init__(self):
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))

    def connect(self, url: str) -> None:
        result = self.sdk.add_any_connection(url)
        assert int(result) == 0, f"MAVSDK could not open {url}: {result!r}"

    def mission_raw(self) -> MissionRaw:
        system = self.sdk.first_autopilot(5.0)
        assert system is not None, "MAVSDK found no autopilot"
        return MissionRaw(system)


@pytest.fixture
def ground_station():
    station = GroundStation()
    yield station
    station.sdk.destroy()


def raw_waypoints(n: int, *, first_seq: int = 0, current: bool = True) -> list[RawItem]:
    return [
        RawItem(
            first_seq + i,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_NAV_WAYPOINT,
            int(current and i == 0),
            1,
            0.0,
            0.0,
            0.0,
            math.nan,
            241203000 + 1500 * i,
            1205001000 - 700 * i,
            46.9575 + 5 * i,
            0,
        )
        for i in range(n)
    ]


def as_model(item: RawItem) -> MissionItem:
    return MissionItem(
        command=item.command,
        frame=item.frame,
        params=(item.param1, item.param2, item.param3, item.param4),
        lat_e7=item.x,
        lon_e7=item.y,
        alt_m=item.z,
        autocontinue=bool(item.autocontinue),
    )


def same_items(a: list[MissionItem], b: list[MissionItem], alt_tol_m: float = 0.0) -> bool:
    """Item lists equal field by field (NaN params equal to NaN), altitudes within ``alt_tol_m``."""
    return len(a) == len(b) and all(
        x.same_as(y, alt_tol_m=alt_tol_m) for x, y in zip(a, b, strict=True)
    )


@pytest.mark.parametrize("vehicle_listens", [False, True])
def test_mavsdk_uploads_to_px4_and_reads_the_same_items_back(
    sim_vehicle, ground_station, free_udp_port, vehicle_listens
):
    if vehicle_listens:
        vehicle = sim_vehicle(f"udpin:127.0.0.1:{free_udp_port}", autopilot="px4")
        ground_station.connect(f"udpout://127.0.0.1:{free_udp_port}")
    else:
        ground_station.connect(f"udpin://127.0.0.1:{free_udp_port}")
        vehicle = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="px4")
    mission_raw = ground_station.mission_raw()
    sent = raw_waypoints(3)
    assert mission_raw.upload_mission(sent) == MissionRawResult.SUCCESS
    held = vehicle.mission()
    assert len(held) == 3
    assert same_items(held, [as_model(s) for s in sent], alt_tol_m=1e-5)  # z travels as float32
    back = mission_raw.download_mission()
    assert same_items([as_model(b) for b in back], held)


def test_mavsdk_uploads_to_ardupilot_and_sees_its_read_back_habits(
    sim_vehicle, ground_station, free_udp_port
):
    ground_station.connect(f"udpin://127.0.0.1:{free_udp_port}")
    vehicle = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="ardupilot")
    mission_raw = ground_station.mission_raw()
    home = RawItem(0, 0, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, 0)
    sent = [home, *raw_waypoints(3, first_seq=1)]
    assert mission_raw.upload_mission(sent) == MissionRawResult.SUCCESS
    back = mission_raw.download_mission()
    assert same_items([as_model(b) for b in back], vehicle.mission())
    assert (back[0].x, back[0].y) == (vehicle.home.lat_e7, vehicle.home.lon_e7)
    assert [b.frame for b in back[1:]] == [M.MAV_FRAME_GLOBAL_RELATIVE_ALT] * 3
    assert [b.param4 for b in back[1:]] == [0.0] * 3  # NaN yaw not kept
    assert back[1].z == pytest.approx(46.95, abs=1e-5)  # whole centimetres
    assert [(b.x, b.y) for b in back[1:]] == [(s.x, s.y) for s in sent[1:]]


def test_mavsdk_upload_of_a_spline_to_px4_fails_as_unsupported(
    sim_vehicle, ground_station, free_udp_port
):
    ground_station.connect(f"udpin://127.0.0.1:{free_udp_port}")
    vehicle = sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="px4")
    mission_raw = ground_station.mission_raw()
    sent = raw_waypoints(2)
    sent[1].command = M.MAV_CMD_NAV_SPLINE_WAYPOINT
    with pytest.raises(MissionRawError) as info:
        mission_raw.upload_mission(sent)
    assert info.value.result == MissionRawResult.UNSUPPORTED
    assert vehicle.mission() == []


def test_mavsdk_upload_beyond_capacity_is_refused(sim_vehicle, ground_station, free_udp_port):
    ground_station.connect(f"udpin://127.0.0.1:{free_udp_port}")
    sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot="px4", capacity=2)
    mission_raw = ground_station.mission_raw()
    with pytest.raises(MissionRawError) as info:
        mission_raw.upload_mission(raw_waypoints(3))
    assert info.value.result == MissionRawResult.TOO_MANY_MISSION_ITEMS


def test_mavsdk_gets_the_mission_through_a_lossy_link(sim_vehicle, ground_station, free_udp_port):
    ground_station.connect(f"udpin://127.0.0.1:{free_udp_port}")
    vehicle = sim_vehicle(
        f"udpout:127.0.0.1:{free_udp_port}",
        autopilot="px4",
        faults=FaultConfig(loss_up=0.1, loss_down=0.1, duplicate=0.05),
        seed=5,
    )
    mission_raw = ground_station.mission_raw()
    sent = raw_waypoints(8)
    assert mission_raw.upload_mission(sent) == MissionRawResult.SUCCESS
    assert len(vehicle.mission()) == 8
    assert vehicle.fault_events, "the seed should have produced some faults"
