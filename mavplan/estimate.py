"""Flight time and battery energy of a mission, from momentum theory and the autopilots' speeds.

The model (documented in ``docs/design.md``, section "estimate"), per flown segment:

* **Hover** (Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., Cambridge University
  Press 2006, ch. 2: momentum theory in hover, the figure of merit): each of the ``n`` rotors of
  disk area ``A`` carries ``T = W / n``; the ideal induced velocity is
  ``v_h = sqrt(T / (2 rho A))`` and the ideal power ``T v_h``; the real rotor power is the ideal
  power over the figure of merit ``FM``, split into the induced power times Leishman's
  induced-power factor ``kappa`` = 1.15 and a constant profile power ``P_0``. The battery
  delivers that over the motor and ESC efficiency ``eta``, plus the avionics' constant draw.
* **Forward flight and climb** (Leishman ch. 2, momentum theory in axial climb and in forward
  flight: Glauert's inflow, with the disk's tilt neglected): the induced velocity ``v_i`` solves
  ``v_i = v_h^2 / sqrt(V_h^2 + (V_z + v_i)^2)`` for horizontal speed ``V_h`` and climb rate
  ``V_z``; it falls as the vehicle speeds up (translational lift). The thrust balances weight
  and the body's drag ``D = rho V_h^2 f / 2`` (``f`` the equivalent flat-plate area), so
  ``P_rotor = T (V_z + kappa v_i) + P_0 + D V_h``: the climb work, the induced power, the
  profile power and the parasite power.
* **Descent**: momentum theory has no solution in the vortex-ring state; for descents slower
  than ``2 v_h`` the induced velocity is the larger of Glauert's and Leishman's empirical
  vortex-ring curve (ch. 2, axial descent: a quartic fit to flight tests, kappa divided out),
  faded out as forward speed grows past ``v_h`` (the vortex ring needs the vehicle to sink
  into its own wake). Potential energy given back is not recovered (``P_rotor >= 0``).
* **Speeds**: the autopilot flies a leg at the cruise speed horizontally unless its vertical
  speed limit binds (PX4 ``MPC_Z_V_AUTO_UP``/``DN``, ArduCopter ``WPNAV_SPEED_UP``/``DN``):
  the speed along the leg is ``min(cruise / cos gamma, v_z_max / |sin gamma|)``. The cruise speed
  is the autopilot's default mission speed until a ``DO_CHANGE_SPEED`` changes it.
* **Corners**: through a waypoint where the path turns by ``theta``, the vehicle follows an arc
  tangent to both legs that passes within the acceptance radius ``r`` of the waypoint, of
  radius ``R = r cos(theta/2) / (1 - cos(theta/2))``; its speed there is limited to
  ``sqrt(a R)`` by the autopilot's acceleration limit ``a`` (PX4 ``MPC_ACC_HOR``, ArduCopter
  ``WPNAV_ACCEL``). The legs on either side are flown with a trapezoidal speed profile (slow
  down at ``a``, speed up at ``a``); a hold, a takeoff or a landing starts or ends at rest. The
  kinetic energy gained is paid for (over ``eta``); braking gives nothing back.
* **Takeoff and landing** climb and descend at the autopilot's default rates (PX4
  ``MPC_TKO_SPEED``, ``MPC_Z_V_AUTO_DN`` ramping down to ``MPC_LAND_SPEED`` between
  ``MPC_LAND_ALT1`` and ``MPC_LAND_ALT2``; ArduCopter ``WPNAV_SPEED_UP``, ``WPNAV_SPEED_DN``
  then ``LAND_SPEED`` below ``LAND_ALT_LOW``). ``RETURN_TO_LAUNCH`` climbs to the return
  altitude if lower (PX4 ``RTL_RETURN_ALT`` 60 m, ArduCopter ``RTL_ALT`` 15 m), flies home in a
  straight line and lands.
* **Holds** (a waypoint's param1, ``LOITER_TIME``) hover for their time.
* **Air density** follows the ISA troposphere (ICAO Doc 7488/3, 1993):
  ``rho = 1.225 (1 - 2.25577e-5 h)^4.2559`` at ``h`` metres AMSL.

Not modelled: wind, battery voltage sag and temperature, the rotor's profile power growing with
advance ratio (small below ~15 m/s for these rotors; ``P_0`` is kept constant), yaw turns, the
time a mission ending in ``LOITER_UNLIM`` spends loitering (it is reported in ``notes``).

Frame profiles (:data:`ENERGY_PROFILES`) describe one real class each; every number is cited
where it is defined. The scenario's ``vehicle.mass_kg``, ``vehicle.battery_wh`` and
``vehicle.reserve`` override the profile (``docs/scenario-format.md``).

>>> round(hover_power_w(ENERGY_PROFILES["quad"]), 1)
187.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from mavplan.dialects import DIALECTS, FlightDefaults, dialect_for
from mavplan.errors import PlanningError

if TYPE_CHECKING:
    from mavplan.mission.items import Mission
    from mavplan.scenario import Scenario

#: Standard gravity, m/s^2 (CGPM 1901; ISO 80000-3).
G_M_S2 = 9.80665
#: ISA sea-level air density, kg/m^3 (ICAO Doc 7488/3, 1993).
SEA_LEVEL_AIR_DENSITY_KG_M3 = 1.225
#: Leishman's vortex-ring-state fit (Principles of Helicopter Aerodynamics, 2nd ed., ch. 2):
#: v_i / v_h = kappa + k1 x + k2 x^2 + k3 x^3 + k4 x^4 for x = V_z / v_h in [-2, 0].
_VRS_KAPPA = 1.15
#: Induced power factor kappa (ideal induced power x kappa = real induced power): 1.15, the
#: typical value Leishman gives for tip losses and non-uniform inflow (ch. 2, non-ideal effects).
INDUCED_POWER_FACTOR = 1.15
_VRS_COEFFS = (-1.125, -1.372, -1.718, -0.655)


def air_density_kg_m3(alt_amsl_m: float) -> float:
    """ISA troposphere density at an altitude above mean sea level (valid below 11 km).

    >>> round(air_density_kg_m3(0.0), 3), round(air_density_kg_m3(4000.0), 3)
    (1.225, 0.819)
    """
    h = min(max(float(alt_amsl_m), -1000.0), 11000.0)
    return SEA_LEVEL_AIR_DENSITY_KG_M3 * (1.0 - 2.25577e-5 * h) ** 4.2559


# --------------------------------------------------------------------------------- profiles


@dataclass(frozen=True)
class EnergyProfile:
    """What the energy model needs to know about a multirotor.

    Attributes:
        name: the frame (``quad``, ``hexa``, ``octo``).
        reference: the real vehicle class the numbers describe.
        mass_kg: take-off mass with battery and payload.
        rotor_count: number of rotors (coaxial pairs count twice).
        rotor_diameter_m: propeller diameter.
        battery_wh: the battery's whole (nameplate) energy.
        reserve: fraction of the battery kept unused at landing (0.2 = land with 20 %).
        figure_of_merit: rotor hover efficiency (ideal over actual power, Leishman ch. 2).
        drive_efficiency: motor and ESC efficiency (shaft power over battery power).
        avionics_w: constant electrical draw of the autopilot, radios, GNSS, camera.
        drag_area_m2: equivalent flat-plate area ``f`` of the body (drag = rho V^2 f / 2).
    """

    name: str
    reference: str
    mass_kg: float
    rotor_count: int
    rotor_diameter_m: float
    battery_wh: float
    reserve: float
    figure_of_merit: float
    drive_efficiency: float
    avionics_w: float
    drag_area_m2: float

    def __post_init__(self) -> None:
        for key in ("mass_kg", "rotor_diameter_m", "battery_wh", "avionics_w", "drag_area_m2"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0) or (key != "avionics_w" and value == 0):
                raise ValueError(f"{key} must be a positive number, not {value!r}")
        if self.rotor_count < 1:
            raise ValueError(f"rotor_count must be >= 1, not {self.rotor_count!r}")
        if not 0 <= self.reserve < 1:
            raise ValueError(f"reserve must be in [0, 1), not {self.reserve!r}")
        if not 0 < self.drive_efficiency <= 1:
            raise ValueError(f"drive_efficiency must be in (0, 1], not {self.drive_efficiency!r}")
        if not 0 < self.figure_of_merit < 1 / INDUCED_POWER_FACTOR:
            raise ValueError(
                f"figure_of_merit must be in (0, {1 / INDUCED_POWER_FACTOR:.3f}), "
                f"not {self.figure_of_merit!r}"
            )

    @property
    def disk_area_m2(self) -> float:
        """Total rotor disk area (all rotors)."""
        return self.rotor_count * math.pi * (self.rotor_diameter_m / 2.0) ** 2

    @property
    def usable_wh(self) -> float:
        """Energy the mission may use: the battery less the reserve."""
        return self.battery_wh * (1.0 - self.reserve)

    def with_overrides(
        self,
        *,
        mass_kg: float | None = None,
        battery_wh: float | None = None,
        reserve: float | None = None,
    ) -> EnergyProfile:
        """The profile with the scenario's ``vehicle.mass_kg``/``battery_wh``/``reserve``."""
        if mass_kg is None and battery_wh is None and reserve is None:
            return self
        return replace(
            self,
            mass_kg=self.mass_kg if mass_kg is None else float(mass_kg),
            battery_wh=self.battery_wh if battery_wh is None else float(battery_wh),
            reserve=self.reserve if reserve is None else float(reserve),
        )

    def as_json(self) -> dict:
        return {
            "frame": self.name,
            "reference": self.reference,
            "mass_kg": self.mass_kg,
            "rotor_count": self.rotor_count,
            "rotor_diameter_m": self.rotor_diameter_m,
            "battery_wh": self.battery_wh,
            "reserve": self.reserve,
            "figure_of_merit": self.figure_of_merit,
            "drive_efficiency": self.drive_efficiency,
            "avionics_w": self.avionics_w,
            "drag_area_m2": self.drag_area_m2,
        }


