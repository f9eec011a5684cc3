"""A return from anywhere on the route (contract section 11; ``docs/failsafe.md``).

A lost link, a low battery or a fence breach makes the autopilot fly home on its own from
wherever it is, by its own rules (:mod:`mavplan.dialects.returns`), not along the mission.
This module checks that return from every point of the flown route: each waypoint and points
along each leg at most ``max(clearance / 2, 5)`` metres apart (the takeoff column included),
each return (climb, straight line, descent, landing) tested exactly (segment tests of
:class:`mavplan.geometry.World`, not sampling) against the obstacles and no-fly zones with the
clearance and against the bounds. It also finds the lowest return altitude (whole metres) that
clears every return; the estimate adds the point of no return from its energy model
(:func:`mavplan.estimate.with_point_of_no_return`).

Two layers: :func:`sample_route`, :func:`check_returns` and :func:`lowest_safe_altitude_m`
take arrays, a world and a return model (no scenario, no I/O); :func:`failsafe_for` gathers
them for a scenario and its flown route into a :class:`FailsafeReport` (``--json``
``failsafe``, the summary line, the vehicle requirement). The final return of ``end: rtl`` is
the same model from one point, the goal (``mavplan.pipeline.rtl_path_m``).

Cost: the returns of all ``n`` points are tested in one vectorised batch of ``4 n`` segments
against the world's spatial grid (each segment meets the few obstacles near it, so
O(n log obstacles)); the lowest safe altitude bisects every point's own lowest altitude at
once, about log2(ceiling) batches, then confirms the maximum with one more.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from mavplan.dialects.returns import RETURN_PARTS, ReturnModel, ReturnTarget
from mavplan.mission.requirements import VehicleRequirement

if TYPE_CHECKING:
    from mavplan import geometry
    from mavplan.scenario import Scenario

__all__ = [
    "FAILSAFE_MODES",
    "FailsafeReport",
    "PointVerdicts",
    "UnsafeStretch",
    "check_returns",
    "failsafe_for",
    "lowest_safe_altitude_m",
    "return_targets",
    "sample_route",
    "unsafe_stretches",
]

#: ``mission.failsafe``.
FAILSAFE_MODES = ("warn", "refuse", "off")
#: Written numbers may lie this far outside a face of the bounds (altitudes in whole cm, lat/lon
#: in 1e-7 degrees) and still count as inside (as the mission check).
BOUNDS_SLACK_M = 0.02
#: The least spacing of the checked points, metres (contract section 11).
MIN_SPACING_M = 5.0


def spacing_m(clearance_m: float) -> float:
    """The largest gap between checked points: ``max(clearance / 2, 5)`` metres."""
    return max(clearance_m / 2.0, MIN_SPACING_M)


def sample_route(route_m: Any, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Every vertex of the polyline ``route_m`` (n, 3) and points along each segment at most
    ``step_m`` apart: ``(points (k, 3), along_m (k,))``, the distance along the route of each."""
    route = np.asarray(route_m, dtype=float).reshape(-1, 3)
    if len(route) == 1:
        return route.copy(), np.zeros(1)
    seg = np.diff(route, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    starts = np.concatenate(([0.0], np.cumsum(lengths)))
    pieces = np.maximum(1, np.ceil(lengths / step_m - 1e-9).astype(int))
    index = np.repeat(np.arange(len(seg)), pieces)
    first = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    frac = (np.arange(len(index)) - np.repeat(first, pieces)) / np.repeat(pieces, pieces)
    points = route[index] + seg[index] * frac[:, None]
    along = starts[index] + lengths[index] * frac
    return np.vstack((points, route[-1:])), np.concatenate((along, starts[-1:]))


#: Points of a run of failing points whose returns are measured for the message.
DISTANCE_SAMPLES = 12


def _spread(point: np.ndarray, most: int) -> np.ndarray:
    """Positions in ``point`` (sorted point numbers, possibly repeated) keeping every
    segment of at most ``most`` points of each run of consecutive points, evenly spread."""
    keep = np.zeros(len(point), dtype=bool)
    unique = np.unique(point)
    runs = np.split(unique, np.flatnonzero(np.diff(unique) != 1) + 1)
    chosen = []
    for run in runs:
        picks = np.linspace(0, len(run) - 1, min(len(run), most)).round().astype(int)
        chosen.append(run[picks])
    keep[np.isin(point, np.concatenate(chosen))] = True
    return np.flatnonzero(keep)


@dataclass(frozen=True)
class PointVerdicts:
    """The returns from each checked point.

    Attributes:
        safe: (n,) bool.
        part: (n,) int: the first segment of the return that fails (an index of
            :data:`~mavplan.dialects.returns.RETURN_PARTS`), -1 when safe.
        out_of_bounds: (n,) bool: it fails by leaving the bounds.
        distance_m: (n,) the smallest distance from the failing return to an obstacle
            (inf when safe, when it only leaves the bounds, or not measured: at most
            :data:`DISTANCE_SAMPLES` points of a run of failing points are).
        obstacle: (n,) the obstacle that distance is to (an index of ``world.obstacles``),
            -1 when not measured.
        destination: (n,) -1 home, else the rally point's index.
        paths_m: (n, 5, 3) the returns.
        blocker_top_z: (n,) the highest top of what is near a failing return (``-inf``:
            not asked, or safe).
    """

    safe: np.ndarray
    part: np.ndarray
    out_of_bounds: np.ndarray
    distance_m: np.ndarray
    obstacle: np.ndarray
    destination: np.ndarray
    paths_m: np.ndarray
    blocker_top_z: np.ndarray


def check_returns(
    world: geometry.World,
    model: ReturnModel,
    params: Mapping[str, float],
    starts_m: Any,
    home: ReturnTarget,
    rally: Sequence[ReturnTarget],
    home_z_m: float,
    *,
    roofs: Mapping[int, int] | None = None,
    near: Mapping[int, int] | None = None,
    distances: bool = True,
    samples: int | None = None,
    blocker_tops: bool = False,
) -> PointVerdicts:
    """Test the return from every one of ``starts_m`` (n, 3).

    Args:
        world: the obstacles (and no-fly zones) with the clearance, and the bounds.
        model, params: the autopilot's return and the parameters assumed.
        home, rally, home_z_m: where it may return to (:func:`return_targets`).
        roofs: {destination (-1 home, else rally index): the obstacle it lands on}: the
            descent and landing there may touch that obstacle, and only that one.
        near: {point index: obstacle}: points of the route that are themselves allowed
            closer than the clearance to that obstacle (a landing column onto a roof); the
            climb from them is tested without it.
        distances: also measure the failing returns' smallest distance and obstacle.
        samples: measure at most this many points of each run of failing points (None:
            every one).
        blocker_tops: also find, for each failing point, the highest top of the obstacles
            near its failing segments (:attr:`PointVerdicts.blocker_top_z`).
    """
    paths = model.paths_m(starts_m, home, rally, home_z_m, params)
    pts = paths.points_m
    n = len(pts)
    lo = np.asarray(world.bounds.min_m, dtype=float)
    hi = np.asarray(world.bounds.max_m, dtype=float)
    inside = np.all((pts >= lo - BOUNDS_SLACK_M) & (pts <= hi + BOUNDS_SLACK_M), axis=2)
    # A segment lies in the box when both ends do; the first end outside names the part.
    seg_out = ~(inside[:, :-1] & inside[:, 1:])
    a = np.clip(pts[:, :-1], lo, hi).reshape(-1, 3)
    b = np.clip(pts[:, 1:], lo, hi).reshape(-1, 3)
    free = np.ones(len(a), dtype=bool)
    # Which world each segment is tested in: -1 the whole one, else without that obstacle.
    skip_2d = np.full((n, 4), -1)
    for dest, roof in (roofs or {}).items():
        skip_2d[paths.destination == dest, 2:] = roof
    for k, obstacle in (near or {}).items():
        skip_2d[k, 0] = obstacle
    skip = skip_2d.reshape(-1)
    moving = np.any(np.abs(b - a) > 1e-9, axis=1)
    # The descents at one destination from one altitude are one column: test it once (the
    # first point's), and copy the answer to the others.
    key = paths.destination * 1e7 + np.round(paths.return_z_m * 1e3)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    copy_2d = np.full((n, 4), -1)
    for k in (2, 3):
        copy_2d[:, k] = first[inverse] * 4 + k
    copy_of = copy_2d.reshape(-1)
    own = (copy_of < 0) | (copy_of == np.arange(4 * n))
    for s in np.unique(skip):
        rows = np.flatnonzero((skip == s) & moving & own)
        if len(rows):
            w = world if s < 0 else world.without(int(s))
            free[rows] = w.segments_free(a[rows], b[rows])
    copies = np.flatnonzero(~own)
    free[copies] = free[copy_of[copies]]
    hit = ~free.reshape(n, 4) & ~seg_out
    bad = hit | seg_out
    safe = ~bad.any(axis=1)
    part = np.where(safe, -1, np.argmax(bad, axis=1))
    out = ~safe & seg_out[np.arange(n), np.maximum(part, 0)]
    dist = np.full(n, np.inf)
    which = np.full(n, -1)
    if distances and hit.any():
        from mavplan.geometry.world import segments_nearest_obstacle  # noqa: PLC0415

        # The failing points' returns, at most DISTANCE_SAMPLES of each run (evenly spread):
        # for the message, the obstacle and about the smallest distance.
        rows = np.flatnonzero(hit.reshape(-1))
        if samples is not None:
            rows = rows[_spread(rows // 4, samples)]
        for s in np.unique(skip[rows]):
            sel = rows[skip[rows] == s]
            w = world if s < 0 else world.without(int(s))
            index, d = segments_nearest_obstacle(w, a[sel], b[sel])
            index = np.where((s >= 0) & (index >= s), index + 1, index)  # the world's numbers
            point = sel // 4
            for k in np.argsort(-d):  # the nearest last: it wins
                if d[k] <= dist[point[k]]:
                    dist[point[k]], which[point[k]] = d[k], index[k]
    tops = np.full(n, -np.inf)
    if blocker_tops and hit.any():
        from mavplan.geometry.world import segments_candidate_tops  # noqa: PLC0415

        rows = np.flatnonzero(hit.reshape(-1))
        np.maximum.at(tops, rows // 4, segments_candidate_tops(world, a[rows], b[rows]))
    return PointVerdicts(safe, part, out, dist, which, paths.destination, pts, tops)


#: Starts tested at once while narrowing the lowest safe altitude.
CHUNK = 48


def lowest_safe_altitude_m(
    world: geometry.World,
    model: ReturnModel,
    params: Mapping[str, float],
    starts_m: Any,
    home: ReturnTarget,
    rally: Sequence[ReturnTarget],
    home_z_m: float,
    *,
    roofs: Mapping[int, int] | None = None,
    near: Mapping[int, int] | None = None,
    known: tuple[float, PointVerdicts] | None = None,
) -> int | None:
    """The lowest return altitude parameter, in whole metres from 0 up, with which the return
    from every one of ``starts_m`` is clear; None when none up to the ceiling is.

    The highest altitude tried is the one whose return line reaches the top of the bounds
    above the lowest reference (home, or the lowest destination for an autopilot measuring
    above the destination): higher returns leave the bounds.

    Every start's own lowest clear altitude is searched at once, one batch a step, on the
    rule that a higher return clears more (true of obstacles standing on the ground; for
    ``rtl_altitude: auto`` the report's check at the answer confirms it). ``known``:
    ``(altitude, verdicts)``, the test already made of every start at the assumed altitude
    (the report's, with :attr:`PointVerdicts.blocker_top_z`): when some are blocked
    there, only those are searched, above it. A blocked return tries next the altitude whose
    line is the clearance above the top of what blocks it (the answer for an obstacle
    standing on the ground), then one metre lower to confirm; else it bisects.
    """
    starts = np.atleast_2d(np.asarray(starts_m, dtype=float))
    n = len(starts)
    refs = [home_z_m] + [t.surface_z_m for t in rally]
    top = int(math.ceil(float(world.bounds.max_m[2]) - min(refs)))
    # Each start's own lowest clear altitude, all starts searched at once (the model takes
    # an altitude per start): low blocked (-1: below 0), high clear (top: not yet tested).
    low = np.full(n, -1)
    high = np.full(n, top)
    tested_top = np.zeros(n, dtype=bool)
    if known is not None:
        alt_m, first = known
        safe = first.safe
        high[safe] = min(top, int(math.ceil(alt_m)))
        tested_top[safe] = True
        low[~safe] = min(top, int(math.floor(alt_m)))
    c = world.clearance_m

    def test(alts: np.ndarray, rows: np.ndarray) -> PointVerdicts:
        p: dict[str, Any] = dict(params)
        p[model.altitude_param] = alts.astype(float) * model.altitude_param_per_m
        return check_returns(
            world, model, p, starts[rows], home, rally, home_z_m,
            roofs=roofs, near=_subset(near, rows), distances=False, blocker_tops=True,
        )

    def guesses(v: PointVerdicts, alts: np.ndarray, rows: np.ndarray) -> np.ndarray:
        del rows
        # A return blocked by an obstacle standing on the ground clears it once its line is
        # the clearance above the top: the altitude to try next (else -1).
        dest_z = np.array([home_z_m] + [t.surface_z_m for t in rally])[v.destination + 1]
        ref = home_z_m if model.altitude_reference == "home" else dest_z
        g = np.ceil(v.blocker_top_z + c - ref - 1e-9)
        return np.where(np.isfinite(g) & (g > alts), g, -1).astype(int)

    # Only the starts blocked at the assumed altitude can raise the answer above it; when
    # every start is clear there, all are searched below it.
    blocked = np.flatnonzero(low >= 0)
    rows = blocked if len(blocked) else np.arange(n)
    guess = np.full(n, -1)
    if len(blocked) and known is not None:
        guess = guesses(known[1], low, np.arange(n))
    confirming = np.zeros(n, dtype=bool)
    searched = rows

    def step(rows: np.ndarray, floor: int) -> bool:
        """Test ``rows`` at their next altitude; False: one is blocked at the ceiling."""
        g = guess[rows]
        mid = (np.maximum(low[rows], floor - 1) + high[rows]) // 2
        alts = np.where((g > low[rows]) & (g < high[rows]), g, mid)
        alts = np.where(high[rows] - low[rows] <= 1, high[rows], alts)  # top, to confirm
        v = test(alts, rows)
        ok = v.safe
        if np.any(~ok & (alts >= top)):
            return False  # blocked at the ceiling: no return altitude clears it
        high[rows[ok]] = alts[ok]
        tested_top[rows[ok]] = True
        low[rows[~ok]] = alts[~ok]
        # Next: one metre below a clear guess (is it the lowest?), bisecting after that; for
        # a blocked one the top of what blocks it now.
        was_guess = (g == alts) & ~confirming[rows]
        guess[rows] = np.where(ok, np.where(was_guess, alts - 1, -1), guesses(v, alts, rows))
        confirming[rows] = ok & was_guess
        return True

    while True:
        # The answer is at least one above the highest blocked altitude: a start already
        # clear at or below that needs no lower bound of its own.
        floor = int(low[searched].max()) + 1
        open_ = (high[rows] - low[rows] > 1) & (high[rows] > floor)
        rows = rows[open_ | ((high[rows] == top) & ~tested_top[rows])]
        if not len(rows):
            break
        # The answer is the largest of the starts' own lowest altitudes: only the starts
        # whose bound is the largest can decide it, so they are narrowed first (a start
        # confirmed at the largest bound ends the search).
        largest = int(high[searched].max())
        decided = (high[searched] == largest) & (high[searched] - low[searched] <= 1)
        if np.any(decided & tested_top[searched]):
            break
        chosen = rows[high[rows] == int(high[rows].max())]
        # Confirming (one metre below a clear guess): a chunk at a time, one blocked ends it.
        size = CHUNK if confirming[chosen].all() else len(chosen)
        for k0 in range(0, len(chosen), size):
            if not step(chosen[k0 : k0 + size], floor):
                return None
            done = (high[chosen] == largest) & (high[chosen] - low[chosen] <= 1)
            if np.any(done & ~confirming[chosen]):
                break

    searched = blocked if len(blocked) else np.arange(n)
    return int(high[searched].max()) if len(searched) else 0


def _subset(near: Mapping[int, int] | None, rows: np.ndarray) -> dict[int, int] | None:
    if not near:
        return None
    position = {int(r): k for k, r in enumerate(rows)}
    return {position[i]: o for i, o in near.items() if i in position}


@dataclass(frozen=True)
class UnsafeStretch:
    """Consecutive checked points from which a return is not clear.

    Attributes:
        from_m, to_m: distances along the flown route (from the start on the ground).
        obstacle: index into the scenario's ``planning_obstacles()``; -1: it leaves the bounds.
        label: how messages name it (``obstacles[3] "tower" (box)``, ``the bounds``).
        distance_m: the smallest distance from any of these returns to it.
        part: what fails first in words (``the straight line``).
        destination: -1 home, else the rally point's index (of the worst return).
    """

    from_m: float
    to_m: float
    obstacle: int
    label: str
    distance_m: float | None
    part: str
    destination: int

    def as_json(self) -> dict[str, Any]:
        return {
            "from_m": round(self.from_m, 1),
            "to_m": round(self.to_m, 1),
            "obstacle": self.label,
            "obstacle_index": self.obstacle,
            "distance_m": None if self.distance_m is None else round(self.distance_m, 2),
            "part": self.part,
            "destination": "home" if self.destination < 0 else f"rally[{self.destination}]",
        }


_KINDS = ("box", "cylinder", "sphere", "prism", "circle", "polygon")


def short_label(label: str) -> str:
    """An obstacle's label without its kind, as the contract's messages quote it:
    ``obstacles[3] "tower" (box)`` -> ``obstacles[3] "tower"``."""
    for kind in _KINDS:
        if label.endswith(f" ({kind})"):
            return label[: -len(kind) - 3]
    return label


def unsafe_stretches(safe: np.ndarray, along_m: np.ndarray) -> list[tuple[int, int]]:
    """Runs of consecutive unsafe points: ``[(first, last), ...]`` point indices."""
    bad = ~np.asarray(safe, dtype=bool)
    edges = np.diff(np.concatenate(([0], bad.astype(int), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


@dataclass(frozen=True)
class FailsafeReport:
    """The failsafe check of one planned mission (``--json`` ``failsafe``).

    Attributes:
        mode: ``warn``, ``refuse`` or ``off`` (``mission.failsafe``).
        autopilot: whose return model it is.
        rtl_altitude_m: the return altitude assumed (``mission.rtl_altitude``, the lowest
            safe one for ``auto``, else the autopilot's default).
        auto: ``mission.rtl_altitude: auto``.
        altitude_param: the parameter holding it (``RTL_ALT``, ``RTL_RETURN_ALT``).
        destination_rules: how the destination is chosen, in words, with the parameters.
        checked_points: how many points of the route were checked.
        spacing_m: the largest gap between them.
        unsafe: the unsafe stretches.
        min_safe_rtl_altitude_m: the lowest return altitude (whole metres) that clears every
            return; None when none fits inside the bounds.
        point_of_no_return_m: distance along the route from which the usable battery no longer
            brings the vehicle back to its destination; None when it always does or before
            the estimate gave it (:func:`mavplan.estimate.with_point_of_no_return`).
        route_length_m: the flown route's length.
        along_m, safe: each checked point's distance along the route and verdict (for views).
        route_m: the flown route (for views).
        paths_m: (n, 5, 3) the return from each checked point at ``rtl_altitude_m``.
        requirements: what the vehicle's parameters must be for this check to hold (a
            ``rtl_altitude: auto`` return altitude, ``equals``; contract section 10).
    """

    mode: str
    autopilot: str
    rtl_altitude_m: float
    auto: bool
    altitude_param: str
    destination_rules: dict[str, Any]
    checked_points: int
    spacing_m: float
    unsafe: tuple[UnsafeStretch, ...]
    min_safe_rtl_altitude_m: int | None
    point_of_no_return_m: float | None
    route_length_m: float
    along_m: np.ndarray = field(repr=False, compare=False)
    safe: np.ndarray = field(repr=False, compare=False)
    route_m: np.ndarray = field(repr=False, compare=False)
    paths_m: np.ndarray = field(repr=False, compare=False)
    requirements: tuple[VehicleRequirement, ...] = ()

    @property
    def ok(self) -> bool:
        """Every return is clear and the route stays short of its point of no return."""
        return not self.unsafe and self.point_of_no_return_m is None

    def unsafe_spans_m(self) -> list[tuple[float, float]]:
        """The unsafe stretches as (from_m, to_m)."""
        return [(s.from_m, s.to_m) for s in self.unsafe]

    def summary_line(self) -> str:
        """The summary's one line (contract section 11)."""
        alt = f"{self.altitude_param} {self.rtl_altitude_m:g} m"
        if not self.unsafe:
            line = f"a failsafe return is clear from every point of the route ({alt})"
        else:
            worst = min(self.unsafe, key=lambda s: s.distance_m if s.distance_m is not None else 0)
            spans = ", ".join(f"{s.from_m:.0f}-{s.to_m:.0f}" for s in self.unsafe)
            what = "leave the bounds" if worst.obstacle < 0 else f"hit {worst.label}"
            line = f"a failsafe return from {spans} m along the route would {what} at {alt}"
            if self.min_safe_rtl_altitude_m is not None:
                line += (
                    f"; {self.altitude_param} {self.min_safe_rtl_altitude_m} m clears every return"
                )
            else:
                line += "; no return altitude inside the bounds clears every return"
        if self.point_of_no_return_m is not None:
            line += (
                f"; past {self.point_of_no_return_m:.0f} m along the route the battery no "
                "longer brings it back"
            )
        return line

    def as_json(self) -> dict[str, Any]:
        """The ``--json`` ``failsafe`` object (contract section 11)."""
        return {
            "mode": self.mode,
            "autopilot": self.autopilot,
            "rtl_altitude_m": self.rtl_altitude_m,
            "rtl_altitude_auto": self.auto,
            "altitude_param": self.altitude_param,
            "destination": self.destination_rules,
            "checked_points": self.checked_points,
            "spacing_m": self.spacing_m,
            "unsafe": [s.as_json() for s in self.unsafe],
            "min_safe_rtl_altitude_m": self.min_safe_rtl_altitude_m,
            "point_of_no_return_m": (
                None if self.point_of_no_return_m is None else round(self.point_of_no_return_m, 1)
            ),
            "route_length_m": round(self.route_length_m, 1),
            "ok": self.ok,
        }


# ---------------------------------------------------------------------------- a scenario's


def return_model_for(scenario: Scenario) -> ReturnModel | None:
    """The scenario's autopilot's return model (None: unknown autopilot)."""
    from mavplan.dialects import dialect_for  # noqa: PLC0415

    return dialect_for(scenario.vehicle.autopilot).return_model


def return_targets(
    scenario: Scenario, model: ReturnModel
) -> tuple[ReturnTarget, list[ReturnTarget], dict[int, int], float]:
    """``(home, rally, roofs, home_z)``: where the scenario's vehicle may return to, as its
    autopilot reads the written rally items, and the roofs they land on."""
    from mavplan.scenario.geometry_checks import landing_surface  # noqa: PLC0415

    start = np.asarray(scenario.start.position_m, dtype=float)
    home_z = float(start[2])
    home = ReturnTarget((float(start[0]), float(start[1])), 0.0, home_z)
    rally, roofs = [], {}
    for i, point in enumerate(scenario.rally_m):
        surface_z, roof = landing_surface(point, scenario.bounds, scenario.planning_obstacles())
        rally.append(model.rally_target(point, surface_z, home_z))
        if roof >= 0:
            roofs[i] = roof
    return home, rally, roofs, home_z


def params_for(
    scenario: Scenario, model: ReturnModel, rtl_altitude_m: float
) -> dict[str, Any]:
    """The return parameters the plan assumes: the autopilot's defaults with the return
    altitude."""
    return model.params_for(rtl_altitude_m)


def _near_obstacles(world: geometry.World, points: np.ndarray) -> dict[int, int]:
    """{index: obstacle} for the points that are themselves closer than the clearance to an
    obstacle (the columns onto a roof the route lands on)."""
    if not len(world.obstacles):
        return {}
    lo = np.asarray(world.bounds.min_m, dtype=float)
    hi = np.asarray(world.bounds.max_m, dtype=float)
    free = world.points_free(np.clip(points, lo, hi))
    return {int(k): world.nearest_obstacle(points[k])[0] for k in np.flatnonzero(~free)}


def failsafe_for(
    scenario: Scenario,
    route_m: Any,
    *,
    mode: str | None = None,
    world: geometry.World | None = None,
) -> FailsafeReport | None:
    """The failsafe check of the flown route ``route_m`` (from the start on the ground).

    Args:
        scenario: gives the autopilot, ``mission.rtl_altitude`` (a number, ``auto`` or the
            default), ``mission.failsafe``, the obstacles, bounds and rally points.
        route_m: the flown route (:func:`mavplan.pipeline.flown_geometry_m`).
        mode: overrides ``mission.failsafe``.
        world: the scenario's world (to reuse its index).

    Returns:
        The :class:`FailsafeReport`; None with ``mission.failsafe: off`` (unless
        ``rtl_altitude: auto`` needs the altitude) or an autopilot without a known return
        model.
    """
    mode = mode or getattr(scenario.mission, "failsafe", "warn")
    model = return_model_for(scenario)
    auto = bool(getattr(scenario.mission, "rtl_altitude_auto", False))
    if model is None or (mode == "off" and not auto):
        return None
    world = world or scenario.world()
    route = np.asarray(route_m, dtype=float).reshape(-1, 3)
    points, along = sample_route(route, spacing_m(scenario.clearance_m))
    home, rally, roofs, home_z = return_targets(scenario, model)
    near = _near_obstacles(world, points)
    base = model.params_for(None)
    if scenario.mission.rtl_altitude_m is not None:
        assumed_m = float(scenario.mission.rtl_altitude_m)
    else:
        assumed_m = model.rtl_altitude_m(base)
    params = model.params_for(assumed_m)
    v = check_returns(
        world, model, params, points, home, rally, home_z, roofs=roofs, near=near,
        samples=DISTANCE_SAMPLES, blocker_tops=True,
    )
    lowest = lowest_safe_altitude_m(
        world, model, base, points, home, rally, home_z, roofs=roofs, near=near,
        known=(assumed_m, v),
    )
    rtl_m = assumed_m
    if auto and lowest is not None:
        rtl_m = float(lowest)
        params = model.params_for(rtl_m)
        v = check_returns(
            world, model, params, points, home, rally, home_z, roofs=roofs, near=near,
            samples=DISTANCE_SAMPLES,
        )
    stretches = []
    for first, last in unsafe_stretches(v.safe, along):
        rows = np.arange(first, last + 1)
        k = int(rows[np.argmin(v.distance_m[rows])])
        part = int(v.part[k])
        dest = int(v.destination[k])
        if not np.isfinite(v.distance_m[k]):
            obstacle, label, d = -1, "the bounds", None
        else:
            obstacle = int(v.obstacle[k])
            label, d = short_label(scenario.obstacle_label(obstacle)), float(v.distance_m[k])
        stretches.append(
            UnsafeStretch(
                float(along[first]), float(along[last]), obstacle, label, d,
                RETURN_PARTS[part], dest,
            )
        )
    pnr = None  # the estimate's energy model gives it (mavplan.estimate.point_of_no_return_m)
    requirements: tuple[VehicleRequirement, ...] = ()
    if auto and lowest is not None:
        requirements = (
            VehicleRequirement(
                model.altitude_param,
                "equals",
                model.altitude_param_value(rtl_m),
                model.altitude_param_value(rtl_m),
                f"mission.rtl_altitude: auto (the lowest return altitude that clears every "
                f"failsafe return: {rtl_m:g} m)",
            ),
        )
    return FailsafeReport(
        mode=mode,
        autopilot=model.autopilot,
        rtl_altitude_m=rtl_m,
        auto=bool(auto),
        altitude_param=model.altitude_param,
        destination_rules=model.destination_rules(params, len(rally)),
        checked_points=len(points),
        spacing_m=spacing_m(scenario.clearance_m),
        unsafe=tuple(stretches),
        min_safe_rtl_altitude_m=lowest,
        point_of_no_return_m=pnr,
        route_length_m=float(along[-1]),
        along_m=along,
        safe=v.safe,
        route_m=route,
        paths_m=v.paths_m,
        requirements=requirements,
    )
