"""Multi-RRT (bidirectional, RRT-Connect style) and basic-RRT searches (paper section 3.1).

The planners never look at obstacles: like OMPL's RRTConnect, which only calls its
``StateValidityChecker`` and ``MotionValidator``, they ask the world two questions,
``world.point_free(p)`` and ``world.segment_free(a, b)`` (or its batched form
``world.segments_free(A, B)``), and read ``world.bounds.min_m / max_m`` to sample in.
Randomness comes only from the ``numpy.random.Generator`` passed in, and time only from the
injected ``clock``, so the same seed gives the same path, bit for bit.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable

import numpy as np

from mavplan.planning.budget import MAX_CONNECT_NODES, MAX_STEPS_PER_SCENE, MAX_TREE_NODES
from mavplan.planning.status import PlannerStatus, RrtResult

__all__ = ["basic_rrt", "multi_rrt"]

# Read the clock once per this many iterations: a clock call costs about as much as a
# nearest-neighbour query, and a deadline overshoot of 32 iterations is well under a millisecond.
_CLOCK_EVERY = 32
# Uniform samples are drawn in blocks (one Generator call per block instead of per iteration).
_SAMPLE_BLOCK = 64
# Past this many nodes a nearest-neighbour query costs more than a clock call: read it every
# iteration, so a deadline overshoot stays small however big the trees grow.
_BIG_TREES = 4096


class _Tree:
    """A growable array of nodes with parent indices; nearest neighbour by brute force.

    Brute force over a contiguous array is one vectorised numpy pass; for the few thousand
    nodes a planning run makes it beats building a k-d tree that changes every iteration.
    """

    __slots__ = ("nodes", "parents", "size")

    def __init__(self, root: np.ndarray, capacity: int):
        self.nodes = np.empty((max(capacity, 16), 3))
        self.parents = np.empty(max(capacity, 16), dtype=np.int64)
        self.nodes[0] = root
        self.parents[0] = -1
        self.size = 1

    def _reserve(self, extra: int) -> None:
        need = self.size + extra
        if need > len(self.nodes):
            cap = max(need, 2 * len(self.nodes))
            nodes = np.empty((cap, 3))
            nodes[: self.size] = self.nodes[: self.size]
            parents = np.empty(cap, dtype=np.int64)
            parents[: self.size] = self.parents[: self.size]
            self.nodes, self.parents = nodes, parents

    def add(self, point: np.ndarray | tuple[float, float, float], parent: int) -> int:
        self._reserve(1)
        i = self.size
        self.nodes[i] = point
        self.parents[i] = parent
        self.size += 1
        return i

    def add_chain(self, points: np.ndarray, parent: int) -> int:
        """Append points[0] as child of ``parent``, each later point as child of the one before."""
        m = len(points)
        self._reserve(m)
        i = self.size
        self.nodes[i : i + m] = points
        self.parents[i] = parent
        self.parents[i + 1 : i + m] = np.arange(i, i + m - 1)
        self.size += m
        return i + m - 1

    def nearest(self, point: np.ndarray) -> int:
        # Squares summed by hand: the same sums as einsum("ij,ij->i"), at about 2/3 of its cost.
        diff = self.nodes[: self.size] - point
        diff *= diff
        return int((diff[:, 0] + diff[:, 1] + diff[:, 2]).argmin())

    def branch(self, index: int) -> np.ndarray:
        """(m, 3) nodes from ``index`` back to the root, inclusive."""
        chain = []
        while index >= 0:
            chain.append(index)
            index = int(self.parents[index])
        return self.nodes[chain]


def _check_inputs(
    world, start_m, goal_m, rng, step_m, max_iterations
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate the caller's arguments; return start, goal and the sampling box as arrays."""
    start = np.array(start_m, dtype=float)
    goal = np.array(goal_m, dtype=float)
    for name, p in (("start_m", start), ("goal_m", goal)):
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} should be 3 finite ENU metres, not {p.tolist()!r}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng should be a numpy.random.Generator, not {type(rng).__name__}")
    if not (
        isinstance(step_m, numbers.Real)
        and not isinstance(step_m, bool)
        and math.isfinite(float(step_m))
        and float(step_m) > 0
    ):
        raise ValueError(f"step_m should be a positive number of metres, not {step_m!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer):
        raise ValueError(f"max_iterations should be an integer, not {max_iterations!r}")
    if max_iterations < 0:
        raise ValueError(f"max_iterations should be >= 0, not {max_iterations}")
    lo = np.array(world.bounds.min_m, dtype=float)
    hi = np.array(world.bounds.max_m, dtype=float)
    diagonal_m = float(np.linalg.norm(hi - lo))
    if diagonal_m / float(step_m) > MAX_STEPS_PER_SCENE:
        raise ValueError(
            f"step_m {step_m!r} is too small for a flight volume whose diagonal is "
            f"{diagonal_m:.6g} m: the smallest accepted is {diagonal_m / MAX_STEPS_PER_SCENE:.6g} m "
            f"(the diagonal / {MAX_STEPS_PER_SCENE})"
        )
    return start, goal, lo, hi


def _steer(near, target, step_m: float) -> tuple[float, float, float]:
    """The point ``step_m`` from ``near`` towards ``target``, or ``target`` if it is closer.

    On (x, y, z) floats: per call, numpy's overhead on 3-vectors costs more than the
    arithmetic, and these are the same IEEE operations (the same points, bit for bit).
    """
    nx, ny, nz = near
    tx, ty, tz = target
    dx, dy, dz = tx - nx, ty - ny, tz - nz
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist <= step_m:
        return (tx, ty, tz)
    f = step_m / dist
    return (nx + dx * f, ny + dy * f, nz + dz * f)


def _result(status, path, iterations, trees, algorithm) -> RrtResult:
    # The CONNECT steps' collinear nodes stay in the path (the tree's own nodes); the
    # multi-rrt planner (mavplan.planning.registry) drops them before its A*.
    offsets = np.cumsum([0] + [t.size for t in trees])
    nodes = np.concatenate([t.nodes[: t.size] for t in trees])
    parents = np.concatenate(
        [
            np.where(t.parents[: t.size] >= 0, t.parents[: t.size] + off, -1)
            for t, off in zip(trees, offsets, strict=False)
        ]
    )
    return RrtResult(
        status=status,
        path=path,
        iterations=iterations,
        tree_sizes=tuple(t.size for t in trees),
        nodes=nodes,
        parents=parents,
        algorithm=algorithm,
    )


def _chain_steps(n: int) -> np.ndarray:
    """Step numbers 1..n of a free CONNECT run that become nodes: all of them, or at most
    ``MAX_CONNECT_NODES`` evenly spaced ones ending at n (a coarser chain of the same line)."""
    if n <= MAX_CONNECT_NODES:
        return np.arange(1, n + 1)
    return np.unique(np.round(np.linspace(1.0, n, MAX_CONNECT_NODES)).astype(np.int64))


def _connect(world, tree: _Tree, target: np.ndarray, step_m: float) -> tuple[bool, int]:
    """Greedily grow ``tree`` towards ``target`` in steps of ``step_m`` (RRT-Connect's CONNECT).

    The steps tile one straight segment, so with an exact segment test "the first k steps are
    free" is the same as "the segment to step k is free", which is monotone in k: the first
    step is asked, then the whole segment, and only when that is blocked is the longest free
    prefix found by galloping and bisection over k (O(log k) exact tests instead of k, and
    nothing allocated per step). The free prefix's step points are added as a chain (the same nodes
    a step-by-step CONNECT adds; at most ``MAX_CONNECT_NODES`` of them, evenly spaced, when
    the ratio of length to step is huge).

    Returns:
        (reached, index): whether ``target`` is reachable from node ``index`` by a free
        straight leg (the target itself is not added), and the last node added or the
        nearest node when nothing was added.
    """
    near = tree.nearest(target)
    sx, sy, sz = tree.nodes[near].tolist()
    tx, ty, tz = target.tolist()
    dx, dy, dz = tx - sx, ty - sy, tz - sz
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist == 0.0:
        return True, near
    n_steps = math.ceil(dist / step_m)
    ratio = step_m / dist
    start = (sx, sy, sz)
    end = (tx, ty, tz)

    def point(k: int) -> tuple[float, float, float]:
        # Points at step_m, 2 step_m, ... strictly before the target, then the target.
        if k >= n_steps:
            return end
        f = min(k * ratio, 1.0)
        return (sx + f * dx, sy + f * dy, sz + f * dz)

    # The first step first: most CONNECTs of a search are blocked within it (measured: 84 to
    # 92 % of them on the paper's and the urban scenes), and a short segment is cheaper to
    # test than the whole line, which by monotonicity is then blocked too.
    if n_steps > 1 and not world.segment_free(start, point(1)):
        return False, near
    if world.segment_free(start, end):
        reached, n_free = True, n_steps - 1
    else:
        # Galloping, then bisection: the prefix to step lo is free, to hi is not. A blocked
        # CONNECT usually stops within a few steps, which the gallop finds in as many tests.
        reached, lo, hi = False, min(1, n_steps - 1), n_steps
        probe = 2 * lo or 1
        while probe < hi:
            if world.segment_free(start, point(probe)):
                lo, probe = probe, 2 * probe
            else:
                hi = probe
                break
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if world.segment_free(start, point(mid)):
                lo = mid
            else:
                hi = mid
        n_free = lo
    if n_free > 0:
        if tree.size + min(n_free, MAX_CONNECT_NODES) > MAX_TREE_NODES:
            return False, near  # the caller stops with NODE_LIMIT
        k = _chain_steps(n_free)
        frac = np.minimum(k * ratio, 1.0)
        near = tree.add_chain(np.array(start) + frac[:, None] * np.array((dx, dy, dz)), near)
    return reached, near


def multi_rrt(
    world,
    start_m,
    goal_m,
    rng: np.random.Generator,
    *,
    step_m: float,
    max_iterations: int,
    deadline: float | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> RrtResult:
    """Find a collision-free polyline from start to goal with two trees (multi-RRT, section 3.1).

    One tree grows from the start and one from the goal. Each iteration draws a uniform
    random sample in the bounds, extends the current tree one step of ``step_m`` from its
    nearest node towards the sample (if that leg is free), then greedily connects the other
    tree towards the new node in steps of ``step_m`` (RRT-Connect's CONNECT); then the trees
    swap roles. When the connect reaches the new node the trees are joined and the path
    runs root to root. Before any sampling the direct start-goal segment is tried, which
    solves the paper's scenes with a clear line in one segment test.

    Args:
        world: answers ``point_free(p)``, ``segment_free(a, b)``, ``segments_free(A, B)``
            and has ``bounds.min_m / max_m`` (a :class:`mavplan.geometry.World`).
        start_m: (3,) ENU metres.
        goal_m: (3,) ENU metres.
        rng: the only source of randomness; the same seed gives the same result bit for bit.
        step_m: extension step in metres (> 0).
        max_iterations: sampling iterations before giving up with ``ITERATION_LIMIT`` (>= 0).
        deadline: an absolute ``clock()`` value after which the search stops with
            ``TIMEOUT``, or ``None`` for no deadline. The clock is read every 32 iterations
            (every iteration once the trees hold more than 4096 nodes).
        clock: returns seconds (monotonic); injected so tests need not sleep.

    Returns:
        An :class:`RrtResult`; ``path`` is (k, 3) from ``start_m`` to ``goal_m`` inclusive
        with every leg free in ``world``, or ``None`` with a status saying why not.

    Raises:
        ValueError: a malformed start/goal, a non-positive step or one below the volume's
            diagonal / ``MAX_STEPS_PER_SCENE``, a negative iteration limit.
        TypeError: ``rng`` is not a ``numpy.random.Generator``.
    """
    start, goal, lo, hi = _check_inputs(world, start_m, goal_m, rng, step_m, max_iterations)
    step_m = float(step_m)
    capacity = min(max_iterations, 4096) + 16
    trees = [_Tree(start, capacity), _Tree(goal, capacity)]
    if not world.point_free(start):
        return _result(PlannerStatus.INVALID_START, None, 0, trees, "multi-rrt")
    if not world.point_free(goal):
        return _result(PlannerStatus.INVALID_GOAL, None, 0, trees, "multi-rrt")
    if world.segment_free(start, goal):
        return _result(PlannerStatus.EXACT_SOLUTION, np.stack([start, goal]), 0, trees, "multi-rrt")

    samples = np.empty((0, 3))
    samples_xyz: list = []
    a, b = 0, 1  # a: the tree extended towards the sample; b: the tree connected to it
    for iteration in range(max_iterations):
        if (
            deadline is not None
            and (iteration % _CLOCK_EVERY == 0 or trees[0].size + trees[1].size > _BIG_TREES)
            and clock() >= deadline
        ):
            return _result(PlannerStatus.TIMEOUT, None, iteration, trees, "multi-rrt")
        if max(trees[0].size, trees[1].size) >= MAX_TREE_NODES - 1:
            return _result(PlannerStatus.NODE_LIMIT, None, iteration, trees, "multi-rrt")
        k = iteration % _SAMPLE_BLOCK
        if k == 0:
            samples = rng.uniform(lo, hi, size=(_SAMPLE_BLOCK, 3))
            samples_xyz = samples.tolist()
        x_rand = samples[k]

        tree_a = trees[a]
        near = tree_a.nearest(x_rand)
        x_near = tree_a.nodes[near].tolist()
        x_new = _steer(x_near, samples_xyz[k], step_m)
        if world.segment_free(x_near, x_new):
            new = tree_a.add(x_new, near)
            reached, joint = _connect(world, trees[b], tree_a.nodes[new], step_m)
            if reached:
                branch_a = tree_a.branch(new)  # new ... root_a
                branch_b = trees[b].branch(joint)  # joint ... root_b
                if a == 0:
                    path = np.vstack([branch_a[::-1], branch_b])
                else:
                    path = np.vstack([branch_b[::-1], branch_a])
                return _result(
                    PlannerStatus.EXACT_SOLUTION, path, iteration + 1, trees, "multi-rrt"
                )
        a, b = b, a
    return _result(PlannerStatus.ITERATION_LIMIT, None, max_iterations, trees, "multi-rrt")


def basic_rrt(
    world,
    start_m,
    goal_m,
    rng: np.random.Generator,
    *,
    step_m: float,
    max_iterations: int,
    deadline: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    goal_bias: float = 0.05,
) -> RrtResult:
    """Find a collision-free polyline with a single tree from the start (the paper's basic-RRT).

    Each iteration samples the goal with probability ``goal_bias`` and otherwise a uniform
    point in the bounds, extends the tree one step of ``step_m`` from its nearest node
    towards it, and ends when a new node lies within ``step_m`` of the goal with a free leg
    to it ("join the goal node to the random tree", section 3.1). As in :func:`multi_rrt`,
    the direct start-goal segment is tried first.

    Args:
        world: as for :func:`multi_rrt`.
        start_m: (3,) ENU metres.
        goal_m: (3,) ENU metres.
        rng: the only source of randomness.
        step_m: extension step in metres (> 0).
        max_iterations: sampling iterations before ``ITERATION_LIMIT`` (>= 0).
        deadline: absolute ``clock()`` value for ``TIMEOUT``, or ``None``.
        clock: returns seconds (monotonic).
        goal_bias: probability in [0, 1] of sampling the goal instead of a uniform point.

    Returns:
        An :class:`RrtResult` with one tree; ``path`` ends at ``goal_m`` (the goal is the
        tree's last node).

    Raises:
        ValueError: as for :func:`multi_rrt`, or ``goal_bias`` outside [0, 1].
        TypeError: ``rng`` is not a ``numpy.random.Generator``.
    """
    start, goal, lo, hi = _check_inputs(world, start_m, goal_m, rng, step_m, max_iterations)
    if not (0.0 <= goal_bias <= 1.0):
        raise ValueError(f"goal_bias should be a probability in [0, 1], not {goal_bias!r}")
    step_m = float(step_m)
    tree = _Tree(start, min(max_iterations, 4096) + 16)
    if not world.point_free(start):
        return _result(PlannerStatus.INVALID_START, None, 0, [tree], "basic-rrt")
    if not world.point_free(goal):
        return _result(PlannerStatus.INVALID_GOAL, None, 0, [tree], "basic-rrt")
    if world.segment_free(start, goal):
        tree.add(goal, 0)
        return _result(
            PlannerStatus.EXACT_SOLUTION, np.stack([start, goal]), 0, [tree], "basic-rrt"
        )

    samples = np.empty((0, 3))
    samples_xyz: list = []
    goal_xyz = tuple(goal.tolist())
    use_goal = np.empty(0, dtype=bool)
    for iteration in range(max_iterations):
        if (
            deadline is not None
            and (iteration % _CLOCK_EVERY == 0 or tree.size > _BIG_TREES)
            and clock() >= deadline
        ):
            return _result(PlannerStatus.TIMEOUT, None, iteration, [tree], "basic-rrt")
        if tree.size >= MAX_TREE_NODES - 1:
            return _result(PlannerStatus.NODE_LIMIT, None, iteration, [tree], "basic-rrt")
        k = iteration % _SAMPLE_BLOCK
        if k == 0:
            samples = rng.uniform(lo, hi, size=(_SAMPLE_BLOCK, 3))
            samples_xyz = samples.tolist()
            use_goal = rng.random(_SAMPLE_BLOCK) < goal_bias
        x_rand = goal if use_goal[k] else samples[k]

        near = tree.nearest(x_rand)
        x_near = tree.nodes[near].tolist()
        x_new = _steer(x_near, goal_xyz if use_goal[k] else samples_xyz[k], step_m)
        if not world.segment_free(x_near, x_new):
            continue
        new = tree.add(x_new, near)
        gx, gy, gz = x_new[0] - goal_xyz[0], x_new[1] - goal_xyz[1], x_new[2] - goal_xyz[2]
        if math.sqrt(gx * gx + gy * gy + gz * gz) <= step_m and world.segment_free(x_new, goal):
            if x_new != goal_xyz:
                new = tree.add(goal, new)
            path = tree.branch(new)[::-1]
            return _result(PlannerStatus.EXACT_SOLUTION, path, iteration + 1, [tree], "basic-rrt")
    return _result(PlannerStatus.ITERATION_LIMIT, None, max_iterations, [tree], "basic-rrt")
