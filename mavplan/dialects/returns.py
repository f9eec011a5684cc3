"""The autopilots' own return (RTL), as data and pure functions (contract section 11).

What ArduCopter's RTL mode and PX4's Return mode fly from wherever the vehicle is when a
return starts (a lost link, a low battery, a fence breach, or ``end: rtl``): which place they
go to, how high, and the path there, in local metres (x east, y north, z up, the scenario's
frame; home is the start). One model per autopilot, used by the final ``end: rtl`` check and by
the failsafe check of every point of the route (``mavplan.failsafe``), and flown by the built-in
simulated vehicle.

Each rule cites its source file in the autopilot's tree (ArduPilot at commit 90700977, 4.7.0-dev;
PX4 at commit 99c40407, v1.15 line; ``docs/failsafe.md`` lists them). Parameters travel in the
autopilot's own units (ArduCopter ``RTL_ALT`` in cm, PX4 ``RTL_RETURN_ALT`` in m), as a ground
station shows them; the functions convert.

The altitude functions take numbers or numpy arrays alike (element-wise), so the failsafe check
asks for every point of the route at once.

>>> from mavplan.dialects.returns import ARDUCOPTER_RETURN as m
>>> float(m.return_z_m(here_z_m=10.0, home_z_m=0.0, dist_m=200.0, floor_alt_m=0.0,
...                    params=m.params_for(15.0)))
15.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "ARDUCOPTER_RETURN",
    "PX4_RETURN",
    "ReturnModel",
    "ReturnPaths",
    "ReturnTarget",
    "RETURN_PARTS",
]


@dataclass(frozen=True)
class ReturnTarget:
    """A place a return may end at: home or a rally point, local metres.

    Attributes:
        xy_m: where it is (x, y).
        item_alt_m: the altitude the place's item carries above home as the autopilot reads
            it (home: 0). ArduCopter takes a rally point's for the least return altitude
            (whole metres, ``AP_Rally.cpp:127-138``); PX4 for the destination's own height,
            the place it lands on (``rtl.cpp:481-508``).
        surface_z_m: the z it lands on (the ground or a roof under the point).
        valid: the autopilot would take it (ArduCopter: the rally point lies inside the
            enabled fences, ``ArduCopter/AP_Rally.cpp`` ``check_destination_within_fence``).
    """

    xy_m: tuple[float, float]
    item_alt_m: float
    surface_z_m: float
    valid: bool = True


@dataclass(frozen=True)
class ReturnPaths:
    """The returns from ``n`` start points.

    Attributes:
        points_m: (n, 5, 3): the start, the top of the climb above it, above the destination
            at the return altitude, the end of the descent before landing (ArduCopter: the
            same point, where it loiters ``RTL_LOIT_TIME``; PX4: ``RTL_DESCEND_ALT`` above
            the destination, where it waits ``RTL_LAND_DELAY``), and the touchdown.
        destination: (n,) int: -1 home, else the index of the rally point.
        return_z_m: (n,) the altitude (z) of the straight line.
    """

    points_m: np.ndarray
    destination: np.ndarray
    return_z_m: np.ndarray


#: What each of the four segments of a return is, in words.
RETURN_PARTS: tuple[str, ...] = ("the climb", "the straight line", "the descent", "the landing")


@dataclass(frozen=True)
class ReturnModel:
    """One autopilot's return: its parameters (defaults and units) and its rules.

    Attributes:
        autopilot: the dialect's name.
        altitude_param: the parameter holding the return altitude.
        altitude_param_per_m: its units per metre (ArduCopter cm: 100; PX4 m: 1).
        altitude_reference: what the return altitude is measured above (``home`` or
            ``destination``), in words for messages.
        defaults: every parameter the model reads, in the autopilot's units, with the
            multicopter default the SITL builds report.
        sources: where each parameter and rule is in the autopilot's tree.
        climbs_over: where the climb starts when a return interrupts a flight: ``stopping
            point`` (ArduCopter: it brakes, then climbs over where it stopped) or ``start``
            (PX4: it climbs over where it was when the return began, flying back there
            after braking). The braking itself runs on along the route, whose points are
            checked too.
    """

    autopilot: str
    altitude_param: str
    altitude_param_per_m: float
    altitude_reference: str
    defaults: Mapping[str, float]
    sources: Mapping[str, str]
    climbs_over: str = "start"

    # -------------------------------------------------------------- parameters

    def params_for(
        self, rtl_altitude_m: float | None = None, overrides: Mapping[str, float] | None = None
    ) -> dict[str, Any]:
        """The defaults with ``rtl_altitude_m`` (metres; None: the default) and ``overrides``
        (parameter name -> value in its units) applied."""
        params = dict(self.defaults)
        if rtl_altitude_m is not None:
            params[self.altitude_param] = self.altitude_param_value(rtl_altitude_m)
        params.update(overrides or {})
        return params

    def altitude_param_value(self, rtl_altitude_m: float) -> float:
        """The return altitude parameter's value for ``rtl_altitude_m`` metres, in its units
        (ArduCopter ``RTL_ALT`` 15 m -> 1500 cm)."""
        return float(round(rtl_altitude_m * self.altitude_param_per_m, 6))

    def rtl_altitude_m(self, params: Mapping[str, Any]) -> float:
        """The return altitude parameter of ``params`` in metres."""
        return float(params[self.altitude_param]) / self.altitude_param_per_m

    # -------------------------------------------------------------- rules (overridden)

    def rally_target(self, point_m: Any, surface_z_m: float, home_z_m: float) -> ReturnTarget:
        """A rally point at ``point_m`` (local metres) over the surface ``surface_z_m``, as
        the autopilot reads the item mavplan writes for it (``docs/airspace.md``, section 9)."""
        raise NotImplementedError

    def destination_rules(self, params: Mapping[str, Any], rally_points: int) -> dict[str, Any]:
        """How it chooses where to return to, for ``--json`` (``failsafe.destination``)."""
        raise NotImplementedError

    def choose(self, here_xy_m: np.ndarray, home: ReturnTarget, rally: Sequence[ReturnTarget],
               params: Mapping[str, Any]) -> np.ndarray:
        """(n,) the destination of a return from each of ``here_xy_m`` (n, 2): -1 home, else
        the rally point's index."""
        raise NotImplementedError

    def return_z_m(self, *, here_z_m: Any, home_z_m: float, dist_m: Any, floor_alt_m: Any,
                   params: Mapping[str, Any], dest_z_m: Any = None) -> Any:
        """The altitude (z) of the straight line of a return from height ``here_z_m``,
        ``dist_m`` horizontally from its destination. ``floor_alt_m``: the destination item's
        altitude above home (:attr:`ReturnTarget.item_alt_m`); ``dest_z_m``: its z."""
        raise NotImplementedError

    def descend_z_m(self, dest_z_m: Any, return_z_m: Any, params: Mapping[str, Any]) -> Any:
        """Where the descent at the destination stops before landing (z)."""
        raise NotImplementedError

    # -------------------------------------------------------------- the path

    def paths_m(
        self,
        starts_m: Any,
        home: ReturnTarget,
        rally: Sequence[ReturnTarget],
        home_z_m: float,
        params: Mapping[str, Any],
        destination: Any = None,
    ) -> ReturnPaths:
        """The return from each of ``starts_m`` (n, 3): climb straight up to the return
        altitude (never down), straight to above the destination at that altitude, descend,
        land (``mode_rtl.cpp:375-395`` ``build_path``; PX4 ``rtl_direct.cpp`` states CLIMBING,
        MOVE_TO_LOITER, LOITER_DOWN, LOITER_HOLD, LAND).

        ``destination`` (-1 home, else a rally index; one or one per start) replaces the
        autopilot's choice (:meth:`choose`), to ask what a return to another place would be."""
        import numpy as np  # noqa: PLC0415
        here = np.atleast_2d(np.asarray(starts_m, dtype=float))
        n = len(here)
        if destination is None:
            dest = self.choose(here[:, :2], home, rally, params)
        else:
            dest = np.broadcast_to(np.asarray(destination, dtype=int), (n,)).copy()
        targets = [home, *rally]
        pick = dest + 1
        dxy = np.array([t.xy_m for t in targets], dtype=float).reshape(-1, 2)[pick]
        floor = np.array([t.item_alt_m for t in targets], dtype=float)[pick]
        surface = np.array([t.surface_z_m for t in targets], dtype=float)[pick]
        dist = np.hypot(dxy[:, 0] - here[:, 0], dxy[:, 1] - here[:, 1])
        z = np.asarray(
            self.return_z_m(
                here_z_m=here[:, 2], home_z_m=home_z_m, dist_m=dist, floor_alt_m=floor,
                params=params, dest_z_m=surface,
            ),
            dtype=float,
        ) * np.ones(n)
        low = np.minimum(np.asarray(self.descend_z_m(surface, z, params), dtype=float), z)
        low = np.maximum(low, surface)
        points = np.empty((n, 5, 3))
        points[:, 0] = here
        points[:, 1, :2] = here[:, :2]
        points[:, 1, 2] = z
        points[:, 2, :2] = dxy
        points[:, 2, 2] = z
        points[:, 3, :2] = dxy
        points[:, 3, 2] = low
        points[:, 4, :2] = dxy
        points[:, 4, 2] = surface
        return ReturnPaths(points, dest, z)

    def path_m(self, start_m, home: ReturnTarget, rally: Sequence[ReturnTarget],
               home_z_m: float, params: Mapping[str, Any],
               destination: int | None = None) -> tuple[np.ndarray, int]:
        """:meth:`paths_m` for one start point: ((5, 3) polyline, destination)."""
        import numpy as np  # noqa: PLC0415
        paths = self.paths_m(np.asarray(start_m, dtype=float)[None, :], home, rally, home_z_m,
                             params, destination)
        return paths.points_m[0], int(paths.destination[0])


