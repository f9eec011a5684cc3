"""The planners ``planner.algorithm`` names: one table, one signature, one result type.

Every entry runs a search and its refinement on arrays and returns a :class:`PlannerResult`;
the pipeline only looks the name up (``PLANNERS[name].run(...)``), and the scenario
validation and the CLI take the names from :data:`ALGORITHMS`. Adding a planner is one
function with :data:`PlannerFn`'s signature and one entry in :data:`PLANNERS`.

=============  =====================================================================
name           what runs
=============  =====================================================================
multi-rrt      the paper's: bidirectional multi-RRT, improved A*, then the path is
               tightened (:func:`~mavplan.planning.shortcut.tighten_path`)
rrt            single-tree RRT, then the same refinement
rrt-dijkstra   the paper's Table 4 baseline: RRT, then Dijkstra over the RRT graph
=============  =====================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from mavplan.planning.astar import drop_collinear_interior, improved_astar
from mavplan.planning.budget import Deadline
from mavplan.planning.rrt import basic_rrt, multi_rrt
from mavplan.planning.shortcut import tighten_path
from mavplan.planning.status import PlannerStatus, RrtResult

__all__ = ["ALGORITHMS", "PLANNERS", "Planner", "PlannerFn", "PlannerResult"]


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """What every planner returns.

    Attributes:
        algorithm: the planner's name in :data:`PLANNERS`.
        status: why the search stopped (``EXACT_SOLUTION`` when ``path`` is set).
        search_path: (k, 3) ENU metres, the search's own polyline (the RRT path), or None.
        path: (j, 3) ENU metres, the refined path the Bezier stage smooths, or None.
        iterations: search iterations run.
        tree_sizes: node count of each search tree.
        stage_times_s: seconds per stage, in order (``rrt``, ``astar``, ``shortcut``, or
            ``rrt``, ``dijkstra``).
        summary: one sentence for messages: what was found or tried.
        stage_paths: (n, 3) ENU metres, the path after each refinement stage that has one
            (``astar``, ``shortcut``; the last is ``path``).
        rrt: the RRT search's own result (trees: nodes, parents, sizes), for figures.
    """

    algorithm: str
    status: PlannerStatus
    search_path: np.ndarray | None
    path: np.ndarray | None
    iterations: int
    tree_sizes: tuple[int, ...]
    stage_times_s: dict[str, float] = field(default_factory=dict)
    summary: str = ""
    stage_paths: dict[str, np.ndarray] = field(default_factory=dict)
    rrt: RrtResult | None = None

    @property
    def success(self) -> bool:
        """True when a path was found."""
        return self.status.success and self.path is not None


class PlannerFn(Protocol):
    """The one signature of every planner (all positions ENU metres, headings degrees)."""

    def __call__(
        self,
        world,
        start_m: np.ndarray,
        goal_m: np.ndarray,
        rng: np.random.Generator,
        *,
        step_m: float,
        max_iterations: int,
        start_heading_deg: float | None,
        goal_heading_deg: float | None,
        deadline: Deadline,
    ) -> PlannerResult: ...


@dataclass(frozen=True)
class Planner:
    """One entry of :data:`PLANNERS`: its name, what it is, and the function that runs it."""

    name: str
    description: str
    run: PlannerFn


def _timed_search(search, world, start_m, goal_m, rng, step_m, max_iterations, deadline: Deadline):
    """Run ``search`` under the route's deadline: (its result, the clock before, after)."""
    clock = deadline.clock
    t0 = clock()
    result = search(
        world,
        start_m,
        goal_m,
        rng,
        step_m=step_m,
        max_iterations=max_iterations,
        deadline=deadline.at,
        clock=clock,
    )
    return result, t0, clock()


def _refined(
    name: str,
    search: Callable[..., RrtResult],
    world,
    start_m,
    goal_m,
    rng,
    *,
    step_m,
    max_iterations,
    start_heading_deg,
    goal_heading_deg,
    deadline: Deadline,
) -> PlannerResult:
    clock = deadline.clock
    rrt, t0, t1 = _timed_search(search, world, start_m, goal_m, rng, step_m, max_iterations, deadline)
    times = {"rrt": t1 - t0}
    if not rrt.success or rrt.path is None:
        return PlannerResult(
            name,
            rrt.status,
            None,
            None,
            rrt.iterations,
            rrt.tree_sizes,
            times,
            rrt.summary(),
            rrt=rrt,
        )
    raw = np.asarray(rrt.path, dtype=float)
    # The A* runs over the RRT path's turning points: the collinear nodes of CONNECT runs
    # made its k^2 visibility test 2-4x slower, and since the tightening slides waypoints
    # along their legs they no longer pay for themselves (measured on the bench's scenes:
    # the same or shorter flown paths, except +1.4 % on the random urban field).
    turning = raw[drop_collinear_interior(raw)]
    astar = improved_astar(world, turning, start_heading_deg, goal_heading_deg, deadline=deadline)
    t2 = clock()
    path = tighten_path(world, astar.path, start_heading_deg, deadline=deadline)
    t3 = clock()
    times.update(astar=t2 - t1, shortcut=t3 - t2)
    return PlannerResult(
        name,
        rrt.status,
        raw,
        path,
        rrt.iterations,
        rrt.tree_sizes,
        times,
        rrt.summary().replace(rrt.algorithm, name, 1),
        {"astar": astar.path, "shortcut": path},
        rrt,
    )


def _multi_rrt(world, start_m, goal_m, rng, **limits) -> PlannerResult:
    return _refined("multi-rrt", multi_rrt, world, start_m, goal_m, rng, **limits)


def _rrt(world, start_m, goal_m, rng, **limits) -> PlannerResult:
    return _refined("rrt", basic_rrt, world, start_m, goal_m, rng, **limits)


def _rrt_dijkstra(
    world,
    start_m,
    goal_m,
    rng,
    *,
    step_m,
    max_iterations,
    start_heading_deg,
    goal_heading_deg,
    deadline: Deadline,
) -> PlannerResult:
    from mavplan.planning.baselines import rrt_dijkstra  # scipy: only for this baseline

    search, t0, t1 = _timed_search(
        rrt_dijkstra, world, start_m, goal_m, rng, step_m, max_iterations, deadline
    )
    rrt = search.rrt
    return PlannerResult(
        "rrt-dijkstra",
        search.status,
        None if rrt.path is None else np.asarray(rrt.path, dtype=float),
        None if search.path is None else np.asarray(search.path, dtype=float),
        rrt.iterations,
        rrt.tree_sizes,
        {"rrt": t1 - t0, "dijkstra": 0.0},  # one call: Dijkstra's time is in "rrt"
        search.summary(),
        rrt=rrt,
    )


#: Every planner by the name ``planner.algorithm`` / ``--algorithm`` gives.
PLANNERS: dict[str, Planner] = {
    p.name: p
    for p in (
        Planner("multi-rrt", "multi-RRT + improved A* + tightening (the paper's)", _multi_rrt),
        Planner("rrt", "single-tree RRT + improved A* + tightening", _rrt),
        Planner("rrt-dijkstra", "RRT + Dijkstra over the RRT graph (paper Table 4)", _rrt_dijkstra),
    )
}

#: The names, in table order (what the scenario validation and the CLI accept).
ALGORITHMS: tuple[str, ...] = tuple(PLANNERS)
