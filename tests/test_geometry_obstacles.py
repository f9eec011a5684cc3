"""Obstacle constructors refuse bad shapes with a clear message; shapes report their boxes."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.geometry import Bounds, Box, Cylinder, Prism, Sphere, World
from mavplan.geometry.obstacles import convex_decomposition, ear_clip, signed_area

NAN = float("nan")
INF = float("inf")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Sphere((0, 0, 0), -1), "radius_m must be > 0, got -1.0"),
        (lambda: Sphere((0, 0, 0), 0), "radius_m must be > 0"),
        (lambda: Sphere((0, NAN, 0), 1), "center_m[1] must be a finite number"),
        (lambda: Sphere((0, 0), 1), "center_m must be 3 numbers"),
        (lambda: Sphere("abc", 1), "center_m must be 3 numbers"),
        (lambda: Sphere((0, 0, 0), "big"), "radius_m must be a number"),
        (lambda: Sphere((0, 0, 0), True), "radius_m must be a number"),
        (lambda: Cylinder((0, 0), INF, 0, 10), "radius_m must be a finite number"),
        (lambda: Cylinder((0, 0), 5, 10, 10), "z_min_m (10.0) must be below z_max_m (10.0)"),
        (lambda: Cylinder((0, 0, 0), 5, 0, 10), "center_xy_m must be 2 numbers"),
        (lambda: Box((0, 0, 5), (1, 1, 4)), "on z, 5.0 is not below 4.0"),
        (lambda: Box((0, 0, 0), (1, 1, INF)), "max_m[2] must be a finite number"),
        (lambda: Bounds((0, 0, 0), (-1, 1, 1)), "on x, 0.0 is not below -1.0"),
        (lambda: Prism([(0, 0), (1, 0)], 0, 1), "at least 3 distinct vertices, got 2"),
        (lambda: Prism([(0, 0), (1, 0), (1, 0), (0, 0)], 0, 1), "got 2"),
        (lambda: Prism([(0, 0), (1, 1), (2, 2)], 0, 1), "edges 1-2 and 2-0 fold back"),
        (lambda: Prism([(0, 0), (2, 2), (2, 0), (0, 2)], 0, 1), "is not simple: edge 0-1"),
        (lambda: Prism([(0, 0), (4, 0), (4, 4), (2, 0), (0, 4)], 0, 1), "is not simple"),
        (lambda: Prism([(0, 0), (4, 0), (2, 0), (2, 3)], 0, 1), "fold back"),
        (lambda: Prism([(0, 0), (1, 0), (0, 1)], 3, 1), "z_min_m (3.0) must be below"),
        (lambda: Prism([(0, 0), (1, NAN), (0, 1)], 0, 1), "polygon_xy_m[1][1] must be a finite"),
        (lambda: Prism(5, 0, 1), "polygon_xy_m must be a list"),
    ],
)
def test_constructor_refuses_bad_shape_with_exact_reason(make, message):
    with pytest.raises(ValueError) as excinfo:
        make()
    assert message in str(excinfo.value)


def test_world_refuses_negative_or_nan_clearance_and_non_obstacles():
    bounds = Bounds((0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match="clearance_m must be a finite number >= 0, got -1"):
        World(bounds, [], -1)
    with pytest.raises(ValueError, match="clearance_m"):
        World(bounds, [], NAN).with_clearance(1)
    with pytest.raises(ValueError, match=r"obstacles\[1\] must be a Box"):
        World(bounds, [Sphere((0, 0, 0), 1), "tower"], 1)
    with pytest.raises(ValueError, match="clearance_m"):
        World(bounds, [], 1).with_clearance(INF)


def test_prism_drops_closing_vertex_and_accepts_clockwise_winding():
    square_cw = Prism([(0, 0), (0, 2), (2, 2), (2, 0), (0, 0)], 0, 5)
    assert square_cw.polygon_xy_m == ((0, 0), (0, 2), (2, 2), (2, 0))
    assert square_cw.aabb_min_m == (0, 0, 0)
    assert square_cw.aabb_max_m == (2, 2, 5)
    assert square_cw.point_distance((1, 1, 2)) == 0.0
    assert square_cw.point_distance((5, 6, 2)) == pytest.approx(5.0)


def test_obstacles_report_kind_and_bounding_box():
    assert Box((0, 1, 2), (3, 4, 5)).kind == "box"
    cyl = Cylinder((10, 20), 5, 0, 30)
    assert (cyl.kind, cyl.aabb_min_m, cyl.aabb_max_m) == ("cylinder", (5, 15, 0), (15, 25, 30))
    ball = Sphere((1, 2, 3), 2)
    assert (ball.kind, ball.aabb_min_m, ball.aabb_max_m) == ("sphere", (-1, 0, 1), (3, 4, 5))
    assert Prism([(0, 0), (1, 0), (0, 1)], 0, 1).kind == "prism"


def test_point_distance_of_each_shape_matches_geometry():
    assert Sphere((0, 0, 0), 1).point_distance((3, 0, 0)) == pytest.approx(2.0)
    assert Box((0, 0, 0), (1, 1, 1)).point_distance((2, 2, 1)) == pytest.approx(math.sqrt(2))
    # Beside the cylinder's rim: hypot of the radial and vertical gaps.
    assert Cylinder((0, 0), 1, 0, 1).point_distance((4, 0, 5)) == pytest.approx(5.0)
    # In the notch of a U-shaped footprint the nearest point is an arm of the U.
    u_shape = Prism([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)], 0, 1)
    assert u_shape.point_distance((1.5, 2.5, 0.5)) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "polygon",
    [
        [(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)],
        [(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)],
        [(math.cos(k * 0.3), math.sin(k * 0.3)) for k in range(20)],  # convex, 20 vertices
        [(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)],  # collinear vertex
    ],
)
def test_convex_decomposition_covers_the_footprint_exactly(polygon):
    pieces = convex_decomposition(polygon)
    assert all(len(p) <= 8 for p in pieces)
    assert all(signed_area(p) > 0 for p in pieces)
    assert sum(signed_area(p) for p in pieces) == pytest.approx(abs(signed_area(polygon)))


# The textbook decomposition, one helper call per turn and per point-in-triangle test: the
# inlined one in mavplan.geometry.obstacles must give the same polygons, float for float.


def _ref_cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _ref_area(poly):
    n = len(poly)
    return 0.5 * sum(
        poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1] for i in range(n)
    )


def _ref_drop_collinear(poly):
    out = list(poly)
    changed = True
    while changed and len(out) > 3:
        changed = False
        for i in range(len(out)):
            if _ref_cross(out[i - 1], out[i], out[(i + 1) % len(out)]) == 0:
                del out[i]
                changed = True
                break
    return out


def _ref_normalised(poly):
    pts = [tuple(map(float, v)) for v in poly]
    if _ref_area(pts) < 0:
        pts.reverse()
    return _ref_drop_collinear(pts)


def _ref_ear_clip(poly):
    pts = _ref_normalised(poly)
    triangles = []
    while len(pts) > 3:
        n = len(pts)
        for i in range(n):
            a, b, c = pts[i - 1], pts[i], pts[(i + 1) % n]
            turn = _ref_cross(a, b, c)
            if turn == 0:
                del pts[i]
                break
            if turn < 0:
                continue
            if any(
                _ref_cross(a, b, p) >= 0 and _ref_cross(b, c, p) >= 0 and _ref_cross(c, a, p) >= 0
                for p in pts
                if p != a and p != b and p != c
            ):
                continue
            triangles.append((a, b, c))
            del pts[i]
            break
        else:
            raise ValueError("not simple")
    if len(pts) == 3 and _ref_cross(*pts) > 0:
        triangles.append(tuple(pts))
    return triangles


def _ref_convex_decomposition(poly):
    pts = _ref_normalised(poly)
    n = len(pts)
    if not all(_ref_cross(pts[i - 1], pts[i], pts[(i + 1) % n]) > 0 for i in range(n)):
        return [list(t) for t in _ref_ear_clip(pts)]
    if n <= 8:
        return [pts]
    return [[pts[0], *pts[k : min(k + 7, n)]] for k in range(1, n - 1, 6)]


@st.composite
def grid_polygons(draw):
    """Footprints on a coarse grid, so that vertices on other edges and straight turns are
    common: star-shaped ones (wound either way, some of more than 8 vertices) and arbitrary
    point lists (the two must agree on any input, simple or not)."""
    if draw(st.booleans()):
        corner = st.tuples(st.integers(0, 4), st.integers(0, 4))
        return draw(st.lists(corner, min_size=3, max_size=10, unique=True))
    n = draw(st.integers(3, 14))
    angles = sorted(draw(st.lists(st.integers(0, 23), min_size=n, max_size=n, unique=True)))
    radii = draw(st.lists(st.integers(1, 4), min_size=n, max_size=n))
    poly = [
        (round(r * math.cos(t * math.pi / 12)), round(r * math.sin(t * math.pi / 12)))
        for r, t in zip(radii, angles, strict=True)
    ]
    if draw(st.booleans()):
        poly.reverse()
    return poly


@settings(max_examples=300, deadline=None, derandomize=True)
@given(polygon=grid_polygons())
def test_convex_decomposition_matches_the_textbook_one_float_for_float(polygon):
    try:
        expected = _ref_convex_decomposition(polygon)
    except ValueError:
        with pytest.raises(ValueError):
            convex_decomposition(polygon)
        return
    assert convex_decomposition(polygon) == expected
    assert signed_area(polygon) == _ref_area(polygon)
    try:
        assert ear_clip(polygon) == _ref_ear_clip(polygon)
    except ValueError:
        with pytest.raises(ValueError):
            _ref_ear_clip(polygon)


def test_ear_clip_of_clockwise_polygon_gives_counter_clockwise_triangles():
    triangles = ear_clip([(0, 4), (2, 1), (4, 4), (4, 0), (0, 0)])
    assert len(triangles) == 3
    assert all(signed_area(t) > 0 for t in triangles)


def test_no_import_cycles_inside_geometry_and_planning():
    """Imports inside mavplan.geometry and mavplan.planning form no cycle, counting the lazy
    ones inside functions too (distance <-> obstacles was one)."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "mavplan"
    for package in ("geometry", "planning"):
        graph: dict[str, set[str]] = {}
        for path in sorted((root / package).glob("*.py")):
            if path.name == "__init__.py":
                continue
            name = f"mavplan.{package}.{path.stem}"
            tree = ast.parse(path.read_text())
            graph[name] = {
                node.module
                for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom)
                and node.module
                and node.module.startswith(f"mavplan.{package}.")
            }
        state: dict[str, int] = {}

        def visit(node: str, trail: list[str], graph=graph, state=state) -> None:
            state[node] = 1
            for nxt in sorted(graph.get(node, ())):
                assert state.get(nxt) != 1, f"import cycle: {' -> '.join([*trail, node, nxt])}"
                if nxt not in state:
                    visit(nxt, [*trail, node])
            state[node] = 2

        for module in sorted(graph):
            if module not in state:
                visit(module, [])
