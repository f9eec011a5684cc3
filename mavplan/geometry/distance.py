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

from mavplan.geometry.index import sorted_unique
from mavplan.geometry.kernels import (
    TOLERANCE_M,
    project_cylinder,
    project_cylinder_quiet,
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
    """What :class:`PieceSet` needs of an obstacle.

    An obstacle may also have ``convex_piece_args()``: the same pieces as (piece class,
    constructor arguments) pairs, without making them (:class:`mavplan.geometry.Box` and
    the other shapes do).
    """

    def convex_pieces(self) -> Sequence[ConvexPiece]: ...


class _Group:
    """The pieces of one kind (and, for prisms, one vertex count) as arrays."""

    #: The typed piece class whose constructor arguments are the group's rows.
    piece_type: type[ConvexPiece]

    def point_distances(self, q: np.ndarray, loc: np.ndarray) -> np.ndarray:
        gap = q - self.project(q, loc)
        return np.sqrt(np.einsum("ij,ij->i", gap, gap))

    def project(self, q: np.ndarray, loc: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def segment_distances(self, a, d, loc, stop_below: float | None) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover - overridden

    def __init__(self, rows: list[tuple]):  # pragma: no cover - overridden
        """The pieces whose constructor arguments (``piece_type(*row)``) are ``rows``."""
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - overridden
        """(lo, hi): (n, 3) bounding boxes of the group's pieces, in their order."""
        raise NotImplementedError


class _Spheres(_Group):
    piece_type = SpherePiece

    def __init__(self, rows: list[tuple]):
        centers, radii = zip(*rows, strict=True)
        self.c = np.array(centers, dtype=float).reshape(-1, 3)
        self.r = np.array(radii, dtype=float)

    def bounds(self):
        return self.c - self.r[:, None], self.c + self.r[:, None]

    def point_distances(self, q, loc):
        gap = q - self.c[loc]
        return np.maximum(np.sqrt(np.einsum("ij,ij->i", gap, gap)) - self.r[loc], 0.0)

    def segment_distances(self, a, d, loc, stop_below):
        return segment_sphere(a, d, self.c[loc], self.r[loc])


class _Boxes(_Group):
    piece_type = BoxPiece

    def __init__(self, rows: list[tuple]):
        corners = np.array(rows, dtype=float).reshape(-1, 2, 3)
        self.lo = np.ascontiguousarray(corners[:, 0])
        self.hi = np.ascontiguousarray(corners[:, 1])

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
    piece_type = CylinderPiece

    def __init__(self, rows: list[tuple]):
        centers, radii, z_min, z_max = zip(*rows, strict=True)
        self.c = np.array(centers, dtype=float).reshape(-1, 2)
        self.r = np.array(radii, dtype=float)
        self.z = np.array((z_min, z_max), dtype=float).T.copy()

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
        return segment_bisect(a, d, project_cylinder_quiet, params, stop_below)


class _Prisms(_Group):
    """Convex polygon prisms of one vertex count k (so the arrays are (n, k, 2))."""

    piece_type = PrismPiece

    def __init__(self, rows: list[tuple]):
        polygons, z_min, z_max = zip(*rows, strict=True)
        verts = np.array(polygons, dtype=float)  # counter-clockwise
        edges = np.roll(verts, -1, axis=1) - verts
        edge_len = np.hypot(edges[..., 0], edges[..., 1])
        normals = np.stack((edges[..., 1], -edges[..., 0]), axis=-1) / edge_len[..., None]
        z = np.array((z_min, z_max), dtype=float).T.copy()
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


#: A packed group: its piece class, and for prisms the vertex count (0 for the other kinds).
_Key = tuple[type[ConvexPiece], int]

_GROUP_OF: dict[type[ConvexPiece], type[_Group]] = {
    SpherePiece: _Spheres,
    BoxPiece: _Boxes,
    CylinderPiece: _Cylinders,
    PrismPiece: _Prisms,
}


def _piece_args(piece: ConvexPiece) -> tuple[type[ConvexPiece], tuple]:
    """(piece class, constructor arguments) of a typed piece."""
    if isinstance(piece, SpherePiece):
        return SpherePiece, (piece.center_m, piece.radius_m)
    if isinstance(piece, BoxPiece):
        return BoxPiece, (piece.min_m, piece.max_m)
    if isinstance(piece, CylinderPiece):
        return CylinderPiece, (piece.center_xy_m, piece.radius_m, piece.z_min_m, piece.z_max_m)
    if isinstance(piece, PrismPiece):
        return PrismPiece, (piece.vertices_xy_m, piece.z_min_m, piece.z_max_m)
    raise TypeError(f"not a convex piece: {type(piece).__name__}")  # pragma: no cover


class PieceSet:
    """The convex pieces of a list of obstacles, packed into per-kind numpy arrays.

    Args:
        obstacles: the obstacles (anything with ``convex_pieces()``); piece ``i`` belongs to
            obstacle ``owner[i]``.

    Attributes:
        count: number of pieces.
        lo, hi: (count, 3) piece bounding boxes, metres.
        owner: (count,) obstacle index of each piece.
        group: (count,) index of the piece's packed group; local: its row in that group.
    """

    def __init__(self, obstacles: Sequence[HasPieces]):
        # The pieces are packed straight from each obstacle's convex_piece_args() (the
        # floats its convex_pieces() would hold), and the typed piece objects, which only
        # the scalar fast path reads, made on first use: making thousands of them cost more
        # than a plan among them.
        rows_of: dict[_Key, list[tuple]] = {}
        key_of_piece: list[_Key] = []
        owner: list[int] = []
        local: list[int] = []
        made: dict[int, ConvexPiece] = {}
        prism = PrismPiece
        for index, obstacle in enumerate(obstacles):
            piece_args = getattr(obstacle, "convex_piece_args", None)
            parts: Sequence[tuple[type[ConvexPiece], tuple]]
            if piece_args is None:
                parts = []
                for piece in obstacle.convex_pieces():
                    made[len(owner) + len(parts)] = piece
                    parts.append(_piece_args(piece))
            else:
                parts = piece_args()
            for piece_type, args in parts:
                key = (piece_type, len(args[0]) if piece_type is prism else 0)
                rows = rows_of.get(key)
                if rows is None:
                    rows = rows_of[key] = []
                local.append(len(rows))
                rows.append(args)
                key_of_piece.append(key)
                owner.append(index)
        # Group numbers in order of first appearance (dicts keep insertion order).
        number = {key: g for g, key in enumerate(rows_of)}
        kinds = [_GROUP_OF[key[0]] for key in rows_of]
        rows_by_group = list(rows_of.values())
        self.count = len(owner)
        self.owner = np.array(owner, dtype=np.int64)
        self.group = np.array([number[key] for key in key_of_piece], dtype=np.int64)
        self.local = np.array(local, dtype=np.int64)
        self._groups: list[_Group] = [cls(r) for cls, r in zip(kinds, rows_by_group, strict=True)]
        self._rows = rows_by_group
        #: The typed pieces made so far (None: not yet), see :meth:`piece`.
        self.made: list[ConvexPiece | None] = [None] * self.count
        for i, piece in made.items():
            self.made[i] = piece
        # Bounding boxes from the packed arrays (the same numbers as each piece's
        # aabb_min_m / aabb_max_m, without a Python call per piece).
        self.lo = np.empty((self.count, 3))
        self.hi = np.empty((self.count, 3))
        for g, packed in enumerate(self._groups):
            at = np.flatnonzero(self.group == g)  # in local order: pieces were appended
            self.lo[at], self.hi[at] = packed.bounds()

    def without_owner(self, index: int) -> PieceSet:
        """These pieces but those of obstacle ``index``, as the PieceSet of the other obstacles.

        Nothing is packed again: the packed groups and the typed pieces made so far are
        shared, and only the per-piece index arrays are cut, so every kernel reads the same
        numbers, and every answer is the one a PieceSet packed from the other obstacles
        gives (its pieces in the same order, obstacles after ``index`` numbered one lower).
        """
        keep = np.flatnonzero(self.owner != index)
        other = PieceSet.__new__(PieceSet)
        other.count = len(keep)
        owner = self.owner[keep]
        other.owner = owner - (owner > index)
        other.group = self.group[keep]
        other.local = self.local[keep]
        other._groups = self._groups
        other._rows = self._rows
        other.made = [self.made[k] for k in keep.tolist()]
        other.lo = self.lo[keep]
        other.hi = self.hi[keep]
        return other

    def piece(self, i: int) -> ConvexPiece:
        """Piece ``i`` as a typed object (:mod:`mavplan.geometry.pieces`), made once."""
        found = self.made[i]
        if found is None:
            g = int(self.group[i])
            row = self._rows[g][int(self.local[i])]
            found = self.made[i] = self._groups[g].piece_type(*row)
        return found

    @property
    def pieces(self) -> list[ConvexPiece]:
        """Every piece as a typed object, in order."""
        return [self.piece(i) for i in range(self.count)]

    def kind_mask(self, piece_type: type[ConvexPiece]) -> np.ndarray:
        """(count,) bool: which pieces are of ``piece_type``."""
        mask = np.zeros(self.count, dtype=bool)
        for g, packed in enumerate(self._groups):
            if packed.piece_type is piece_type:
                mask |= self.group == g
        return mask

    def _by_group(self, ids: np.ndarray) -> Iterator[tuple[_Group, np.ndarray, np.ndarray]]:
        groups = self.group[ids]
        for g in sorted_unique(groups):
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