# ---------------------------------------------------------------------------- ArduCopter

#: RTL_ALT_MIN: the least return altitude, 30 cm (``ArduCopter/mode_rtl.cpp``
#: ``compute_return_target``, ``MAX(RTL_ALT_MIN, curr_alt + MAX(0, g.rtl_climb_min))``).
_AC_RTL_ALT_MIN_CM = 30.0
#: Cone slopes below this disable the cone (``RTL_MIN_CONE_SLOPE``, ``ArduCopter/config.h:426-430``).
_AC_MIN_CONE_SLOPE = 0.5
#: FENCE_TYPE bit for the maximum-altitude fence (``libraries/AC_Fence/AC_Fence.cpp:20-26``).
_AC_FENCE_ALT_MAX_BIT = 1


@dataclass(frozen=True)
class _ArduCopterReturn(ReturnModel):
    def rally_target(self, point_m, surface_z_m, home_z_m):
        """The item's altitude is whole metres above home, at least 0 (int16 ``cmd.z``,
        ``MissionItemProtocol_Rally.cpp:58-93``; ``MAX(return_target.alt, 0)``); it lands on
        the surface under the point (``RTL_ALT_FINAL`` 0)."""
        item_alt = max(math.floor(float(point_m[2]) - home_z_m + 0.5), 0.0)
        return ReturnTarget((float(point_m[0]), float(point_m[1])), item_alt, surface_z_m)

    def destination_rules(self, params, rally_points):
        return {
            "rule": "the nearest rally point valid inside the fences, only if nearer than home "
            "(RALLY_INCL_HOME) and within RALLY_LIMIT_KM, else home",
            "rally_points": rally_points,
            "RALLY_INCL_HOME": float(params["RALLY_INCL_HOME"]),
            "RALLY_LIMIT_KM": float(params["RALLY_LIMIT_KM"]),
            "altitude": "RTL_ALT above home, at least RTL_CLIMB_MIN above the start, never "
            "below it; RTL_CONE_SLOPE near the destination; FENCE_ALT_MAX clamp",
            "source": self.sources["destination"],
        }

    def choose(self, here_xy_m, home, rally, params):
        """``AP_Rally::calc_best_rally_or_home_location`` (``libraries/AP_Rally/AP_Rally.cpp:
        144-184``): the nearest valid rally point (horizontal distance); home instead when it
        is farther than ``RALLY_LIMIT_KM`` (non-zero; compared with the rally point's own
        distance, not home's, ``:161-164``) or, with ``RALLY_INCL_HOME``, when home is nearer
        (``:169-184``)."""
        import numpy as np  # noqa: PLC0415
        here = np.atleast_2d(np.asarray(here_xy_m, dtype=float))
        n = len(here)
        best = np.full(n, -1)
        best_d = np.full(n, np.inf)
        for i, point in enumerate(rally):
            if not point.valid:
                continue
            d = np.hypot(here[:, 0] - point.xy_m[0], here[:, 1] - point.xy_m[1])
            nearer = d < best_d
            best[nearer], best_d[nearer] = i, d[nearer]
        limit_m = float(params["RALLY_LIMIT_KM"]) * 1000.0
        if limit_m > 0:
            best[best_d > limit_m] = -1
        if float(params["RALLY_INCL_HOME"]):
            home_d = np.hypot(here[:, 0] - home.xy_m[0], here[:, 1] - home.xy_m[1])
            best[home_d <= best_d] = -1  # the rally point only if strictly nearer
        return best

    def return_z_m(self, *, here_z_m, home_z_m, dist_m, floor_alt_m, params, dest_z_m=None):
        """``ModeRTL::compute_return_target`` (``ArduCopter/mode_rtl.cpp:399-503``), in cm
        above home as the source computes:

        - ``target_alt = MAX(return_target.alt, 0)`` (the rally item's altitude; home 0);
        - ``min_rtl_alt = MAX(RTL_ALT_MIN, curr_alt + MAX(0, RTL_CLIMB_MIN))``;
        - ``target_alt = MAX(target_alt, MAX(RTL_ALT, min_rtl_alt))``;
        - cone (``RTL_CONE_SLOPE >= 0.5``): ``target_alt = MIN(target_alt,
          MAX(dist * RTL_CONE_SLOPE, min_rtl_alt))``;
        - the alt fence on (``FENCE_ENABLE`` and ``FENCE_TYPE`` bit 1):
          ``MIN(target_alt, FENCE_ALT_MAX - FENCE_MARGIN)`` (``get_safe_alt_max``, ``:491-503``);
        - ``MAX(target_alt, curr_alt)``: it never descends for the return leg.
        """
        import numpy as np  # noqa: PLC0415
        cur_cm = (np.asarray(here_z_m, dtype=float) - home_z_m) * 100.0
        target = np.maximum(np.asarray(floor_alt_m, dtype=float) * 100.0, 0.0)
        min_rtl = np.maximum(_AC_RTL_ALT_MIN_CM, cur_cm + max(0.0, float(params["RTL_CLIMB_MIN"])))
        target = np.maximum(target, np.maximum(np.asarray(params["RTL_ALT"], dtype=float), min_rtl))
        slope = float(params["RTL_CONE_SLOPE"])
        if slope >= _AC_MIN_CONE_SLOPE:
            dist_cm = np.asarray(dist_m, dtype=float) * 100.0
            target = np.minimum(target, np.maximum(dist_cm * slope, min_rtl))
        if float(params["FENCE_ENABLE"]) and int(params["FENCE_TYPE"]) & _AC_FENCE_ALT_MAX_BIT:
            safe_max_cm = (float(params["FENCE_ALT_MAX"]) - float(params["FENCE_MARGIN"])) * 100
            target = np.minimum(target, safe_max_cm)
        target = np.maximum(target, cur_cm)
        return home_z_m + target / 100.0

    def descend_z_m(self, dest_z_m, return_z_m, params):
        """``RTL_ALT_FINAL`` 0 (the default) lands; else it stops that high above the target
        (``mode_rtl.cpp:387-394``; the source measures it above home: the same for a target
        at home's height). The loiter of ``RTL_LOIT_TIME`` is above the target, before."""
        import numpy as np  # noqa: PLC0415
        final_m = float(params["RTL_ALT_FINAL"]) / 100.0
        return np.asarray(dest_z_m, dtype=float) + final_m


