"""Benchmark mission upload over loopback UDP: mavplan's VehicleLink vs a bare pymavlink loop.

Both upload the same 50 / 300 / 700-item missions to the same SimVehicle in the same run; the
bare loop sends MISSION_COUNT and answers every request with no checks, no retries, no
time-outs other than an overall deadline (so with packet loss it usually stalls: "failed").

    /tmp/venv/bin/python tools/bench_link.py [--loss 0.2] [--sizes 50,300,700] [--repeat 3]

Prints one JSON object per line: size, loss, tool, seconds (median of repeats) or "failed".
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import time

from pymavlink.dialects.v20 import common as mavlink

from mavplan.link import Timeouts, connect
from mavplan.link.transfer import item_to_message
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.sim.faults import FaultConfig
from mavplan.sim.vehicle import SimVehicle

HOME = HomePosition(241203000, 1206736000, 80.0)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def mission(n: int) -> Mission:
    items = tuple(
        MissionItem(
            16, 3, (0.0, 2.0, 0.0, 0.0), HOME.lat_e7 + 100 * i, HOME.lon_e7 + 50 * i, 20.0 + i % 7
        )
        for i in range(n)
    )
    return Mission(items, HOME, mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_QUADROTOR)


def bare_upload(url: str, m: Mission, deadline_s: float) -> float | None:
    """The simplest uploader: COUNT, answer each request, wait for the ACK. None on stall."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        url, source_system=255, source_component=190, dialect="common"
    )
    try:
        hb = conn.wait_heartbeat(timeout=10)
        if hb is None:
            return None
        sysid, compid = hb.get_srcSystem(), hb.get_srcComponent()
        items = m.link_items()
        start = time.monotonic()
        conn.mav.mission_count_send(sysid, compid, len(items), 0)
        while time.monotonic() - start < deadline_s:
            msg = conn.recv_match(
                type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                blocking=True,
                timeout=0.1,
            )
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                return time.monotonic() - start if msg.type == 0 else None
            conn.mav.send(
                item_to_message(
                    items[msg.seq],
                    msg.seq,
                    target_system=sysid,
                    target_component=compid,
                    mission_type=0,
                )
            )
        return None
    finally:
        conn.close()


def mavplan_upload(url: str, m: Mission) -> float | None:
    with connect(url, heartbeat_timeout_s=10) as link:
        start = time.monotonic()
        try:
            link.upload(m, verify=False, timeouts=Timeouts(handshake_s=0.5, item_s=0.1, retries=8))
        except Exception as exc:  # a benchmark reports, it does not stop
            print(json.dumps({"error": str(exc)}))
            return None
        return time.monotonic() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loss", type=float, default=0.0, help="packet loss each way, 0..1")
    ap.add_argument("--sizes", default="50,300,700")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    faults = FaultConfig(loss_up=args.loss, loss_down=args.loss)
    for n in (int(s) for s in args.sizes.split(",")):
        m = mission(n)
        for tool in ("mavplan", "bare"):
            times = []
            for r in range(args.repeat):
                port = free_port()
                with SimVehicle(
                    f"udpout:127.0.0.1:{port}",
                    frame="quad",
                    autopilot="px4",
                    capacity=1000,
                    faults=faults,
                    seed=args.seed + r,
                ):
                    url = f"udpin:127.0.0.1:{port}"
                    t = mavplan_upload(url, m) if tool == "mavplan" else bare_upload(url, m, 10.0)
                times.append(t)
            ok = [t for t in times if t is not None]
            print(
                json.dumps(
                    {
                        "items": n,
                        "loss": args.loss,
                        "tool": tool,
                        "median_s": round(statistics.median(ok), 4) if ok else "failed",
                        "failed_runs": len(times) - len(ok),
                    }
                )
            )


if __name__ == "__main__":
    main()
