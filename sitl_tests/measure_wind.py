"""Measure how far ArduCopter SITL strays from mavplan's legs in wind (contract section 13).

    MAVPLAN_ARDUCOPTER_SITL=... python -m sitl_tests.measure_wind [SPEED,TURB ...]

Flies the 60-prism urban block (sitl_tests/test_flights.py, seed 1, 5 m clearance, hexa) once
per wind (SIM_WIND_SPD m/s from SIM_WIND_DIR 45 deg, SIM_WIND_TURB m/s) and prints, per wind,
the judge's largest cross-track error from the written legs and the track's smallest
clearance: the figures of the wind table in docs/wind.md.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from sitl_tests import flights as F
from sitl_tests.sitl import start_arducopter
from sitl_tests.test_flights import urban_block


def measure(speed_m_s: float, turb_m_s: float, direction_deg: float = 45.0) -> dict:
    data = urban_block("ardupilot")
    with tempfile.TemporaryDirectory(prefix="mavplan-wind-") as tmp:
        tmp_path = Path(tmp)
        defaults = {"SIM_WIND_SPD": speed_m_s, "SIM_WIND_DIR": direction_deg, "SIM_WIND_TURB": turb_m_s}
        vehicle = start_arducopter(tmp_path / "sitl", F.home_of(data), frame="hexa", speedup=5.0, defaults=defaults)
        try:
            scenario = F.write_scenario(tmp_path / "urban.yaml", data)
            plan_file = F.plan(scenario, tmp_path / "out")
            F.upload(vehicle, plan_file)
            on_board = F.download(vehicle, tmp_path / "on-board.plan")
            spec = F.flight_spec(scenario, on_board)
            mark = F.fly(vehicle, timeout_s=900.0)
            verdict = F.judge_flight(vehicle, spec, since=max(0, mark - 1))
        finally:
            vehicle.stop()
    return {
        "wind_m_s": speed_m_s,
        "turbulence_m_s": turb_m_s,
        "direction_deg": direction_deg,
        "max_cross_track_m": round(verdict.max_cross_track_m, 2),
        "max_cross_track_at": verdict.max_cross_track_at,
        "min_clearance_m": round(verdict.min_clearance_m, 2),
        "problems": verdict.problems,
    }


def main(argv: list[str]) -> int:
    winds = [tuple(float(v) for v in a.split(",")) for a in argv] or [(0, 0), (4, 1), (8, 2), (12, 3)]
    for speed, turb in winds:
        print(json.dumps(measure(speed, turb)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
