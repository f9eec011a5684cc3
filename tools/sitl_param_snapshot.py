"""Read every parameter of a running vehicle and write the rows of one dialect's table as it
reports them: ``tests/fixtures/sitl_params/*.json`` come from this, against the SITL builds.

    python tools/sitl_param_snapshot.py tcp:127.0.0.1:5760 ardupilot > arducopter.json
    python tools/sitl_param_snapshot.py udpin:127.0.0.1:14550 px4 > px4.json

``PARAM_REQUEST_LIST``, then ``PARAM_REQUEST_READ`` by index for the ones that did not come, and
``AUTOPILOT_VERSION`` for the capability bits (which parameter encoding it uses). A parameter of
the table the vehicle does not list is asked for by name once more and written as null when it
stays silent (ArduCopter hides GRIP_TYPE until GRIP_ENABLE is 1). Start the SITL yourself,
holding its lock (``TEAM``-wide: ``/tmp/mavplan-arducopter-I.lock``, ``/tmp/mavplan-px4-sitl.lock``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from pymavlink import mavutil

from mavplan.dialects import dialect_for


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url")
    parser.add_argument("autopilot", choices=["ardupilot", "px4"])
    parser.add_argument("--timeout", type=float, default=60.0)
    args = parser.parse_args()
    dialect = dialect_for(args.autopilot)
    link = mavutil.mavlink_connection(args.url, source_system=245, source_component=190)
    beat = link.wait_heartbeat(timeout=args.timeout)
    if beat is None:
        print(f"{args.url}: no heartbeat", file=sys.stderr)
        return 4
    sysid, compid = beat.get_srcSystem(), beat.get_srcComponent()
    link.mav.command_long_send(
        sysid, compid, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
    )
    version = link.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=5)
    seen: dict[str, object] = {}
    indexes: set[int] = set()
    count = None
    link.mav.param_request_list_send(sysid, compid)
    end = time.monotonic() + args.timeout
    while time.monotonic() < end:
        msg = link.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
        if msg is None:
            if count is None:
                link.mav.param_request_list_send(sysid, compid)
                continue
            missing = sorted(set(range(count)) - indexes)
            if not missing:
                break
            for index in missing[:50]:
                link.mav.param_request_read_send(sysid, compid, b"", index)
            continue
        count = msg.param_count
        indexes.add(msg.param_index)
        seen[msg.param_id] = msg
    rows: dict[str, object] = {}
    for name in sorted(dialect.parameters):
        msg = seen.get(name)
        if msg is None:
            link.mav.param_request_read_send(sysid, compid, name.encode(), -1)
            msg = link.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
            msg = msg if msg is not None and msg.param_id == name else None
        rows[name] = (
            None
            if msg is None
            else {
                "param_type": msg.param_type,
                "param_value": msg.param_value,
                "value": dialect.decode_param(msg.param_value, msg.param_type),
            }
        )
    out = {
        "capabilities": None if version is None else version.capabilities,
        "param_count": count,
        "params": rows,
    }
    json.dump(out, sys.stdout, indent=1, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