# Shared constants of the three profiles, with their sources:
#: Figure of merit of 9-15 inch fixed-pitch propellers in hover. The static thrust and power
#: coefficients measured on the UIUC propeller stand (Brandt and Selig, "Propeller Performance
#: Data at Low Reynolds Numbers", AIAA 2011-1255) give FM = C_T^1.5 / (sqrt(2) C_P) of roughly
#: 0.5-0.65 for these sizes, against ~0.75 for full-size helicopter rotors (Leishman, ch. 2).
#: 0.55 is the low middle, for propellers on an airframe (arm blockage, interference).
_FIGURE_OF_MERIT = 0.55
#: Motor and ESC efficiency near hover throttle: brushless outrunners of this class reach
#: 80-88 % at their best operating point in manufacturers' datasheets (T-Motor, KDE Direct),
#: less at partial load, and the ESC loses a few percent more; 0.8 is taken.
_DRIVE_EFFICIENCY = 0.8
#: Equivalent flat-plate area, m^2: a drag coefficient of about 1 on the frontal area of the
#: body, arms and battery (0.03 m^2 for a 450 mm quad, about 0.12 m^2 for a 1 m octo with its
#: landing gear), the order of the drag areas measured on small multicopters in the wind tunnel
#: (Russell et al., "Wind Tunnel and Hover Performance Test Results for Multicopter UAS
#: Vehicles", NASA/TM-2018-219071).

