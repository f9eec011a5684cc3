"""Time the three parts of an upload (mission, fence, rally) to the simulated PX4 and ArduPilot.

A realistic scene: a 30-item mission, an inclusion polygon round the bounds (4 vertices), an
exclusion polygon (3 vertices), an exclusion circle, two rally points (8 fence items, 2 rally
items). For each autopilot and link (loopback UDP; 20 % loss each way; an emulated
57,600-baud radio, both directions paced), the median over ``--repeat`` runs (a fresh vehicle
and connection each) of each part's upload and read-back time, seconds.

    python tools/bench_airspace.py [--repeat 5] [--json] [--scenario missions/hospital-nofly.yaml]

With ``--scenario`` the mission, fence and rally points are that scenario's, planned once for
each autopilot (its ``vehicle.autopilot`` replaced).

The vehicle's timers are the firmware's (PX4 250 ms re-request / 5 s transfer time-out,
ArduPilot 1 s / 8 s); the link's are mavplan's defaults with 10 retries. Figures depend on the
machine's load.
"""

from __future__ import annotations

import argparse
import json
import statistics

from pymavlink.dialects.v20 import common as mavlink

from mavplan.geodesy import LocalFrame
from mavplan.link import Timeouts, connect
from mavplan.mission.airspace import (
    Airspace,
    fence_circle_from_local,
    fence_polygon_from_local,
    inclusion_polygon_for_bounds,
    rally_point_from_local,
)
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.sim import free_udp_port
from mavplan.sim.faults import FaultConfig
from mavplan.sim.vehicle import SimVehicle
from mavplan.vehicles import AUTOPILOTS

#: mavplan's default time-outs with more patience (the default 5 retries give up on about one
#: 30-item read-back in 15 at 20 % loss each way: six losses in a row of one item's exchange).
TIMEOUTS = Timeouts(retries=10)
FRAME = LocalFrame(47.3977419, 8.5455938, 488.0)
HOME = HomePosition(473977419, 85455938, 488.0)
LINKS = {
    "udp": {},
    "udp, 20% loss": {"faults": FaultConfig(loss_up=0.2, loss_down=0.2)},
    "57600 baud": {"line_rate_bps": 57600},
}


def scene(autopilot: str) -> Mission:
    airspace = Airspace(
        polygons=(
            fence_polygon_from_local(
                inclusion_polygon_for_bounds((-200, -200), (1500, 1200), 10), FRAME, inclusion=True
            ),
            fence_polygon_from_local(
                [(900, 100), (1100, 150), (1000, 400)], FRAME, inclusion=False
            ),
        ),
        circles=(fence_circle_from_local((620, 520), 150, FRAME, inclusion=False),),
        rally_points=(
            rally_point_from_local((400, -50, 30), FRAME),
            rally_point_from_local((1200, 900, 45), FRAME),
        ),
    )
    items = tuple(
        MissionItem(16, 3, (0, 0, 0, 0), HOME.lat_e7 + 400 * i, HOME.lon_e7 + 300 * i, 30.0)
        for i in range(30)
    )
    return Mission(
        items,
        HOME,
        AUTOPILOTS[autopilot].mav_autopilot,
        mavlink.MAV_TYPE_QUADROTOR,
        airspace=airspace,
    )


def planned(path: str, autopilot: str) -> Mission:
    """The scenario's mission (with its airspace) for ``autopilot``."""
    from dataclasses import replace

    from mavplan.dialects import dialect_for
    from mavplan.pipeline import plan_mission
    from mavplan.scenario import load_scenario

    scenario = load_scenario(path)
    scenario = replace(
        scenario, vehicle=replace(scenario.vehicle, autopilot=dialect_for(autopilot).name)
    )
    return plan_mission(scenario).mission


def one_run(
    autopilot: str, link_kw: dict, seed: int, mission: Mission
) -> dict[str, tuple[float, float, int]]:
    port = free_udp_port()
    with (
        SimVehicle(
            f"udpout:127.0.0.1:{port}",
            autopilot=autopilot,
            home=mission.home,
            seed=seed,
            **link_kw,
        ),
        connect(f"udpin:127.0.0.1:{port}", heartbeat_timeout_s=10.0) as link,
    ):
        report = link.upload(mission, check_fence=False, timeouts=TIMEOUTS)
    return {p.part: (p.elapsed_s, p.verify_s, p.items) for p in report.parts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenario", help="a scenario file whose mission and airspace to send")
    args = parser.parse_args()
    rows = []
    for autopilot in ("px4", "ardupilot"):
        mission = planned(args.scenario, autopilot) if args.scenario else scene(autopilot)
        for name, link_kw in LINKS.items():
            runs = [one_run(autopilot, link_kw, seed, mission) for seed in range(args.repeat)]
            for part in ("mission", "fence", "rally"):
                rows.append(
                    {
                        "autopilot": autopilot,
                        "link": name,
                        "part": part,
                        "items": runs[0][part][2],
                        "upload_s": statistics.median(r[part][0] for r in runs),
                        "read_back_s": statistics.median(r[part][1] for r in runs),
                    }
                )
    if args.json:
        for row in rows:
            print(json.dumps(row))
        return
    print(
        f"{'autopilot':10s} {'link':14s} {'part':8s} {'items':>5s} {'upload s':>9s} {'read-back s':>11s}"
    )
    for r in rows:
        print(
            f"{r['autopilot']:10s} {r['link']:14s} {r['part']:8s} {r['items']:5d} "
            f"{r['upload_s']:9.3f} {r['read_back_s']:11.3f}"
        )


if __name__ == "__main__":
    main()
