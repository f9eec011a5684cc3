"""The SITL layer itself: each real autopilot starts at the home it is given, is ready to arm,
and answers the product's link and the harness's link at the same time."""

from __future__ import annotations

import math

import pytest

from sitl_tests.sitl import Home

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

HOME = Home(47.397742, 8.545594, 488.0, 0.0)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
@pytest.mark.xdist_group("px4")
def test_a_started_autopilot_is_at_its_home_and_answers_both_links(start_sitl, autopilot, tmp_path):
    vehicle = start_sitl(autopilot, HOME)
    home = vehicle.recorder.last("HOME_POSITION")
    assert home is not None
    # within the simulated GPS's noise (PX4 SIH set its home 2.7 m east of it once)
    north_m = (home["latitude"] * 1e-7 - HOME.lat_deg) * 111_320.0
    east_m = (home["longitude"] * 1e-7 - HOME.lon_deg) * 111_320.0 * math.cos(math.radians(HOME.lat_deg))
    assert math.hypot(north_m, east_m) < 5.0
    assert abs(home["altitude"] * 1e-3 - HOME.alt_amsl_m) < 2.0
    from sitl_tests.sitl import run_cli

    done = run_cli("download", "--connect", vehicle.product_url, "-o", str(tmp_path / "on-board.plan"))
    assert done.returncode == 0, done.stderr
    # the harness link still hears the vehicle while the product talks to it
    mark = vehicle.recorder.mark()
    vehicle.recorder.wait(lambda r: r["mavpackettype"] == "GLOBAL_POSITION_INT", 10.0, since=mark)
    if autopilot == "ardupilot":
        vehicle.set_mode("GUIDED")
    vehicle.arm()
    assert vehicle.armed()
    vehicle.command(400, 0)  # disarm
