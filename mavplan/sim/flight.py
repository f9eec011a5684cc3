"""The simulated vehicle's flight: arm, modes, and a stored mission flown item by item.

:class:`FlightModel` is pure and clock-injected: it is told the time (:meth:`FlightModel.step`,
seconds of vehicle time) and answers what a ground station would see (:attr:`position_m`,
:attr:`armed`, :attr:`mode`, :attr:`current_seq`, :meth:`servo_outputs`) and the events it
raised (:meth:`FlightModel.drain_events`: texts, items reached, current item changes). The
vehicle loop (:class:`~mavplan.sim.vehicle.SimVehicle`) turns those into MAVLink.

The kinematics are plain: straight 3D legs at the mission speed (``DO_CHANGE_SPEED``, else the
autopilot's cruise parameter), climbs and descents at the autopilot's rates, a waypoint reached
within the acceptance radius (the vehicle keeps converging on it during a hold), yaw turned at
the autopilot's yaw rate. No wind, no acceleration limits, no ground but home's and the landing
item's own altitude (a roof landing touches down at the NAV_LAND altitude mavplan writes).

What differs between autopilots is the dialect's :class:`~mavplan.dialects.flight.FlightRules`
(when DO commands run, what a touchdown mid-mission does, the gripper, the fences the autopilot
enforces itself, the modes and texts); every value comes from the parameter store, read through
``param`` (a callable: name -> value, or None when the vehicle has no such parameter).
Parameters that take effect only after a reboot are read through ``boot_param`` (the values at
the last boot).

Positions are metres north, east and up from home (flat earth, the same sphere both ways, so a
mission's lat/lon and the reported GLOBAL_POSITION_INT agree to the millimetre over a few km).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects.flight import FlightRules, ParamRef
from mavplan.mission.items import HomePosition, MissionItem

__all__ = ["EARTH_RADIUS_M", "FlightEvent", "FlightModel", "ReturnLeg", "return_legs"]

M = mavlink
EARTH_RADIUS_M = 6378137.0
#: The model's internal time step, seconds of vehicle time.
STEP_S = 0.05
#: Vertical acceptance, metres (PX4 NAV_MC_ALT_RAD 0.8; ArduCopter's S-curve ends on the point).
ALT_ACCEPT_M = 0.3

ParamReader = Callable[[str], "float | None"]

_NAV_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TURNS,
        M.MAV_CMD_NAV_SPLINE_WAYPOINT,
        M.MAV_CMD_NAV_DELAY,
    }
)
#: Turns sharper than this at a pass-through waypoint are flown as a stop (degrees).
_SHARP_TURN_DEG = 30.0
_POSITION_COMMANDS = _NAV_COMMANDS - {M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_DELAY}


@dataclass(frozen=True)
class FlightEvent:
    """Something a ground station is told.

    Attributes:
        kind: ``text`` (STATUSTEXT), ``reached`` (MISSION_ITEM_REACHED), ``current``
            (MISSION_CURRENT changed), ``armed``, ``mode``, ``servo`` (an output changed).
        seq: the item (``reached``, ``current``).
        text: the STATUSTEXT.
        severity: its MAV_SEVERITY.
        time_s: when (vehicle time).
    """

    kind: str
    time_s: float
    seq: int = -1
    text: str = ""
    severity: int = M.MAV_SEVERITY_INFO


@dataclass(frozen=True)
class ReturnLeg:
    """One stretch of a return: fly to (north, east, up) m from home, then hold ``hold_s``;
    ``land`` ends it with a landing there."""

    north_m: float
    east_m: float
    up_m: float
    hold_s: float = 0.0
    land: bool = False


def return_legs(
    rules: FlightRules,
    param: ParamReader,
    position_m: tuple[float, float, float],
    *,
    model=None,
    rally_m: Sequence[tuple[float, float, float]] = (),
) -> list[ReturnLeg]:
    """The return to launch from ``position_m``: the one place the simulated return is decided.

    With the dialect's return model (``mavplan.dialects.returns``, ``model``): its destination
    (home or one of ``rally_m``, each (north, east, item altitude above home) m), altitude,
    path and descent, with the vehicle's parameters; the loiter before landing is the rules'
    ``rtl_loiter``. Without one: climb to ``max(rtl_altitude, current)``, straight home, land.
    """
    north, east, up = position_m
    hold = max(0.0, _si(param, rules.rtl_loiter))
    if model is not None:
        from mavplan.dialects.returns import ReturnTarget

        params = dict(model.defaults)
        for name in params:
            value = param(name)
            if value is not None:
                params[name] = float(value)
        home = ReturnTarget((0.0, 0.0), 0.0, 0.0)
        rally = [ReturnTarget((e, n), alt, 0.0) for n, e, alt in rally_m]
        points, _ = model.path_m((east, north, up), home, rally, 0.0, params)
        (_, _, _), top, above, low, down = (tuple(float(v) for v in p) for p in points)
        return [
            ReturnLeg(top[1], top[0], top[2]),
            ReturnLeg(above[1], above[0], above[2]),
            ReturnLeg(low[1], low[0], low[2], hold_s=hold),
            ReturnLeg(down[1], down[0], down[2], land=True),
        ]
    rtl_up = max(_si(param, rules.rtl_altitude), up)
    return [
        ReturnLeg(north, east, rtl_up),
        ReturnLeg(0.0, 0.0, rtl_up, hold_s=hold),
        ReturnLeg(0.0, 0.0, 0.0, land=True),
    ]


def _si(param: ParamReader, ref: ParamRef) -> float:
    value = param(ref.name)
    return ref.fallback if value is None else float(value) * ref.scale


def _wrap_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


@dataclass
class _Target:
    """What the vehicle flies to now."""

    north_m: float
    east_m: float
    up_m: float
    kind: str = "waypoint"  # waypoint, takeoff, land, hold
    hold_s: float = 0.0
    accept_m: float = 2.0
    yaw_deg: float | None = None  # a heading to take at the point before it counts
    reached_s: float | None = None
    ground_m: float = 0.0  # where a landing touches down
    touched_s: float | None = None
    stop: bool = True  # the vehicle stops at the point (else it flies through)


class _Brake:
    """A jerk-limited stop from ``v0`` (deceleration at most ``a_max``): the speed falls as
    the autopilots' S-curves end a leg, symmetric in jerk (triangular, or trapezoidal once
    the deceleration reaches ``a_max``)."""

    @staticmethod
    def _shape(v0: float, a_max: float, jerk: float) -> tuple[float, float, float]:
        """(peak deceleration, ramp time, plateau time)."""
        if jerk <= 0:
            return a_max, 0.0, v0 / a_max
        if v0 < a_max * a_max / jerk:
            peak = math.sqrt(v0 * jerk)
            return peak, peak / jerk, 0.0
        return a_max, a_max / jerk, v0 / a_max - a_max / jerk

    @classmethod
    def distance_m(cls, v0: float, a_max: float, jerk: float) -> float:
        _, ramp_s, plateau_s = cls._shape(v0, a_max, jerk)
        return v0 * (2 * ramp_s + plateau_s) / 2.0  # symmetric: the mean speed is v0 / 2

    def __init__(self, key, v0: float, a_max: float, jerk: float, length0: float) -> None:
        self.key = key
        self.v0, self.jerk = v0, jerk
        self.peak, self.ramp_s, self.plateau_s = self._shape(v0, a_max, jerk)
        self.total_s = 2 * self.ramp_s + self.plateau_s
        self.total_m = max(self.distance_m(v0, a_max, jerk), 1e-6)
        self.length0 = length0
        self.t_s = 0.0
        self.speed_m_s = v0
        self.travelled_m = 0.0
        self.done = False

    def _speed_at(self, t: float) -> float:
        if t >= self.total_s:
            return 0.0
        if t < self.ramp_s:
            return self.v0 - self.jerk * t * t / 2
        if t < self.ramp_s + self.plateau_s:
            return self.v0 - self.peak * self.ramp_s / 2 - self.peak * (t - self.ramp_s)
        u = self.total_s - t
        return self.jerk * u * u / 2 if self.jerk > 0 else self.peak * u

    def advance(self, dt: float) -> None:
        before = self.speed_m_s
        self.t_s += dt
        self.speed_m_s = max(0.0, self._speed_at(self.t_s))
        self.travelled_m += (before + self.speed_m_s) / 2 * dt
        self.done = self.t_s >= self.total_s


@dataclass
class _DoQueue:
    """ArduPilot's DO command slot: the DO commands between two nav commands, one at a time."""

    seqs: list[int] = field(default_factory=list)
    running: int | None = None
    wait_until_s: float | None = None
    yaw_target_deg: float | None = None


