"""Tighten a refined path by moving its waypoints along continuous positions (after the A*).

The improved A* (eqs 1-9) can only keep or drop the RRT's waypoints, so its path still has
the RRT's corners wherever they are: often metres off the obstacle they turn around. This
stage moves them, as an elastic band does, and keeps a move only when every leg stays free
(exact segment tests) and the paper's heading-weighted moving cost G (eqs 2-5, the A*'s own
objective: length times ``1 + f(climb change) + f(yaw change)`` per leg) goes down:

* drop a waypoint whose neighbours see each other (the A*'s rule, now after the moves);
* slide a waypoint towards the closest point of the chord between its neighbours, or along
  one of its two legs towards a neighbour, as far as both of its legs stay free (bisection on
  the fraction moved); the chord move is tried first, a leg only when it does not lower G.

Each sweep visits every interior waypoint once; sweeps stop when one gains less than
``min_gain`` of the cost or after ``max_sweeps``. No randomness, so the same input gives the
same path, bit for bit. The result keeps the first and last waypoint and has free legs.
"""

from __future__ import annotations

import math

import numpy as np

from mavplan.planning.astar import _scalar_factor
from mavplan.planning.budget import NO_DEADLINE, Deadline
from mavplan.planning.rrt import _float_segment_test

__all__ = ["path_cost", "tighten_path"]


def _climb_bearing(a, b) -> tuple[float, float | None]:
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    horizontal = math.hypot(dx, dy)
    climb = math.degrees(math.atan2(dz, horizontal))
    length = math.sqrt(horizontal * horizontal + dz * dz)
    if horizontal <= max(1e-9 * length, 1e-3):
        return climb, None  # vertical: keeps the previous heading (as in the A*)
    return climb, math.degrees(math.atan2(dx, dy)) % 360.0


def path_cost(points: list, start_heading_deg: float | None) -> float:
    """The moving cost G of a polyline (eqs 2-5), as :func:`improved_astar` charges it.

    Args:
        points: (k, 3) ENU metres (lists or an array).
        start_heading_deg: the heading at the start, or None (the first leg then costs no
            yaw change).

    Returns:
        Metres weighted by :func:`~mavplan.planning.astar.heading_cost_factor`.
    """
    climb_in = 0.0
    heading = None if start_heading_deg is None else float(start_heading_deg) % 360.0
    total = 0.0
    for a, b in zip(points[:-1], points[1:], strict=True):
        length = math.dist(a, b)
        if length == 0.0:
            continue
        climb, bearing = _climb_bearing(a, b)
        yaw = 0.0
        if heading is not None and bearing is not None:
            yaw = abs((bearing - heading + 180.0) % 360.0 - 180.0)
        total += length * _scalar_factor(min(abs(climb - climb_in), 180.0), yaw)
        climb_in = climb
        if bearing is not None:
            heading = bearing
    return total


def _slide(free, a, v, b, target, steps: int):
    """The farthest point found from v towards target (bisection on the fraction moved) whose
    legs to a and b are both free, or None.

    Sliding along a leg towards its end (target a or b) keeps the new point on that leg, so
    its leg to that end is part of a free leg: only the other leg is tested (as a CONNECT's
    chain of steps relies on one test of the whole run).
    """
    lo, hi = 0.0, 1.0
    best = None
    test_a, test_b = target is not a, target is not b
    for _ in range(steps):
        s = 0.5 * (lo + hi)
        w = (
            v[0] + s * (target[0] - v[0]),
            v[1] + s * (target[1] - v[1]),
            v[2] + s * (target[2] - v[2]),
        )
        if (not test_a or free(a, w)) and (not test_b or free(w, b)):
            lo, best = s, w
        else:
            hi = s
    return best


def tighten_path(
    world,
    waypoints_m,
    start_heading_deg: float | None,
    *,
    max_sweeps: int = 2,
    bisection_steps: int = 4,
    min_gain: float = 1e-3,
    deadline: Deadline = NO_DEADLINE,
) -> np.ndarray:
    """Move and drop interior waypoints while the heading-weighted cost G falls (module doc).

    Args:
        world: answers ``segment_free(a, b)`` (a :class:`mavplan.geometry.World`).
        waypoints_m: (k, 3) ENU metres with free legs (the improved A*'s path).
        start_heading_deg: the vehicle's heading at the start (or None), as for the A*.
        max_sweeps: most passes over the waypoints (>= 0).
        bisection_steps: halvings of the fraction a waypoint slides (>= 1); the last free
            fraction found is kept.
        min_gain: stop when a sweep lowers G by less than this fraction of it.
        deadline: checked before every waypoint; the path found so far is returned when it
            passes (every intermediate path is a valid answer).

    Returns:
        (j, 3) ENU metres, j <= k, same first and last waypoint, every leg free in ``world``,
        G no higher than the input's.
    """
    pts = [tuple(map(float, p)) for p in np.asarray(waypoints_m, dtype=float)]
    cost = path_cost(pts, start_heading_deg)
    free = _float_segment_test(world)  # the points are float tuples
    # A waypoint's moves and their effect on G depend only on the waypoints within two of
    # it, so one that found no move stays unmoved until one of those changes: skipped.
    stuck: dict[tuple, tuple] = {}
    for _ in range(max_sweeps):
        before = cost
        i = 1
        while i < len(pts) - 1:
            if deadline.passed():
                return np.array(pts)
            a, v, b = pts[i - 1], pts[i], pts[i + 1]
            window = tuple(pts[max(0, i - 2) : i + 3])
            if stuck.get(v) == window:
                i += 1
                continue
            if free(a, b):
                trial = pts[:i] + pts[i + 1 :]
                trial_cost = path_cost(trial, start_heading_deg)
                if trial_cost < cost:
                    pts, cost = trial, trial_cost
                    continue
            # Slide v towards the closest point of chord a-b, or along one of its legs.
            ab = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
            ab2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2]
            t = 0.0
            if ab2 > 0.0:
                t = ((v[0] - a[0]) * ab[0] + (v[1] - a[1]) * ab[1] + (v[2] - a[2]) * ab[2]) / ab2
                t = min(max(t, 0.0), 1.0)
            c = (a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2])
            best_trial = None
            for target in (c, a, b):
                w = _slide(free, a, v, b, target, bisection_steps)
                if w is None:
                    continue
                trial = pts[:i] + [w] + pts[i + 1 :]
                trial_cost = path_cost(trial, start_heading_deg)
                if trial_cost < cost:
                    best_trial = (trial_cost, trial)
                    break  # the chord move first; along a leg only when it fails
            if best_trial is not None:
                cost, pts = best_trial
            else:
                stuck[v] = window
            i += 1
        if before - cost <= min_gain * before:
            break
    return np.array(pts)