ARDUCOPTER_RETURN = _ArduCopterReturn(
    autopilot="ardupilot",
    climbs_over="stopping point",  # mode_rtl.cpp build_path: origin_point = stopping point
    altitude_param="RTL_ALT",
    altitude_param_per_m=100.0,
    altitude_reference="home",
    defaults={
        "RTL_ALT": 1500.0,
        "RTL_CLIMB_MIN": 0.0,
        "RTL_CONE_SLOPE": 3.0,
        "RTL_ALT_FINAL": 0.0,
        "RTL_LOIT_TIME": 5000.0,
        "RTL_SPEED": 0.0,
        "RALLY_INCL_HOME": 1.0,
        "RALLY_LIMIT_KM": 0.3,
        "FENCE_ENABLE": 0.0,
        "FENCE_TYPE": 7.0,
        "FENCE_ALT_MAX": 100.0,
        "FENCE_MARGIN": 2.0,
    },
    sources={
        "RTL_ALT": "ArduCopter/Parameters.cpp:79-86; ArduCopter/config.h:414",
        "RTL_CLIMB_MIN": "ArduCopter/Parameters.cpp:115-122; ArduCopter/mode_rtl.cpp:481",
        "RTL_CONE_SLOPE": "ArduCopter/Parameters.cpp:88-95; ArduCopter/mode_rtl.cpp:484-489",
        "RTL_ALT_FINAL": "ArduCopter/Parameters.cpp:106-113; ArduCopter/mode_rtl.cpp:387-394",
        "RTL_LOIT_TIME": "ArduCopter/Parameters.cpp:124-131; ArduCopter/mode_rtl.cpp:226",
        "RTL_SPEED": "ArduCopter/Parameters.cpp:97-104; ArduCopter/mode_rtl.cpp:21",
        "RALLY_INCL_HOME": "libraries/AP_Rally/AP_Rally.cpp:15-17, :44-49, :169-184",
        "RALLY_LIMIT_KM": "libraries/AP_Rally/AP_Rally.cpp:15-17, :36-42, :161-164",
        "FENCE_ENABLE": "libraries/AC_Fence/AC_Fence.cpp:51-56",
        "FENCE_TYPE": "libraries/AC_Fence/AC_Fence.cpp:20-26, :58-64",
        "FENCE_ALT_MAX": "libraries/AC_Fence/AC_Fence.cpp:28, :76-83; mode_rtl.cpp:491-503",
        "FENCE_MARGIN": "libraries/AC_Fence/AC_Fence.cpp:33, :93-99",
        "altitude": "ArduCopter/mode_rtl.cpp:399-503 (ModeRTL::compute_return_target)",
        "path": "ArduCopter/mode_rtl.cpp:375-395 (ModeRTL::build_path: climb over the "
        "stopping point)",
        "destination": "libraries/AP_Rally/AP_Rally.cpp:144-184; ArduCopter/AP_Rally.cpp",
        "exclusion zones": "libraries/AC_Avoidance/AP_OAPathPlanner.cpp:39-44 (OA_TYPE 0)",
    },
)