#: The frame profiles. Masses, rotors and batteries from the manufacturers' datasheets:
#:
#: * quad: DJI Flame Wheel F450 (DJI F450 ARF kit specification: take-off weight 800-1600 g,
#:   10 x 4.5 in propellers, 3S-4S LiPo); 1.5 kg flying with a 4S 5000 mAh pack
#:   (14.8 V x 5 Ah = 74 Wh).
#: * hexa: Tarot FY680 Pro class (Tarot's FY680 Pro frame: 680 mm wheelbase, 6 arms), as commonly
#:   built with 15 in propellers on 6S; 3.5 kg flying (frame 0.72 kg, six ~0.15 kg motors, ESCs,
#:   autopilot, a 6S 10000 mAh pack of ~1.3 kg: 22.2 V x 10 Ah = 222 Wh). No hover time is
#:   published for this build; the DJI S900 (below, same 15 in class) is the check.
#: * octo: DJI Spreading Wings S1000 class (DJI S1000 specification: 15 in 1552 propellers,
#:   take-off weight 6-11 kg, 6S 10000-20000 mAh LiPo); 9.5 kg with a 6S 15000 mAh pack
#:   (22.2 V x 15 Ah = 333 Wh), DJI's hover-time condition.
#:
#: Reserve 20 %: the usual "land with 20 %" rule (ArduPilot's and PX4's low-battery failsafes
#: are set near 20-30 % remaining on most builds; Li-ion and LiPo cells also lose voltage fast
#: below it).
ENERGY_PROFILES: dict[str, EnergyProfile] = {
    "quad": EnergyProfile(
        "quad", "DJI F450-class 450 mm quad", 1.5, 4, 0.254, 74.0, 0.2,
        _FIGURE_OF_MERIT, _DRIVE_EFFICIENCY, 5.0, 0.03,
    ),
    "hexa": EnergyProfile(
        "hexa", "Tarot 680 Pro-class 680 mm hexa", 3.5, 6, 0.381, 222.0, 0.2,
        _FIGURE_OF_MERIT, _DRIVE_EFFICIENCY, 8.0, 0.06,
    ),
    "octo": EnergyProfile(
        "octo", "DJI S1000-class 1045 mm octo", 9.5, 8, 0.381, 333.0, 0.2,
        _FIGURE_OF_MERIT, _DRIVE_EFFICIENCY, 10.0, 0.12,
    ),
}  # fmt: skip


#: The autopilot's default vertical speeds and accelerations: each dialect's
#: :attr:`~mavplan.dialects.Dialect.flight_defaults` (the facts and their sources are there).
AutopilotSpeeds = FlightDefaults
AUTOPILOT_SPEEDS: dict[str, FlightDefaults] = {
    name: d.flight_defaults for name, d in DIALECTS.items() if d.flight_defaults is not None
}


def flight_defaults(autopilot: str) -> FlightDefaults:
    """The flight defaults of a scenario's ``vehicle.autopilot``.

    Raises:
        KeyError: an autopilot that has none (the message names it).
    """
    speeds = dialect_for(autopilot).flight_defaults
    if speeds is None:
        raise KeyError(f"no flight defaults for autopilot {autopilot!r}")
    return speeds


# --------------------------------------------------------------------------------- physics


def hover_induced_velocity_m_s(profile: EnergyProfile, rho_kg_m3: float = 1.225) -> float:
    """Ideal induced velocity in hover, ``v_h = sqrt(W / (2 rho A))`` (momentum theory).

    >>> p = replace(ENERGY_PROFILES["quad"], mass_kg=1.0)
    >>> round(hover_induced_velocity_m_s(p), 3)
    4.444
    """
    weight_n = profile.mass_kg * G_M_S2
    return math.sqrt(weight_n / (2.0 * rho_kg_m3 * profile.disk_area_m2))


def induced_velocity_m_s(v_h: float, horizontal_m_s: float, vertical_m_s: float) -> float:
    """Induced velocity ``v_i`` at the disk for a horizontal speed and climb rate (m/s).

    Glauert's inflow ``v_i = v_h^2 / sqrt(V_h^2 + (V_z + v_i)^2)`` (disk tilt neglected),
    solved by Newton's method; in a slow descent (``-2 v_h < V_z < 0``) at least Leishman's
    empirical vortex-ring curve (normalised to 1 in hover), faded out linearly as ``V_h``
    grows to ``v_h``.

    >>> induced_velocity_m_s(5.0, 0.0, 0.0)
    5.0
    >>> round(induced_velocity_m_s(5.0, 0.0, 3.0), 4)  # axial climb: -Vc/2 + sqrt((Vc/2)^2 + vh^2)
    3.7202
    """
    vh, vz = float(horizontal_m_s), float(vertical_m_s)
    if v_h <= 0:
        return 0.0
    v = v_h if vz >= 0 else v_h - vz  # a start on the normal-working-state branch
    for _ in range(60):
        s = math.sqrt(vh * vh + (vz + v) ** 2)
        f = v * s - v_h * v_h
        df = s + v * (vz + v) / s
        step = f / df
        v -= step
        if v <= 0:
            v = 1e-9
        if abs(step) < 1e-12 * v_h:
            break
    x = vz / v_h
    if -2.0 < x < 0.0:
        fit = _VRS_KAPPA + sum(k * x ** (i + 1) for i, k in enumerate(_VRS_COEFFS))
        weight = max(0.0, 1.0 - vh / v_h)
        v = max(v, weight * v_h * fit / _VRS_KAPPA)
    return v


