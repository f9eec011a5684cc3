"""The lossy soak: 200 seeded uploads of a 300-item mission, each read back and compared.

The client (:class:`~mavplan.link.client.VehicleLink`, its restarts and read-backs) and the
simulated vehicle's mission server run over an in-memory link (:mod:`tests.memory_link`) that
loses 20 % of the packets each way and duplicates and reorders 5 %, on a simulated clock: the
run is the same on an idle or a busy machine, and takes seconds. A smaller soak over real UDP
sockets is in ``sitl_tests/test_link_loss.py``.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.errors import LinkError, MissionRejectedError
from mavplan.link import VehicleLink
from mavplan.mission.compare import compare_items
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.sim import FaultConfig
from tests.memory_link import MemoryConnection

HOME = HomePosition(241203000, 1206736000, 80.0)
SOAK_UPLOADS = 100  # per autopilot: 200 in all
SOAK_ITEMS = 300
SOAK_FAULTS = FaultConfig(loss_up=0.2, loss_down=0.2, duplicate=0.05, reorder=0.05)
AUTOPILOT_NUMBER = {"px4": M.MAV_AUTOPILOT_PX4, "ardupilot": M.MAV_AUTOPILOT_ARDUPILOTMEGA}


def mission(n: int, variant: int, autopilot: int) -> Mission:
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


@pytest.mark.slow  # one of the suite's four slowest (--durations)
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_100_seeded_lossy_uploads_of_300_items_all_end_verified_and_identical(autopilot):
    """Every upload ends verified: the read-back and the vehicle's store are exactly what was
    sent. PX4 aborts about half of the 300-item read-backs (a late copy of an old request),
    and the client starts them again; ArduPilot does not answer a repeated last item, so a lost
    final ACK leaves only a read-back to prove the upload complete (reported as a warning)."""
    connection = MemoryConnection(autopilot, HOME, faults=SOAK_FAULTS)
    link = VehicleLink(connection, clock=connection.clock)
    number = AUTOPILOT_NUMBER[autopilot]
    failed, warned, resends = [], 0, 0
    started_s = connection.clock()
    for seed in range(SOAK_UPLOADS):
        connection.reset_faults(seed=seed)
        sent = mission(SOAK_ITEMS, seed, number)
        items = sent.link_items()
        try:
            report = link.upload(sent)
        except (MissionRejectedError, LinkError) as exc:
            failed.append((seed, str(exc)))
            continue
        resends += report.resends
        warned += bool(report.warnings)
        held = connection.server.items()
        assert report.verified and report.items == len(items), f"seed {seed}"
        # The read-back is the store as the wire carries it (float32 as shortest decimals).
        assert len(report.read_back) == len(held) and all(
            r.same_as(h, alt_tol_m=0.0) for r, h in zip(report.read_back, held, strict=True)
        ), f"seed {seed}: the read-back differs from what the vehicle stores"
        assert compare_items(items, held, number) == [], f"seed {seed}"
    print(
        f"\n{autopilot}: {SOAK_UPLOADS} uploads + read-backs of {SOAK_ITEMS} items: "
        f"{connection.clock() - started_s:.1f} s simulated, {len(failed)} failed, {warned} "
        f"with a lost final ACK, {resends} upload re-sends"
    )
    assert failed == [], failed
    assert resends > SOAK_UPLOADS * 50, "the faults should have forced many re-sends"
    assert {e.action for e in connection.fault_events} == {"lost", "duplicated", "reordered"}


def test_the_in_memory_link_is_deterministic():
    """Same seed, same run: the number of messages sent and the simulated time agree."""
    runs = []
    for _ in range(2):
        connection = MemoryConnection("px4", HOME, faults=SOAK_FAULTS, seed=3)
        link = VehicleLink(connection, clock=connection.clock)
        report = link.upload(mission(50, 3, M.MAV_AUTOPILOT_PX4))
        runs.append((connection.messages_sent, connection.clock(), report.resends))
    assert runs[0] == runs[1]