# ---------------------------------------------------------------------------- PX4

#: A safe point must be this much closer than the best so far to win (``MIN_DIST_THRESHOLD``,
#: ``src/modules/navigator/rtl.cpp:55``).
_PX4_MIN_DIST_THRESHOLD_M = 2.0
#: Safe points this close to home are ignored (``MAX_DIST_FROM_HOME_FOR_LAND_APPROACHES``,
#: ``rtl.cpp:54``).
_PX4_MAX_DIST_FROM_HOME_M = 10.0


@dataclass(frozen=True)
class _Px4Return(ReturnModel):
    def rally_target(self, point_m, surface_z_m, home_z_m):
        """A safe point's altitude is the destination's ground height (frame 3, above home):
        it returns ``RTL_RETURN_ALT`` above it and lands there (``rtl.cpp:481-508``)."""
        return ReturnTarget(
            (float(point_m[0]), float(point_m[1])), surface_z_m - home_z_m, surface_z_m
        )

    def destination_rules(self, params, rally_points):
        return {
            "rule": "RTL_TYPE 0: the closest of home and the rally points (a rally point wins "
            "when more than 2 m closer; rally points within 10 m of home are ignored)",
            "rally_points": rally_points,
            "RTL_TYPE": float(params["RTL_TYPE"]),
            "altitude": "RTL_RETURN_ALT above the destination, never below the start; "
            "RTL_CONE_ANG within RTL_MIN_DIST; descend to RTL_DESCEND_ALT, wait "
            "RTL_LAND_DELAY, land",
            "source": self.sources["destination"],
        }

    def choose(self, here_xy_m, home, rally, params):
        """``RTL::findRtlDestination`` with ``RTL_TYPE`` 0 (``src/modules/navigator/rtl.cpp:
        370-467``): home first; a safe point wins when it is more than 2 m closer
        (horizontally) than the best so far; safe points within 10 m of home are skipped."""
        import numpy as np  # noqa: PLC0415
        if int(params["RTL_TYPE"]) != 0:
            raise NotImplementedError(f"RTL_TYPE {int(params['RTL_TYPE'])} is not modelled")
        here = np.atleast_2d(np.asarray(here_xy_m, dtype=float))
        best = np.full(len(here), -1)
        best_d = np.hypot(here[:, 0] - home.xy_m[0], here[:, 1] - home.xy_m[1])
        for i, point in enumerate(rally):
            if math.hypot(point.xy_m[0] - home.xy_m[0], point.xy_m[1] - home.xy_m[1]) < (
                _PX4_MAX_DIST_FROM_HOME_M
            ):
                continue
            d = np.hypot(here[:, 0] - point.xy_m[0], here[:, 1] - point.xy_m[1])
            wins = d + _PX4_MIN_DIST_THRESHOLD_M < best_d
            best[wins], best_d[wins] = i, d[wins]
        return best

    def return_z_m(self, *, here_z_m, home_z_m, dist_m, floor_alt_m, params, dest_z_m=None):
        """``RTL::calculate_return_alt_from_cone_half_angle`` (``rtl.cpp:457-463``,
        ``:513-546``), multicopter, ``dest.alt`` the destination's height (``dest_z_m``):

        - ``alt = dest.alt + RTL_RETURN_ALT``;
        - within ``RTL_MIN_DIST`` and ``RTL_CONE_ANG > 0``: ``min(alt, dist / tan(cone) +
          dest.alt)``, the angle constrained to 1-89 degrees;
        - ``max(alt, dest.alt + 2 * NAV_ACC_RAD)``;
        - ``max(alt, current_alt)``.

        With the cone off (``RTL_CONE_ANG`` 0): ``max(current_alt, dest.alt +
        RTL_RETURN_ALT)``.
        """
        import numpy as np  # noqa: PLC0415
        dest = np.asarray(home_z_m if dest_z_m is None else dest_z_m, dtype=float)
        here = np.asarray(here_z_m, dtype=float)
        alt = dest + np.asarray(params["RTL_RETURN_ALT"], dtype=float)
        cone_deg = float(params["RTL_CONE_ANG"])
        if cone_deg <= 0:
            return np.maximum(here, alt)
        cone = math.radians(min(max(cone_deg, 1.0), 89.0))
        dist = np.asarray(dist_m, dtype=float)
        within = dist <= float(params["RTL_MIN_DIST"])
        alt = np.where(within, np.minimum(alt, dist / math.tan(cone) + dest), alt)
        alt = np.maximum(alt, dest + 2.0 * float(params["NAV_ACC_RAD"]))
        return np.maximum(alt, here)

    def descend_z_m(self, dest_z_m, return_z_m, params):
        """``RTL_DESCEND_ALT`` above the destination, where it waits ``RTL_LAND_DELAY``
        (``rtl_direct.cpp:226-240``, ``:490-505``), then lands."""
        import numpy as np  # noqa: PLC0415
        return np.asarray(dest_z_m, dtype=float) + float(params["RTL_DESCEND_ALT"])


