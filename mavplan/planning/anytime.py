"""``planner.quality``: how many independent searches a leg gets, and which one is kept.

One search (a multi-RRT, the improved A* over its path, the tightening) finds one homotopy
class: one side of each building. The tightening then converges inside that class, so what
is left of the gap to a shortest path is the class itself (measured on the random urban
field of 60 prisms: the tightening gains nothing more, a different side of two buildings
gains 3-5 %). More independent searches from the same seed find other classes; the one with
the shortest refined path is kept, and the Bezier and leg stages run only on it.

=========  =========================================================================
quality    what runs, per leg
=========  =========================================================================
fast       one search: the paper's pipeline (the same path as before this setting)
balanced   up to :data:`SEARCHES` ``["balanced"]`` searches, the shortest kept
best       up to :data:`SEARCHES` ``["best"]`` searches, the shortest kept
=========  =========================================================================

Why the refined LENGTH selects, not the A*'s heading-weighted cost G (eqs 2-5): G stays
the objective inside each search (the A* and the tightening minimise it, unchanged), but its
turn penalties do not track length across homotopy classes. Keeping the least-G of four
searches gave longer paths than the first search alone (urban-random-60, seeds 1-7: 932 m
mean against 926 m), keeping the shortest gave 898 m. Ties (equal length) go to the lower
G, then to the earlier search.

Determinism: search 1 draws from the leg's generator exactly as ``fast`` does, so it IS
the ``fast`` path, and a kept path is never longer than it. Search ``k > 1`` draws from its
own generator, made by the caller from the seed, the leg and ``k`` (so the first search of
every later leg also stays the ``fast`` one). The searches stop early, and deterministically,
when the best refined path is within :data:`NEAR_STRAIGHT_FRACTION` of the straight line
from start to goal, a lower bound on every path: no other search can gain more than that.

Time: ``planner.timeout`` bounds all searches together (one :class:`Deadline`). An extra
search never makes the output depend on the clock: when the deadline passes during or
before one, :class:`PlanningTimeout` is raised (the Bezier stage would stop there anyway),
rather than keeping the best so far; the first search behaves as it always did.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mavplan.planning.budget import Deadline, PlanningTimeout
from mavplan.planning.registry import PlannerFn, PlannerResult
from mavplan.planning.shortcut import path_cost

__all__ = [
    "DEFAULT_QUALITY",
    "NEAR_STRAIGHT_FRACTION",
    "QUALITIES",
    "SEARCHES",
    "EXTRA_ITERATION_FACTOR",
    "EXTRA_STEP_FACTORS",
    "MIN_EXTRA_ITERATIONS",
    "SearchChoice",
    "best_of_searches",
    "extra_step_factor",
]

#: Independent searches per leg for each ``planner.quality`` (at most; see the early stop).
#: Measured with ``python tools/bench.py --runs 5 --no-ompl --quality LEVEL`` (the table is
#: in docs/scenario-format.md), every search at the first's step: each extra search then
#: cost one search's time (8-11 ms on the paper's scenes, 25 ms on the random urban field;
#: the longer steps of :data:`EXTRA_STEP_FACTORS` cut that to about half). On urban-random-60 (seeds 1-5) the mean
#: flown length is 1.08x the reference with one search, 1.05x with three, 1.01x with six;
#: offline over seeds 1-8, four searches still left a seed at 1.10x, six at most 1.05x and
#: eight gained nothing more. Over all 14 bench scenes: 1.016x, 1.007x, 1.004x on average.
SEARCHES: dict[str, int] = {"fast": 1, "balanced": 3, "best": 6}

#: The ``planner.quality`` values, in order of effort.
QUALITIES: tuple[str, ...] = tuple(SEARCHES)

#: ``planner.quality`` when the scenario gives none: the least effort that met the path
#: targets on the bench (every scene <= 1.05x the reference, 1.03x on average; ``fast``
#: flies 1.08x on the random urban field), at 1.0-1.5x ``fast``'s whole-plan time
#: (``python tools/bench_quality.py``; table in docs/scenario-format.md).
DEFAULT_QUALITY = "balanced"

#: No further search starts once the best refined path is within this fraction of the
#: straight start-goal line (a lower bound on every path's length), so no search skipped
#: could have been shorter by more. 2 % (not 1 %) stops field-5000 after one or two
#: searches (its paths are 1-2 % above the line), at a measured cost of at most 0.2 % in
#: length on any bench scene.
NEAR_STRAIGHT_FRACTION = 0.02

#: The RRT step of search ``k`` > 1, in units of the first search's (the scenario's
#: ``planner.step_m``, or a twentieth of the volume): search 2 takes the first factor,
#: search 3 the second, and so on (cycling). A longer step finds a way round with a
#: smaller tree and fewer turning points, so its A* (a visibility test of every pair) and
#: tightening cost less: measured on paper-case-3, urban-block and the random urban field
#: (seeds 1-10), one search costs 0.60x at twice the step, 0.46x at three times. And the
#: ways round it finds are as short: over the bench's 14 scenes, seeds 1-10, ``balanced``
#: with steps (2, 3) kept refined paths 0.07 % shorter on average than with (1, 1), at
#: 0.83x the search time (0.63-0.72x on paper-case-1/2/3, urban-block and the random urban
#: field); ``best`` with (2, 3, 1, 3, 1) 0.02 % shorter than with (1, 1, 1, 1, 1), at 0.86x
#: (0.72-0.79x on those). Seed by seed it differs either way by up to 1.5 %; it loses a
#: little in dense fields (field-5000: +0.4 %), where a long step fails to extend more
#: often, hence searches at the first's step in ``best``. The first search keeps its step:
#: it is the ``fast`` one.
EXTRA_STEP_FACTORS: tuple[float, ...] = (2.0, 3.0, 1.0, 3.0, 1.0)

#: A search after the first stops (as one that found nothing) after this many times the
#: first search's RRT iterations, and at least :data:`MIN_EXTRA_ITERATIONS`: a guard for a
#: scene whose only way through is too narrow for a longer step, where the search would
#: otherwise sample up to ``planner.max_iterations``. Counts, not time, so deterministic.
#: On the bench's scenes (seeds 1-10) it stops only some of narrow-gap's later searches
#: (up to 1761 iterations after a first search of 7), none of which was the shortest.
EXTRA_ITERATION_FACTOR = 8

#: The least iteration cap of a search after the first (see :data:`EXTRA_ITERATION_FACTOR`).
MIN_EXTRA_ITERATIONS = 500


@dataclass(frozen=True, eq=False)
class SearchChoice:
    """The kept search of :func:`best_of_searches` and what the others found.

    Attributes:
        result: the kept search's :class:`PlannerResult`, its ``stage_times_s`` the sums
            over every search that ran.
        chosen: index of the kept search (0 = the first, the ``fast`` one).
        lengths_m: refined path length of every search that ran, in order (``inf`` for a
            search that found no path).
        planned: searches the quality allowed; ``planned - len(lengths_m)`` were skipped
            because the best path was already within :data:`NEAR_STRAIGHT_FRACTION` of the
            straight line.
    """

    result: PlannerResult
    chosen: int
    lengths_m: tuple[float, ...]
    planned: int

    @property
    def skipped(self) -> int:
        """Searches not run (the early stop)."""
        return self.planned - len(self.lengths_m)


def extra_step_factor(k: int) -> float:
    """Search ``k``'s RRT step in units of the first search's (``k`` >= 1)."""
    return EXTRA_STEP_FACTORS[(k - 1) % len(EXTRA_STEP_FACTORS)]


def _length_m(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def best_of_searches(
    planner: PlannerFn,
    world,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    rng: np.random.Generator,
    extra_rng: Callable[[int], np.random.Generator],
    *,
    searches: int,
    step_m: float,
    max_iterations: int,
    start_heading_deg: float | None,
    goal_heading_deg: float | None,
    deadline: Deadline,
    what: str = "",
) -> SearchChoice:
    """Run ``planner`` up to ``searches`` times and keep the shortest refined path.

    Args:
        planner: a :data:`~mavplan.planning.registry.PLANNERS` entry's ``run``.
        rng: the first search's generator (the one a single search would use).
        extra_rng: ``extra_rng(k)`` is search ``k``'s generator (k = 1, 2, ...); it must not
            share a stream with ``rng``.
        searches: most searches to run (>= 1).
        what: how messages name the leg (e.g. `` (leg 2 of 3: stops[0] -> goal)``).
        The other arguments are :data:`~mavplan.planning.registry.PlannerFn`'s.

    Returns:
        A :class:`SearchChoice`. When the first search finds no path, its result is kept
        and no other runs (the caller reports the failure as for one search).

    Raises:
        PlanningTimeout: the deadline passed before or during a search after the first.
        ValueError: ``searches`` < 1.
    """
    if searches < 1:
        raise ValueError(f"searches must be at least 1, got {searches}")

    def search(generator: np.random.Generator, step: float, iterations: int) -> PlannerResult:
        return planner(
            world,
            start_m,
            goal_m,
            generator,
            step_m=step,
            max_iterations=iterations,
            start_heading_deg=start_heading_deg,
            goal_heading_deg=goal_heading_deg,
            deadline=deadline,
        )

    first = search(rng, step_m, max_iterations)
    if not first.success or first.path is None:
        return SearchChoice(first, 0, (math.inf,), searches)
    straight_m = float(np.linalg.norm(np.subtract(goal_m, start_m)))
    enough_m = straight_m * (1.0 + NEAR_STRAIGHT_FRACTION)
    extra_iterations = min(
        max_iterations, max(MIN_EXTRA_ITERATIONS, EXTRA_ITERATION_FACTOR * first.iterations)
    )
    results = [first]
    lengths = [_length_m(first.path)]
    # (length, G, index): the shortest refined path, ties to the lower G, then the earlier.
    best_key = (lengths[0], path_cost(first.path.tolist(), start_heading_deg), 0)
    for k in range(1, searches):
        if best_key[0] <= enough_m:
            break
        if deadline.passed():
            raise _timeout(k, searches, what)
        result = search(extra_rng(k), step_m * extra_step_factor(k), extra_iterations)
        if deadline.passed():  # its RRT or tightening may have stopped short
            raise _timeout(k, searches, what)
        results.append(result)
        if not result.success or result.path is None:
            lengths.append(math.inf)  # this one ran out of iterations; the others stand
            continue
        lengths.append(_length_m(result.path))
        key = (lengths[-1], path_cost(result.path.tolist(), start_heading_deg), k)
        best_key = min(best_key, key)
    chosen = best_key[2]
    times: dict[str, float] = {}
    for r in results:
        for stage, seconds in r.stage_times_s.items():
            times[stage] = times.get(stage, 0.0) + seconds
    kept = dataclasses.replace(results[chosen], stage_times_s=times)
    return SearchChoice(kept, chosen, tuple(lengths), searches)


def _timeout(k: int, searches: int, what: str) -> PlanningTimeout:
    return PlanningTimeout(
        f"rrt{what}: planner.timeout passed before search {k + 1} of {searches} finished "
        "(planner.quality; nothing was written): raise planner.timeout or lower "
        "planner.quality"
    )