class FlightModel:
    """One multirotor's flight (see the module docstring).

    Args:
        rules: the autopilot's flight rules (its dialect's ``flight_rules``).
        home: the vehicle's home (positions are relative to it).
        param: the parameter store: name -> value, None for a parameter it does not have.
        boot_param: the values at the last boot (reboot-only parameters); default ``param``.
        mission: called for the stored mission (seq order, as a download returns it).
        rally: called for the stored rally points (the return may go to one).
        return_model: the dialect's return model (``mavplan.dialects.returns``), or None for
            the simple climb, straight home, land of :func:`return_legs`.
        home_in_mission: seq 0 is home (ArduPilot): the mission starts at seq 1.
        now_s: the time it starts at.
    """

    def __init__(
        self,
        rules: FlightRules,
        home: HomePosition,
        param: ParamReader,
        *,
        mission: Callable[[], Sequence[MissionItem]] = lambda: (),
        rally: Callable[[], Sequence[MissionItem]] = lambda: (),
        return_model=None,
        boot_param: ParamReader | None = None,
        home_in_mission: bool = False,
        now_s: float = 0.0,
    ) -> None:
        self.rules = rules
        self.home = home
        self.param = param
        self.boot_param = boot_param or param
        self._mission_source = mission
        self._rally_source = rally
        self.return_model = return_model
        self.first_seq = 1 if home_in_mission else 0
        self.time_s = now_s
        self.armed = False
        self.mode = rules.idle_mode
        self.landed = True
        self.north_m = self.east_m = self.up_m = 0.0
        self.yaw_deg = 0.0
        self.ground_m = 0.0
        #: The current mission item (MISSION_CURRENT): ArduPilot's nav command (0 until a
        #: mission has started).
        self.current_seq = 0
        self.mission_active = False
        self.finished = False
        self._items: list[MissionItem] = []
        self._target: _Target | None = None
        self._speed_m_s: float | None = None  # DO_CHANGE_SPEED (None: the parameter)
        self._climb_m_s: float | None = None
        self._descent_m_s: float | None = None
        self._fixed_yaw_deg: float | None = None
        self._fixed_yaw_rate: float | None = None  # CONDITION_YAW param2, deg/s
        self._do = _DoQueue()
        self._wait_until_s: float | None = None  # PX4: an item that waits (DO_GRIPPER)
        self._return: list[ReturnLeg] = []
        self._returning = False
        self._landed_since_s: float | None = now_s
        self._final_land_s: float | None = None
        self._events: list[FlightEvent] = []
        self._servo_pwm: dict[int, int] = {}
        self._fence_breached = False
        self._pending_text: tuple[float, str] | None = None
        self.gripper_released = False
        self._boot_servos()

    # -- what a ground station sees ------------------------------------------------------------

    @property
    def position_m(self) -> tuple[float, float, float]:
        """(north, east, up) metres from home."""
        return self.north_m, self.east_m, self.up_m

    def lat_lon_e7(self) -> tuple[int, int]:
        """The position as GLOBAL_POSITION_INT's lat/lon (1e-7 degrees)."""
        lat0 = math.radians(self.home.lat_deg)
        lat = self.home.lat_deg + math.degrees(self.north_m / EARTH_RADIUS_M)
        lon = self.home.lon_deg + math.degrees(self.east_m / (EARTH_RADIUS_M * math.cos(lat0)))
        return int(round(lat * 1e7)), int(round(lon * 1e7))

    def heading_deg(self) -> float:
        return self.yaw_deg % 360.0

    def ground_speed_m_s(self) -> float:
        return self._last_speed

    def velocity_m_s(self) -> tuple[float, float, float]:
        """(north, east, up) m/s over the last step."""
        return self._velocity

    def servo_outputs(self) -> list[int]:
        """The first 16 outputs' PWM (0 where nothing drives an output), SERVO_OUTPUT_RAW."""
        return [self._servo_pwm.get(n, 0) for n in range(1, 17)]

    def drain_events(self) -> list[FlightEvent]:
        out, self._events = self._events, []
        return out

    # -- commands ------------------------------------------------------------------------------

    def arm(self) -> bool:
        """MAV_CMD_COMPONENT_ARM_DISARM 1: False when refused (already armed is accepted)."""
        if self.armed:
            return True
        if self.mode in ("rtl", "land"):
            return False
        self.armed = True
        self._landed_since_s = self.time_s
        self._text(self.rules.arm_text)
        self._emit("armed")
        if self.mission_active and not self.rules.start_needs_armed:
            self._begin_mission()
        return True

    def disarm(self, *, reason: str | None = None) -> bool:
        """Disarm (refused in the air: a real vehicle needs a force flag)."""
        if not self.armed:
            return True
        if not self.landed:
            return False
        self._disarm()
        return True

    def set_mode(self, name: str) -> bool:
        """Switch to a mode the rules have (``auto`` on the ground needs a takeoff first)."""
        if name not in self.rules.modes:
            return False
        if name == self.mode:
            return True
        if name == "auto":
            return self.start_mission(via_mode=True)
        self._leave_mission()
        self._set_mode(name)
        if name == "rtl":
            self._start_return()
        elif name == "land":
            self._returning = True
            self._return = [ReturnLeg(self.north_m, self.east_m, 0.0, land=True)]
            self._next_return_leg()
        elif name in ("guided", "loiter", "manual"):
            self._target = _Target(self.north_m, self.east_m, self.up_m, kind="hold", hold_s=math.inf)
        return True

    def start_mission(self, *, via_mode: bool = False) -> bool:
        """MAV_CMD_MISSION_START (or a switch to the mission mode): False when refused."""
        self._items = list(self._mission_source())
        if len(self._items) <= self.first_seq:
            return False
        if self.rules.takeoff_only_first and not self._feasible():
            self._text(self.rules.takeoff_only_first, M.MAV_SEVERITY_CRITICAL)
            return False
        if self.rules.start_needs_armed and not via_mode and not self.armed:
            return False
        self._set_mode("auto")
        self.mission_active = True
        if self.armed and (not via_mode or not self.rules.start_needs_armed):
            self._begin_mission()
        return True

    def jump_to(self, seq: int) -> None:
        """MAV_CMD_DO_SET_MISSION_CURRENT: fly item ``seq`` next (at once when flying it)."""
        self.current_seq = seq
        if self.mission_active and self.armed and not self.landed and seq < len(self._items):
            self._do = _DoQueue()
            self._start_item(seq)

    def reboot(self) -> None:
        """The vehicle restarts: on the ground at home, disarmed, reboot-only values read."""
        self.armed = False
        self.mode = self.rules.idle_mode
        self.landed = True
        self.north_m = self.east_m = self.up_m = 0.0
        self.ground_m = 0.0
        self._leave_mission()
        self.current_seq = 0
        self.finished = False
        self._speed_m_s = self._climb_m_s = self._descent_m_s = None
        self._target = None
        self._boot_servos()

    # -- time ----------------------------------------------------------------------------------

    def step(self, now_s: float) -> None:
        """Fly until ``now_s`` (vehicle seconds) in steps of at most :data:`STEP_S`."""
        while self.time_s < now_s - 1e-9:
            dt = min(STEP_S, now_s - self.time_s)
            self.time_s += dt
            self._tick(dt)

    # -- internals -----------------------------------------------------------------------------

    _last_speed = 0.0
    _brake: _Brake | None = None  # the stop being flown, if braking
    _line_speed = 0.0  # m/s along the current line
    _line_accel = 0.0  # m/s^2 along it
    _velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _emit(self, kind: str, **kw) -> None:
        self._events.append(FlightEvent(kind, self.time_s, **kw))

    def _text(self, text: str | None, severity: int = M.MAV_SEVERITY_INFO) -> None:
        if text:
            self._emit("text", text=text, severity=severity)

    def _set_mode(self, name: str) -> None:
        if name != self.mode:
            self.mode = name
            self._emit("mode")

    def _set_current(self, seq: int) -> None:
        if seq != self.current_seq:
            self.current_seq = seq
            self._emit("current", seq=seq)

    def _si(self, ref: ParamRef) -> float:
        return _si(self.param, ref)

    def _boot_servos(self) -> None:
        """Outputs at boot: the gripper's at neutral when it was enabled at boot."""
        self._servo_pwm = {}
        self.gripper_released = False
        channel = self._gripper_channel()
        if channel is not None and self._gripper_enabled():
            neutral = self.rules.gripper.neutral_pwm
            if neutral is not None:
                self._servo_pwm[channel] = int(_si(self.boot_param, neutral))

    def _gripper_enabled(self) -> bool:
        g = self.rules.gripper
        if int(self.boot_param(g.enable) or 0) != 1:
            return False
        return g.type_param is None or int(self.boot_param(g.type_param) or 0) != 0

    def _gripper_channel(self) -> int | None:
        g = self.rules.gripper
        if g.output_function is None:
            return None
        for n, name in enumerate(self.rules.servo_function_names(), start=1):
            if int(self.param(name) or 0) == g.output_function:
                return n
        return None

    def _feasible(self) -> bool:
        """No NAV_TAKEOFF after a position item (PX4's feasibility check)."""
        seen_position = False
        for item in self._items[self.first_seq :]:
            if item.command == M.MAV_CMD_NAV_TAKEOFF and seen_position:
                return False
            if item.command in _POSITION_COMMANDS and item.command != M.MAV_CMD_NAV_TAKEOFF:
                seen_position = True
        return True

    def _begin_mission(self) -> None:
        """Armed and in the mission mode: start at the current item (ArduPilot resumes)."""
        self.finished = False
        seq = self.current_seq if self.current_seq >= self.first_seq else self.first_seq
        if seq >= len(self._items):
            seq = self.first_seq
        first = self._items[seq]
        missing = self.rules.missing_takeoff_text
        if self.landed and missing and first.command != M.MAV_CMD_NAV_TAKEOFF:
            self._text(missing, M.MAV_SEVERITY_CRITICAL)
            self.mission_active = False
            self._set_mode(self.rules.idle_mode)
            return
        self._do = _DoQueue()
        self._start_item(seq)

    def _leave_mission(self) -> None:
        self.mission_active = False
        self._do = _DoQueue()
        self._wait_until_s = None
        self._return = []
        self._returning = False

    # The mission, item by item.

    def _item_up_m(self, item: MissionItem) -> float:
        if item.frame == M.MAV_FRAME_GLOBAL:
            return item.alt_m - self.home.alt_amsl_m
        return item.alt_m

    def _item_ne_m(self, item: MissionItem) -> tuple[float, float]:
        if item.lat_e7 == 0 and item.lon_e7 == 0:
            return self.north_m, self.east_m
        lat0 = math.radians(self.home.lat_deg)
        north = math.radians(item.lat_deg - self.home.lat_deg) * EARTH_RADIUS_M
        east = math.radians(item.lon_deg - self.home.lon_deg) * EARTH_RADIUS_M * math.cos(lat0)
        return north, east

    def _start_item(self, seq: int) -> None:
        """Make ``seq`` the current item and start it (a nav command, or with PX4 any item)."""
        if seq >= len(self._items):
            self._mission_finished()
            return
        item = self._items[seq]
        if self.rules.do_commands_with_next_leg and item.command not in _NAV_COMMANDS:
            # ArduPilot never makes a DO command current: the nav commands after it run first.
            self._queue_dos_and_next_nav(seq - 1)
            return
        self._set_current(seq)
        self._command_text(seq, item)
        command = item.command
        accept = self._si(self.rules.acceptance_radius)
        if self.rules.item_acceptance_radius and item.params[1] > 0:
            accept = item.params[1]
        north, east = self._item_ne_m(item)
        if command == M.MAV_CMD_NAV_TAKEOFF:
            self.landed = False
            self._fence_breached = False
            # The takeoff altitude is above home; climbing from a roof it is at least 1 m up.
            up = max(self._item_up_m(item), self.up_m + 1.0)
            self._target = _Target(self.north_m, self.east_m, up, kind="takeoff")
        elif command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_SPLINE_WAYPOINT):
            yaw = None
            if self.rules.waypoint_yaw and math.isfinite(item.params[3]):
                yaw = item.params[3]
            self._target = _Target(
                north, east, self._item_up_m(item), hold_s=max(item.params[0], 0.0),
                accept_m=accept, yaw_deg=yaw, stop=self._stops_at(seq),
            )
            if self._do.yaw_target_deg is None:
                # wp_start: the yaw goes back to facing the next point, unless a
                # CONDITION_YAW runs (ModeAuto::verify_yaw keeps it fixed until reached).
                self._fixed_yaw_deg = None
        elif command == M.MAV_CMD_NAV_LOITER_TIME:
            self._target = _Target(
                north, east, self._item_up_m(item), hold_s=max(item.params[0], 0.0), accept_m=accept
            )
        elif command == M.MAV_CMD_NAV_LOITER_UNLIM:
            self._target = _Target(north, east, self._item_up_m(item), hold_s=math.inf)
        elif command == M.MAV_CMD_NAV_LAND:
            ground = self._item_up_m(item) if (item.lat_e7 or item.lon_e7) else self.ground_m
            self._target = _Target(north, east, self.up_m, kind="land", accept_m=accept)
            self._target.ground_m = ground
        elif command == M.MAV_CMD_NAV_DELAY:
            self._target = _Target(self.north_m, self.east_m, self.up_m, kind="hold",
                                   hold_s=max(item.params[0], 0.0), accept_m=math.inf)
        elif command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if not self.rules.do_commands_with_next_leg:
                self._set_mode("rtl")  # PX4's navigator switches to RTL mode
                self._emit("reached", seq=seq)
                self.mission_active = False
                self.finished = True
            self._target = None
            self._start_return()
        elif command == M.MAV_CMD_DO_CHANGE_SPEED:
            self._change_speed(item)
            self._item_done(seq)
        elif command == M.MAV_CMD_DO_GRIPPER:
            self._gripper(item)
            wait = self.rules.gripper.mission_wait
            if wait is not None:
                self._wait_until_s = self.time_s + self._si(wait)
                self._target = _Target(self.north_m, self.east_m, self.up_m, kind="hold",
                                       hold_s=math.inf)
            else:
                self._item_done(seq)
        else:
            self._item_done(seq)  # a command it does not fly: go on (mode_auto.cpp:803-806)

    def _stops_at(self, seq: int) -> bool:
        """Whether the vehicle stops at waypoint ``seq``: a hold, a heading to take, or no
        waypoint next to fly on to (AC_WPNav's fast waypoints; PX4 likewise)."""
        item = self._items[seq]
        if item.params[0] > 0 or (self.rules.waypoint_yaw and math.isfinite(item.params[3])):
            return True
        nxt = self._next_nav_after(seq)
        if nxt is None or self._items[nxt].command != M.MAV_CMD_NAV_WAYPOINT:
            return True
        if any(self._items[n].command not in _NAV_COMMANDS for n in range(seq + 1, nxt)):
            return True  # DO commands in between: it stops there (they run at the stop)
        a, b = self._item_ne_m(item), self._item_ne_m(self._items[nxt])
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1.0:
            return True
        # A sharp corner is flown slowly (the S-curve's corner speed); the model stops there.
        inbound = math.atan2(a[1] - self.east_m, a[0] - self.north_m)
        outbound = math.atan2(b[1] - a[1], b[0] - a[0])
        turn_deg = abs(_wrap_deg(math.degrees(outbound - inbound)))
        far = math.hypot(a[0] - self.north_m, a[1] - self.east_m) > 1.0
        return far and turn_deg > _SHARP_TURN_DEG

    def _command_text(self, seq: int, item: MissionItem) -> None:
        names = self.rules.command_texts
        if names is not None and item.command in names:
            self._text(f"Mission: {seq} {names[item.command]}")

    def _item_done(self, seq: int) -> None:
        """Item ``seq`` is complete: the next one (ArduPilot: its DO commands, next nav)."""
        item = self._items[seq]
        if item.command in _NAV_COMMANDS or not self.rules.do_commands_with_next_leg:
            self._emit("reached", seq=seq)
        if item.command == M.MAV_CMD_NAV_WAYPOINT and self.rules.waypoint_reached_text:
            self._text(self.rules.waypoint_reached_text.format(seq=seq))
        if self.rules.do_commands_with_next_leg:
            self._queue_dos_and_next_nav(seq)
        else:
            self._start_item(seq + 1)

    def _queue_dos_and_next_nav(self, after_seq: int) -> None:
        """AP_Mission::advance_current_nav_cmd: the DO commands met before the next nav
        command go to the DO slot, and the next nav command starts now."""
        seq = after_seq + 1
        dos: list[int] = []
        while seq < len(self._items) and self._items[seq].command not in _NAV_COMMANDS:
            dos.append(seq)
            seq += 1
        self._do = _DoQueue(seqs=dos)
        # advance_current_nav_cmd meets the first DO command first and starts it, then the
        # nav command; the DO slot takes the others one at a time after (the SITL's order:
        # "Mission: 2 ChangeSpeed", "Mission: 5 WP", "Mission: 3 ChangeSpeed", ...).
        self._run_dos(limit=1)
        if seq >= len(self._items):
            self._run_dos()
            self._mission_finished()
            return
        self._start_item(seq)
        self._run_dos()

    def _run_dos(self, limit: int | None = None) -> None:
        """Start DO commands until one must wait (CONDITION_YAW, CONDITION_DELAY), at most
        ``limit`` of them."""
        q = self._do
        started = 0
        while q.running is None and q.seqs and (limit is None or started < limit):
            started += 1
            seq = q.seqs.pop(0)
            item = self._items[seq]
            self._command_text(seq, item)
            command = item.command
            if command == M.MAV_CMD_DO_CHANGE_SPEED:
                self._change_speed(item)
            elif command == M.MAV_CMD_DO_GRIPPER:
                self._gripper(item)
            elif command == M.MAV_CMD_CONDITION_YAW:
                target = item.params[0]
                if item.params[3]:  # relative
                    direction = -1.0 if item.params[2] < 0 else 1.0
                    target = self.yaw_deg + direction * target
                self._fixed_yaw_deg = target % 360.0
                self._fixed_yaw_rate = item.params[1] if item.params[1] > 0 else None
                q.running, q.yaw_target_deg = seq, target % 360.0
            elif command == M.MAV_CMD_CONDITION_DELAY:
                q.running, q.wait_until_s = seq, self.time_s + max(item.params[0], 0.0)
            if (
                q.running is None
                and self.rules.reached_for_do_commands
                and command not in self.rules.mission_library_commands
            ):
                self._emit("reached", seq=seq)

    def _verify_do(self) -> None:
        if self._pending_text is not None and self.time_s >= self._pending_text[0]:
            self._text(self._pending_text[1])
            self._pending_text = None
        q = self._do
        if q.running is None:
            return
        if q.yaw_target_deg is not None:
            if abs(_wrap_deg(self.yaw_deg - q.yaw_target_deg)) > self.rules.yaw_error_deg:
                return
        elif q.wait_until_s is not None and self.time_s < q.wait_until_s:
            return
        if self.rules.reached_for_do_commands:
            self._emit("reached", seq=q.running)
        q.running, q.yaw_target_deg, q.wait_until_s = None, None, None
        self._run_dos()

    def _change_speed(self, item: MissionItem) -> None:
        """DO_CHANGE_SPEED: param1 the speed type, param2 the speed (-1: unchanged)."""
        if item.params[1] <= 0:
            return
        kind = self.rules.speed_types.get(int(item.params[0]))
        if kind == "horizontal":
            self._speed_m_s = item.params[1]
        elif kind == "climb":
            self._climb_m_s = item.params[1]
        elif kind == "descent":
            self._descent_m_s = item.params[1]

    def _gripper(self, item: MissionItem) -> None:
        release = item.params[1] == M.GRIPPER_ACTION_RELEASE
        texts = self.rules.gripper.texts
        if texts is not None:
            self._text(texts[0] if release else texts[1])
        if not self._gripper_enabled():
            return  # AP_Gripper::release returns at once; PX4: no module handles it
        self.gripper_released = release
        g = self.rules.gripper
        if g.load_texts is not None:
            going, done = g.load_texts[0 if release else 1]
            self._text(going)
            self._pending_text = (self.time_s + g.actuation_s, done)
        channel = self._gripper_channel()
        pwm_ref = self.rules.gripper.release_pwm if release else self.rules.gripper.grab_pwm
        if channel is not None and pwm_ref is not None:
            pwm = int(_si(self.boot_param, pwm_ref))
            if self._servo_pwm.get(channel) != pwm:
                self._servo_pwm[channel] = pwm
                self._emit("servo", seq=channel)

    def _mission_finished(self) -> None:
        self.finished = True
        self.mission_active = False
        if self.landed:
            self._text(self.rules.finished_landed_text)
        else:
            self._text(self.rules.finished_text)
            self._set_mode(self.rules.mission_end_mode)
            self._target = _Target(self.north_m, self.east_m, self.up_m, kind="hold", hold_s=math.inf)

    # The return.

    def _start_return(self) -> None:
        """A return from wherever the vehicle is: it brakes to its stopping point first and
        the return is planned from there (ArduCopter ``build_path``: "climb over the stopping
        point"; seen on the SITL: 22 m past the fence at 10 m/s)."""
        self._returning = True
        start = self.position_m
        vn, ve, _ = self._velocity
        speed = math.hypot(vn, ve)
        braking = []
        if speed > 0.5:
            reach_m = speed * speed / (2.0 * self._si(self.rules.accel))
            start = (self.north_m + vn / speed * reach_m, self.east_m + ve / speed * reach_m,
                     self.up_m)
            braking = [ReturnLeg(*start)]
        rally = []
        for item in self._rally_source():
            north, east = self._item_ne_m(item)
            rally.append((north, east, self._item_up_m(item)))
        self._return = braking + return_legs(
            self.rules, self.param, start, model=self.return_model, rally_m=rally
        )
        self._next_return_leg()

    def _next_return_leg(self) -> None:
        if not self._return:
            self._target = None
            return
        leg = self._return.pop(0)
        kind = "land" if leg.land else "waypoint"
        self._target = _Target(leg.north_m, leg.east_m, leg.up_m if not leg.land else self.up_m,
                               kind=kind, hold_s=leg.hold_s, accept_m=0.5)
        self._target.ground_m = 0.0 if leg.land else self.ground_m

    # One time step.

    def _speed(self) -> float:
        if self.mode == "rtl" and self.rules.rtl_speed is not None:
            rtl = self._si(self.rules.rtl_speed)
            if rtl > 0:
                return rtl
        if self._speed_m_s is not None and self.mode == "auto":
            return self._speed_m_s
        return self._si(self.rules.cruise_speed)

    def _climb_speed(self) -> float:
        if self._climb_m_s is not None and self.mode == "auto":
            return self._climb_m_s
        return self._si(self.rules.climb_speed)

    def _descent_speed(self) -> float:
        if self._descent_m_s is not None and self.mode == "auto":
            return self._descent_m_s
        return self._si(self.rules.descent_speed)

    def _tick(self, dt: float) -> None:
        self._last_speed = 0.0
        before = self.position_m
        if self.armed:
            self._fly(dt)
            self._check_fence()
            self._auto_disarm()
        self._verify_do()
        after = self.position_m
        self._velocity = (
            (after[0] - before[0]) / dt,
            (after[1] - before[1]) / dt,
            (after[2] - before[2]) / dt,
        )

    def _move_toward(self, north: float, east: float, up: float, dt: float, *,
                     vertical_m_s: float | None = None, stop: bool = True) -> float:
        """Move along the straight line to the point; returns the horizontal distance left.

        The speed along the line follows a jerk- and acceleration-limited profile (the
        autopilots' S-curves, ArduCopter ``AC_WPNav``/``SCurve``, PX4 ``MPC_JERK_AUTO``): it
        is limited so that neither the horizontal nor the vertical component exceeds its
        speed or acceleration, and (``stop``) it slows down to stop at the point.
        """
        dn, de, du = north - self.north_m, east - self.east_m, up - self.up_m
        horizontal = math.hypot(dn, de)
        length = math.sqrt(horizontal * horizontal + du * du)
        if length < 1e-6:
            self._line_speed = self._line_accel = 0.0
            return 0.0
        h_frac, v_frac = horizontal / length, abs(du) / length
        v_h = self._speed()
        v_v = vertical_m_s if vertical_m_s is not None else (
            self._climb_speed() if du > 0 else self._descent_speed()
        )
        a_h, a_v = self._si(self.rules.accel), self._si(self.rules.accel_z)
        v_max = min(v_h / h_frac if h_frac > 1e-9 else math.inf,
                    v_v / v_frac if v_frac > 1e-9 else math.inf)
        a_max = min(a_h / h_frac if h_frac > 1e-9 else math.inf,
                    a_v / v_frac if v_frac > 1e-9 else math.inf)
        jerk = self._si(self.rules.jerk)
        v_want = v_max
        key = (north, east, up)
        if self._brake is not None and (self._brake.key != key or not stop):
            self._brake = None
        if stop and self._brake is None and self._line_speed > 0.05:
            # Brake when the jerk-limited stop from this speed (after the acceleration is
            # brought to zero) needs the distance that is left.
            v = self._line_speed
            ahead = v * (max(self._line_accel, 0.0) / jerk + dt) if jerk > 0 else v * dt
            if length <= _Brake.distance_m(v, a_max, jerk) + ahead:
                self._brake = _Brake(key, v, a_max, jerk, length)
        if self._brake is not None:
            return self._brake_step(north, east, up, dt, horizontal)
        # Acceleration toward the wanted speed, its change limited by the jerk.
        a_want = max(-a_max, min(a_max, (v_want - self._line_speed) / max(dt, 0.25)))
        step = jerk * dt
        self._line_accel += max(-step, min(step, a_want - self._line_accel))
        speed = max(0.0, self._line_speed + self._line_accel * dt)
        if speed > v_max:
            speed, self._line_accel = v_max, 0.0
        if stop and speed < 0.05 and length < 0.5:
            speed = length / dt  # the last centimetres
        self._line_speed = speed
        travel = speed * dt
        if travel >= length:
            self.north_m, self.east_m, self.up_m = north, east, up
            self._last_speed = horizontal / dt
            if stop:
                self._line_speed = self._line_accel = 0.0
            return 0.0
        frac = travel / length
        self.north_m += dn * frac
        self.east_m += de * frac
        self.up_m += du * frac
        self._last_speed = horizontal * frac / dt
        if horizontal > 0.5 and self._fixed_yaw_deg is None:
            self._turn_toward(math.degrees(math.atan2(de, dn)), dt)
        return horizontal * (1 - frac)

    def _brake_step(self, north: float, east: float, up: float, dt: float,
                    horizontal: float) -> float:
        """One step of the planned stop: the vehicle stays on the braking profile, scaled so
        that it ends on the point."""
        b = self._brake
        assert b is not None
        b.advance(dt)
        remaining = b.length0 * (1.0 - min(b.travelled_m / b.total_m, 1.0))
        if b.done or remaining < 1e-3:
            self.north_m, self.east_m, self.up_m = north, east, up
            self._line_speed = self._line_accel = 0.0
            self._brake = None
            self._last_speed = 0.0
            return 0.0
        dn, de, du = north - self.north_m, east - self.east_m, up - self.up_m
        length = math.sqrt(dn * dn + de * de + du * du)
        frac = max(0.0, 1.0 - remaining / length) if length > 0 else 1.0
        self.north_m += dn * frac
        self.east_m += de * frac
        self.up_m += du * frac
        self._line_speed = b.speed_m_s * b.length0 / b.total_m
        self._line_accel = 0.0
        self._last_speed = horizontal * frac / dt
        return horizontal * (1.0 - frac)

    def _turn_toward(self, heading_deg: float, dt: float, rate_deg_s: float | None = None) -> None:
        rate = rate_deg_s if rate_deg_s is not None else self._si(self.rules.yaw_rate)
        error = _wrap_deg(heading_deg - self.yaw_deg)
        turn = max(-rate * dt, min(rate * dt, error))
        self.yaw_deg = (self.yaw_deg + turn) % 360.0

    def _fly(self, dt: float) -> None:
        if self._fixed_yaw_deg is not None:
            self._turn_toward(self._fixed_yaw_deg, dt, self._fixed_yaw_rate)
        t = self._target
        if t is None:
            return
        if t.kind == "takeoff":
            if t.reached_s is None:
                t.reached_s = self.time_s  # when the spool-up began
            if self.time_s - t.reached_s < self.rules.takeoff_delay_s:
                return
            self._move_toward(self.north_m, self.east_m, t.up_m, dt,
                              vertical_m_s=self._si(self.rules.takeoff_speed))
            if abs(self.up_m - t.up_m) <= ALT_ACCEPT_M:
                self._target_done()
            return
        if t.kind == "land":
            self._land_step(t, dt)
            return
        if t.kind == "hold" and not math.isfinite(t.hold_s):
            if not self.landed:
                self._move_toward(t.north_m, t.east_m, t.up_m, dt)
            if self._wait_until_s is not None and self.time_s >= self._wait_until_s:
                self._wait_until_s = None
                self._target_done()
            return
        left = self._move_toward(t.north_m, t.east_m, t.up_m, dt, stop=t.stop)
        if t.reached_s is None:
            # A stopping point counts once the vehicle has (nearly) stopped on it; a point
            # flown through, once it is within the acceptance radius.
            close = self._line_speed < 0.3 and left < max(0.2, t.accept_m / 10) if t.stop else (
                left <= t.accept_m
            )
            if close and abs(self.up_m - t.up_m) <= ALT_ACCEPT_M + 0.5:
                if t.yaw_deg is not None:
                    self._turn_toward(t.yaw_deg, dt)
                    if abs(_wrap_deg(self.yaw_deg - t.yaw_deg)) > self.rules.yaw_error_deg:
                        return
                t.reached_s = self.time_s
            else:
                return
        if t.yaw_deg is not None:
            self._turn_toward(t.yaw_deg, dt)
        if self.time_s - t.reached_s >= t.hold_s:
            self._target_done()

    def _land_step(self, t: _Target, dt: float) -> None:
        # Over the landing point first (at the current altitude), then down.
        if math.hypot(t.north_m - self.north_m, t.east_m - self.east_m) > 0.05:
            self._move_toward(t.north_m, t.east_m, self.up_m, dt)
            return
        if self.up_m > t.ground_m:
            # The slow final descent starts at a height above home (neither SITL has a
            # rangefinder: ArduCopter LAND_ALT_LOW 10 m, PX4 MPC_LAND_ALT2 5 m), so a roof
            # higher than that is met at the fast descent rate.
            slow = self.up_m <= self._si(self.rules.land_slow_below)
            rate = self._si(self.rules.land_speed) if slow else self._descent_speed()
            self.up_m = max(t.ground_m, self.up_m - rate * dt)
            return
        self.ground_m = t.ground_m
        if t.touched_s is None:
            t.touched_s = self.time_s
        if self.time_s - t.touched_s < self.rules.land_detect_s:
            return
        self.landed = True
        self._landed_since_s = self.time_s
        self._text(self.rules.landed_text)
        self._target = None
        self._touchdown()

    def _touchdown(self) -> None:
        """Landed at the end of a NAV_LAND, a return or a LAND mode."""
        self._fence_breached = False
        if not self.mission_active or self._returning:
            # A return (mode or mission item) or LAND mode: the landing ends the flight.
            if self.mission_active:
                self._emit("reached", seq=self.current_seq)
                self._mission_finished()
            self._returning = False
            if self.rules.disarm_after_final_land is None:
                self._disarm()
            else:
                self._final_land_s = self.time_s
            return
        seq = self.current_seq
        next_nav = self._next_nav_after(seq)
        if next_nav is None:
            # The last item: the mission is over.
            if self.rules.final_land_reached:
                self._emit("reached", seq=seq)
            self._queue_final_dos(seq)
            self._mission_finished()
            if self.rules.disarm_after_final_land is None:
                self._disarm()
            else:
                self._final_land_s = self.time_s
            return
        bit = self.rules.continue_after_land
        if bit is not None:
            name, mask = bit
            options = int(self.param(name) or 0)
            takeoff_next = self._items[next_nav].command == M.MAV_CMD_NAV_TAKEOFF
            if not (options & mask and takeoff_next):
                # verify_land stays false; the landed copter disarms and the disarm resets
                # the mission (AP_Arming_Copter.cpp:838-841).
                self._disarm()
                return
        self._item_done(seq)

    def _queue_final_dos(self, seq: int) -> None:
        if self.rules.do_commands_with_next_leg:
            self._do = _DoQueue(seqs=list(range(seq + 1, len(self._items))))
            self._run_dos()

    def _next_nav_after(self, seq: int) -> int | None:
        for n in range(seq + 1, len(self._items)):
            if self._items[n].command in _NAV_COMMANDS:
                return n
        return None

    def _target_done(self) -> None:
        if self._returning:
            self._next_return_leg()
        elif self.mission_active:
            self._item_done(self.current_seq)

    def _disarm(self) -> None:
        was_mission = self.mission_active or self.finished
        self.armed = False
        self._fence_breached = False
        self._text(self.rules.disarm_text)
        self._emit("armed")
        self._leave_mission()
        self._target = None
        self._final_land_s = None
        if self.rules.disarm_resets_mission and was_mission:
            # ArduCopter: the disarm resets the mission (AP_Arming_Copter.cpp:838-841); still
            # in AUTO, the mission library loads its first command again.
            self._set_current(self.first_seq)
            if self.mode == "auto" and len(self._items) > self.first_seq:
                self._command_text(self.first_seq, self._items[self.first_seq])
        # The mode stays what it was (a landed ArduCopter in AUTO is still in AUTO).

    def _auto_disarm(self) -> None:
        if not self.armed or not self.landed:
            return
        if self._final_land_s is not None:
            wait = self.rules.disarm_after_final_land
            if wait is not None and self.time_s - self._final_land_s >= self._si(wait):
                self._disarm()
            return
        busy = self._target is not None and self._target.kind == "takeoff"
        if self.mission_active and busy:
            return
        delay = self._si(self.rules.auto_disarm)
        since = self._landed_since_s if self._landed_since_s is not None else self.time_s
        if delay > 0 and self.time_s - since >= delay and not self.mission_active:
            self._disarm()

    def _check_fence(self) -> None:
        f = self.rules.fence
        if f is None or self.landed or self._fence_breached:
            return
        if f.enable is not None and int(self.param(f.enable) or 0) != 1:
            return
        kinds = int(self.param(f.type_param) or 0) if f.type_param is not None else None
        breach = False
        radius = self._si(f.radius)
        if (kinds is None or kinds & f.circle_bit) and radius > 0:
            breach = math.hypot(self.north_m, self.east_m) > radius
        if not breach and f.altitude_max is not None and (kinds is None or kinds & f.altitude_bit):
            ceiling = self._si(f.altitude_max)
            breach = ceiling > 0 and self.up_m > ceiling
        if not breach:
            return
        action = int(self.param(f.action) or 0)
        mode = f.actions.get(action)
        if mode is None:
            return
        self._fence_breached = True
        self._text(f.text, M.MAV_SEVERITY_CRITICAL)
        self.set_mode(mode)
