"""Improved A* over the RRT path's waypoints (paper sections 3.2 and 3.3, equations 1 to 9).

A path-in, path-out stage: it takes the multi-RRT waypoints and returns the subsequence (first
and last kept) that the heading-weighted cost prefers, dropping waypoints wherever a straight
leg between two of them is collision-free, as in the paper's Tables 1 to 3.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from mavplan.errors import PlanningError
from mavplan.planning.budget import MAX_ASTAR_WAYPOINTS, NO_DEADLINE, Deadline
from mavplan.planning.status import AstarResult

__all__ = ["drop_collinear_interior", "heading_cost_factor", "improved_astar"]

# A leg whose horizontal run is below this fraction of its length (or below 1 mm) is vertical:
# its compass bearing is noise, so it keeps the previous heading.
_VERTICAL_RATIO = 1e-9
_VERTICAL_MIN_M = 1e-3
#: Leg visibility is asked in batches of this many pairs, the deadline checked between them.
_VISIBILITY_CHUNK = 4096
#: The search reads the clock once per this many expansions.
_CLOCK_EVERY = 256


def _angle_term(angle_deg):
    """f(a) of eqs 2-9: sin(a) for a <= 90 deg, 1 + sin(a - 90 deg) for a > 90 deg.

    f rises continuously from 0 (a = 0) through 1 (a = 90) to 2 (a = 180).
    """
    a = np.radians(angle_deg)
    return np.where(angle_deg <= 90.0, np.sin(a), 1.0 + np.sin(a - np.pi / 2))


def _scalar_angle_term(angle_deg: float) -> float:
    """:func:`_angle_term` for one float, with the math module (the same values, bit for bit,
    at a tenth of numpy's per-call cost: the tightening evaluates it for every trial move)."""
    a = math.radians(angle_deg)
    return math.sin(a) if angle_deg <= 90.0 else 1.0 + math.sin(a - math.pi / 2)


def _scalar_factor(climb_change_deg: float, yaw_change_deg: float) -> float:
    """:func:`heading_cost_factor` without the argument checks."""
    return 1.0 + _scalar_angle_term(climb_change_deg) + _scalar_angle_term(yaw_change_deg)


def heading_cost_factor(climb_change_deg: float, yaw_change_deg: float) -> float:
    """The bracket of eqs 2-9: 1 + f(climb change) + f(yaw change).

    The four cases of the paper (each angle below or above 90 deg) are one rule per angle:
    f(a) = sin(a) for a <= 90 deg and f(a) = 1 + sin(a - 90 deg) above, so case 1 is
    ``1 + sin(s) + sin(p)`` (eq 2), cases 2 and 3 are the ``2 + ...`` brackets (eqs 3, 4) and
    case 4 is the ``3 + ...`` bracket (eq 5). The factor lies in [1, 5].

    Args:
        climb_change_deg: absolute change of the climb angle, degrees in [0, 180].
        yaw_change_deg: absolute change of the compass heading, degrees in [0, 180].

    Returns:
        The factor that multiplies a leg's length in metres.

    Raises:
        ValueError: an angle that is not finite or outside [0, 180] degrees.

    >>> round(heading_cost_factor(30, 60), 6)   # 1 + sin 30 + sin 60
    2.366025
    >>> round(heading_cost_factor(120, 45), 6)  # 2 + sin 30 + sin 45
    3.207107
    """
    for name, value in (("climb_change_deg", climb_change_deg), ("yaw_change_deg", yaw_change_deg)):
        if not (math.isfinite(value) and 0.0 <= value <= 180.0):
            raise ValueError(
                f"{name} should be an absolute angle in [0, 180] degrees, not {value!r}"
            )
    return _scalar_factor(float(climb_change_deg), float(yaw_change_deg))


def _wrapped_difference_deg(a_deg, b_deg):
    """|a - b| wrapped to [0, 180] degrees."""
    return np.abs((np.asarray(a_deg) - b_deg + 180.0) % 360.0 - 180.0)


def _leg_tables(points: np.ndarray):
    """Length, climb angle and compass bearing of every leg i -> j.

    Returns:
        (dist_m, climb_deg, bearing_deg), each (k, k). climb is the elevation angle in
        [-90, 90] deg and NaN for a zero-length leg; bearing is clockwise from north in
        [0, 360) and NaN for a vertical or zero-length leg.
    """
    delta = points[None, :, :] - points[:, None, :]
    dist_m = np.linalg.norm(delta, axis=2)
    horizontal_m = np.hypot(delta[..., 0], delta[..., 1])
    with np.errstate(invalid="ignore"):
        climb_deg = np.degrees(np.arctan2(delta[..., 2], horizontal_m))
        bearing_deg = np.degrees(np.arctan2(delta[..., 0], delta[..., 1])) % 360.0
    climb_deg[dist_m == 0.0] = np.nan
    vertical = horizontal_m <= np.maximum(_VERTICAL_RATIO * dist_m, _VERTICAL_MIN_M)
    bearing_deg[vertical] = np.nan
    return dist_m, climb_deg, bearing_deg


def drop_collinear_interior(points: np.ndarray) -> np.ndarray:
    """Indices of the waypoints to keep when dropping interior ones on a straight run.

    A waypoint exactly between its neighbours on one line adds no leg the A* could not
    make from the run's ends (a sub-segment of a free leg is free), so only the turning
    points and the ends are needed when there are too many waypoints.
    """
    if len(points) == 2:
        return np.array([0, 1])
    d_in = points[1:-1] - points[:-2]
    d_out = points[2:] - points[1:-1]
    # np.cross's formula, written out (np.cross costs more per call than the arithmetic).
    (ax, ay, az), (bx, by, bz) = d_in.T, d_out.T
    cross = np.linalg.norm(
        np.stack((ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx), 1), axis=1
    )
    forward = np.einsum("ij,ij->i", d_in, d_out) > 0.0
    scale = np.linalg.norm(d_in, axis=1) * np.linalg.norm(d_out, axis=1)
    straight = forward & (cross <= 1e-12 * np.maximum(scale, 1e-300))
    return np.concatenate(([0], 1 + np.flatnonzero(~straight), [len(points) - 1]))


def improved_astar(
    world,
    waypoints_m,
    start_heading_deg: float | None,
    goal_heading_deg: float | None,
    *,
    deadline: Deadline = NO_DEADLINE,
) -> AstarResult:
    """Keep the subsequence of the RRT waypoints with the least heading-weighted cost (eqs 1-9).

    The graph has an edge i -> j (i < j) between any two waypoints whose straight leg is
    collision-free (all pairs tested in one batched ``world.segments_free`` call). A leg's
    cost is its length times :func:`heading_cost_factor` of

    * the climb change: |climb angle of the leg - climb angle of the incoming leg| (the
      incoming climb angle is 0 at the start: the vehicle starts level), and
    * the yaw change: the wrapped |compass bearing of the leg - current heading|, where the
      current heading is ``start_heading_deg`` at the start and afterwards the bearing of
      the incoming leg. A vertical leg has no bearing: it costs no yaw change and keeps the
      previous heading. With ``start_heading_deg=None`` the first leg costs no yaw change.

    The estimate H (eqs 6-9) of a node is the straight line from the node to the goal,
    weighted by the same factor of its climb change against the incoming leg and of the yaw
    change between its bearing and ``goal_heading_deg`` (or, when that is ``None``, the
    current heading). H = 0 at the goal. Because a leg's cost depends on the incoming
    direction, search states are (node, incoming climb angle, heading), not nodes alone.
    As in the paper (section 3.2, steps 1-4) a state on the closed list is never reopened.

    H is not admissible in general (the paper's choice): its angle terms charge for turning
    onto the straight line to the goal and onto the goal heading, which the true remaining
    cost may never pay (G never charges the goal heading, and a path can spread a turn over
    several legs more cheaply). So the search is best-first guided by H: the result is
    always a collision-free subsequence from the first to the last waypoint, but its cost
    G can be higher than the least cost over all such subsequences, and a goal heading
    steers which one is found.

    Args:
        world: answers ``segments_free(A, B)`` (a :class:`mavplan.geometry.World`).
        waypoints_m: (k, 3) ENU metres, the RRT path from start to goal (k >= 1).
        start_heading_deg: the vehicle's heading at the start, degrees clockwise from
            north, or ``None`` when it does not matter.
        goal_heading_deg: the wanted heading at the goal, degrees clockwise from north, or
            ``None``.
        deadline: checked between visibility batches and every 256 expansions; when it
            passes, :class:`~mavplan.planning.budget.PlanningTimeout` is raised.

    Returns:
        An :class:`AstarResult`: the kept waypoints (first and last included), their
        indices into ``waypoints_m`` and the moving cost G at the goal.

    Raises:
        ValueError: waypoints that are not a (k, 3) finite array, or a non-finite heading.
        PlanningError: no chain of free legs joins the first and last waypoint (the input
            path itself is not collision-free in ``world``), or more than
            ``MAX_ASTAR_WAYPOINTS`` waypoints that are not on straight runs.
    """
    points = np.array(waypoints_m, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(
            f"waypoints_m should be a (k, 3) array with k >= 1, not shape {points.shape}"
        )
    if not np.all(np.isfinite(points)):
        raise ValueError("waypoints_m should be finite ENU metres; it contains NaN or inf")
    for name, value in (
        ("start_heading_deg", start_heading_deg),
        ("goal_heading_deg", goal_heading_deg),
    ):
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{name} should be finite degrees or None, not {value!r}")
    k = len(points)
    if k == 1:
        return AstarResult(points.copy(), np.array([0]), 0.0, 0)
    start_heading = None if start_heading_deg is None else float(start_heading_deg) % 360.0
    goal_heading = None if goal_heading_deg is None else float(goal_heading_deg) % 360.0
    if k == 2:
        return _one_leg(world, points, start_heading, deadline)

    original = None
    if k > MAX_ASTAR_WAYPOINTS:
        original = drop_collinear_interior(points)
        if len(original) > MAX_ASTAR_WAYPOINTS:
            raise PlanningError(
                f"improved A*: the RRT path has {len(original)} turning waypoints, more than "
                f"the {MAX_ASTAR_WAYPOINTS} it accepts (a larger planner.step gives fewer)"
            )
        points = points[original]
        k = len(points)

    dist_m, climb_deg, bearing_deg = _leg_tables(points)
    first, second = np.triu_indices(k, 1)
    visible = np.zeros((k, k), dtype=bool)
    for s0 in range(0, len(first), _VISIBILITY_CHUNK):
        deadline.check("improved A*")
        f, t = first[s0 : s0 + _VISIBILITY_CHUNK], second[s0 : s0 + _VISIBILITY_CHUNK]
        visible[f, t] = np.asarray(world.segments_free(points[f], points[t]), dtype=bool)
    tables = (points, dist_m, climb_deg, bearing_deg, visible, start_heading, goal_heading)
    # A vertical or zero-length leg carries the previous heading (or climb) through, so the
    # state after it is not fixed by the leg alone: only then is the general search needed.
    if np.isnan(bearing_deg[visible]).any():
        result = _search_general(*tables, deadline)
    else:
        result = _search_by_leg(*tables, deadline)
    if original is not None:
        indices = original[result.indices]
        result = AstarResult(result.path, indices, result.cost, result.expansions)
    return result


def _one_leg(
    world, points: np.ndarray, start_heading: float | None, deadline: Deadline
) -> AstarResult:
    """:func:`improved_astar` for two waypoints, without the tables: the search pops the
    start, then the goal over the one leg (two expansions), or finds no chain.

    A quarter of a millisecond less per call, which is most of the A*'s time on a leg with a
    clear line (every leg of a sparse field, the short legs of a route with stops).
    """
    deadline.check("improved A*")
    if not world.segment_free(points[0], points[1]):
        raise _no_chain_error(np.zeros((2, 2), dtype=bool))
    dx, dy, dz = (points[1] - points[0]).tolist()
    # As _leg_tables' norm computes it (not math.dist, which does not underflow): a leg of
    # 1e-284 m is then 0 m here too, and the cost the same as the general search's.
    length_m = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length_m == 0.0:
        return AstarResult(points.copy(), np.array([0, 1]), 0.0, 2)
    horizontal_m = math.hypot(dx, dy)
    climb_change = abs(math.degrees(math.atan2(dz, horizontal_m)))  # the vehicle starts level
    yaw_change = 0.0  # no start heading, or a vertical leg (no bearing): no yaw change
    if start_heading is not None and horizontal_m > max(
        _VERTICAL_RATIO * length_m, _VERTICAL_MIN_M
    ):
        bearing = math.degrees(math.atan2(dx, dy)) % 360.0
        yaw_change = abs((bearing - start_heading + 180.0) % 360.0 - 180.0)
    # Eqs 2-5 for the one leg.
    cost = length_m * _scalar_factor(climb_change, yaw_change)
    return AstarResult(points.copy(), np.array([0, 1]), cost, 2)


def _no_chain_error(visible: np.ndarray) -> PlanningError:
    """The error for a waypoint graph in which the goal cannot be reached."""
    k = len(visible)
    blocked = [i for i in range(k - 1) if not visible[i, i + 1]]
    return PlanningError(
        f"improved A*: no chain of collision-free legs joins waypoint 0 to waypoint {k - 1}; "
        f"the input path's legs {blocked} are not free in this world"
    )


def _search_by_leg(
    points: np.ndarray,
    dist_m: np.ndarray,
    climb_deg: np.ndarray,
    bearing_deg: np.ndarray,
    visible: np.ndarray,
    start_heading: float | None,
    goal_heading: float | None,
    deadline: Deadline = NO_DEADLINE,
) -> AstarResult:
    """The search of :func:`improved_astar` when every free leg has a climb angle and a bearing.

    Then the state reached over a leg i -> j is (j, climb angle of i -> j, bearing of i -> j),
    fixed by the leg alone, so the cost of every leg pair i -> j -> l (eqs 2-5) and the
    estimate H of every leg (eqs 6-9) are computed once here with numpy, and the A* loop
    runs over plain lists. Legs with the same (node, climb, bearing), as along a straight
    line, share one state, exactly as the general search's state tuples do; the pops,
    tie-breaks and results are those of :func:`_search_general`.

    Args:
        points: (k, 3) ENU metres, k >= 2.
        dist_m, climb_deg, bearing_deg: (k, k) leg tables from :func:`_leg_tables`.
        visible: (k, k) bool, free legs i -> j (i < j); none of them vertical or zero-length.
        start_heading: degrees in [0, 360) or ``None``.
        goal_heading: degrees in [0, 360) or ``None``.

    Returns:
        The :class:`AstarResult` of :func:`improved_astar`.

    Raises:
        PlanningError: the goal cannot be reached over free legs.
    """
    k = len(points)
    goal = k - 1
    # Legs in row-major order: grouped by origin, destinations increasing (the general
    # search's successor order, which sets the insertion counter and so the tie-breaks).
    leg_from, leg_to = np.nonzero(visible)
    n_legs = len(leg_from)
    leg_m = dist_m[leg_from, leg_to]
    leg_climb = climb_deg[leg_from, leg_to]
    leg_bearing = bearing_deg[leg_from, leg_to]
    out_first = np.searchsorted(leg_from, np.arange(k + 1))  # legs out of n: [n], [n + 1]

    # Leg pairs (incoming leg, outgoing leg); the start is a pseudo incoming leg numbered
    # n_legs (climb 0: the vehicle starts level), its pairs last.
    n_out = out_first[leg_to + 1] - out_first[leg_to]
    n_out = np.append(n_out, out_first[1] - out_first[0])
    pair_first = np.zeros(n_legs + 2, dtype=np.intp)
    np.cumsum(n_out, out=pair_first[1:])
    pair_in = np.repeat(np.arange(n_legs + 1), n_out)
    in_out_first = np.append(out_first[leg_to], out_first[0])
    pair_out = in_out_first[pair_in] + (np.arange(pair_first[-1]) - pair_first[pair_in])
    in_climb = np.append(leg_climb, 0.0)[pair_in]
    in_bearing = np.append(leg_bearing, 0.0)[pair_in]  # the start's entry is replaced below
    out_m, out_climb, out_bearing = leg_m[pair_out], leg_climb[pair_out], leg_bearing[pair_out]
    climb_change = np.abs(out_climb - in_climb)
    yaw_change = _wrapped_difference_deg(out_bearing, in_bearing)
    from_start = pair_in == n_legs
    if start_heading is None:
        yaw_change[from_start] = 0.0  # no start heading: the first leg costs no yaw change
    else:
        yaw_change[from_start] = _wrapped_difference_deg(out_bearing[from_start], start_heading)
    # Eqs 2-5: the leg's share of G, Dis * (1 + f(climb change) + f(yaw change)).
    pair_cost = out_m * (1.0 + _angle_term(climb_change) + _angle_term(yaw_change))

    # Eqs 6-9: H after each leg i -> j, from the straight line j -> goal (that line may be
    # blocked, vertical or of zero length: it is an estimate, as in the general search).
    to_goal_climb = climb_deg[leg_to, goal]
    h_climb = np.abs(np.where(np.isnan(to_goal_climb), leg_climb, to_goal_climb) - leg_climb)
    reference = leg_bearing if goal_heading is None else goal_heading
    h_yaw = np.nan_to_num(_wrapped_difference_deg(bearing_deg[leg_to, goal], reference), nan=0.0)
    leg_h = dist_m[leg_to, goal] * (1.0 + _angle_term(h_climb) + _angle_term(h_yaw))
    leg_h[leg_to == goal] = 0.0

    # One state per distinct (node, climb, bearing): the general search's state tuples
    # compare by value, so equal legs (collinear predecessors) must share a state.
    state_of_leg = np.arange(n_legs)
    order = np.lexsort((leg_bearing, leg_climb, leg_to))
    same = (
        (np.diff(leg_to[order]) == 0)
        & (np.diff(leg_climb[order]) == 0.0)
        & (np.diff(leg_bearing[order]) == 0.0)
    )
    if same.any():
        group_start = np.maximum.accumulate(np.where(np.append(False, same), 0, np.arange(n_legs)))
        state_of_leg[order] = order[group_start]

    start = n_legs
    successor = state_of_leg[pair_out].tolist()
    cost = pair_cost.tolist()
    first_pair = pair_first.tolist()
    h = leg_h.tolist()
    node_of = leg_to.tolist() + [0]
    came_from = [-1] * (n_legs + 1)
    best_g = [math.inf] * (n_legs + 1)
    best_g[start] = 0.0
    closed = [False] * (n_legs + 1)
    counter = 0  # insertion order breaks ties deterministically
    open_heap = [(0.0, counter, start)]
    expansions = 0
    pop, push = heapq.heappop, heapq.heappush
    while open_heap:
        state = pop(open_heap)[2]
        if closed[state]:
            continue
        closed[state] = True
        expansions += 1
        if expansions % _CLOCK_EVERY == 0:
            deadline.check("improved A*")
        if node_of[state] == goal:
            g_goal = best_g[state]
            chain = []
            while state >= 0:
                chain.append(node_of[state])
                state = came_from[state]
            indices = np.array(chain[::-1])
            return AstarResult(points[indices], indices, float(g_goal), expansions)
        g = best_g[state]
        for pair in range(first_pair[state], first_pair[state + 1]):
            nxt = successor[pair]
            if closed[nxt]:
                continue
            g_next = g + cost[pair]
            if g_next < best_g[nxt]:
                best_g[nxt] = g_next
                came_from[nxt] = state
                counter += 1
                push(open_heap, (g_next + h[nxt], counter, nxt))
    raise _no_chain_error(visible)


def _search_general(
    points: np.ndarray,
    dist_m: np.ndarray,
    climb_deg: np.ndarray,
    bearing_deg: np.ndarray,
    visible: np.ndarray,
    start_heading: float | None,
    goal_heading: float | None,
    deadline: Deadline = NO_DEADLINE,
) -> AstarResult:
    """The search of :func:`improved_astar` over (node, incoming climb, heading) states.

    Handles every input, including vertical and zero-length legs (which keep the previous
    heading or climb angle), with numpy work per expansion.

    Args:
        points: (k, 3) ENU metres, k >= 2.
        dist_m, climb_deg, bearing_deg: (k, k) leg tables from :func:`_leg_tables`.
        visible: (k, k) bool, free legs i -> j (i < j).
        start_heading: degrees in [0, 360) or ``None``.
        goal_heading: degrees in [0, 360) or ``None``.

    Returns:
        The :class:`AstarResult` of :func:`improved_astar`.

    Raises:
        PlanningError: the goal cannot be reached over free legs.
    """
    k = len(points)
    goal = k - 1
    # Per-node line to the goal for H (eqs 6-9).
    to_goal_m = dist_m[:, goal]
    to_goal_climb = climb_deg[:, goal]
    to_goal_bearing = bearing_deg[:, goal]

    # State: (node, incoming climb angle, heading); heading None = not known/not charged.
    start_state = (0, 0.0, start_heading)
    best_g = {start_state: 0.0}
    came_from: dict[tuple, tuple | None] = {start_state: None}
    closed: set[tuple] = set()
    counter = 0  # insertion order breaks ties deterministically
    open_heap = [(0.0, counter, start_state)]
    expansions = 0
    while open_heap:
        _, _, state = heapq.heappop(open_heap)
        if state in closed:
            continue
        closed.add(state)
        expansions += 1
        if expansions % _CLOCK_EVERY == 0:
            deadline.check("improved A*")
        node, climb_in, heading = state
        g = best_g[state]
        if node == goal:
            chain = []
            s: tuple | None = state
            while s is not None:
                chain.append(s[0])
                s = came_from[s]
            indices = np.array(chain[::-1])
            return AstarResult(points[indices], indices, float(g), expansions)

        succ = np.flatnonzero(visible[node])
        if len(succ) == 0:
            continue
        leg_climb = climb_deg[node, succ]
        leg_bearing = bearing_deg[node, succ]
        # A zero-length leg keeps the climb angle; a vertical one keeps the heading.
        new_climb = np.where(np.isnan(leg_climb), climb_in, leg_climb)
        climb_change = np.abs(new_climb - climb_in)
        if heading is None:
            yaw_change = np.zeros(len(succ))
            new_heading = leg_bearing
        else:
            yaw_change = np.nan_to_num(_wrapped_difference_deg(leg_bearing, heading), nan=0.0)
            new_heading = np.where(np.isnan(leg_bearing), heading, leg_bearing)
        # Eqs 2-5: G_j = Dis * (1 + f(climb change) + f(yaw change)) + G_i.
        g_new = g + dist_m[node, succ] * (1.0 + _angle_term(climb_change) + _angle_term(yaw_change))

        # Eqs 6-9: H_j from the straight line j -> goal.
        h_climb = np.abs(
            np.where(np.isnan(to_goal_climb[succ]), new_climb, to_goal_climb[succ]) - new_climb
        )
        reference = np.full(len(succ), goal_heading if goal_heading is not None else np.nan)
        if goal_heading is None:
            reference = new_heading
        h_yaw = np.nan_to_num(_wrapped_difference_deg(to_goal_bearing[succ], reference), nan=0.0)
        h = to_goal_m[succ] * (1.0 + _angle_term(h_climb) + _angle_term(h_yaw))
        h[succ == goal] = 0.0

        for idx, j in enumerate(succ.tolist()):
            hj = new_heading[idx]
            new_state = (j, float(new_climb[idx]), None if np.isnan(hj) else float(hj))
            if new_state in closed:
                continue
            gj = float(g_new[idx])
            if gj < best_g.get(new_state, math.inf):
                best_g[new_state] = gj
                came_from[new_state] = state
                counter += 1
                heapq.heappush(open_heap, (gj + float(h[idx]), counter, new_state))
    raise _no_chain_error(visible)
