"""The pieces of a list of obstacles packed into per-kind numpy arrays, with batched queries.

:class:`PieceSet` gathers the typed convex pieces (:mod:`mavplan.geometry.pieces`) of the
obstacles, packs each kind into arrays (prisms by vertex count, so one array shape per
group), and answers point and segment distances for arrays of (query, piece) pairs with the
exact kernels of :mod:`mavplan.geometry.kernels`. It takes anything with
``convex_pieces()``, so it does not import :mod:`mavplan.geometry.obstacles` (which imports
it lazily for ``Obstacle.point_distance``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Protocol

import numpy as np

from mavplan.geometry.kernels import (
    TOLERANCE_M,
    project_cylinder,
    project_poly,
    segment_bisect,
    segment_box,
    segment_prism,
    segment_sphere,
)
from mavplan.geometry.pieces import (
    BAND_M,
    BLOCKED,
    FREE,
    UNSURE,
    BoxPiece,
    ConvexPiece,
    CylinderPiece,
    PrismPiece,
    SpherePiece,
)
from mavplan.geometry.slab import slab_hits

__all__ = [
    "BAND_M",
    "BLOCKED",
    "FREE",
    "TOLERANCE_M",
    "UNSURE",
    "PieceSet",
    "segment_piece_distance",
    "segment_piece_verdict",
    "slab_hits",
]

_CHUNK = 20000  # pairs per kernel call: bounds temporary memory (box kernel: 15 x 3 floats/pair)


class HasPieces(Protocol):
    """What :class:`PieceSet` needs of an obstacle."""

    def convex_pieces(self) -> Sequence[ConvexPiece]: ...


class _Group:
    """The pieces of one kind (and, for prisms, one vertex count) as arrays."""

    def point_distances(self, q: np.ndarray, loc: np.ndarray) -> np.ndarray:
        gap = q - self.project(q, loc)
        return np.sqrt(np.einsum("ij,ij->i", gap, gap))

    def project(self, q: np.ndarray, loc: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def segment_distances(self, a, d, loc, stop_below: float | None) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover - overridden

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - overridden
        """(lo, hi): (n, 3) bounding boxes of the group's pieces, in their order."""
        raise NotImplementedError


class _Spheres(_Group):
    def __init__(self, pieces: list[SpherePiece]):
        self.c = np.array([p.center_m for p in pieces], dtype=float).reshape(-1, 3)
        self.r = np.array([p.radius_m for p in pieces], dtype=float)

    def bounds(self):
        return self.c - self.r[:, None], self.c + self.r[:, None]

    def point_distances(self, q, loc):
        gap = q - self.c[loc]
        return np.maximum(np.sqrt(np.einsum("ij,ij->i", gap, gap)) - self.r[loc], 0.0)

    def segment_distances(self, a, d, loc, stop_below):
        return segment_sphere(a, d, self.c[loc], self.r[loc])


class _Boxes(_Group):
    def __init__(self, pieces: list[BoxPiece]):
        self.lo = np.array([p.min_m for p in pieces], dtype=float).reshape(-1, 3)
        self.hi = np.array([p.max_m for p in pieces], dtype=float).reshape(-1, 3)

    def bounds(self):
        return self.lo, self.hi

    def project(self, q, loc):
        return np.clip(q, self.lo[loc], self.hi[loc])

    def segment_distances(self, a, d, loc, stop_below):
        lo, hi = self.lo[loc], self.hi[loc]
        # A segment through the box has distance 0, even where rounding puts every face
        # crossing a hair outside (which matters at clearance 0); only the others need the
        # kernel.
        out = np.zeros(len(loc))
        rest = np.flatnonzero(~slab_hits(a, d, lo, hi))
        if len(rest) == len(loc):
            return segment_box(a, d, lo, hi)
        out[rest] = segment_box(a[rest], d[rest], lo[rest], hi[rest])
        return out


class _Cylinders(_Group):
    def __init__(self, pieces: list[CylinderPiece]):
        self.c = np.array([p.center_xy_m for p in pieces], dtype=float).reshape(-1, 2)
        self.r = np.array([p.radius_m for p in pieces], dtype=float)
        self.z = np.array([(p.z_min_m, p.z_max_m) for p in pieces], dtype=float).reshape(-1, 2)

    def bounds(self):
        r = self.r[:, None]
        return (
            np.column_stack((self.c - r, self.z[:, 0])),
            np.column_stack((self.c + r, self.z[:, 1])),
        )

    def project(self, q, loc):
        return project_cylinder(q, self.c[loc], self.r[loc], self.z[loc])

    def segment_distances(self, a, d, loc, stop_below):
        params = (self.c[loc], self.r[loc], self.z[loc])
        return segment_bisect(a, d, project_cylinder, params, stop_below)


class _Prisms(_Group):
    """Convex polygon prisms of one vertex count k (so the arrays are (n, k, 2))."""

    def __init__(self, pieces: list[PrismPiece]):
        verts = np.array([p.vertices_xy_m for p in pieces], dtype=float)  # counter-clockwise
        edges = np.roll(verts, -1, axis=1) - verts
        edge_len = np.hypot(edges[..., 0], edges[..., 1])
        normals = np.stack((edges[..., 1], -edges[..., 0]), axis=-1) / edge_len[..., None]
        z = np.array([(p.z_min_m, p.z_max_m) for p in pieces], dtype=float)
        self.arrays = (verts, edges, normals, edge_len**2, z)

    def bounds(self):
        verts, z = self.arrays[0], self.arrays[4]
        return (
            np.column_stack((verts.min(axis=1), z[:, 0])),
            np.column_stack((verts.max(axis=1), z[:, 1])),
        )

    def _params(self, loc):
        return tuple(x[loc] for x in self.arrays)

    def project(self, q, loc):
        return project_poly(q, *self._params(loc))

    def segment_distances(self, a, d, loc, stop_below):
        return segment_prism(a, d, *self._params(loc))  # closed form: exact, no bisection


