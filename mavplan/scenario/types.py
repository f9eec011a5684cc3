"""The typed result of reading a scenario: frozen values in local ENU metres.

Positions are local ENU metres at the origin (x east, y north, z up; the origin is the home
point); headings are degrees clockwise from north, normalised to [0, 360). See
``docs/scenario-format.md`` for every key and its limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from mavplan import geometry
from mavplan.planning.anytime import DEFAULT_QUALITY

__all__ = [
    "NO_FLY_Z_PAD_M",
    "GeofenceSettings",
    "MissionSettings",
    "NoFlyZone",
    "Origin",
    "PlannerSettings",
    "Pose",
    "Scenario",
    "Stop",
    "VehicleSpec",
]


@dataclass(frozen=True)
class VehicleSpec:
    """The vehicle a scenario's mission is for.

    Attributes:
        frame: ``quad``, ``hexa`` or ``octo`` (a key of :data:`mavplan.vehicles.FRAMES`).
        autopilot: ``px4`` or ``ardupilot`` (a key of :data:`mavplan.vehicles.AUTOPILOTS`).
        cruise_speed_m_s: mission speed in m/s, or ``None`` for the frame profile's default.
        mass_kg, battery_wh, reserve: the energy estimate's take-off mass, whole battery
            energy and unused fraction at landing, or ``None`` for the frame's profile
            (:data:`mavplan.estimate.ENERGY_PROFILES`).
    """

    frame: str
    autopilot: str
    cruise_speed_m_s: float | None = None
    mass_kg: float | None = None
    battery_wh: float | None = None
    reserve: float | None = None


@dataclass(frozen=True)
class Origin:
    """The home / launch point and origin of the local ENU frame (WGS84).

    Attributes:
        lat_deg: geodetic latitude in degrees, in [-90, 90].
        lon_deg: geodetic longitude in degrees, in [-180, 180].
        alt_amsl_m: altitude above mean sea level in metres.
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class Pose:
    """A start or goal pose.

    Attributes:
        position_m: ENU position in metres (x east, y north, z up) at the origin.
        heading_deg: degrees clockwise from north in [0, 360), or ``None`` (start: towards the
            goal; goal: whatever the path arrives with).
    """

    position_m: tuple[float, float, float]
    heading_deg: float | None = None


@dataclass(frozen=True)
class Stop:
    """A point visited between start and goal (``stops:``, in order).

    Attributes:
        position_m: local metres (x east, y north, z above the origin).
        heading_deg: the stop waypoint's yaw, degrees clockwise from north in [0, 360), or None.
        hold_s: seconds held at the stop (NAV_WAYPOINT param1; on the ground for ``land``).
        action: ``none``, or ``release`` (MAV_CMD_DO_GRIPPER release, after the hold).
        land: land at the stop (approach point, vertical column, NAV_LAND), then take off
            again (NAV_TAKEOFF, ``takeoff_altitude`` above the surface it stands on).
    """

    position_m: tuple[float, float, float]
    heading_deg: float | None = None
    hold_s: float = 0.0
    action: str = "none"
    land: bool = False


@dataclass(frozen=True)
class PlannerSettings:
    """How the path planner runs.

    Attributes:
        seed: seed of the ``numpy.random.Generator``; same seed + same file => same mission.
        step_m: RRT extension step in metres, or ``None`` for one derived from the scene size.
        max_iterations: RRT iteration limit (>= 1).
        timeout_s: planning time limit in seconds (> 0).
        algorithm: ``multi-rrt`` (the paper's), ``rrt`` (basic RRT) or ``rrt-dijkstra`` (the
            paper's baseline).
        quality: ``fast`` (one search per leg), ``balanced`` or ``best`` (more independent
            searches, the shortest refined path kept; :mod:`mavplan.planning.anytime`).
    """

    seed: int = 1
    step_m: float | None = None
    max_iterations: int = 20000
    timeout_s: float = 10.0
    algorithm: str = "multi-rrt"
    quality: str = DEFAULT_QUALITY


@dataclass(frozen=True)
class MissionSettings:
    """How the planned path becomes a mission.

    Attributes:
        altitude_frame: ``relative`` (to home) or ``amsl``.
        takeoff_altitude_m: takeoff altitude in metres above home (> 0).
        end: ``none``, ``land``, ``rtl``, ``loiter`` or ``return``.
        max_items: the vehicle's mission capacity in items (>= 2); more is an error.
        path_tolerance_m: largest distance in metres between the smooth curve and the legs.
        acceptance_radius_m: waypoint acceptance radius in metres (written as param2).
        landing_approach_m: for ``end: land``, metres above the landing surface where the
            final vertical column starts (> 0), or None for the default, the larger of the
            clearance and 5 m.
        rtl_altitude_m: for ``end: rtl`` and the failsafe returns, the autopilot's return
            altitude (its RTL_ALT above home / RTL_RETURN_ALT above the destination), or None
            for the autopilot's default (or for ``auto`` until the plan resolves it).
        failsafe: ``warn``, ``refuse`` or ``off``: what a failsafe return that is not clear
            from some point of the route does (``mavplan.failsafe``).
        rtl_altitude_auto: ``rtl_altitude: auto``: the lowest return altitude that clears
            every failsafe return, in whole metres.
        split_at_landings: write one mission per ``land: true`` stop (``<name>.1.plan``,
            ``<name>.2.plan``, ...) for an autopilot that cannot take off again within one
            mission (PX4); without it such a stop is refused there.
    """

    altitude_frame: str = "relative"
    takeoff_altitude_m: float = 10.0
    end: str = "none"
    max_items: int = 700
    path_tolerance_m: float = 5.0
    acceptance_radius_m: float = 2.0
    landing_approach_m: float | None = None
    rtl_altitude_m: float | None = None
    split_at_landings: bool = False
    failsafe: str = "warn"
    rtl_altitude_auto: bool = False