def rotor_power_w(
    profile: EnergyProfile, horizontal_m_s: float, vertical_m_s: float, rho_kg_m3: float = 1.225
) -> float:
    """Shaft power of all rotors in steady flight (W).

    ``P = T V_z + kappa T v_i + P_0 + D V_h``: the climb work, the induced power with
    Leishman's induced-power factor ``kappa`` = 1.15, the profile power ``P_0`` (constant; it
    is what the figure of merit leaves once ``kappa`` is counted: in hover
    ``kappa T v_h + P_0 = T v_h / FM``) and the parasite power of the body's drag.
    """
    vh, vz = abs(float(horizontal_m_s)), float(vertical_m_s)
    weight_n = profile.mass_kg * G_M_S2
    area = profile.disk_area_m2
    v_h_weight = math.sqrt(weight_n / (2.0 * rho_kg_m3 * area))
    profile_power = weight_n * v_h_weight * (1.0 / profile.figure_of_merit - INDUCED_POWER_FACTOR)
    drag_n = 0.5 * rho_kg_m3 * vh * vh * profile.drag_area_m2
    thrust_n = math.hypot(weight_n, drag_n)
    v_h = math.sqrt(thrust_n / (2.0 * rho_kg_m3 * area))
    v_i = induced_velocity_m_s(v_h, vh, vz)
    power = thrust_n * (vz + INDUCED_POWER_FACTOR * v_i) + profile_power + drag_n * vh
    return max(power, 0.0)


def electrical_power_w(
    profile: EnergyProfile, horizontal_m_s: float, vertical_m_s: float, rho_kg_m3: float = 1.225
) -> float:
    """Battery power in steady flight: rotor power over the drive efficiency, plus avionics."""
    rotor = rotor_power_w(profile, horizontal_m_s, vertical_m_s, rho_kg_m3)
    return rotor / profile.drive_efficiency + profile.avionics_w


def hover_power_w(profile: EnergyProfile, rho_kg_m3: float = 1.225) -> float:
    """Battery power in hover (W): ``W v_h / (FM eta) + avionics``.

    >>> round(hover_power_w(replace(ENERGY_PROFILES["quad"], mass_kg=2.0, rotor_diameter_m=0.25,
    ...     figure_of_merit=0.5, avionics_w=0.0)), 2)
    313.09
    """
    return electrical_power_w(profile, 0.0, 0.0, rho_kg_m3)


def hover_time_s(profile: EnergyProfile, rho_kg_m3: float = 1.225) -> float:
    """Seconds of hover on the whole battery (the figure manufacturers publish)."""
    return profile.battery_wh * 3600.0 / hover_power_w(profile, rho_kg_m3)


def leg_speed_m_s(
    horizontal_m: float, vertical_m: float, cruise_m_s: float, climb_m_s: float, descent_m_s: float
) -> float:
    """Speed along a straight leg: the cruise speed horizontally unless the climb or descent
    limit binds.

    >>> leg_speed_m_s(100.0, 0.0, 10.0, 3.0, 1.5)
    10.0
    >>> leg_speed_m_s(0.0, 50.0, 10.0, 3.0, 1.5)
    3.0
    >>> round(leg_speed_m_s(100.0, 100.0, 10.0, 3.0, 1.5), 4)  # 45 degrees up: 3 m/s vertical
    4.2426
    """
    length = math.hypot(horizontal_m, vertical_m)
    if length == 0:
        return cruise_m_s
    limits = []
    if horizontal_m > 0:
        limits.append(cruise_m_s * length / horizontal_m)
    if vertical_m > 0:
        limits.append(climb_m_s * length / vertical_m)
    elif vertical_m < 0:
        limits.append(descent_m_s * length / -vertical_m)
    return min(limits)


def turn_angle_rad(a_m, b_m, c_m) -> float:
    """Angle between the legs a->b and b->c (0 straight on, pi back the way it came).

    >>> round(math.degrees(turn_angle_rad((0, 0, 0), (10, 0, 0), (10, 10, 0))), 6)
    90.0
    """
    u = np.asarray(b_m, float) - np.asarray(a_m, float)
    w = np.asarray(c_m, float) - np.asarray(b_m, float)
    nu, nw = float(np.linalg.norm(u)), float(np.linalg.norm(w))
    if nu == 0 or nw == 0:
        return 0.0
    cos = float(np.dot(u, w)) / (nu * nw)
    return math.acos(min(1.0, max(-1.0, cos)))


def corner_speed_m_s(turn_rad: float, acceptance_radius_m: float, accel_m_s2: float) -> float:
    """Fastest speed through a waypoint where the path turns by ``turn_rad``.

    The arc tangent to both legs that passes ``acceptance_radius_m`` from the waypoint has
    radius ``R = r cos(theta/2) / (1 - cos(theta/2))``; ``sqrt(a R)`` keeps the centripetal
    acceleration within the autopilot's limit. A straight line is not limited (inf).

    >>> round(corner_speed_m_s(math.pi / 2, 2.0, 3.0), 3)
    3.806
    """
    c = math.cos(turn_rad / 2.0)
    if c >= 1.0 - 1e-12:
        return math.inf
    if c <= 0.0:
        return 0.0
    radius_m = acceptance_radius_m * c / (1.0 - c)
    return math.sqrt(accel_m_s2 * radius_m)


# --------------------------------------------------------------------------------- segments


@dataclass(frozen=True)
class Segment:
    """One straight piece of the flight, flown at the autopilot's speed.

    Attributes:
        kind: ``takeoff``, ``leg``, ``landing`` or ``return`` (the phase it counts in).
        start_m, end_m: ENU metres.
        speed_m_s: the cruise speed the autopilot holds (horizontal), m/s.
        hold_s: seconds hovered at ``end_m`` after arriving.
        stop: whether the vehicle comes to rest at ``end_m`` (a hold, the end, a phase change).
        landing_ground_z_m: for ``landing``: the ground's z (for the slow final descent).
    """

    kind: str
    start_m: tuple[float, float, float]
    end_m: tuple[float, float, float]
    speed_m_s: float
    hold_s: float = 0.0
    stop: bool = False
    landing_ground_z_m: float | None = None


