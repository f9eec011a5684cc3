"""The world the planners query: flight volume, obstacles, clearance, and a spatial index.

As OMPL's state validity checker and motion validator, a :class:`World` answers only "is this
point free" and "is this segment free" (plus distances); the planners never see obstacles.

*Free* means inside the bounds (for a segment: the whole segment, which for a box volume is
both ends) and at distance >= ``clearance_m`` from every obstacle. Distances are unsigned (0
on or inside a solid), so with ``clearance_m == 0`` touching an obstacle is not free either:
the rule is ``distance >= clearance_m and distance > 0``.

Segment tests are exact (see :mod:`mavplan.geometry.distance`), never sampled. Each query
first collects candidate pieces from a uniform grid (worlds of more than
``_PYTHON_LOOP_PIECES`` pieces), rejects those whose bounding box inflated by the clearance
the segment misses (slab test), and runs the exact kernels on the rest.
"""

from __future__ import annotations

import math
import numbers
import threading
from collections.abc import Iterable
from functools import cached_property
from typing import Any

import numpy as np

from mavplan.geometry.distance import PieceSet
from mavplan.geometry.index import UniformGrid, sorted_unique
from mavplan.geometry.kernels import segment_box
from mavplan.geometry.obstacles import Bounds, Obstacle
from mavplan.geometry.pieces import BLOCKED, UNSURE, SpherePiece
from mavplan.geometry.slab import slab_hits

__all__ = ["World"]

#: Up to this many pieces, single queries loop over all of them in pure Python and batched
#: queries test every pair; above it they go through the grid.
_PYTHON_LOOP_PIECES = 48
#: A single query whose bounding box spans more grid cells than this collects the cells
#: along the segment instead; beyond _PYTHON_MAX_SEGMENT_CELLS of those it goes through the
#: batched path.
_PYTHON_MAX_CELLS = 64
_PYTHON_MAX_SEGMENT_CELLS = 1024
#: ... and with more candidate pieces from the grid than this (before their box tests).
_PYTHON_MAX_CANDIDATES = 2048
#: Pairs per all-pairs step (small worlds, batched queries).
_PAIR_CHUNK = 1_000_000
#: A single segment with at most this many candidate pieces is decided by the scalar
#: kernels (:meth:`mavplan.geometry.pieces.ConvexPiece.segment_verdict`); numpy's per-call
#: overhead dominates below that.
_SCALAR_MAX_PIECES = 96
#: Batches of at most this many segments loop over the scalar path one segment at a time;
#: in a world of at most _SCALAR_ALL_PIECES pieces every batch does (measured on the bench's
#: scenes: the A*'s visibility table 1.7-2x faster there, the vectorised path ahead only
#: with a grid and long segments).
_SCALAR_MAX_SEGMENTS = 16
_SCALAR_ALL_PIECES = 16


def _as_points(name: str, values: Any) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(
            f"{name} must be an (n, 3) array of points in metres, got shape {arr.shape}"
        )
    return arr


def _as_xyz(name: str, p: Any) -> tuple[float, float, float]:
    values = p.tolist() if isinstance(p, np.ndarray) else list(p)
    if len(values) != 3:
        raise ValueError(f"{name} must have 3 coordinates (x, y, z metres), got {len(values)}")
    return float(values[0]), float(values[1]), float(values[2])


class _Shared:
    """What every clearance variant of a world shares: pieces and the spatial index."""

    def __init__(
        self,
        obstacles: tuple[Obstacle, ...],
        pieces: PieceSet | None = None,
        grid: UniformGrid | None = None,
    ):
        self.pieces = PieceSet(obstacles) if pieces is None else pieces
        n = self.pieces.count
        if n <= _PYTHON_LOOP_PIECES:
            grid = None
        elif grid is None:
            grid = UniformGrid(self.pieces.lo, self.pieces.hi)
        self.grid = grid
        #: The scalar path's box rows of a gridded world (World._scalar_tables), on first use.
        self.rows: list[tuple] | None = None

    # Made on first use: a world of World.without, for the vectorised clearance checks of a
    # roof, may never need them, and listing thousands of boxes cost more than the rest of
    # making it.
    @cached_property
    def boxes(self) -> list:
        """(lx, ly, lz, hx, hy, hz) per piece, as Python floats (the scalar paths)."""
        return np.hstack((self.pieces.lo, self.pieces.hi)).tolist()

    @cached_property
    def is_sphere(self) -> list[bool]:
        """Whether each piece is a sphere (the scalar box loop skips its slab test)."""
        return self.pieces.kind_mask(SpherePiece).tolist()


