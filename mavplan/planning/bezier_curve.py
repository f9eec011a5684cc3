"""One Bezier curve: evaluation in the Bernstein basis (paper eqs 10-13), its derivatives, and
the chords that stay within a bound of it (what the smoothing of :mod:`mavplan.planning.bezier`
measures its curves with)."""

from __future__ import annotations

import math

import numpy as np

from mavplan.planning.budget import MAX_CHORDS_PER_PIECE

#: Cached Bernstein matrices (``_uniform_basis``): at most this many, of at most this many
#: chords (at most 74 KB each, for a degree 8 curve: 9.4 MB in all).
_BASIS_CACHE: dict[tuple[int, int], np.ndarray] = {}
_BASIS_CACHE_ENTRIES = 128
_BASIS_CACHE_MAX_CHORDS = 1024


# ---------------------------------------------------------------------------------------------
# Evaluation (eqs 10-13)
# ---------------------------------------------------------------------------------------------


def _check_nodes(nodes_m: np.ndarray) -> np.ndarray:
    nodes = np.asarray(nodes_m, dtype=float)
    if nodes.ndim != 2 or nodes.shape[1] != 3 or nodes.shape[0] < 1:
        raise ValueError(
            f"Bezier control nodes should be an (n+1, 3) array, not shape {nodes.shape}"
        )
    if not np.all(np.isfinite(nodes)):
        raise ValueError("Bezier control nodes should be finite (found NaN or inf)")
    return nodes


def _check_t(t: np.ndarray | float) -> np.ndarray:
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if tt.ndim != 1:
        raise ValueError(f"the curve parameter t should be a scalar or 1-D array, not {tt.shape}")
    if np.any(~np.isfinite(tt)) or np.any(tt < 0.0) or np.any(tt > 1.0):
        raise ValueError("the curve parameter t should lie in [0, 1]")
    return tt


def _bernstein(degree: int, t: np.ndarray) -> np.ndarray:
    """Bernstein polynomials ``B_{i,n}(t)`` (eq 11) as a ``(len(t), n + 1)`` matrix."""
    i = np.arange(degree + 1)
    binom = np.array([math.comb(degree, k) for k in i], dtype=float)
    # 0 ** 0 == 1 in numpy, so the end points are reproduced exactly.
    return binom * t[:, None] ** i * (1.0 - t[:, None]) ** (degree - i)


def _uniform_basis(degree: int, chords: int) -> np.ndarray:
    """``_bernstein(degree, linspace(0, 1, chords + 1))``, read-only, cached.

    The chords of :func:`chord_parameters` are uniform, so the alpha tries, the pieces and the
    leg sampling ask for the same few matrices again and again; the powers cost more than the
    product with the nodes. The values are those :func:`bezier_points` computes, bit for bit.
    """
    key = (degree, chords)
    basis = _BASIS_CACHE.get(key)
    if basis is None:
        basis = _bernstein(degree, np.linspace(0.0, 1.0, chords + 1))
        basis.flags.writeable = False
        if chords <= _BASIS_CACHE_MAX_CHORDS:
            if len(_BASIS_CACHE) >= _BASIS_CACHE_ENTRIES:
                _BASIS_CACHE.clear()  # rare (many distinct chord counts); clear() is atomic
            _BASIS_CACHE[key] = basis
    return basis


def _chord_points(nodes: np.ndarray, chords: int) -> np.ndarray:
    """The curve at ``linspace(0, 1, chords + 1)``: :func:`bezier_points` of valid nodes, with
    the cached basis."""
    return _uniform_basis(nodes.shape[0] - 1, chords) @ nodes


def chord_points(nodes_m: np.ndarray, max_chord_error_m: float) -> tuple[np.ndarray, float]:
    """The curve at the parameters of :func:`chord_parameters`: the ends of its chords.

    Args:
        nodes_m: control nodes, shape ``(n + 1, 3)``, metres.
        max_chord_error_m: wanted bound on the chord deviation, metres, ``> 0``.

    Returns:
        ``(points_m, error_m)``: ``bezier_points(nodes_m, t)`` for the ``t`` of
        :func:`chord_parameters` (the same numbers), and its error bound.

    Raises:
        ValueError: as :func:`chord_parameters`.

    >>> points, error = chord_points([[0, 0, 0], [1, 2, 0], [2, 0, 0]], 0.1)
    >>> points.tolist(), error
    ([[0.0, 0.0, 0.0], [0.5, 0.75, 0.0], [1.0, 1.0, 0.0], [1.5, 0.75, 0.0], [2.0, 0.0, 0.0]], 0.0625)
    """
    nodes = _check_nodes(nodes_m)
    chords, _, error_m = _chord_count(nodes, max_chord_error_m)
    return _chord_points(nodes, chords), error_m


