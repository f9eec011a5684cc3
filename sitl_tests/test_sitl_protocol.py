"""The built-in vehicle against the real ones: the same upload, read-back and download on
``mavplan sim``'s vehicle and on the real SITL of the same autopilot, with the same assertions.
Where they disagree, the sim is wrong.

The mission carries what each autopilot does something to: yaws that PX4 rounds through its
float radians (225 comes back 224.99998), altitudes ArduPilot keeps in whole centimetres, a
fence and rally points (PX4's in frame 3: its RTL takes no other).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mavplan.mission.items import HomePosition
from sitl_tests import flights as F
from sitl_tests.sitl import Home

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

ORIGIN = {"lat": 47.3769, "lon": 8.5417, "alt": 408.0}
HOME = Home(ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt"])
YAWS = [15.0, 225.0, 60.0, 359.0, 315.0, 200.0, 33.3, 10.0]


def awkward_plan(tmp_path: Path, autopilot: str) -> Path:
    """A planned scenario with fence and rally, its stops' yaws replaced by YAWS."""
    data = {
        "name": f"awkward-{autopilot}",
        "vehicle": {"frame": "quad", "autopilot": autopilot},
        "origin": dict(ORIGIN),
        "start": {"position": [0, 0, 0]},
        "stops": [{"position": [20 + 15 * k, 10 * (k % 2), 12.3456 + k], "heading": y % 360}
                  for k, y in enumerate(YAWS)],
        "goal": {"position": [160, 0, 10]},
        "bounds": {"min": [-30, -30, 0], "max": [200, 60, 60]},
        "clearance": 3,
        "obstacles": [],
        "geofence": {"inclusion": "bounds", "margin": 5},
        "rally": [{"position": [40, 40, 20]}, {"position": [150, -20, 25]}],
        "mission": {"takeoff_altitude": 10, "end": "land"},
    }
    scenario = F.write_scenario(tmp_path / f"{data['name']}.yaml", data)
    return F.plan(scenario, tmp_path / "out")


@pytest.fixture
def vehicle(request, start_sitl, sim_vehicle, free_udp_port):
    """``vehicle(kind, autopilot)`` -> (the product's URL, what to stop), sim or SITL."""

    def start(kind: str, autopilot: str):
        if kind == "sim":
            home = HomePosition(int(round(HOME.lat_deg * 1e7)), int(round(HOME.lon_deg * 1e7)), HOME.alt_amsl_m)
            sim_vehicle(f"udpout:127.0.0.1:{free_udp_port}", autopilot=autopilot, home=home)
            return f"udpin:127.0.0.1:{free_udp_port}"
        return start_sitl(autopilot, HOME, speedup=4.0).product_url

    return start


@pytest.mark.parametrize(
    "kind,autopilot",
    [
        ("sim", "ardupilot"),
        ("sim", "px4"),
        ("sitl", "ardupilot"),
        pytest.param("sitl", "px4", marks=pytest.mark.xdist_group("px4")),
    ],
)
def test_upload_reads_back_as_the_autopilot_keeps_it_and_download_returns_the_file(
    tmp_path, vehicle, kind, autopilot
):
    plan_file = awkward_plan(tmp_path, autopilot)
    url = vehicle(kind, autopilot)
    # The protocol is under test, not the vehicle's set-up (the fence wants FENCE_ENABLE 1,
    # which a stock vehicle lacks): upload despite the parameters, as a user who knows would.
    up = F.run_cli("upload", str(plan_file), "--connect", url, "--ignore-params")
    # exit 0: every part was read back as the dialect's model of this autopilot predicts
    assert up.returncode == 0, f"{up.stdout}\n{up.stderr}"
    assert "rally" in up.stdout and "fence" in up.stdout
    back = tmp_path / "back.plan"
    down = F.run_cli("download", "--connect", url, "-o", str(back))
    assert down.returncode == 0, down.stderr
    diffs = F.compare_plans(json.loads(plan_file.read_text()), json.loads(back.read_text()))
    assert diffs == []