#: How far below the lowest and above the highest point anything is flown or checked at the
#: planner's no-fly obstacles reach, metres (more than any clearance, MAX_CLEARANCE_M): the
#: zones are of unlimited height, and within that range a distance to one is the horizontal
#: distance to its footprint. See :meth:`Scenario.no_fly_z_range_m`.
NO_FLY_Z_PAD_M = 1_000.0


@dataclass(frozen=True)
class NoFlyZone:
    """A ``no_fly`` zone: an area of unlimited height the vehicle keeps out of.

    The planner keeps ``clearance`` from it (as an obstacle from far below to far above
    everything flown: :meth:`Scenario.no_fly_obstacles`); the written exclusion fence is the
    zone as given, not inflated (``docs/scenario-format.md``, "Airspace").

    Attributes:
        kind: ``circle`` or ``polygon``.
        name: the zone's ``name``, or None; messages quote it (``no_fly[0] "helipad"``).
        center_xy_m, radius_m: a circle's centre (local metres) and radius; None for a polygon.
        polygon_xy_m: a polygon's vertices (local metres, as given); None for a circle.
    """

    kind: str
    name: str | None = None
    center_xy_m: tuple[float, float] | None = None
    radius_m: float | None = None
    polygon_xy_m: tuple[tuple[float, float], ...] | None = None

    def obstacle(self, z_min_m: float, z_max_m: float) -> Any:
        """The zone as a :mod:`mavplan.geometry` obstacle from ``z_min_m`` to ``z_max_m``."""
        if self.kind == "circle":
            assert self.center_xy_m is not None and self.radius_m is not None
            return geometry.Cylinder(self.center_xy_m, self.radius_m, z_min_m, z_max_m, self.name)
        assert self.polygon_xy_m is not None
        return geometry.Prism(self.polygon_xy_m, z_min_m, z_max_m, self.name)

    def label(self, i: int) -> str:
        """``no_fly[1] "school" (polygon)``: how messages name ``no_fly[i]``."""
        import json  # noqa: PLC0415

        named = f" {json.dumps(self.name, ensure_ascii=False)}" if self.name else ""
        return f"no_fly[{i}]{named} ({self.kind})"