#: The shared part of the last few worlds, by the identities of their obstacles: the
#: scenario's validation, the planner's world (with its margin) and the mission check's
#: (without) are built from the same obstacle objects, and packing thousands of obstacles
#: into pieces and a grid costs more than planning among them. Obstacles are frozen and each
#: entry keeps its obstacles alive, so their ids cannot be reused while it lives.
_SHARED: dict[tuple[int, ...], tuple[tuple[Obstacle, ...], _Shared]] = {}
_SHARED_ENTRIES = 4
_SHARED_LOCK = threading.Lock()


def _shared_for(obstacles: tuple[Obstacle, ...]) -> _Shared:
    key = tuple(map(id, obstacles))
    # A lock: a Dask worker (or any caller) may plan on several threads at once.
    with _SHARED_LOCK:
        hit = _SHARED.pop(key, None)
        if hit is not None:
            _SHARED[key] = hit  # most recently used last: the scenario's own world stays
            return hit[1]
    shared = _Shared(obstacles)  # outside the lock: packing may take a while
    with _SHARED_LOCK:
        while len(_SHARED) >= _SHARED_ENTRIES:
            _SHARED.pop(next(iter(_SHARED)))
        _SHARED[key] = (obstacles, shared)
    return shared


class World:
    """Flight volume, obstacles and clearance, with exact free-space queries.

    Args:
        bounds: the flight volume.
        obstacles: the obstacles (any iterable of :class:`Obstacle`).
        clearance_m: distance to keep from every obstacle surface, metres, finite and >= 0.

    Raises:
        ValueError: ``bounds`` is not a :class:`Bounds`, an obstacle is not an
            :class:`Obstacle`, or the clearance is negative or not finite.
    """

    def __init__(self, bounds: Bounds, obstacles: Iterable[Obstacle], clearance_m: float):
        if not isinstance(bounds, Bounds):
            raise ValueError(f"bounds must be a Bounds, got {type(bounds).__name__}")
        obstacles = tuple(obstacles)
        for i, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, Obstacle):
                raise ValueError(
                    f"obstacles[{i}] must be a Box, Cylinder, Sphere or Prism, "
                    f"got {type(obstacle).__name__}"
                )
        self._init(bounds, obstacles, clearance_m, _shared_for(obstacles), {})

    def _init(self, bounds, obstacles, clearance_m, shared: _Shared, variants: dict) -> None:
        try:
            c = float(clearance_m)
        except (TypeError, ValueError):
            raise ValueError(f"clearance_m must be a number, got {clearance_m!r}") from None
        if not math.isfinite(c) or c < 0.0:
            raise ValueError(f"clearance_m must be a finite number >= 0, got {clearance_m!r}")
        self._bounds = bounds
        self._obstacles = obstacles
        self._clearance_m = c
        self._shared = shared
        #: Worlds of other clearances made by with_clearance, by clearance (a few at most:
        #: the Bezier stage asks for the same inflated clearances piece after piece).
        self._variants = variants
        self._inflated: list[tuple[float, ...]] | None = None
        self._fast: tuple | None = None  # what the scalar path reads, gathered on first use
        lo, hi = bounds.min_m, bounds.max_m
        self._b = (lo[0], lo[1], lo[2], hi[0], hi[1], hi[2])

    @property
    def bounds(self) -> Bounds:
        """The flight volume."""
        return self._bounds

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles, in the order given."""
        return self._obstacles

    @property
    def clearance_m(self) -> float:
        """Distance kept from every obstacle surface, metres."""
        return self._clearance_m

    def with_clearance(self, clearance_m: float) -> World:
        """The same bounds, obstacles and spatial index with another clearance.

        Args:
            clearance_m: metres, finite and >= 0.

        Returns:
            A World with that clearance (this one is unchanged); the same object for the
            same float clearance, as worlds are immutable.

        Raises:
            ValueError: the clearance is negative or not finite.
        """
        variants = self._variants
        key = clearance_m if isinstance(clearance_m, float) else None
        if key is not None and key in variants:
            return variants[key]
        other = World.__new__(World)
        other._init(self._bounds, self._obstacles, clearance_m, self._shared, variants)
        if key is not None:
            if len(variants) >= 32:
                variants.clear()
            variants[key] = other
        return other

    def without(self, index: int) -> World:
        """The same bounds and clearance without ``obstacles[index]`` (the roof a landing
        column stands on, in the scenario checks).

        The answers of ``World(bounds, the other obstacles, clearance_m)``, bit for bit, but
        the obstacles are not packed into pieces again: the other obstacles' packed pieces
        are reused (:meth:`PieceSet.without_owner`), and so is the spatial index, with the
        obstacle's pieces taken out (:meth:`UniformGrid.without`).

        Args:
            index: 0 <= index < len(obstacles).

        Returns:
            A new World (this one is unchanged).

        Raises:
            IndexError: ``index`` is not the index of an obstacle.
        """
        n = len(self._obstacles)
        if not (isinstance(index, numbers.Integral) and 0 <= index < n):
            raise IndexError(f"obstacle index {index!r} is not in [0, {n})")
        index = int(index)
        rest = self._obstacles[:index] + self._obstacles[index + 1 :]
        pieces = self._shared.pieces
        grid = self._shared.grid
        if grid is not None:
            # The parent's grid with the obstacle's pieces taken out (binning thousands of
            # piece boxes again was most of the time of a roof check on a field).
            grid = grid.without(np.flatnonzero(pieces.owner != index))
        shared = _Shared(rest, pieces.without_owner(index), grid)
        other = World.__new__(World)
        other._init(self._bounds, rest, self._clearance_m, shared, {})
        return other

    def __repr__(self) -> str:
        return (
            f"World(bounds={self._bounds!r}, obstacles=<{len(self._obstacles)}>, "
            f"clearance_m={self._clearance_m!r})"
        )

    # ------------------------------------------------------------------ helpers

    def _scalar_boxes(self) -> tuple[list[tuple[float, ...]], float]:
        """(boxes, pad): the pieces' boxes, to be inflated by ``pad`` by whoever reads them.

        A small world inflates its few boxes once per clearance (pad 0); a gridded one shares
        the uninflated boxes between clearances and inflates the few candidates a query reads
        (the Bezier stage asks for a new clearance per piece, and rebuilding thousands of
        boxes each time cost more than the queries).
        """
        if self._shared.grid is None:
            return self._inflated_boxes(), 0.0
        return self._shared.boxes, self._clearance_m

    def _scalar_tables(self) -> tuple:
        """What the scalar segment path reads, gathered on its first query.

        (rows, pad, grid, made, make): per piece one tuple (lx, ly, lz, hx, hy, hz, is
        sphere, index), so that the box loop unpacks one tuple per candidate and does pure
        arithmetic (indexing a box, then a sphere flag, per candidate); ``pad`` as in
        :meth:`_scalar_boxes`.
        """
        shared = self._shared
        if shared.grid is None:
            # The boxes inflated once per clearance (at most _PYTHON_LOOP_PIECES of them).
            rows = [
                (*box, sphere, i)
                for i, (box, sphere) in enumerate(
                    zip(self._inflated_boxes(), shared.is_sphere, strict=True)
                )
            ]
            pad = 0.0
        else:
            # Uninflated and shared by every clearance (thousands of pieces: see
            # _scalar_boxes), zipped from the arrays' columns (a tuple per piece built in
            # Python cost half a millisecond on a field of a thousand obstacles).
            if shared.rows is None:
                pieces = shared.pieces
                shared.rows = list(
                    zip(
                        *pieces.lo.T.tolist(),
                        *pieces.hi.T.tolist(),
                        shared.is_sphere,
                        range(pieces.count),
                        strict=True,
                    )
                )
            rows, pad = shared.rows, self._clearance_m
        return rows, pad, shared.grid, shared.pieces.made, shared.pieces.piece

    def _inflated_boxes(self) -> list[tuple[float, ...]]:
        if self._inflated is None:
            c = self._clearance_m
            self._inflated = [
                (lx - c, ly - c, lz - c, hx + c, hy + c, hz + c)
                for lx, ly, lz, hx, hy, hz in self._shared.boxes
            ]
        return self._inflated

    def _is_free(self, distance: np.ndarray) -> np.ndarray:
        return (distance >= self._clearance_m) & (distance > 0.0)

    def _segment_pairs(self, a: np.ndarray, d: np.ndarray, margin_m: float):
        """(segment, piece) pairs whose piece box inflated by margin_m the segment meets."""
        pieces = self._shared.pieces
        grid = self._shared.grid
        if grid is None:
            m, n = len(a), pieces.count
            step = max(1, _PAIR_CHUNK // max(n, 1))
            segs, ids = [], []
            for s0 in range(0, m, step):
                rows = np.arange(s0, min(s0 + step, m))
                seg = np.repeat(rows, n)
                pid = np.tile(np.arange(n), len(rows))
                hit = slab_hits(
                    a[seg], d[seg], pieces.lo[pid] - margin_m, pieces.hi[pid] + margin_m
                )
                segs.append(seg[hit])
                ids.append(pid[hit])
            return np.concatenate(segs), np.concatenate(ids)
        seg, pid = grid.segment_candidates(a, d, margin_m)
        hit = slab_hits(a[seg], d[seg], pieces.lo[pid] - margin_m, pieces.hi[pid] + margin_m)
        return seg[hit], pid[hit]

    def _min_segment_distance(self, a, d, margin_m, stop_below):
        """Per segment, the minimum distance over pieces within margin_m (inf if none)."""
        out = np.full(len(a), np.inf)
        if len(a) == 0 or self._shared.pieces.count == 0:
            return out
        seg, pid = self._segment_pairs(a, d, margin_m)
        if len(seg):
            dist = self._shared.pieces.segment_distances(a[seg], d[seg], pid, stop_below)
            np.minimum.at(out, seg, dist)
        return out

    def _nearest_segment_distance(self, a, d, margin_m):
        """Per segment, the exact minimum distance over pieces within margin_m (inf if none).

        Branch and bound, so only a few pairs run the exact kernels: the exact segment-box
        distance to each candidate's bounding box is a lower bound of its distance; the
        candidate with the smallest bound is evaluated first, and then only candidates whose
        bound is below that value. A skipped candidate's distance is at least its bound, so
        the minimum is the one an evaluation of every pair gives, bit for bit.
        """
        out = np.full(len(a), np.inf)
        pieces = self._shared.pieces
        if len(a) == 0 or pieces.count == 0:
            return out
        seg, pid = self._segment_pairs(a, d, margin_m)
        if len(seg) == 0:
            return out
        lower = np.where(
            slab_hits(a[seg], d[seg], pieces.lo[pid], pieces.hi[pid]),
            0.0,
            segment_box(a[seg], d[seg], pieces.lo[pid], pieces.hi[pid]),
        )
        # The pair with the smallest bound of each segment (pairs are sorted by segment).
        order = np.lexsort((lower, seg))
        first = order[np.flatnonzero(np.r_[True, np.diff(seg[order]) != 0])]
        upper = np.full(len(a), np.inf)
        upper[seg[first]] = pieces.segment_distances(a[seg[first]], d[seg[first]], pid[first])
        rest = np.setdiff1d(np.flatnonzero(lower < upper[seg]), first, assume_unique=True)
        if len(rest):
            dist = pieces.segment_distances(a[seg[rest]], d[seg[rest]], pid[rest])
            np.minimum.at(upper, seg[rest], dist)
        return upper

    def _inside_bounds(self, x: float, y: float, z: float) -> bool:
        b = self._b
        return b[0] <= x <= b[3] and b[1] <= y <= b[4] and b[2] <= z <= b[5]

    # ------------------------------------------------------------------ points

    def point_free(self, p: Any) -> bool:
        """Whether a point is inside the bounds and at least clearance_m from every obstacle.

        Args:
            p: the point (x, y, z), metres.

        Returns:
            True when free (see the module doc for the exact rule).
        """
        x, y, z = _as_xyz("p", p)
        if not self._inside_bounds(x, y, z):
            return False
        if self._shared.pieces.count == 0:
            return True
        boxes, pad = self._scalar_boxes()
        grid = self._shared.grid
        if grid is None:
            ids: Iterable[int] = range(len(boxes))
        else:
            c = self._clearance_m
            found = grid.cells_of_box(
                (x - c, y - c, z - c), (x + c, y + c, z + c), _PYTHON_MAX_CELLS
            )
            if found is None:
                return bool(self.points_free(np.array([[x, y, z]]))[0])
            ids = found
        near = [
            i
            for i in ids
            if boxes[i][0] - pad <= x <= boxes[i][3] + pad
            and boxes[i][1] - pad <= y <= boxes[i][4] + pad
            and boxes[i][2] - pad <= z <= boxes[i][5] + pad
        ]
        if not near:
            return True
        ids_arr = np.array(near, dtype=np.int64)
        q = np.repeat(np.array([[x, y, z]]), len(near), axis=0)
        return bool(self._is_free(self._shared.pieces.point_distances(q, ids_arr)).all())

    def points_free(self, points: Any) -> np.ndarray:
        """Vectorised :meth:`point_free`.

        Args:
            points: (n, 3) points, metres.

        Returns:
            (n,) bool.

        Raises:
            ValueError: ``points`` is not an (n, 3) array.
        """
        pts = _as_points("points", points)
        free = self._bounds.contains_points(pts)
        pieces = self._shared.pieces
        if pieces.count == 0 or not free.any():
            return free
        rows = np.flatnonzero(free)
        q = pts[rows]
        c = self._clearance_m
        if self._shared.grid is None:
            qi = np.repeat(np.arange(len(q)), pieces.count)
            pid = np.tile(np.arange(pieces.count), len(q))
        else:
            qi, pid = self._shared.grid.box_candidates(q - c, q + c)
        near = np.all((q[qi] >= pieces.lo[pid] - c) & (q[qi] <= pieces.hi[pid] + c), axis=1)
        qi, pid = qi[near], pid[near]
        if len(qi):
            bad = ~self._is_free(pieces.point_distances(q[qi], pid))
            free[rows[sorted_unique(qi[bad])]] = False
        return free

    def point_distances(self, p: Any) -> np.ndarray:
        """Distance from a point to each obstacle (0 on or inside it).

        Args:
            p: the point (x, y, z), metres.

        Returns:
            (n_obstacles,) distances, metres, in the order of :attr:`obstacles`.
        """
        x, y, z = _as_xyz("p", p)
        pieces = self._shared.pieces
        out = np.full(len(self._obstacles), np.inf)
        if pieces.count:
            q = np.repeat(np.array([[x, y, z]]), pieces.count, axis=0)
            np.minimum.at(out, pieces.owner, pieces.point_distances(q, np.arange(pieces.count)))
        return out

    def nearest_obstacle(self, p: Any) -> tuple[int, float]:
        """The obstacle nearest to a point.

        Args:
            p: the point (x, y, z), metres.

        Returns:
            (index into :attr:`obstacles`, distance in metres); (-1, inf) with no obstacles.
        """
        dist = self.point_distances(p)
        if len(dist) == 0:
            return -1, math.inf
        i = int(np.argmin(dist))
        return i, float(dist[i])

    # ------------------------------------------------------------------ segments

    def segment_free(self, a: Any, b: Any) -> bool:
        """Whether the whole segment a-b is inside the bounds and clearance_m from obstacles.

        Exact (not sampled): a thin wall between a and b is found however far apart they are.

        Args:
            a, b: the ends (x, y, z), metres.

        Returns:
            True when free.
        """
        return self.segment_free_floats(_as_xyz("a", a), _as_xyz("b", b))

    def segment_free_floats(
        self, a: tuple[float, float, float], b: tuple[float, float, float]
    ) -> bool:
        """:meth:`segment_free` for ends that are already three Python floats each.

        The same answer as :meth:`segment_free` (which converts its arguments and calls
        this), bit for bit, without converting or checking the arguments: for the planners'
        inner loops, whose points are float tuples or ``ndarray.tolist()`` lists, and where
        the conversion cost about a third of a test in a sparse scene. The bounds are still
        checked.

        Args:
            a, b: the ends as (x, y, z) tuples (or lists) of Python floats, metres.

        Returns:
            True when free.
        """
        ax, ay, az = a
        bx, by, bz = b
        lx, ly, lz, hx, hy, hz = self._b
        if not (
            lx <= ax <= hx
            and ly <= ay <= hy
            and lz <= az <= hz
            and lx <= bx <= hx
            and ly <= by <= hy
            and lz <= bz <= hz
        ):
            return False
        if self._shared.pieces.count == 0:
            return True
        free = self._scalar_segment_free(a, b)
        if free is None:
            return bool(self.segments_free(np.array([a]), np.array([b]))[0])
        return free

    def _scalar_segment_free(self, pa, pb) -> bool | None:
        """segment_free for ends inside the bounds, in pure Python; None: use numpy.

        The cheap exact decisions come first: a piece whose clearance-inflated bounding
        box the segment misses cannot block it. The others (at most _SCALAR_MAX_PIECES)
        are tried one at a time and the first "blocked" ends the test. A piece the scalar
        kernel cannot decide (the segment grazes its inflated surface to within BAND_M) goes
        to the vectorised kernels, so both paths answer the same.
        """
        ax, ay, az = pa
        bx, by, bz = pb
        dx, dy, dz = bx - ax, by - ay, bz - az
        x0, x1 = (ax, bx) if ax <= bx else (bx, ax)
        y0, y1 = (ay, by) if ay <= by else (by, ay)
        z0, z1 = (az, bz) if az <= bz else (bz, az)
        c = self._clearance_m
        fast = self._fast
        if fast is None:
            fast = self._fast = self._scalar_tables()
        rows, pad, grid, made, make = fast
        if grid is None:
            candidates: Iterable = rows
        else:
            found = grid.cells_of_box(
                (x0 - c, y0 - c, z0 - c), (x1 + c, y1 + c, z1 + c), _PYTHON_MAX_CELLS
            )
            if found is None:
                # A long segment: only the cells along it (a diagonal's bounding box holds
                # most of the grid).
                found = grid.cells_along_segment(pa, pb, c, _PYTHON_MAX_SEGMENT_CELLS)
                if found is None:
                    return None
            if len(found) > _PYTHON_MAX_CANDIDATES:
                return None
            if not found:
                return True
            candidates = map(rows.__getitem__, found)
        hits = []
        for lx, ly, lz, hx, hy, hz, sphere, i in candidates:
            if pad:
                # Inflated only as far as the rejection needs (most candidates of a gridded
                # world fail on x or y), then wholly for the slab test: the same values.
                if (
                    x1 < lx - pad
                    or x0 > hx + pad
                    or y1 < ly - pad
                    or y0 > hy + pad
                    or z1 < lz - pad
                    or z0 > hz + pad
                ):
                    continue
                lx, ly, lz, hx, hy, hz = lx - pad, ly - pad, lz - pad, hx + pad, hy + pad, hz + pad
            elif x1 < lx or x0 > hx or y1 < ly or y0 > hy or z1 < lz or z0 > hz:
                continue
            if sphere:
                hits.append(i)  # its closed form costs no more than the slab test
                continue
            # Slab test: mavplan.geometry.slab.slab_hit unrolled over x, y, z (a call here
            # costs as much as the test; the boxes overlap, so a flat axis is inside its slab).
            t_in, t_out = 0.0, 1.0
            if dx != 0.0:
                t1, t2 = (lx - ax) / dx, (hx - ax) / dx
                if t1 > t2:
                    t1, t2 = t2, t1
                if t1 > t_in:
                    t_in = t1
                if t2 < t_out:
                    t_out = t2
            if dy != 0.0:
                t1, t2 = (ly - ay) / dy, (hy - ay) / dy
                if t1 > t2:
                    t1, t2 = t2, t1
                if t1 > t_in:
                    t_in = t1
                if t2 < t_out:
                    t_out = t2
            if dz != 0.0:
                t1, t2 = (lz - az) / dz, (hz - az) / dz
                if t1 > t2:
                    t1, t2 = t2, t1
                if t1 > t_in:
                    t_in = t1
                if t2 < t_out:
                    t_out = t2
            if t_in <= t_out:
                hits.append(i)
                if len(hits) > _SCALAR_MAX_PIECES:
                    return None  # the vectorised kernels do many at once
        if not hits:
            return True
        if len(hits) > _SCALAR_MAX_PIECES:
            return None
        unsure = []
        for i in hits:
            piece = made[i]
            if piece is None:
                piece = make(i)
            verdict = piece.segment_verdict(ax, ay, az, dx, dy, dz, c)
            if verdict == BLOCKED:
                return False
            if verdict == UNSURE:
                unsure.append(i)
        if not unsure:
            return True
        n = len(unsure)
        a_arr = np.repeat(np.array([pa]), n, axis=0)
        d_arr = np.repeat(np.array([(dx, dy, dz)]), n, axis=0)
        dist = self._shared.pieces.segment_distances(
            a_arr, d_arr, np.array(unsure, dtype=np.int64), c
        )
        return bool(self._is_free(dist).all())

    def segments_free(self, starts: Any, ends: Any) -> np.ndarray:
        """Vectorised :meth:`segment_free`.

        Args:
            starts, ends: (n, 3) segment ends, metres.

        Returns:
            (n,) bool.

        Raises:
            ValueError: the arrays are not (n, 3) or differ in length.
        """
        a = _as_points("starts", starts)
        b = _as_points("ends", ends)
        if a.shape != b.shape:
            raise ValueError(f"starts and ends differ in shape: {a.shape} and {b.shape}")
        n_pieces = self._shared.pieces.count
        if (
            n_pieces
            and len(a) > 0
            and (len(a) <= _SCALAR_MAX_SEGMENTS or n_pieces <= _SCALAR_ALL_PIECES)
        ):
            # A short batch (an RRT CONNECT step): one segment at a time in pure Python.
            out = []
            undecided = []
            lx, ly, lz, hx, hy, hz = self._b
            for k, (pa, pb) in enumerate(zip(a.tolist(), b.tolist(), strict=True)):
                if not (
                    lx <= pa[0] <= hx
                    and ly <= pa[1] <= hy
                    and lz <= pa[2] <= hz
                    and lx <= pb[0] <= hx
                    and ly <= pb[1] <= hy
                    and lz <= pb[2] <= hz
                ):
                    out.append(False)
                    continue
                free_k = self._scalar_segment_free(pa, pb)
                if free_k is None:
                    undecided.append(k)
                    free_k = False
                out.append(free_k)
            free = np.array(out, dtype=bool)
            if undecided:
                rows = np.array(undecided, dtype=np.int64)
                c = self._clearance_m
                dist = self._min_segment_distance(a[rows], b[rows] - a[rows], c, c)
                free[rows] = self._is_free(dist)
            return free
        free = self._bounds.contains_points(a) & self._bounds.contains_points(b)
        if self._shared.pieces.count == 0 or not free.any():
            return free
        rows = np.flatnonzero(free)
        c = self._clearance_m
        dist = self._min_segment_distance(a[rows], b[rows] - a[rows], c, c)
        free[rows] = self._is_free(dist)
        return free

    def segment_clearance(self, a: Any, b: Any) -> float:
        """Exact minimum distance between the segment a-b and the obstacle surfaces.

        Bounds are not considered.

        Args:
            a, b: the ends (x, y, z), metres.

        Returns:
            Metres: 0 if the segment touches or enters an obstacle, inf with no obstacles.
            Exact for boxes and spheres; at most ``TOLERANCE_M`` (1e-9 m) high for cylinders
            and prisms.
        """
        return float(
            self.segments_clearance(np.array([_as_xyz("a", a)]), np.array([_as_xyz("b", b)]))[0]
        )

    def segment_nearest_obstacle(self, a: Any, b: Any) -> tuple[int, float]:
        """The obstacle nearest to the segment a-b, and its distance.

        One search of the grid within the segment's clearance (so O(log n) obstacles are
        measured, not all of them); ties go to the lower index.

        Args:
            a, b: the ends (x, y, z), metres.

        Returns:
            (index into :attr:`obstacles`, metres as :meth:`segment_clearance` gives them);
            (-1, inf) with no obstacles.
        """
        pa = np.array([_as_xyz("a", a)])
        pb = np.array([_as_xyz("b", b)])
        d = pb - pa
        pieces = self._shared.pieces
        if pieces.count == 0:
            return -1, math.inf
        nearest = float(self.segments_clearance(pa, pb)[0])
        # Every piece as near as the nearest lies within that margin of the segment.
        _, pid = self._segment_pairs(pa, d, nearest + 1e-6)
        if len(pid) == 0:  # cannot happen (the nearest piece is within its own distance)
            pid = np.arange(pieces.count)
        dist = pieces.segment_distances(np.repeat(pa, len(pid), 0), np.repeat(d, len(pid), 0), pid)
        owners = pieces.owner[pid]
        k = np.lexsort((owners, dist))[0]
        return int(owners[k]), float(dist[k])

    def segments_clearance(self, starts: Any, ends: Any) -> np.ndarray:
        """Vectorised :meth:`segment_clearance`.

        Searches the grid with a growing radius (first the clearance): a piece outside the
        radius is farther than it, so once the nearest piece found is within the radius it
        is the nearest of all.

        Args:
            starts, ends: (n, 3) segment ends, metres.

        Returns:
            (n,) metres.

        Raises:
            ValueError: the arrays are not (n, 3) or differ in length.
        """
        a = _as_points("starts", starts)
        b = _as_points("ends", ends)
        if a.shape != b.shape:
            raise ValueError(f"starts and ends differ in shape: {a.shape} and {b.shape}")
        d = b - a
        out = np.full(len(a), np.inf)
        pieces = self._shared.pieces
        if pieces.count == 0:
            return out
        if self._shared.grid is None:
            return self._nearest_segment_distance(a, d, np.inf)
        remaining = np.arange(len(a))
        radius = max(self._clearance_m, float(self._shared.grid.cell_m.min()))
        # Past this radius every piece is a candidate of every segment.
        span = np.vstack((pieces.lo, pieces.hi, a, b))
        reach = float(np.linalg.norm(span.max(axis=0) - span.min(axis=0)))
        while len(remaining):
            if radius > reach:
                radius = math.inf
            dist = self._nearest_segment_distance(a[remaining], d[remaining], radius)
            done = (dist <= radius) | (radius == math.inf)
            out[remaining[done]] = dist[done]
            remaining = remaining[~done]
            radius *= 4.0
        return out


def segments_nearest_obstacle(world: World, starts: Any, ends: Any) -> tuple[np.ndarray, np.ndarray]:
    """For each segment, the obstacle nearest to it among those within the world's clearance,
    and the exact distance: ``(index (n,) into world.obstacles, distance (n,))``; ``(-1, inf)``
    for a segment farther than the clearance from every obstacle.

    For messages about segments that are not free (the failsafe check names what each return
    would hit): one vectorised pass over the (segment, piece) pairs the grid gives, instead of
    a world per obstacle.
    """
    a = _as_points("starts", starts)
    b = _as_points("ends", ends)
    index = np.full(len(a), -1, dtype=np.int64)
    dist = np.full(len(a), np.inf)
    pieces = world._shared.pieces
    if len(a) == 0 or pieces.count == 0:
        return index, dist
    d = b - a
    seg, pid = world._segment_pairs(a, d, world.clearance_m)
    if len(seg) == 0:
        return index, dist
    pair_dist = pieces.segment_distances(a[seg], d[seg], pid)
    order = np.lexsort((pair_dist, seg))
    first = order[np.flatnonzero(np.r_[True, np.diff(seg[order]) != 0])]
    near = pair_dist[first] <= world.clearance_m
    rows = seg[first][near]
    index[rows] = np.asarray(pieces.owner)[pid[first][near]]
    dist[rows] = pair_dist[first][near]
    return index, dist


def segments_candidate_tops(world: World, starts: Any, ends: Any) -> np.ndarray:
    """For each segment, the highest top (z) of the obstacle pieces whose bounding boxes,
    inflated by the clearance, it meets (``-inf`` for none): a segment raised until it is
    the clearance above that keeps the clearance from all of them. The failsafe check's
    lowest return altitude tries it first (the grid and the box tests only, no exact kernel).
    """
    a = _as_points("starts", starts)
    b = _as_points("ends", ends)
    out = np.full(len(a), -np.inf)
    pieces = world._shared.pieces
    if len(a) == 0 or pieces.count == 0:
        return out
    seg, pid = world._segment_pairs(a, b - a, world.clearance_m)
    if len(seg):
        np.maximum.at(out, seg, pieces.hi[pid][:, 2])
    return out
