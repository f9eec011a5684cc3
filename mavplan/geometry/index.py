"""A uniform grid over piece bounding boxes: which pieces can be near a query box or segment.

Pieces are registered in every cell their (uninflated) bounding box overlaps, so one index
serves every clearance: a query inflates itself instead. Candidate lists are conservative
(they may hold pieces that turn out far away, never miss a near one); callers run the exact
tests on them.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from mavplan.geometry.slab import slab_hits


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)`` of a 1-D integer array: the same sorted values, by a sort and a
    mask (numpy 2.4's hash-based ``np.unique`` took 100x longer on the million-entry
    (segment, piece) keys of a city district)."""
    if len(values) < 2:
        return np.array(values, copy=True)
    ordered = np.sort(values)
    keep = np.empty(len(ordered), dtype=bool)
    keep[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=keep[1:])
    return ordered[keep]

__all__ = ["UniformGrid"]

#: Entries (query x cell) handled per vectorised step; bounds temporary memory.
_ENTRY_CHUNK = 400_000


def _expand_ranges(i0: np.ndarray, i1: np.ndarray):
    """Enumerate the integer boxes [i0, i1] (inclusive, (n, 3) each).

    Returns:
        (owner (e,), cells (e, 3)): for each entry, the row it came from and its cell.
    """
    dims = i1 - i0 + 1
    counts = np.prod(dims, axis=1)
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(i0)), counts)
    starts = np.cumsum(counts) - counts
    k = np.arange(total) - np.repeat(starts, counts)
    dyz = dims[owner, 1] * dims[owner, 2]
    cx = k // dyz
    rem = k - cx * dyz
    cy = rem // dims[owner, 2]
    cz = rem - cy * dims[owner, 2]
    cells = i0[owner] + np.stack((cx, cy, cz), axis=1)
    return owner, cells