PX4_RETURN = _Px4Return(
    autopilot="px4",
    altitude_param="RTL_RETURN_ALT",
    altitude_param_per_m=1.0,
    altitude_reference="destination",
    defaults={
        "RTL_RETURN_ALT": 30.0,
        "RTL_DESCEND_ALT": 10.0,
        "RTL_LAND_DELAY": 0.0,
        "RTL_TYPE": 0.0,
        "RTL_CONE_ANG": 45.0,
        "RTL_MIN_DIST": 10.0,
        "NAV_ACC_RAD": 2.0,
    },
    sources={
        "RTL_RETURN_ALT": "src/modules/navigator/rtl_params.c:46-59; "
        "ROMFS/px4fmu_common/init.d/rc.mc_defaults:20",
        "RTL_DESCEND_ALT": "src/modules/navigator/rtl_params.c:62-75; rc.mc_defaults:21",
        "RTL_LAND_DELAY": "src/modules/navigator/rtl_params.c:77-89; rtl_direct.cpp:226-240",
        "RTL_TYPE": "src/modules/navigator/rtl_params.c:106-117; rtl.cpp:305-467",
        "RTL_CONE_ANG": "src/modules/navigator/rtl_params.c:119-136; rtl.cpp:457-463",
        "RTL_MIN_DIST": "src/modules/navigator/rtl_params.c:91-104",
        "NAV_ACC_RAD": "src/modules/navigator/navigator_params.c:57-70; rc.mc_defaults:18",
        "altitude": "src/modules/navigator/rtl.cpp:457-463, :513-546",
        "path": "src/modules/navigator/rtl_direct.cpp (CLIMBING over the position at the "
        "start, MOVE_TO_LOITER, LOITER_DOWN, LOITER_HOLD, LAND)",
        "destination": "src/modules/navigator/rtl.cpp:54-55, :370-467",
    },
)