@dataclass(frozen=True)
class FlightEstimate:
    """A mission's flight time and energy.

    Attributes:
        flight_time_s: from the start of the takeoff to the end of the mission.
        energy_wh: battery energy used.
        profile: the vehicle the estimate is for (after the scenario's overrides).
        hover_power_w: battery power hovering at home.
        cruise_speed_m_s: the mission's (first) cruise speed.
        cruise_power_w: battery power in level flight at that speed.
        phases: ``takeoff``, ``legs``, ``holds``, ``landing``, ``return``, each
            ``{"time_s", "energy_wh"}``.
        speed_change_time_s: time lost slowing for corners and stops, included in the legs.
        notes: what the estimate leaves out for this mission, in words.
    """

    flight_time_s: float
    energy_wh: float
    profile: EnergyProfile
    hover_power_w: float
    cruise_speed_m_s: float
    cruise_power_w: float
    phases: dict[str, dict[str, float]]
    speed_change_time_s: float
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def battery_wh(self) -> float:
        return self.profile.battery_wh

    @property
    def usable_wh(self) -> float:
        return self.profile.usable_wh

    @property
    def battery_fraction(self) -> float:
        """Energy used over the battery's whole capacity."""
        return self.energy_wh / self.profile.battery_wh

    @property
    def within_battery(self) -> bool:
        """Whether the mission leaves the reserve untouched."""
        return self.energy_wh <= self.usable_wh

    @property
    def hover_time_left_s(self) -> float:
        """Seconds the vehicle could still hover at home on what is left above the reserve."""
        return max(0.0, (self.usable_wh - self.energy_wh) * 3600.0 / self.hover_power_w)

    def as_json(self) -> dict:
        return {
            "flight_time_s": round(self.flight_time_s, 1),
            "energy_wh": round(self.energy_wh, 2),
            "battery_fraction": round(self.battery_fraction, 4),
            "battery_wh": self.battery_wh,
            "reserve": self.profile.reserve,
            "usable_wh": round(self.usable_wh, 2),
            "within_battery": self.within_battery,
            "hover_power_w": round(self.hover_power_w, 1),
            "cruise_speed_m_s": self.cruise_speed_m_s,
            "cruise_power_w": round(self.cruise_power_w, 1),
            "hover_time_left_s": round(self.hover_time_left_s, 1),
            "speed_change_time_s": round(self.speed_change_time_s, 1),
            "phases": {
                name: {k: round(v, 2 if k == "energy_wh" else 1) for k, v in phase.items()}
                for name, phase in self.phases.items()
            },
            "vehicle": self.profile.as_json(),
            "notes": list(self.notes),
        }


def _trapezoid(length_m, v_max, v_in, v_out, accel):
    """Times and mean speeds of the accelerate / cruise / decelerate parts of a leg whose end
    speeds are reachable (``|v_out^2 - v_in^2| <= 2 a L``).

    Returns ((t_acc, v_acc_mean, v_peak), (t_cruise, v_peak), (t_dec, v_dec_mean)).
    """
    v_in, v_out = min(v_in, v_max), min(v_out, v_max)
    d_acc = (v_max**2 - v_in**2) / (2 * accel)
    d_dec = (v_max**2 - v_out**2) / (2 * accel)
    if d_acc + d_dec > length_m:
        # No room to reach v_max: the two ramps meet at the peak.
        v_peak = math.sqrt(max((2 * accel * length_m + v_in**2 + v_out**2) / 2, v_in**2, v_out**2))
        d_acc = (v_peak**2 - v_in**2) / (2 * accel)
        d_dec = max(length_m - d_acc, 0.0)
    else:
        v_peak = v_max
    d_cruise = max(length_m - d_acc - d_dec, 0.0)
    t_acc = (v_peak - v_in) / accel
    t_dec = (v_peak - v_out) / accel
    t_cruise = d_cruise / v_peak if v_peak > 0 else 0.0
    return (t_acc, (v_peak + v_in) / 2, v_peak), (t_cruise, v_peak), (t_dec, (v_peak + v_out) / 2)