def _group_key(piece: ConvexPiece) -> tuple[type, int]:
    if isinstance(piece, PrismPiece):
        return PrismPiece, len(piece.vertices_xy_m)
    return type(piece), 0


_GROUP_OF = {
    SpherePiece: _Spheres,
    BoxPiece: _Boxes,
    CylinderPiece: _Cylinders,
    PrismPiece: _Prisms,
}


class PieceSet:
    """The convex pieces of a list of obstacles, packed into per-kind numpy arrays.

    Args:
        obstacles: the obstacles (anything with ``convex_pieces()``); piece ``i`` belongs to
            obstacle ``owner[i]``.

    Attributes:
        count: number of pieces.
        pieces: the typed pieces, in order (what the scalar fast path uses).
        lo, hi: (count, 3) piece bounding boxes, metres.
        owner: (count,) obstacle index of each piece.
        group: (count,) index of the piece's packed group; local: its row in that group.
    """

    def __init__(self, obstacles: Sequence[HasPieces]):
        pieces: list[ConvexPiece] = []
        owner: list[int] = []
        for index, obstacle in enumerate(obstacles):
            for piece in obstacle.convex_pieces():
                pieces.append(piece)
                owner.append(index)
        keys: dict[tuple[type, int], list[ConvexPiece]] = {}
        group, local = [], []
        order: list[tuple[type, int]] = []
        for piece in pieces:
            key = _group_key(piece)
            if key not in keys:
                keys[key] = []
                order.append(key)
            group.append(order.index(key))
            local.append(len(keys[key]))
            keys[key].append(piece)
        self.pieces = pieces
        self.count = len(pieces)
        self.owner = np.array(owner, dtype=np.int64)
        self.group = np.array(group, dtype=np.int64)
        self.local = np.array(local, dtype=np.int64)
        self._groups: list[_Group] = [_GROUP_OF[key[0]](keys[key]) for key in order]
        # Bounding boxes from the packed arrays (the same numbers as each piece's
        # aabb_min_m / aabb_max_m, without a Python call per piece).
        self.lo = np.empty((self.count, 3))
        self.hi = np.empty((self.count, 3))
        for g, packed in enumerate(self._groups):
            rows = np.flatnonzero(self.group == g)  # in local order: pieces were appended
            self.lo[rows], self.hi[rows] = packed.bounds()

    def _by_group(self, ids: np.ndarray) -> Iterator[tuple[_Group, np.ndarray, np.ndarray]]:
        groups = self.group[ids]
        for g in np.unique(groups):
            sel = np.flatnonzero(groups == g)
            yield self._groups[int(g)], sel, self.local[ids[sel]]

    def point_distances(self, q: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Distance from points to pieces, pairwise.

        Args:
            q: (m, 3) points, metres.
            ids: (m,) piece indices.

        Returns:
            (m,) distances, metres (0 on or inside the piece).
        """
        q = np.asarray(q, dtype=float).reshape(-1, 3)
        out = np.empty(len(ids))
        for group, sel, loc in self._by_group(ids):
            out[sel] = group.point_distances(q[sel], loc)
        return out

    def segment_distances(
        self, a: np.ndarray, d: np.ndarray, ids: np.ndarray, stop_below: float | None = None
    ) -> np.ndarray:
        """Minimum distance from segments ``a + t d`` (t in [0, 1]) to pieces, pairwise.

        Args:
            a: (m, 3) segment starts, metres.
            d: (m, 3) segment vectors (end - start), metres.
            ids: (m,) piece indices.
            stop_below: see :func:`mavplan.geometry.kernels.segment_bisect`; values for
                cylinder/prism pairs are then exact only as far as which side of
                ``stop_below`` they fall on.

        Returns:
            (m,) distances, metres: exact (up to rounding) for spheres, boxes and prisms,
            within ``TOLERANCE_M`` above the true value for cylinders.
        """
        out = np.empty(len(ids))
        for group, sel_all, loc_all in self._by_group(ids):
            for start in range(0, len(sel_all), _CHUNK):
                sel = sel_all[start : start + _CHUNK]
                loc = loc_all[start : start + _CHUNK]
                out[sel] = group.segment_distances(a[sel], d[sel], loc, stop_below)
        return out


def segment_piece_verdict(piece: ConvexPiece, ax, ay, az, dx, dy, dz, clearance_m: float) -> int:
    """:meth:`ConvexPiece.segment_verdict` as a function (FREE, BLOCKED or UNSURE)."""
    return piece.segment_verdict(ax, ay, az, dx, dy, dz, clearance_m)


def segment_piece_distance(piece: ConvexPiece, ax, ay, az, dx, dy, dz) -> float:
    """:meth:`ConvexPiece.segment_distance` as a function, metres."""
    return piece.segment_distance(ax, ay, az, dx, dy, dz)