def bezier_points(nodes_m: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Points of a Bezier curve, ``C(t) = sum_i B_{i,n}(t) N_i`` (eq 10), vectorised over ``t``.

    Args:
        nodes_m: control nodes ``N_0 .. N_n``, shape ``(n + 1, 3)``, metres.
        t: curve parameter(s) in ``[0, 1]`` (scalar or 1-D array).

    Returns:
        ``(len(t), 3)`` points in metres; ``t = 0`` gives ``N_0`` and ``t = 1`` gives ``N_n``
        exactly.

    Raises:
        ValueError: if the nodes are not an ``(n + 1, 3)`` finite array or ``t`` is outside
            ``[0, 1]``.

    >>> bezier_points([[0, 0, 0], [1, 2, 0], [2, 0, 0]], [0.0, 0.5, 1.0]).tolist()
    [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 0.0]]
    """
    nodes = _check_nodes(nodes_m)
    tt = _check_t(t)
    return _bernstein(nodes.shape[0] - 1, tt) @ nodes


def derivative_nodes(nodes_m: np.ndarray, order: int = 1) -> np.ndarray:
    """Control nodes of the ``order``-th derivative (hodograph) of a Bezier curve.

    First order (eq 12): ``D_i = n (N_{i+1} - N_i)``, ``i = 0 .. n - 1``. Second order (eq 13,
    with the factor ``n (n - 1)`` the printed equation leaves out):
    ``E_i = n (n - 1) (N_{i+2} - 2 N_{i+1} + N_i)``. Higher orders repeat the rule.

    Args:
        nodes_m: control nodes, shape ``(n + 1, 3)``, metres.
        order: derivative order, ``>= 0``.

    Returns:
        ``(n + 1 - order, 3)`` nodes (metres per unit parameter ** order); a single zero node when
        ``order > n`` (the derivative vanishes).

    Raises:
        ValueError: for malformed nodes or a negative order.

    >>> derivative_nodes([[0, 0, 0], [1, 2, 0], [2, 0, 0]], 2).tolist()
    [[0.0, -8.0, 0.0]]
    """
    nodes = _check_nodes(nodes_m)
    if order < 0:
        raise ValueError(f"the derivative order should be >= 0, not {order}")
    for _ in range(order):
        n = nodes.shape[0] - 1
        if n == 0:
            return np.zeros((1, 3))
        nodes = n * np.diff(nodes, axis=0)
    return nodes


def bezier_derivative(nodes_m: np.ndarray, t: np.ndarray | float, order: int = 1) -> np.ndarray:
    """Derivative ``d^order C / dt^order`` of a Bezier curve (eqs 12, 13), vectorised over ``t``.

    Args:
        nodes_m: control nodes, shape ``(n + 1, 3)``, metres.
        t: curve parameter(s) in ``[0, 1]``.
        order: derivative order (1 = tangent, 2 = curvature term).

    Returns:
        ``(len(t), 3)`` derivative vectors, metres per unit parameter ** order.

    Raises:
        ValueError: for malformed nodes, a negative order or ``t`` outside ``[0, 1]``.
    """
    return bezier_points(derivative_nodes(nodes_m, order), t)


def max_second_derivative_m(nodes_m: np.ndarray) -> float:
    """Upper bound on ``max_t |C''(t)|``: the largest norm of the second control nodes (eq 13).

    ``C''`` is a Bezier curve with nodes ``E_i`` (eq 13), so by the convex hull property its norm
    never exceeds ``max_i |E_i|``. Used to bound chord deviation: a chord over a parameter span
    ``dt`` stays within ``max|C''| dt^2 / 8`` of the curve.

    Args:
        nodes_m: control nodes, shape ``(n + 1, 3)``, metres.

    Returns:
        The bound in metres per unit parameter squared.
    """
    return _max_second_derivative(_check_nodes(nodes_m))


def _max_second_derivative(nodes: np.ndarray) -> float:
    """:func:`max_second_derivative_m` of valid nodes: ``derivative_nodes(nodes, 2)`` (eq 13)
    without its checks, in its order of operations, and the root of the largest square (the
    same number as the largest norm: sqrt is monotone and correctly rounded)."""
    n = nodes.shape[0] - 1
    if n < 2:
        return 0.0  # the second derivative vanishes
    first = n * (nodes[1:] - nodes[:-1])
    second = (n - 1) * (first[1:] - first[:-1])
    square = second * second
    return math.sqrt(float((square[:, 0] + square[:, 1] + square[:, 2]).max()))


def chord_parameters(nodes_m: np.ndarray, max_chord_error_m: float) -> tuple[np.ndarray, float]:
    """Uniform parameters whose chords stay within ``max_chord_error_m`` of the curve.

    With ``M = max|C''|`` (bounded by :func:`max_second_derivative_m`) the distance between the
    curve on ``[t_k, t_k + dt]`` and the chord through its end points is at most ``M dt^2 / 8``.

    Args:
        nodes_m: control nodes, shape ``(n + 1, 3)``, metres.
        max_chord_error_m: wanted bound on the chord deviation, metres, ``> 0``.

    Returns:
        ``(t, error_m)``: increasing parameters from 0 to 1 inclusive, and the guaranteed bound
        on the deviation of each chord from the curve (``<= max_chord_error_m``).

    Raises:
        ValueError: if ``max_chord_error_m`` is not positive and finite, or the curve would
            need more than ``MAX_CHORDS_PER_PIECE`` chords for it (the message gives the
            smallest bound accepted for this curve).
    """
    n_seg, _, error_m = _chord_count(_check_nodes(nodes_m), max_chord_error_m)
    return np.linspace(0.0, 1.0, n_seg + 1), error_m


def _chord_count(nodes: np.ndarray, max_chord_error_m: float) -> tuple[int, float, float]:
    """(chords, ``max|C''|`` bound, the chords' error bound) of :func:`chord_parameters`, for
    valid nodes."""
    if not (max_chord_error_m > 0.0 and math.isfinite(max_chord_error_m)):
        raise ValueError(
            f"the chord error bound should be a positive number of metres, not {max_chord_error_m}"
        )
    m2 = _max_second_derivative(nodes)
    wanted = math.sqrt(m2 / (8.0 * max_chord_error_m))
    if wanted > MAX_CHORDS_PER_PIECE:
        smallest = m2 / (8.0 * MAX_CHORDS_PER_PIECE**2)
        raise ValueError(
            f"a chord error of {max_chord_error_m:g} m needs {wanted:.3g} chords on this curve, "
            f"more than {MAX_CHORDS_PER_PIECE}; the smallest accepted here is {smallest:.3g} m"
        )
    chords = max(1, math.ceil(wanted))
    dt = 1.0 / chords
    return chords, m2, m2 * dt * dt / 8.0