def estimate_segments(
    segments: Sequence[Segment],
    profile: EnergyProfile,
    speeds: AutopilotSpeeds,
    *,
    acceptance_radius_m: float,
    home_alt_amsl_m: float = 0.0,
    cruise_speed_m_s: float | None = None,
    notes: Sequence[str] = (),
) -> FlightEstimate:
    """Time and energy of a sequence of straight segments (arrays in, numbers out).

    Args:
        segments: the flight, in order (see :class:`Segment`).
        profile: the vehicle.
        speeds: the autopilot's vertical speeds and accelerations.
        acceptance_radius_m: the waypoints' acceptance radius (for the corner speed).
        home_alt_amsl_m: the AMSL altitude of z = 0 (for the air density).
        cruise_speed_m_s: the speed for :attr:`FlightEstimate.cruise_power_w`; default the
            first segment's.
        notes: passed through to the result.

    Returns:
        A :class:`FlightEstimate`.
    """
    phases = {k: {"time_s": 0.0, "energy_wh": 0.0} for k in ("takeoff", "legs", "holds")}
    phases |= {k: {"time_s": 0.0, "energy_wh": 0.0} for k in ("landing", "return")}
    lost_s = 0.0
    segs = [s for s in segments if math.dist(s.start_m, s.end_m) > 1e-9 or s.hold_s > 0]
    # Entry / exit speeds: rest at the start, at every stop, and between different kinds.
    along = []
    for s in segs:
        d = np.subtract(s.end_m, s.start_m)
        horiz, vert = float(math.hypot(d[0], d[1])), float(d[2])
        if s.kind == "takeoff":
            v = speeds.takeoff_m_s
        elif s.kind == "landing":
            v = speeds.descent_m_s
        else:
            v = leg_speed_m_s(horiz, vert, s.speed_m_s, speeds.climb_m_s, speeds.descent_m_s)
        along.append((horiz, vert, v))
    boundary = [0.0] * (len(segs) + 1)
    for k in range(1, len(segs)):
        prev, nxt = segs[k - 1], segs[k]
        if prev.stop or prev.hold_s > 0 or prev.kind != nxt.kind or nxt.kind != "leg":
            boundary[k] = 0.0
            continue
        theta = turn_angle_rad(prev.start_m, prev.end_m, nxt.end_m)
        accel = speeds.horizontal_accel_m_s2
        boundary[k] = min(
            along[k - 1][2], along[k][2], corner_speed_m_s(theta, acceptance_radius_m, accel)
        )
    accels = []
    for horiz, vert, _v in along:
        length = math.hypot(horiz, vert)
        if length == 0:
            accels.append(speeds.horizontal_accel_m_s2)
        elif horiz > 0 and vert != 0:
            accels.append(
                min(
                    speeds.horizontal_accel_m_s2 * length / horiz,
                    speeds.vertical_accel_m_s2 * length / abs(vert),
                )
            )
        elif horiz > 0:
            accels.append(speeds.horizontal_accel_m_s2)
        else:
            accels.append(speeds.vertical_accel_m_s2)
    # A short leg may not leave room to reach its neighbours' speeds: forward and backward
    # passes keep every boundary speed reachable at the legs' accelerations.
    for k, (horiz, vert, _v) in enumerate(along):
        reach = math.sqrt(boundary[k] ** 2 + 2 * accels[k] * math.hypot(horiz, vert))
        boundary[k + 1] = min(boundary[k + 1], reach)
    for k in range(len(along) - 1, -1, -1):
        horiz, vert, _v = along[k]
        reach = math.sqrt(boundary[k + 1] ** 2 + 2 * accels[k] * math.hypot(horiz, vert))
        boundary[k] = min(boundary[k], reach)
    for k, s in enumerate(segs):
        horiz, vert, v = along[k]
        length = math.hypot(horiz, vert)
        mid_z = (s.start_m[2] + s.end_m[2]) / 2.0
        rho = air_density_kg_m3(home_alt_amsl_m + mid_z)
        c, sn = (horiz / length, vert / length) if length > 0 else (0.0, 0.0)
        if length > 0:
            accel = accels[k]
            if s.kind == "landing":
                t, e = _landing(s, profile, speeds, rho, accel)
            else:
                (ta, va, vp), (tc, vc), (td, vd) = _trapezoid(
                    length, v, boundary[k], boundary[k + 1], accel
                )
                t = ta + tc + td
                e_j = (
                    electrical_power_w(profile, va * c, va * sn, rho) * ta
                    + electrical_power_w(profile, vc * c, vc * sn, rho) * tc
                    + electrical_power_w(profile, vd * c, vd * sn, rho) * td
                    # kinetic energy gained, paid over the drive; braking gives none back
                    + 0.5
                    * profile.mass_kg
                    * max(vp**2 - boundary[k] ** 2, 0.0)
                    / profile.drive_efficiency
                )
                e = e_j / 3600.0
                lost_s += t - length / v
            phase = phases["legs" if s.kind == "leg" else s.kind]
            phase["time_s"] += t
            phase["energy_wh"] += e
        if s.hold_s > 0:
            rho_end = air_density_kg_m3(home_alt_amsl_m + s.end_m[2])
            phases["holds"]["time_s"] += s.hold_s
            phases["holds"]["energy_wh"] += hover_power_w(profile, rho_end) * s.hold_s / 3600.0
    cruise = (
        cruise_speed_m_s if cruise_speed_m_s is not None else (segs[0].speed_m_s if segs else 0)
    )
    rho_home = air_density_kg_m3(home_alt_amsl_m)
    return FlightEstimate(
        flight_time_s=sum(p["time_s"] for p in phases.values()),
        energy_wh=sum(p["energy_wh"] for p in phases.values()),
        profile=profile,
        hover_power_w=hover_power_w(profile, rho_home),
        cruise_speed_m_s=float(cruise),
        cruise_power_w=electrical_power_w(profile, cruise, 0.0, rho_home),
        phases=phases,
        speed_change_time_s=lost_s,
        notes=tuple(notes),
    )


def _landing(s: Segment, profile, speeds: AutopilotSpeeds, rho, accel) -> tuple[float, float]:
    """A vertical descent: ``descent_m_s`` high up, ramping to ``land_m_s`` near the ground."""
    ground = s.landing_ground_z_m if s.landing_ground_z_m is not None else s.end_m[2]
    top_h = s.start_m[2] - ground
    bottom_h = max(s.end_m[2] - ground, 0.0)
    hi_v, lo_v = speeds.descent_m_s, speeds.land_m_s
    t_j = []  # (time, descent rate) pieces

    def piece(h_from, h_to, v_from, v_to):
        dh = h_from - h_to
        if dh <= 0:
            return
        if abs(v_from - v_to) < 1e-12:
            t_j.append((dh / v_from, v_from))
        else:  # speed linear in height: t = dh ln(v1/v2) / (v1 - v2)
            t = dh * math.log(v_from / v_to) / (v_from - v_to)
            t_j.append((t, dh / t))

    top, bot = speeds.land_slow_top_m, speeds.land_slow_bottom_m

    def rate_at(h):
        if h >= top:
            return hi_v
        if h <= bot:
            return lo_v
        return lo_v + (hi_v - lo_v) * (h - bot) / (top - bot)

    marks = sorted(
        {top_h, bottom_h, *(m for m in (top, bot) if bottom_h < m < top_h)}, reverse=True
    )
    for h_from, h_to in zip(marks, marks[1:], strict=False):
        # The marks include the zone edges, so each piece lies in one zone.
        mid = (h_from + h_to) / 2.0
        if mid >= top:
            piece(h_from, h_to, hi_v, hi_v)
        elif mid <= bot:
            piece(h_from, h_to, lo_v, lo_v)
        else:
            piece(h_from, h_to, rate_at(h_from), rate_at(h_to))
    t = sum(x for x, _ in t_j) + hi_v / accel  # plus the time to start sinking
    e_j = sum(electrical_power_w(profile, 0.0, -v, rho) * dt for dt, v in t_j)
    e_j += hover_power_w(profile, rho) * hi_v / accel
    return t, e_j / 3600.0


