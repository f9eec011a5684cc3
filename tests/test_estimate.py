"""The flight time and battery estimate: hand-computed cases, properties, published hover times."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import PlanningError
from mavplan.estimate import (
    AUTOPILOT_SPEEDS,
    ENERGY_PROFILES,
    EnergyProfile,
    Segment,
    corner_speed_m_s,
    electrical_power_w,
    energy_profile_for,
    estimate_mission,
    estimate_segments,
    hover_power_w,
    hover_time_s,
    induced_velocity_m_s,
    require_within_battery,
)
from mavplan.scenario import load_scenario, parse_scenario

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
PX4 = AUTOPILOT_SPEEDS["px4"]

#: A round-numbered vehicle for the hand computations: 2 kg, four 0.25 m rotors, FM 0.5,
#: drive efficiency 0.8, no avionics, no drag.
PLAIN = EnergyProfile("quad", "test", 2.0, 4, 0.25, 100.0, 0.2, 0.5, 0.8, 0.0, 1e-9)


def leg(a, b, speed=10.0, **kw):
    return Segment("leg", tuple(map(float, a)), tuple(map(float, b)), speed, **kw)


def test_hover_power_is_momentum_theory_over_figure_of_merit_and_drive():
    # T = 2 kg x 9.80665 = 19.6133 N over A = 4 pi 0.125^2 = 0.19635 m^2:
    # v_h = sqrt(19.6133 / (2 x 1.225 x 0.19635)) = 6.3852 m/s; P = T v_h / 0.5 / 0.8 = 313.09 W.
    assert hover_power_w(PLAIN) == pytest.approx(313.089, abs=0.01)
    # Thinner air needs more power: P ~ 1 / sqrt(rho).
    assert hover_power_w(PLAIN, 0.819) == pytest.approx(
        313.089 * math.sqrt(1.225 / 0.819), rel=1e-6
    )


def test_forward_flight_induced_velocity_is_glauerts_closed_form():
    # Level flight, disk tilt neglected: v_i^4 + V^2 v_i^2 - v_h^4 = 0.
    v_h, speed = 6.385241805819284, 10.0
    expected = math.sqrt((-(speed**2) + math.sqrt(speed**4 + 4 * v_h**4)) / 2)
    assert induced_velocity_m_s(v_h, speed, 0.0) == pytest.approx(expected, rel=1e-9)
    # and the power is kappa T v_i + P_0 over eta (no drag on PLAIN), P_0 = T v_h (1/FM - kappa)
    thrust = 2.0 * 9.80665
    assert electrical_power_w(PLAIN, speed, 0.0) == pytest.approx(
        thrust * (1.15 * expected + v_h * (1 / 0.5 - 1.15)) / 0.8, rel=1e-6
    )


def test_forward_flight_costs_less_than_hover_at_cruise_and_more_when_fast():
    quad = ENERGY_PROFILES["quad"]
    hover = hover_power_w(quad)
    assert electrical_power_w(quad, 8.0, 0.0) < hover  # translational lift
    assert electrical_power_w(quad, 30.0, 0.0) > electrical_power_w(quad, 15.0, 0.0)  # drag


def test_climb_costs_the_potential_energy_and_a_slow_descent_less_than_hover():
    quad = ENERGY_PROFILES["quad"]
    hover = hover_power_w(quad)
    climb = electrical_power_w(quad, 0.0, 3.0)
    # Axial climb at V_c: v_i = -V_c/2 + sqrt(V_c^2/4 + v_h^2); the extra over hover is
    # T (V_c + kappa (v_i - v_h)) / eta: the climb work less the induced power it saves.
    weight = quad.mass_kg * 9.80665
    v_h = math.sqrt(weight / (2 * 1.225 * quad.disk_area_m2))
    v_i = -1.5 + math.sqrt(1.5**2 + v_h**2)
    assert climb - hover == pytest.approx(weight * (3.0 + 1.15 * (v_i - v_h)) / 0.8, rel=1e-6)
    descent = electrical_power_w(quad, 0.0, -1.5)
    assert 0.7 * hover < descent < hover


def test_straight_level_leg_at_cruise_from_rest_to_rest():
    # 1000 m at 10 m/s, PX4 accelerates at 3 m/s^2: each ramp adds V / (2a) to L / V.
    est = estimate_segments([leg((0, 0, 50), (1000, 0, 50))], PLAIN, PX4, acceptance_radius_m=2)
    assert est.flight_time_s == pytest.approx(1000 / 10 + 10 / 3, abs=1e-9)
    t_ramp = 10 / 3
    t_cruise = (1000 - 2 * 100 / 6) / 10
    rho = 1.225 * (1 - 2.25577e-5 * 50) ** 4.2559
    energy_j = (
        electrical_power_w(PLAIN, 10, 0, rho) * t_cruise
        + 2 * electrical_power_w(PLAIN, 5, 0, rho) * t_ramp
        + 0.5 * 2.0 * 10**2 / 0.8
    )
    assert est.energy_wh == pytest.approx(energy_j / 3600, rel=1e-9)
    assert est.speed_change_time_s == pytest.approx(10 / 3)


def test_a_90_degree_corner_slows_to_the_arc_through_the_acceptance_radius():
    # R = r cos 45 / (1 - cos 45) = 2.414 r; sqrt(3 m/s^2 x 4.828 m) = 3.806 m/s.
    v_c = corner_speed_m_s(math.pi / 2, 2.0, 3.0)
    assert v_c == pytest.approx(3.80595, abs=1e-4)
    segs = [leg((0, 0, 50), (500, 0, 50)), leg((500, 0, 50), (500, 500, 50))]
    est = estimate_segments(segs, PLAIN, PX4, acceptance_radius_m=2.0)
    # Start and end ramps add V/(2a) each; slowing to v_c and back adds (V - v_c)^2 / (a V).
    expected = 100 + 2 * 10 / 6 + (10 - v_c) ** 2 / (3 * 10)
    assert est.flight_time_s == pytest.approx(expected, abs=1e-9)
    straight = estimate_segments(
        [leg((0, 0, 50), (500, 0, 50)), leg((500, 0, 50), (1000, 0, 50))],
        PLAIN,
        PX4,
        acceptance_radius_m=2.0,
    )
    assert straight.flight_time_s == pytest.approx(100 + 2 * 10 / 6, abs=1e-9)
    assert est.energy_wh > straight.energy_wh


def test_a_hold_hovers_for_its_time_and_stops_the_vehicle():
    segs = [leg((0, 0, 50), (500, 0, 50), hold_s=30), leg((500, 0, 50), (1000, 0, 50))]
    est = estimate_segments(segs, PLAIN, PX4, acceptance_radius_m=2.0)
    assert est.phases["holds"]["time_s"] == 30
    rho = 1.225 * (1 - 2.25577e-5 * 50) ** 4.2559
    assert est.phases["holds"]["energy_wh"] == pytest.approx(hover_power_w(PLAIN, rho) * 30 / 3600)
    # Two stops: four ramps of V / (2a).
    assert est.flight_time_s == pytest.approx(30 + 100 + 4 * 10 / 6, abs=1e-9)


def test_px4_landing_descends_fast_then_ramps_down_to_the_land_speed():
    # 30 m: 20 m at 1.5 m/s, the ramp from 10 m to 5 m from 1.5 to 0.7 m/s
    # (5 ln(1.5/0.7) / 0.8 s), 5 m at 0.7 m/s, plus 1.5/3 s to start sinking.
    seg = Segment("landing", (0.0, 0.0, 30.0), (0.0, 0.0, 0.0), 10.0, 0.0, True, 0.0)
    est = estimate_segments([seg], PLAIN, PX4, acceptance_radius_m=2.0)
    expected = 20 / 1.5 + 5 * math.log(1.5 / 0.7) / 0.8 + 5 / 0.7 + 0.5
    assert est.flight_time_s == pytest.approx(expected, rel=1e-9)


def test_ardupilot_landing_descends_at_wpnav_speed_dn_then_land_speed_below_10_m():
    # 30 m: 20 m at WPNAV_SPEED_DN 1.5 m/s, 10 m at LAND_SPEED 0.5 m/s, plus 1.5 / 1 s to start.
    seg = Segment("landing", (0.0, 0.0, 30.0), (0.0, 0.0, 0.0), 10.0, 0.0, True, 0.0)
    est = estimate_segments([seg], PLAIN, AUTOPILOT_SPEEDS["ardupilot"], acceptance_radius_m=2.0)
    assert est.flight_time_s == pytest.approx(20 / 1.5 + 10 / 0.5 + 1.5, rel=1e-9)


def test_a_steep_leg_is_flown_at_the_climb_limit():
    # 100 m across and 300 m up: PX4 climbs at 3 m/s, so the leg takes 100 s (+ ramps).
    est = estimate_segments([leg((0, 0, 0), (100, 0, 300))], PLAIN, PX4, acceptance_radius_m=2)
    assert 100 < est.flight_time_s < 102


@settings(max_examples=40, deadline=None)
@given(
    length_m=st.floats(10, 5000),
    extra_m=st.floats(1, 2000),
    climb_m=st.floats(-40, 200),
    turn_deg=st.floats(0, 170),
)
def test_more_distance_needs_more_energy_and_time(length_m, extra_m, climb_m, turn_deg):
    # A climbing (or descending) leg, a turn, then a level leg made longer by extra_m.
    def flight(last_leg_m):
        t = math.radians(turn_deg)
        a, b = (0, 0, 100), (length_m, 0, 100 + climb_m)
        c = (b[0] + last_leg_m * math.cos(t), last_leg_m * math.sin(t), b[2])
        segs = [leg(a, b), leg(b, c)]
        return estimate_segments(segs, ENERGY_PROFILES["quad"], PX4, acceptance_radius_m=2.0)

    short, long = flight(300.0), flight(300.0 + extra_m)
    assert long.energy_wh > short.energy_wh
    assert long.flight_time_s > short.flight_time_s


@settings(max_examples=40, deadline=None)
@given(mass_kg=st.floats(0.5, 20), extra_kg=st.floats(0.05, 10), speed=st.floats(1, 20))
def test_more_mass_needs_more_energy(mass_kg, extra_kg, speed):
    segs = [leg((0, 0, 20), (800, 300, 60), speed), leg((800, 300, 60), (900, 900, 30), speed)]
    base = ENERGY_PROFILES["hexa"]
    light = estimate_segments(segs, replace(base, mass_kg=mass_kg), PX4, acceptance_radius_m=2)
    heavy = estimate_segments(
        segs, replace(base, mass_kg=mass_kg + extra_kg), PX4, acceptance_radius_m=2
    )
    assert heavy.energy_wh > light.energy_wh
    assert heavy.flight_time_s == light.flight_time_s  # the autopilot's speeds, not the mass


#: Published hover times of real frames of each profile's class (minutes), with the datasheet's
#: conditions: take-off mass, battery (nominal V x Ah), propeller diameter.
#: Figures: the manufacturers' specifications, as collected in dronetag's opendronelist
#: (list.csv: 3DR IRIS+ 1282 g 20 min; DJI S900 18 min; DJI S1000+ 15 min; F450 15 min at
#: up to 1600 g). The batteries are the datasheets' hover-time conditions (IRIS+: 3S 5100 mAh;
#: S900: 6S 12000 mAh at 6.8 kg; S1000: 6S 15000 mAh at 9.5 kg). DJI does not state the F450's
#: battery: a 3S 5000 mAh pack is assumed.
PUBLISHED_HOVER = [
    ("quad", "3DR IRIS+ (quad, 550 mm)", 1.282, 0.2413, 11.1 * 5.1, 20.0),
    ("quad", "DJI F450 (quad, 450 mm), 3S 5000 mAh assumed", 1.6, 0.254, 11.1 * 5.0, 15.0),
    ("hexa", "DJI S900 (hexa, 900 mm)", 6.8, 0.381, 22.2 * 12.0, 18.0),
    ("octo", "DJI S1000 (octo, 1045 mm)", 9.5, 0.381, 22.2 * 15.0, 15.0),
]
#: The model's hover time on the whole battery is within 15 % of the published figure.
HOVER_TOLERANCE = 0.15


@pytest.mark.parametrize(("frame", "vehicle", "mass", "diameter", "wh", "minutes"), PUBLISHED_HOVER)
def test_hover_time_matches_published_figures_of_the_class(
    frame, vehicle, mass, diameter, wh, minutes
):
    profile = replace(
        ENERGY_PROFILES[frame], mass_kg=mass, rotor_diameter_m=diameter, battery_wh=wh
    )
    model_min = hover_time_s(profile) / 60
    assert model_min == pytest.approx(minutes, rel=HOVER_TOLERANCE), vehicle


def test_shipped_scenes_are_within_their_batteries():
    for path in sorted(MISSIONS.glob("*.yaml")):
        from mavplan.pipeline import plan_mission

        scenario = load_scenario(path)
        est = estimate_mission(scenario, plan_mission(scenario).mission)
        assert est.within_battery, path.name
        assert 0 < est.battery_fraction < 1
        assert est.flight_time_s > 0


SMALL = """
name: small
vehicle: {frame: quad, autopilot: px4, cruise_speed: 10}
origin: {lat: 47.0, lon: 8.0, alt: 400}
start: {position: [0, 0, 0]}
goal: {position: [900, 0, 30]}
bounds: {min: [-50, -50, 0], max: [1000, 50, 100]}
clearance: 5
mission: {takeoff_altitude: 30, end: land, landing_approach: 30}
"""


def test_mission_estimate_counts_takeoff_legs_and_landing_at_the_autopilots_rates():
    from mavplan.pipeline import plan_mission

    scenario = parse_scenario(SMALL)
    est = estimate_mission(scenario, plan_mission(scenario).mission)
    # Takeoff 30 m at PX4's MPC_TKO_SPEED 1.5 m/s (+ ramps at 3 m/s^2).
    assert est.phases["takeoff"]["time_s"] == pytest.approx(30 / 1.5 + 1.5 / 3, abs=1e-6)
    # 900 m at 10 m/s, from rest to rest.
    assert est.phases["legs"]["time_s"] == pytest.approx(90 + 10 / 3, abs=0.05)
    landing = 20 / 1.5 + 5 * math.log(1.5 / 0.7) / 0.8 + 5 / 0.7 + 0.5
    # (the written altitudes are whole millimetres)
    assert est.phases["landing"]["time_s"] == pytest.approx(landing, abs=1e-3)
    assert est.flight_time_s == pytest.approx(sum(p["time_s"] for p in est.phases.values()))


def test_scenario_keys_override_the_profile():
    scenario = parse_scenario(
        SMALL.replace(
            "cruise_speed: 10}", "cruise_speed: 10, mass_kg: 2.5, battery_wh: 99.9, reserve: 0.3}"
        )
    )
    profile = energy_profile_for(scenario)
    assert (profile.mass_kg, profile.battery_wh, profile.reserve) == (2.5, 99.9, 0.3)
    assert profile.rotor_count == 4  # the rest is the quad's
    assert energy_profile_for(parse_scenario(SMALL)) == ENERGY_PROFILES["quad"]


def test_a_mission_beyond_the_usable_battery_is_refused_with_both_numbers():
    from mavplan.pipeline import plan_mission

    scenario = parse_scenario(
        SMALL.replace("cruise_speed: 10}", "cruise_speed: 10, battery_wh: 5}")
    )
    # plan_mission refuses it itself (the API is safe by default); asked not to, it hands out
    # the mission and its estimate says so.
    est = estimate_mission(scenario, plan_mission(scenario, check_battery=False).mission)
    assert not est.within_battery
    with pytest.raises(PlanningError) as refused:
        plan_mission(scenario)
    assert str(refused.value).startswith("<string>: the mission needs")
    with pytest.raises(PlanningError) as info:
        require_within_battery(est, "small.yaml")
    message = str(info.value)
    assert f"{est.energy_wh:.1f} Wh" in message and f"{est.usable_wh:.1f} Wh" in message
    assert "small.yaml" in message and info.value.exit_status == 3


def test_the_reserve_is_part_of_the_limit():
    est_ok = estimate_segments(
        [leg((0, 0, 20), (2000, 0, 20))], replace(PLAIN, reserve=0.0), PX4, acceptance_radius_m=2
    )
    battery = est_ok.energy_wh / 0.9  # the mission uses 90 % of this battery
    fits = replace(PLAIN, battery_wh=battery, reserve=0.05)
    short = replace(PLAIN, battery_wh=battery, reserve=0.2)
    segs = [leg((0, 0, 20), (2000, 0, 20))]
    assert estimate_segments(segs, fits, PX4, acceptance_radius_m=2).within_battery
    assert not estimate_segments(segs, short, PX4, acceptance_radius_m=2).within_battery
    assert estimate_segments(segs, short, PX4, acceptance_radius_m=2).battery_fraction == (
        pytest.approx(0.9)
    )


def test_a_waypoint_hold_in_the_mission_is_hovered():
    from mavplan.pipeline import plan_mission

    scenario = parse_scenario(SMALL)
    mission = plan_mission(scenario).mission
    base = estimate_mission(scenario, mission)
    items = list(mission.items)
    k = next(i for i, it in enumerate(items) if it.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    items[k] = replace(items[k], params=(20.0, *items[k].params[1:]))
    held = estimate_mission(scenario, replace(mission, items=tuple(items)))
    # (PX4 missions that land already hold at the approach point: Dialect.landing_approach_hold_s)
    assert held.phases["holds"]["time_s"] == base.phases["holds"]["time_s"] + 20
    assert held.flight_time_s == pytest.approx(base.flight_time_s + 20, abs=1e-6)
    assert held.energy_wh > base.energy_wh


def test_return_to_launch_flies_home_at_the_return_altitude_and_lands():
    from mavplan.pipeline import plan_mission

    text = SMALL.replace("end: land, landing_approach: 30", "end: rtl, rtl_altitude: 60")
    scenario = parse_scenario(text)
    est = estimate_mission(scenario, plan_mission(scenario).mission)
    # At the goal (30 m) it is below RTL_RETURN_ALT 60 m: it climbs 30 m at 3 m/s,
    # flies the 900 m home at 10 m/s, then lands from 60 m.
    climb_s = 30 / 3.0
    assert est.phases["return"]["time_s"] == pytest.approx(climb_s + 90, rel=0.05)
    landing = 50 / 1.5 + 5 * math.log(1.5 / 0.7) / 0.8 + 5 / 0.7 + 0.5
    assert est.phases["landing"]["time_s"] == pytest.approx(landing, abs=1e-3)
    assert any("return to launch" in note for note in est.notes)


def test_a_loiter_end_says_the_loiter_is_not_counted():
    from mavplan.pipeline import plan_mission

    scenario = parse_scenario(SMALL.replace("end: land, landing_approach: 30", "end: loiter"))
    est = estimate_mission(scenario, plan_mission(scenario).mission)
    assert est.phases["landing"]["time_s"] == 0
    assert any("loiter" in note for note in est.notes)