@dataclass(frozen=True)
class GeofenceSettings:
    """``geofence``: the inclusion fence written round the flight volume.

    Attributes:
        inclusion: ``bounds`` (an inclusion polygon round the footprint of ``bounds``) or
            ``none`` (no inclusion fence; the no-fly zones are still written).
        margin_m: metres the inclusion polygon lies outside ``bounds`` (>= 0).
    """

    inclusion: str = "bounds"
    margin_m: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: everything needed to plan and build one mission.

    Attributes:
        name: mission name (output files are ``<name>.plan`` and ``<name>.waypoints``).
        source: where it came from (a path or ``<string>``); not part of equality.
        vehicle: frame, autopilot and cruise speed.
        origin: the home point and ENU origin.
        start: start pose (ENU metres); inside ``bounds`` and clear of every obstacle.
        goal: goal pose (ENU metres); inside ``bounds`` and clear of every obstacle.
        bounds: the flight volume (:class:`mavplan.geometry.Bounds`).
        clearance_m: metres kept from every obstacle surface (>= 0).
        obstacles: :mod:`mavplan.geometry` obstacles, in file order (``obstacles[i]``).
        planner: planner settings.
        mission: mission settings.
        stops: points visited in order between start and goal.
        obstacle_labels: how messages name each of ``obstacles`` (``obstacles[8] "crane"
            (box)``); not part of equality. See :meth:`obstacle_label`.
        warnings: what reading it ignored (a GeoJSON Point without a radius), in words.
        no_fly: the ``no_fly`` zones, in file order (``no_fly[i]``).
        geofence: the ``geofence`` settings, or None when the file has no ``geofence`` key.
        rally_m: the ``rally`` points, local metres, in file order.
        bounds_given_as: how the file gave ``bounds`` (``metres``, ``degrees``, ``auto``).
    """

    name: str
    source: str = field(compare=False)
    vehicle: VehicleSpec
    origin: Origin
    start: Pose
    goal: Pose
    bounds: geometry.Bounds
    clearance_m: float
    obstacles: tuple[Any, ...]
    planner: PlannerSettings = PlannerSettings()
    mission: MissionSettings = MissionSettings()
    stops: tuple[Stop, ...] = ()
    obstacle_labels: tuple[str, ...] = field(default=(), compare=False)
    warnings: tuple[str, ...] = field(default=(), compare=False)
    no_fly: tuple[NoFlyZone, ...] = ()
    geofence: GeofenceSettings | None = None
    rally_m: tuple[tuple[float, float, float], ...] = ()
    #: How the file gave ``bounds``: ``metres``, ``degrees`` or ``auto`` (contract section 12).
    bounds_given_as: str = field(default="metres", compare=False)

    def no_fly_z_range_m(self) -> tuple[float, float]:
        """The z range of the planner's no-fly obstacles: "unlimited height" made finite.

        From :data:`NO_FLY_Z_PAD_M` below the lowest to as far above the highest z anything is
        flown or checked at: ``bounds`` (every planned and written point keeps inside it), the
        ground (z = 0: landings), the start, the rally points and the autopilot's return
        climb (``mission.rtl_altitude``, else the autopilot's default, above the start and
        above each rally point).
        Within it the distance to a zone is the horizontal distance to its footprint; a
        finite range keeps the obstacles ordinary cylinders and prisms.
        """
        from mavplan.dialects import dialect_for  # noqa: PLC0415
        from mavplan.scenario.geometry_checks import landing_surface  # noqa: PLC0415

        lo_z = [float(self.bounds.min_m[2]), 0.0, float(self.start.position_m[2])]
        hi_z = [float(self.bounds.max_m[2]), float(self.start.position_m[2])]
        rtl = self.mission.rtl_altitude_m
        if rtl is None:
            rtl = dialect_for(self.vehicle.autopilot).rtl_altitude_m
        if rtl is not None:
            hi_z.append(float(self.start.position_m[2]) + float(rtl))
        for p in self.rally_m:
            lo_z.append(float(p[2]))
            hi_z.append(float(p[2]))
            if rtl is not None:  # PX4 returns RTL_RETURN_ALT above the surface under the point
                surface_z = landing_surface(p, self.bounds, self.obstacles)[0]
                hi_z.append(surface_z + float(rtl))
        return min(lo_z) - NO_FLY_Z_PAD_M, max(hi_z) + NO_FLY_Z_PAD_M

    def no_fly_obstacles(self) -> tuple[Any, ...]:
        """The no-fly zones as planner obstacles (:meth:`no_fly_z_range_m`), ``no_fly`` order.

        Built once per scenario value (a prism's checks cost the square of its vertex count,
        and every :meth:`world` needs them); not part of equality."""
        if not self.no_fly:
            return ()
        cached = self.__dict__.get("_no_fly_obstacles")
        if cached is None:
            z_min, z_max = self.no_fly_z_range_m()
            cached = tuple(zone.obstacle(z_min, z_max) for zone in self.no_fly)
            object.__setattr__(self, "_no_fly_obstacles", cached)  # frozen: a cache only
        return cached

    def planning_obstacles(self) -> tuple[Any, ...]:
        """What the planner and the mission check keep the clearance from: ``obstacles``,
        then the no-fly zones (index ``len(obstacles) + i`` is ``no_fly[i]``)."""
        return self.obstacles + self.no_fly_obstacles() if self.no_fly else self.obstacles

    def obstacle_label(self, i: int) -> str:
        """How messages name ``planning_obstacles()[i]``: key path, ``name`` when given, kind
        (``obstacles[8] "crane" (box)``, ``no_fly[0] "helipad" (circle)``)."""
        if i >= len(self.obstacles):
            k = i - len(self.obstacles)
            return self.no_fly[k].label(k)
        if len(self.obstacle_labels) == len(self.obstacles):
            return self.obstacle_labels[i]
        obstacle = self.obstacles[i]
        name = getattr(obstacle, "name", None)
        return f"obstacles[{i}]" + (f' "{name}"' if name else "") + f" ({obstacle.kind})"

    def world(self, extra_clearance_m: float = 0.0) -> geometry.World:
        """The collision world the planner queries.

        Args:
            extra_clearance_m: metres added to ``clearance_m`` (a safety margin, >= 0).

        Returns:
            ``World(bounds, planning_obstacles(), clearance_m + extra_clearance_m)``: the
            obstacles and the no-fly zones.

        Raises:
            ValueError: ``extra_clearance_m`` is negative or not finite.
        """
        if not math.isfinite(extra_clearance_m) or extra_clearance_m < 0:
            raise ValueError(f"extra_clearance_m must be finite and >= 0, got {extra_clearance_m}")
        return geometry.World(
            self.bounds, self.planning_obstacles(), self.clearance_m + extra_clearance_m
        )