# --------------------------------------------------------------------------------- missions


def energy_profile_for(scenario: Scenario) -> EnergyProfile:
    """The scenario's frame profile with its ``vehicle.mass_kg``/``battery_wh``/``reserve``."""
    v = scenario.vehicle
    return ENERGY_PROFILES[v.frame].with_overrides(
        mass_kg=getattr(v, "mass_kg", None),
        battery_wh=getattr(v, "battery_wh", None),
        reserve=getattr(v, "reserve", None),
    )


def _xyz(p) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def mission_segments(scenario: Scenario, mission: Mission) -> tuple[list[Segment], list[str]]:
    """The flight a mission describes, as :class:`Segment` s in the scenario's ENU frame.

    Reads the items as the autopilot flies them: TAKEOFF climbs above the current position,
    waypoints are straight legs (param1 is the hold), DO_CHANGE_SPEED changes the cruise speed
    (until then the autopilot's default mission speed), LAND flies to its position and descends
    to the ground, RETURN_TO_LAUNCH climbs to the return altitude, flies home and lands.

    Returns:
        (segments, notes): notes say what the segments leave out.
    """
    from pymavlink.dialects.v20 import common as mavlink

    from mavplan.pipeline.route import landing_surface_z_m, local_frame
    from mavplan.pipeline.rtl import rtl_path_m

    frame = local_frame(scenario)
    # Relative altitudes are heights above the home, which is the start (docs/scenario-format.md).
    home_alt = scenario.origin.alt_amsl_m + float(scenario.start.position_m[2])
    dialect = dialect_for(scenario.vehicle.autopilot)
    speed = dialect.default_mission_speed_m_s
    items = list(mission.items)
    glob = [i for i, it in enumerate(items) if it.is_global]
    enu = {}
    if glob:
        lat = np.array([items[i].lat_deg for i in glob])
        lon = np.array([items[i].lon_deg for i in glob])
        alt = np.array(
            [
                items[i].alt_m
                if items[i].frame == mavlink.MAV_FRAME_GLOBAL
                else home_alt + items[i].alt_m
                for i in glob
            ]
        )
        pts = np.asarray(frame.to_enu(lat, lon, alt), dtype=float).reshape(-1, 3)
        enu = {i: _xyz(p) for i, p in zip(glob, pts, strict=True)}
    start = _xyz(scenario.start.position_m)
    home_z = start[2]
    final_ground_z = landing_surface_z_m(scenario)
    cur = start
    segs: list[Segment] = []
    notes: list[str] = []

    def fly(kind, to, hold=0.0, stop=False):
        nonlocal cur
        segs.append(Segment(kind, cur, to, speed, hold, stop))
        cur = to

    def land(ground_z):
        nonlocal cur
        to = (cur[0], cur[1], ground_z)
        segs.append(Segment("landing", cur, to, speed, 0.0, True, ground_z))
        cur = to

    for i, it in enumerate(items):
        cmd = it.command
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            # A climb or descent speed on an autopilot that takes them leaves the horizontal
            # speed alone (the builder writes the default rates the estimate uses); PX4 reads
            # param2 as the cruise speed whatever param1 says (Dialect.speed_change).
            change = dialect.speed_change(it.params)
            if change is not None and change[0] == "horizontal":
                speed = change[1]
            continue
        if cmd == mavlink.MAV_CMD_DO_GRIPPER and dialect.payload_wait_s > 0:
            # PX4 holds at the previous waypoint until the payload ack or MIS_PD_TO, and
            # nothing acks at v1.15: every DO_GRIPPER costs the whole wait.
            fly("leg", cur, hold=dialect.payload_wait_s)
            continue
        if cmd == mavlink.MAV_CMD_NAV_DELAY:
            fly("leg", cur, hold=max(float(it.params[0]), 0.0))
            continue
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            top = enu.get(i, cur)
            fly("takeoff", (cur[0], cur[1], max(cur[2], top[2])), stop=True)
        elif cmd in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT):
            hold = float(it.params[0]) if it.params[0] == it.params[0] else 0.0
            fly("leg", enu.get(i, cur), hold=max(hold, 0.0))
        elif cmd == mavlink.MAV_CMD_NAV_LOITER_TIME:
            fly("leg", enu.get(i, cur), hold=max(float(it.params[0]), 0.0))
        elif cmd in (mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS):
            fly("leg", enu.get(i, cur), stop=True)
            if cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                notes.append(
                    "the estimate stops on arrival at the loiter point: loitering there is extra "
                    "(about the hover power)"
                )
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            p = enu.get(i, cur)
            if math.hypot(p[0] - cur[0], p[1] - cur[1]) > 0.5:
                fly("leg", (p[0], p[1], cur[2]), stop=True)
            last_land = all(
                items[j].command != mavlink.MAV_CMD_NAV_TAKEOFF for j in range(i + 1, len(items))
            )
            land(final_ground_z if last_land else max(0.0, scenario.bounds.min_m[2]))
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            # The autopilot's own return home (mavplan.dialects.returns: the one model of
            # end: rtl, the failsafe check and this): climb, straight line, land.
            _, top, above, _ = (_xyz(p) for p in rtl_path_m(scenario, cur))
            rtl_z = top[2]
            if cur[2] < rtl_z:
                segs.append(Segment("return", cur, top, speed, stop=True))
                cur = top
            segs.append(Segment("return", cur, above, speed, stop=True))
            cur = above
            segs.append(Segment("landing", cur, start, speed, 0.0, True, home_z))
            cur = start
            notes.append(
                "the estimate counts the return to launch as a straight line home at "
                f"{rtl_z - home_z:g} m above home (or higher, if the vehicle already is)"
            )
            if getattr(scenario, "rally_m", ()):
                notes.append(
                    "the autopilot may return to a rally point nearer than home instead (and "
                    "land there); the estimate counts the return home only"
                )
    if segs:
        segs[-1] = replace(segs[-1], stop=True)
    return segs, notes


