"""The simulated vehicle's flight model on a fake clock: what a ground station sees when each
parameter the model obeys takes its stock value or another (contract section 10)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, PX4
from mavplan.mission.items import HomePosition, MissionItem
from mavplan.sim.flight import EARTH_RADIUS_M, FlightModel

HOME = HomePosition(lat_e7=473977420, lon_e7=85455940, alt_amsl_m=488.0)
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
NAN = math.nan


def at(north: float, east: float) -> tuple[int, int]:
    lat0 = math.radians(HOME.lat_deg)
    lat = HOME.lat_deg + math.degrees(north / EARTH_RADIUS_M)
    lon = HOME.lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(lat0)))
    return round(lat * 1e7), round(lon * 1e7)


def nav(command, north=0.0, east=0.0, up=0.0, params=(0.0, 0.0, 0.0, 0.0)) -> MissionItem:
    lat, lon = at(north, east)
    return MissionItem(command, REL, params, lat, lon, up)


def takeoff(up=10.0, north=0.0, east=0.0):
    return nav(M.MAV_CMD_NAV_TAKEOFF, north, east, up)


def wp(north, east, up, hold=0.0, yaw=0.0):
    return nav(M.MAV_CMD_NAV_WAYPOINT, north, east, up, (hold, 2.0, 0.0, yaw))


def land(north, east, up=0.0):
    return nav(M.MAV_CMD_NAV_LAND, north, east, up)


def do(command, *params):
    p = (tuple(params) + (0.0, 0.0, 0.0, 0.0))[:4]
    return MissionItem(command, M.MAV_FRAME_MISSION, p)


def speed(m_s):
    return do(M.MAV_CMD_DO_CHANGE_SPEED, 1, m_s, -1)


def release():
    return do(M.MAV_CMD_DO_GRIPPER, 1, M.GRIPPER_ACTION_RELEASE)


def yaw(deg):
    return do(M.MAV_CMD_CONDITION_YAW, deg, 0, 1, 0)


class Vehicle:
    """A flight model with a parameter store (the dialect's SITL defaults plus ``values``),
    a fake clock and a log of what it told the ground station."""

    def __init__(self, dialect, items, **values):
        self.dialect = dialect
        self.params = {name: spec.default for name, spec in dialect.parameters.items()}
        self.params.update(values)
        self.boot = dict(self.params)
        self.items = ([HOME.as_item()] if dialect.home_in_mission else []) + list(items)
        self.model = FlightModel(
            dialect.flight_rules,
            HOME,
            self.params.get,
            boot_param=self.boot.get,
            mission=lambda: self.items,
            home_in_mission=dialect.home_in_mission,
            return_model=dialect.return_model,
        )
        self.events = []
        self.track = []  # (t, north, east, up, yaw, armed, mode)

    def run(self, until_s=600.0, *, stop=None):
        """Step 0.1 s at a time until disarmed after having flown (or ``stop(self)``)."""
        t = self.model.time_s
        while t < until_s:
            t = round(t + 0.1, 6)
            self.model.step(t)
            new = self.model.drain_events()
            self.events += new
            n, e, u = self.model.position_m
            self.track.append((t, n, e, u, self.model.yaw_deg, self.model.armed, self.model.mode))
            if stop is not None and stop(self):
                return self
            if not self.model.armed and any(ev.kind == "armed" for ev in new):
                return self
        return self

    def start(self):
        assert self.model.arm()
        assert self.model.start_mission()
        return self

    def texts(self):
        return [e.text for e in self.events if e.kind == "text"]

    def reached(self):
        return [e.seq for e in self.events if e.kind == "reached"]

    def when(self, text):
        return next(e.time_s for e in self.events if e.kind == "text" and e.text == text)

    def where(self, t):
        return min(self.track, key=lambda row: abs(row[0] - t))


def near(position, north, east, tol=0.5):
    return math.hypot(position[0] - north, position[1] - east) <= tol


# -- ArduCopter: a land stop and MIS_OPTIONS bit 2 ------------------------------------------------

DELIVERY = [
    takeoff(10),
    wp(0, 0, 10),
    wp(60, 0, 10),
    land(60, 0),
    takeoff(10),
    wp(0, 0, 10),
    land(0, 0),
]


def test_a_stock_arducopter_disarms_on_the_land_stop_and_the_mission_resets_to_item_1():
    v = Vehicle(ARDUPILOT, DELIVERY).start().run()
    assert v.dialect.parameters["MIS_OPTIONS"].default == 0
    assert "Mission: 4 Land" in v.texts()
    # As on the SITL: the disarm resets the mission, and in AUTO its first item is loaded again.
    assert v.texts()[-2:] == ["Disarming motors", "Mission: 1 Takeoff"]
    assert not v.model.armed and near(v.model.position_m, 60, 0)
    assert v.model.position_m[2] == pytest.approx(0.0)
    assert "Mission: 5 Takeoff" not in v.texts()
    assert 4 not in v.reached()  # verify_land stays false
    assert v.model.current_seq == 1  # the disarm reset the mission


def test_with_mis_options_bit_2_it_lands_takes_off_again_and_finishes_at_home():
    v = Vehicle(ARDUPILOT, DELIVERY, MIS_OPTIONS=4).start().run()
    texts = v.texts()
    assert texts.index("Mission: 4 Land") < texts.index("Mission: 5 Takeoff")
    assert texts.count("Disarming motors") == 1
    # The landing that continues is reached; the last one is ended by the disarm (SITL).
    assert v.reached()[-3:] == [4, 5, 6] and 7 not in v.reached()
    assert near(v.model.position_m, 0, 0) and not v.model.armed
    on_roof = [row for row in v.track if near(row[1:3], 60, 0) and row[3] < 0.01]
    assert on_roof and all(row[5] for row in on_roof)  # on the ground at the stop, still armed


def test_the_continue_bit_goes_on_only_to_a_takeoff():
    items = [takeoff(10), wp(60, 0, 10), land(60, 0), wp(0, 0, 10), land(0, 0)]
    v = Vehicle(ARDUPILOT, items, MIS_OPTIONS=4).start().run()
    assert "Disarming motors" in v.texts() and near(v.model.position_m, 60, 0)
    assert "Mission: 4 WP" not in v.texts()


def test_px4_stays_armed_on_a_mid_mission_landing_and_disarms_after_the_last():
    items = [takeoff(10), wp(60, 0, 10), land(60, 0), wp(60, 0, 10), wp(0, 0, 10), land(0, 0)]
    v = Vehicle(PX4, items).start().run()
    texts = v.texts()
    assert texts.count("Landing detected") == 2
    assert texts[-2:] == ["Mission finished, landed", "Disarmed by landing"]
    # COM_DISARM_LAND 2 s after the last touchdown.
    assert v.when("Disarmed by landing") - v.when("Mission finished, landed") == pytest.approx(
        v.params["COM_DISARM_LAND"], abs=0.15
    )
    assert near(v.model.position_m, 0, 0)


def test_px4_refuses_a_mission_with_a_takeoff_after_a_position_item():
    v = Vehicle(PX4, DELIVERY)
    assert v.model.arm()
    assert not v.model.start_mission()
    assert v.model.drain_events()[-1].text == "Mission rejected: takeoff not first waypoint item"


# -- the gripper ------------------------------------------------------------------------------------

GRIPPER = {"GRIP_ENABLE": 1, "GRIP_TYPE": 1, "SERVO9_FUNCTION": 28}
RELEASE_MISSION = [takeoff(10), wp(40, 0, 10, hold=2), release(), wp(0, 0, 10), land(0, 0)]


def test_a_disabled_arducopter_gripper_says_released_and_moves_nothing():
    v = Vehicle(ARDUPILOT, RELEASE_MISSION, SERVO9_FUNCTION=28).start().run()
    assert "Gripper Released" in v.texts()
    assert v.model.servo_outputs()[8] == 0
    assert not [e for e in v.events if e.kind == "servo"]


def test_an_enabled_arducopter_gripper_drives_its_output_to_grip_release_at_the_stop():
    v = Vehicle(ARDUPILOT, RELEASE_MISSION, **GRIPPER).start()
    assert v.model.servo_outputs()[8] == 1500  # GRIP_NEUTRAL from boot
    v.run()
    (moved,) = [e for e in v.events if e.kind == "servo"]
    assert v.model.servo_outputs()[8] == 1100  # GRIP_RELEASE
    # It runs when the stop's waypoint completes (after the hold), as the next leg starts.
    assert moved.time_s == pytest.approx(v.when("Reached command #2"), abs=0.06)
    assert near(v.where(moved.time_s)[1:3], 40, 0, tol=1.5)


def test_enabling_the_gripper_takes_effect_only_after_a_reboot():
    v = Vehicle(ARDUPILOT, RELEASE_MISSION, SERVO9_FUNCTION=28)
    v.params.update(GRIP_ENABLE=1, GRIP_TYPE=1)  # set, saved, not yet booted with
    v.start().run()
    assert v.model.servo_outputs()[8] == 0
    v.boot.update(v.params)
    v.model.reboot()
    assert v.model.servo_outputs()[8] == 1500 and not v.model.armed
    v.start().run()
    assert v.model.servo_outputs()[8] == 1100


@pytest.mark.parametrize("enabled", [0, 1])
@pytest.mark.parametrize("timeout_s", [5.0, 2.0])
def test_px4_waits_mis_pd_to_at_every_do_gripper_enabled_or_not(enabled, timeout_s):
    v = Vehicle(PX4, RELEASE_MISSION, PD_GRIPPER_EN=enabled, MIS_PD_TO=timeout_s).start().run()
    reached = {e.seq: e.time_s for e in v.events if e.kind == "reached"}
    assert reached[2] - reached[1] == pytest.approx(timeout_s, abs=0.15)
    assert v.model.gripper_released == bool(enabled)


# -- speeds, headings, DO commands --------------------------------------------------------------


@pytest.mark.parametrize(
    ("dialect", "cruise"), [(ARDUPILOT, ("WPNAV_SPEED", 0.01)), (PX4, ("MPC_XY_CRUISE", 1.0))]
)
def test_legs_are_flown_at_do_change_speed_else_at_the_cruise_parameter(dialect, cruise):
    name, scale = cruise
    for items, expect in (
        ([takeoff(10), wp(0, 0, 10), wp(200, 0, 10), land(200, 0)], dialect.parameters[name].default * scale),
        ([takeoff(10), speed(4.0), wp(0, 0, 10), wp(200, 0, 10), land(200, 0)], 4.0),
    ):
        v = Vehicle(dialect, items).start().run()
        leg = [row for row in v.track if 70 < row[1] < 130]  # past the S-curve's ramps
        flown_m_s = (leg[-1][1] - leg[0][1]) / (leg[-1][0] - leg[0][0])
        assert flown_m_s == pytest.approx(expect, rel=0.02)


def test_arducopter_turns_to_a_condition_yaw_only_as_it_leaves_the_stop():
    items = [takeoff(10), wp(40, 0, 10), yaw(90), wp(40, 40, 10), land(40, 40)]
    v = Vehicle(ARDUPILOT, items).start().run()
    at_stop = v.when("Reached command #2")
    assert abs(v.where(at_stop)[4] - 0.0) <= 6.0  # still on the inbound heading (one step)
    turned = next(e.time_s for e in v.events if e.kind == "reached" and e.seq == 3)
    # It left the stop at once and ended the turn on the way (SITL: 0.3 m out, 0.8 m/s).
    assert not near(v.where(turned)[1:3], 40, 0, tol=0.2)
    assert v.where(turned)[4] == pytest.approx(90, abs=ARDUPILOT.flight_rules.yaw_error_deg)


def test_px4_takes_the_waypoint_heading_at_the_stop_before_it_counts_as_reached():
    items = [takeoff(10), wp(40, 0, 10, yaw=90.0), wp(40, 40, 10, yaw=NAN), land(40, 40)]
    v = Vehicle(PX4, items).start().run()
    t = next(e.time_s for e in v.events if e.kind == "reached" and e.seq == 1)
    row = v.where(t)
    assert near(row[1:3], 40, 0, tol=2.0)
    assert abs(row[4] - 90.0) <= PX4.flight_rules.yaw_error_deg


# -- fences and the return ----------------------------------------------------------------------

FAR = [takeoff(20), wp(0, 0, 20), wp(400, 0, 20), land(400, 0)]


def test_an_enabled_arducopter_circle_fence_returns_home_at_fence_radius():
    v = Vehicle(ARDUPILOT, FAR, FENCE_ENABLE=1, FENCE_RADIUS=150).start().run()
    t = v.when("Geofence Breach")
    assert math.hypot(*v.where(t)[1:3]) == pytest.approx(150, abs=1.5)
    assert v.track[-1][6] == "rtl"
    assert near(v.model.position_m, 0, 0) and not v.model.armed


def test_arducopter_ignores_its_circle_without_the_circle_bit_or_the_enable():
    for values in ({"FENCE_ENABLE": 1, "FENCE_TYPE": 5}, {"FENCE_ENABLE": 0}):
        v = Vehicle(ARDUPILOT, FAR, FENCE_RADIUS=150, **values).start().run()
        assert "Geofence Breach" not in v.texts() and near(v.model.position_m, 400, 0)


def test_a_return_climbs_to_the_return_altitude_and_lands_home():
    items = [takeoff(5), wp(0, 0, 5), wp(100, 0, 5), nav(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)]
    for dialect, param, per_m in ((ARDUPILOT, "RTL_ALT", 100.0), (PX4, "RTL_RETURN_ALT", 1.0)):
        v = Vehicle(dialect, items).start().run()
        rtl_m = dialect.parameters[param].default / per_m
        top = max(row[3] for row in v.track)
        assert top == pytest.approx(rtl_m, abs=0.3)
        assert near(v.model.position_m, 0, 0) and not v.model.armed


def test_a_mode_change_to_rtl_mid_leg_returns_home():
    v = Vehicle(ARDUPILOT, FAR).start()
    v.run(stop=lambda v: v.model.position_m[0] > 100)
    assert v.model.set_mode("rtl")
    v.run()
    assert near(v.model.position_m, 0, 0) and not v.model.armed
    assert "Disarming motors" in v.texts()


def test_set_mission_current_in_flight_flies_that_item_next():
    v = Vehicle(ARDUPILOT, FAR).start()
    v.run(stop=lambda v: v.model.position_m[0] > 50)
    v.model.jump_to(4)  # straight to the landing item, 400 m out
    v.run()
    assert "Mission: 4 Land" in v.texts() and near(v.model.position_m, 400, 0)