class UniformGrid:
    """Uniform grid of about one cell per piece over the pieces' bounding boxes.

    Args:
        lo, hi: (n, 3) piece bounding boxes, metres (n >= 1).
    """

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.count = len(lo)
        self.origin = lo.min(axis=0)
        extent = np.maximum(hi.max(axis=0) - self.origin, 1e-9)
        # About one cell per piece, cubic cells, but never thinner than the median piece
        # (a piece spanning many cells costs memory and duplicate candidates).
        cell = (np.prod(extent) / self.count) ** (1.0 / 3.0)
        cell = max(cell, float(np.median(np.max(hi - lo, axis=1))) * 0.5)
        self.shape = np.clip(np.ceil(extent / cell), 1, 512).astype(np.int64)
        self.cell_m = extent / self.shape
        i0 = self._cell_index(lo)
        i1 = self._cell_index(hi)
        owner, cells = _expand_ranges(i0, i1)
        flat = self._flat(cells)
        order = np.argsort(flat, kind="stable")
        self.items = owner[order]
        n_cells = int(np.prod(self.shape))
        self.starts = np.concatenate(([0], np.cumsum(np.bincount(flat, minlength=n_cells))))
        self._python_cells: list[tuple[int, ...]] | None = None
        # The same as Python numbers, for the pure-Python queries.
        self._origin_py = tuple(self.origin.tolist())
        self._cell_py = tuple(self.cell_m.tolist())
        self._shape_py = tuple(self.shape.tolist())

    def without(self, keep: np.ndarray) -> UniformGrid:
        """This grid holding only the pieces ``keep`` (ascending indices), renumbered 0, 1, ...
        in that order: the grid of a world without an obstacle (World.without).

        Its cells are this grid's, not the ones a grid of the kept pieces alone would choose;
        candidates stay conservative (a kept piece is in every cell it overlaps), so every
        exact answer is the same, and the piece boxes are not binned again (the most of
        World.without's time on a field of thousands of obstacles).

        Args:
            keep: (k,) int indices into this grid's pieces, ascending, k >= 1.
        """
        new_id = np.full(self.count, -1, dtype=np.int64)
        new_id[keep] = np.arange(len(keep))
        mapped = new_id[self.items]
        kept = mapped >= 0
        other = UniformGrid.__new__(UniformGrid)
        other.count = len(keep)
        other.origin, other.shape, other.cell_m = self.origin, self.shape, self.cell_m
        # Within a cell the items stay in ascending order (the renumbering keeps order).
        other.items = mapped[kept]
        before = np.concatenate(([0], np.cumsum(kept)))
        other.starts = before[self.starts]
        other._python_cells = None
        other._origin_py, other._cell_py, other._shape_py = (
            self._origin_py,
            self._cell_py,
            self._shape_py,
        )
        return other

    def _cell_index(self, p: np.ndarray) -> np.ndarray:
        idx = np.floor((p - self.origin) / self.cell_m).astype(np.int64)
        return np.clip(idx, 0, self.shape - 1)

    def _flat(self, cells: np.ndarray) -> np.ndarray:
        return (cells[:, 0] * self.shape[1] + cells[:, 1]) * self.shape[2] + cells[:, 2]

    # ------------------------------------------------------------------ single (pure Python)

    def _cell_table(self) -> list[tuple[int, ...]]:
        """The pieces of every cell, by flat cell index, as Python tuples (made on first use)."""
        if self._python_cells is None:
            items = self.items.tolist()
            starts = self.starts.tolist()
            self._python_cells = [
                tuple(items[s:e]) if e > s else () for s, e in zip(starts, starts[1:], strict=False)
            ]
        return self._python_cells

    def cells_of_box(self, lo: tuple, hi: tuple, max_cells: int) -> Collection[int] | None:
        """Pieces registered in the cells a box overlaps, or None if that is > max_cells cells.

        Pure Python, for single queries where numpy call overhead dominates. Each piece once,
        in no particular order (callers decide every candidate; sorting them cost more than
        the decisions of the common query).
        """
        cells = self._python_cells
        if cells is None:
            cells = self._cell_table()
        ox, oy, oz = self._origin_py
        hx, hy, hz = self._cell_py
        sx, sy, sz = self._shape_py
        x0 = int((lo[0] - ox) // hx)
        x1 = int((hi[0] - ox) // hx)
        if x1 < 0 or x0 >= sx:
            return ()
        y0 = int((lo[1] - oy) // hy)
        y1 = int((hi[1] - oy) // hy)
        if y1 < 0 or y0 >= sy:
            return ()
        z0 = int((lo[2] - oz) // hz)
        z1 = int((hi[2] - oz) // hz)
        if z1 < 0 or z0 >= sz:
            return ()
        x0, y0, z0 = max(x0, 0), max(y0, 0), max(z0, 0)
        x1, y1, z1 = min(x1, sx - 1), min(y1, sy - 1), min(z1, sz - 1)
        if (x1 - x0 + 1) * (y1 - y0 + 1) * (z1 - z0 + 1) > max_cells:
            return None
        if x0 == x1 and y0 == y1 and z0 == z1:
            return cells[(x0 * sy + y0) * sz + z0]
        found: set[int] = set()
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                base = (x * sy + y) * sz
                for hit in cells[base + z0 : base + z1 + 1]:
                    if hit:
                        found.update(hit)
        return found

    def cells_along_segment(
        self, a: tuple, b: tuple, margin_m: float, max_cells: int
    ) -> Collection[int] | None:
        """Pieces registered in the cells a segment inflated by margin_m may touch (each once,
        in no particular order), or None if that is more than max_cells cells.

        Pure Python, as :meth:`cells_of_box`, but a long segment only collects, per slice of
        the axis along which it moves most, the cells of its part in that slice (widened by
        the margin), as :meth:`segment_candidates` does: O(length / cell) cells, not its
        whole bounding box.
        """
        # A hair wider than asked, so that rounding in the slice bounds never drops a cell.
        margin_m = margin_m * (1.0 + 1e-12) + 1e-9
        d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        # The axis of the largest |d| (the first of equals).
        k = 0
        if abs(d[1]) > abs(d[0]):
            k = 1
        if abs(d[2]) > abs(d[k]):
            k = 2
        if d[k] == 0.0:
            lo = (a[0] - margin_m, a[1] - margin_m, a[2] - margin_m)
            return self.cells_of_box(
                lo, (a[0] + margin_m, a[1] + margin_m, a[2] + margin_m), max_cells
            )
        cells = self._python_cells
        if cells is None:
            cells = self._cell_table()
        origin, size, shape = self._origin_py, self._cell_py, self._shape_py
        sy, sz = shape[1], shape[2]
        a_k, d_k, o_k, c_k = a[k], d[k], origin[k], size[k]
        lo_k = min(a[k], b[k]) - margin_m
        hi_k = max(a[k], b[k]) + margin_m
        j0 = max(int((lo_k - o_k) // c_k), 0)
        j1 = min(int((hi_k - o_k) // c_k), shape[k] - 1)
        # The two other axes, in order: (axis, start, step, origin, cell size, cells).
        u, v = (i for i in range(3) if i != k)
        a_u, d_u, o_u, c_u, n_u = a[u], d[u], origin[u], size[u], shape[u]
        a_v, d_v, o_v, c_v, n_v = a[v], d[v], origin[v], size[v], shape[v]
        found: set[int] = set()
        visited = 0
        # The arithmetic per slice is the one of the batched _slice_long, unrolled over the
        # two other axes (a loop and a list per slice cost as much as the cells' lookups).
        for j in range(j0, j1 + 1):
            # The part of the segment within slice j widened by the margin.
            s_lo = o_k + j * c_k - margin_m
            s_hi = s_lo + c_k + 2.0 * margin_m
            t_a = (s_lo - a_k) / d_k
            t_b = (s_hi - a_k) / d_k
            t0 = max(min(t_a, t_b), 0.0)
            t1 = min(max(t_a, t_b), 1.0)
            if t0 > t1:
                continue
            p0 = a_u + t0 * d_u
            p1 = a_u + t1 * d_u
            u0 = int(((p0 if p0 <= p1 else p1) - margin_m - o_u) // c_u)
            u1 = int(((p1 if p0 <= p1 else p0) + margin_m - o_u) // c_u)
            if u1 < 0 or u0 >= n_u:
                continue
            p0 = a_v + t0 * d_v
            p1 = a_v + t1 * d_v
            v0 = int(((p0 if p0 <= p1 else p1) - margin_m - o_v) // c_v)
            v1 = int(((p1 if p0 <= p1 else p0) + margin_m - o_v) // c_v)
            if v1 < 0 or v0 >= n_v:
                continue
            lo_c = [j, j, j]
            hi_c = [j, j, j]
            lo_c[u], hi_c[u] = max(u0, 0), min(u1, n_u - 1)
            lo_c[v], hi_c[v] = max(v0, 0), min(v1, n_v - 1)
            x0, y0, z0 = lo_c
            x1, y1, z1 = hi_c
            visited += (x1 - x0 + 1) * (y1 - y0 + 1) * (z1 - z0 + 1)
            if visited > max_cells:
                return None
            for x in range(x0, x1 + 1):
                for y in range(y0, y1 + 1):
                    base = (x * sy + y) * sz
                    for hit in cells[base + z0 : base + z1 + 1]:
                        if hit:
                            found.update(hit)
        return found

    # ------------------------------------------------------------------ batched

    def segment_candidates(
        self, a: np.ndarray, d: np.ndarray, margin_m: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(segment, piece) pairs whose cells the segment, inflated by margin_m, may touch.

        Only cells whose box inflated by ``margin_m`` the segment actually crosses (slab test)
        contribute, so a long diagonal segment does not collect its whole bounding box.

        Args:
            a: (m, 3) segment starts, metres.
            d: (m, 3) segment vectors, metres.
            margin_m: inflation (the clearance), metres.

        Returns:
            (segment indices, piece indices), deduplicated, sorted by segment.
        """
        b = a + d
        q_lo = np.minimum(a, b) - margin_m
        q_hi = np.maximum(a, b) + margin_m
        grid_hi = self.origin + self.cell_m * self.shape
        overlaps = np.all((q_hi >= self.origin) & (q_lo <= grid_hi), axis=1)
        rows = np.flatnonzero(overlaps)
        if len(rows) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        i0 = self._cell_index(q_lo[rows])
        i1 = self._cell_index(q_hi[rows])
        rows, i0, i1 = self._slice_long(a, d, rows, i0, i1, margin_m)
        counts = np.prod(i1 - i0 + 1, axis=1)
        seg_parts, piece_parts = [], []
        start = 0
        cum = np.cumsum(counts)
        while start < len(rows):
            # Chunk the queries so that their cell entries stay below _ENTRY_CHUNK.
            limit = (cum[start - 1] if start else 0) + _ENTRY_CHUNK
            stop = max(int(np.searchsorted(cum, limit, side="right")), start + 1)
            sl = slice(start, stop)
            owner, cells = _expand_ranges(i0[sl], i1[sl])
            seg = rows[sl][owner]
            if len(owner) > stop - start:  # some query spans several cells: prune by slab test
                c_lo = self.origin + cells * self.cell_m - margin_m
                c_hi = c_lo + self.cell_m + 2.0 * margin_m
                hit = slab_hits(a[seg], d[seg], c_lo, c_hi)
                seg, cells = seg[hit], cells[hit]
            flat = self._flat(cells)
            n_items = self.starts[flat + 1] - self.starts[flat]
            seg_rep = np.repeat(seg, n_items)
            first = np.repeat(self.starts[flat], n_items)
            offs = np.arange(len(seg_rep)) - np.repeat(np.cumsum(n_items) - n_items, n_items)
            pieces = self.items[first + offs]
            key = sorted_unique(seg_rep * self.count + pieces)
            seg_parts.append(key // self.count)
            piece_parts.append(key % self.count)
            start = stop
        return np.concatenate(seg_parts), np.concatenate(piece_parts)

    def _slice_long(self, a, d, rows, i0, i1, margin_m):
        """Cut the cell boxes of long segments into one thin box per slice of the major axis.

        Within slice j of the axis along which the segment moves most, only the part of the
        segment inside that slice (widened by the margin) can come within the margin of a
        piece registered there, so its cell box is that part's box: a diagonal segment then
        covers O(length / cell) cells instead of its whole bounding box.

        Returns:
            (rows, i0, i1) with long segments replaced by their slices (rows repeat).
        """
        long_ = np.prod(i1 - i0 + 1, axis=1) > 8
        if not long_.any():
            return rows, i0, i1
        keep = ~long_
        r = rows[long_]
        lo_i, hi_i = i0[long_], i1[long_]
        aa, dd = a[r], d[r]
        axis = np.argmax(np.abs(dd), axis=1)
        pick = np.arange(len(r))
        n_slices = hi_i[pick, axis] - lo_i[pick, axis] + 1
        owner = np.repeat(pick, n_slices)
        j = lo_i[owner, axis[owner]] + (
            np.arange(int(n_slices.sum())) - np.repeat(np.cumsum(n_slices) - n_slices, n_slices)
        )
        k = axis[owner]
        a_k = aa[owner, k]
        d_k = dd[owner, k]
        s_lo = self.origin[k] + j * self.cell_m[k] - margin_m
        s_hi = s_lo + self.cell_m[k] + 2.0 * margin_m
        with np.errstate(divide="ignore", invalid="ignore"):
            t_a = (s_lo - a_k) / d_k
            t_b = (s_hi - a_k) / d_k
        flat = d_k == 0.0  # a zero-length segment: its one point is in every slice it spans
        t0 = np.where(flat, 0.0, np.clip(np.minimum(t_a, t_b), 0.0, 1.0))
        t1 = np.where(flat, 1.0, np.clip(np.maximum(t_a, t_b), 0.0, 1.0))
        ok = t0 <= t1
        owner, j, k, t0, t1 = owner[ok], j[ok], k[ok], t0[ok], t1[ok]
        p0 = aa[owner] + t0[:, None] * dd[owner]
        p1 = aa[owner] + t1[:, None] * dd[owner]
        s_i0 = self._cell_index(np.minimum(p0, p1) - margin_m)
        s_i1 = self._cell_index(np.maximum(p0, p1) + margin_m)
        sel = np.arange(len(owner))
        s_i0[sel, k] = j
        s_i1[sel, k] = j
        return (
            np.concatenate((rows[keep], r[owner])),
            np.concatenate((i0[keep], s_i0)),
            np.concatenate((i1[keep], s_i1)),
        )

    def box_candidates(self, q_lo: np.ndarray, q_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(query, piece) pairs registered in cells the boxes [q_lo, q_hi] overlap.

        Args:
            q_lo, q_hi: (m, 3) query boxes, metres.

        Returns:
            (query indices, piece indices), deduplicated.
        """
        grid_hi = self.origin + self.cell_m * self.shape
        rows = np.flatnonzero(np.all((q_hi >= self.origin) & (q_lo <= grid_hi), axis=1))
        if len(rows) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        owner, cells = _expand_ranges(self._cell_index(q_lo[rows]), self._cell_index(q_hi[rows]))
        q = rows[owner]
        flat = self._flat(cells)
        n_items = self.starts[flat + 1] - self.starts[flat]
        q_rep = np.repeat(q, n_items)
        first = np.repeat(self.starts[flat], n_items)
        offs = np.arange(len(q_rep)) - np.repeat(np.cumsum(n_items) - n_items, n_items)
        key = sorted_unique(q_rep * self.count + self.items[first + offs])
        return key // self.count, key % self.count