def estimate_mission(scenario: Scenario, mission: Mission) -> FlightEstimate:
    """Flight time and energy of a built mission for the scenario's vehicle.

    Args:
        scenario: gives the frame (with its overrides), the autopilot, the start and the
            ground, the origin's altitude and the acceptance radius.
        mission: the items, as written.

    Returns:
        A :class:`FlightEstimate`.
    """
    segments, notes = mission_segments(scenario, mission)
    profile = energy_profile_for(scenario)
    speeds = flight_defaults(scenario.vehicle.autopilot)
    legs = [s for s in segments if s.kind == "leg"]
    return estimate_segments(
        segments,
        profile,
        speeds,
        acceptance_radius_m=scenario.mission.acceptance_radius_m,
        home_alt_amsl_m=scenario.origin.alt_amsl_m,
        cruise_speed_m_s=legs[0].speed_m_s if legs else None,
        notes=notes,
    )


def require_within_battery(estimate: FlightEstimate, source: str) -> None:
    """Refuse a mission that needs more than the usable battery (exit status 3).

    Raises:
        PlanningError: naming both numbers: the energy needed and the usable energy.
    """
    if estimate.within_battery:
        return
    p = estimate.profile
    raise PlanningError(
        f"{source}: the mission needs {estimate.energy_wh:.1f} Wh "
        f"({estimate.battery_fraction:.0%} of the {p.battery_wh:g} Wh battery) but only "
        f"{estimate.usable_wh:.1f} Wh is usable (reserve {p.reserve:.0%}); the flight takes "
        f"{format_duration(estimate.flight_time_s)}. Nothing written or uploaded: shorten the "
        "mission, or set vehicle.battery_wh / vehicle.mass_kg / vehicle.reserve to the real "
        "vehicle's",
        reason="battery",
        needed_wh=float(estimate.energy_wh),
        usable_wh=float(estimate.usable_wh),
    )


def format_duration(seconds: float) -> str:
    """``754.2`` -> ``"12 min 34 s"``; under a minute, ``"42 s"``.

    >>> format_duration(754.2), format_duration(42.4), format_duration(3725)
    ('12 min 34 s', '42 s', '1 h 02 min')
    """
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


#: The failsafe return's energy is estimated at this many points of the route at most (evenly spread,
#: then interpolated): it changes slowly along a route, and each estimate costs a few tenths
#: of a millisecond.
ENERGY_SAMPLES = 16


def point_of_no_return_m(scenario: Scenario, mission: Mission, report: Any) -> float | None:
    """Where along the route (metres, from the start on the ground) the usable battery no
    longer brings the vehicle back to its failsafe destination; None when it always does
    (contract section 11). The energy used from the start to each checked point (this
    model's segments of the mission, each from and to rest: a little high) plus the energy of
    the failsafe return from there (``report.paths_m``: climb, straight line, descent and
    landing, at the autopilot's return speed) against the usable battery."""
    segments, _ = mission_segments(scenario, mission)
    profile = energy_profile_for(scenario)
    speeds = flight_defaults(scenario.vehicle.autopilot)
    speed = dialect_for(scenario.vehicle.autopilot).default_mission_speed_m_s
    est_segment = Segment

    def wh(segs) -> float:
        return estimate_segments(
            segs, profile, speeds, acceptance_radius_m=scenario.mission.acceptance_radius_m,
            home_alt_amsl_m=scenario.origin.alt_amsl_m,
        ).energy_wh

    lengths, used = [0.0], [0.0]
    for s in segments:
        if s.kind == "return":
            break
        lengths.append(lengths[-1] + math.dist(s.start_m, s.end_m))
        used.append(used[-1] + wh([s]))

    along_m, paths_m = report.along_m, report.paths_m
    n = len(along_m)
    picks = np.unique(np.linspace(0, n - 1, min(n, ENERGY_SAMPLES)).round().astype(int))
    back = []
    for k in picks:
        p = [(float(q[0]), float(q[1]), float(q[2])) for q in paths_m[k]]
        back.append(wh([
            est_segment("return", p[0], p[1], speed, stop=True),
            est_segment("return", p[1], p[2], speed, stop=True),
            est_segment("landing", p[2], p[4], speed, 0.0, True, p[4][2]),
        ]))
    return_wh = np.interp(along_m, along_m[picks], back)
    used_wh = np.interp(along_m, lengths, used)
    over = np.flatnonzero(used_wh + return_wh > profile.usable_wh)
    return float(along_m[over[0]]) if len(over) else None


def with_point_of_no_return(scenario: Scenario, planned: Any) -> Any:
    """``planned`` (a :class:`mavplan.pipeline.PlannedMission`) with its failsafe report's
    point of no return (:func:`point_of_no_return_m`).

    Raises:
        PlanningError: ``mission.failsafe: refuse`` and the route passes its point of no
            return (exit 3).
    """
    import dataclasses  # noqa: PLC0415

    report = planned.failsafe
    if report is None:
        return planned
    pnr = point_of_no_return_m(scenario, planned.mission, report)
    report = dataclasses.replace(report, point_of_no_return_m=pnr)
    if pnr is not None and report.mode == "refuse":
        raise PlanningError(
            f"{scenario.source}: mission.failsafe: refuse: {report.summary_line()}. Nothing "
            "written: shorten the route, or set vehicle.battery_wh / vehicle.reserve to the "
            "real vehicle's, or set mission.failsafe: warn"
        )
    return dataclasses.replace(planned, failsafe=report)
