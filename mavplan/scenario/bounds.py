"""``bounds`` in its three forms: local metres, degrees, and ``auto`` (contract section 12).

* ``{min: [x, y, z], max: [x, y, z]}``: local metres (section 2);
* ``{lat: [S, N], lon: [W, E], z: [ZMIN, ZMAX]}``: the local box that holds the whole
  latitude/longitude box (its edges sampled through the scenario's aeqd frame), z as given
  (default 0 to 120 m);
* ``auto`` or ``{auto: true, margin: M}``: the box around start, stops, goal, rally points and
  no-fly zones widened by ``margin`` (default 100 m), from z 0 up to 120 m above the origin
  (:func:`auto_box_m`, the one place that computes it).

:func:`bounds_report` gives the bounds used in metres and degrees, for the summary and JSON.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mavplan.scenario.schema import BAD, BOUNDS_KEYS, Collector, ok, section
from mavplan.validation import Problem, describe, fmt, number

#: The widening of ``bounds: auto`` when no ``margin`` is given, metres.
DEFAULT_AUTO_MARGIN_M = 100.0
#: The top of ``bounds: auto`` without terrain: metres above the origin (most countries'
#: 120 m limit for open-category drones).
AUTO_TOP_M = 120.0
#: Points sampled along each edge of a latitude/longitude box.
_EDGE_SAMPLES = 33


def form(c: Collector, value: Any) -> tuple[str, Any] | Any:
    """The ``bounds`` key -> ``("metres", (min, max))``, ``("degrees", (lat, lon, z))``,
    ``("auto", margin_m)``, or BAD (the problem is added)."""
    if isinstance(value, str) and value == "auto":
        return ("auto", DEFAULT_AUTO_MARGIN_M)
    if value is None or value is BAD:  # absent: the metric keys are required
        return _metres(c, value)
    if not isinstance(value, dict):
        c.add(
            "bounds",
            "must be {min: [x, y, z], max: [x, y, z]} (metres), {lat: [S, N], lon: [W, E], "
            f"z: [ZMIN, ZMAX]}} (degrees) or auto, got {describe(value)}",
        )
        return BAD
    keys = set(value)
    if "auto" in keys:
        return _auto(c, value)
    if keys & {"lat", "lon"}:
        return _degrees(c, value)
    return _metres(c, value)


def _unknown(c: Collector, value: dict, allowed: set[str], what: str) -> bool:
    extra = sorted(str(k) for k in set(value) - allowed)
    if extra:
        c.add(f"bounds.{extra[0]}", f"is not a key of {what} bounds ({', '.join(sorted(allowed))})")
    return bool(extra)


def _metres(c: Collector, value: Any) -> Any:
    fields = section(c, value, "bounds", BOUNDS_KEYS)  # section 2's keys and messages
    if fields is BAD or not ok(fields["min"], fields["max"]):
        return BAD
    return ("metres", (fields["min"], fields["max"]))


def _pair(c: Collector, value: dict, key: str, lo: float, hi: float, unit: str) -> Any:
    if key not in value:
        c.add(f"bounds.{key}", "is required")
        return BAD
    pair = value[key]
    if not isinstance(pair, list) or len(pair) != 2:
        c.add(f"bounds.{key}", f"must be [low, high] ({unit}), got {describe(pair)}")
        return BAD
    try:
        a, b = (number(v, ge=lo, le=hi) for v in pair)
    except Problem as p:
        c.add(f"bounds.{key}", f"{p.problem} ({unit})")
        return BAD
    if not a < b:
        c.add(f"bounds.{key}", f"must be [low, high] with low < high, got [{fmt(a)}, {fmt(b)}]")
        return BAD
    return (a, b)


def _degrees(c: Collector, value: dict) -> Any:
    if _unknown(c, value, {"lat", "lon", "z"}, "latitude/longitude"):
        return BAD
    lat = _pair(c, value, "lat", -90.0, 90.0, "degrees, south first")
    lon = _pair(c, value, "lon", -180.0, 180.0, "degrees, west first")
    z = (
        _pair(c, value, "z", -10_000.0, 100_000.0, "metres above the origin")
        if "z" in value
        else (0.0, AUTO_TOP_M)
    )
    if BAD in (lat, lon, z):
        return BAD
    return ("degrees", (lat, lon, z))


def _auto(c: Collector, value: dict) -> Any:
    if _unknown(c, value, {"auto", "margin"}, "auto"):
        return BAD
    if value["auto"] is not True:
        c.add("bounds.auto", f"must be true (or write bounds: auto), got {describe(value['auto'])}")
        return BAD
    margin = value.get("margin", DEFAULT_AUTO_MARGIN_M)
    try:
        return ("auto", number(margin, ge=0.0, le=100_000.0))
    except Problem as p:
        c.add("bounds.margin", f"{p.problem} (metres)")
        return BAD


def degrees_box_m(frame: Any, lat: Sequence[float], lon: Sequence[float]) -> tuple[tuple, tuple]:
    """The local (x, y) box that holds a latitude/longitude box (its edges sampled)."""
    import numpy as np  # noqa: PLC0415

    t = np.linspace(0.0, 1.0, _EDGE_SAMPLES)
    s, n = lat
    w, e = lon
    lats = np.concatenate([np.full_like(t, s), np.full_like(t, n), s + (n - s) * t, s + (n - s) * t])
    lons = np.concatenate([w + (e - w) * t, w + (e - w) * t, np.full_like(t, w), np.full_like(t, e)])
    enu = np.asarray(frame.to_enu(lats, lons, np.full(len(lats), frame.alt_amsl_m)))
    return (float(enu[:, 0].min()), float(enu[:, 1].min())), (
        float(enu[:, 0].max()),
        float(enu[:, 1].max()),
    )


def auto_box_m(
    points_m: Sequence[Sequence[float]],
    zones_xy_m: Sequence[Sequence[float]],
    margin_m: float,
    top_m: float = AUTO_TOP_M,
    bottom_m: float = 0.0,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``bounds: auto``: the box around the route's points (start, stops, goal, rally) and
    the no-fly zones' extents (their (x, y) corners), widened by ``margin_m`` horizontally,
    from ``bottom_m`` to ``top_m`` (0 and 120 m above the origin without terrain; with
    terrain, the lowest ground and ``ceiling_agl`` above the highest)."""
    xs = [float(p[0]) for p in points_m] + [float(p[0]) for p in zones_xy_m]
    ys = [float(p[1]) for p in points_m] + [float(p[1]) for p in zones_xy_m]
    return (
        (min(xs) - margin_m, min(ys) - margin_m, bottom_m),
        (max(xs) + margin_m, max(ys) + margin_m, top_m),
    )


def zone_extents_xy_m(zones: Sequence[Any]) -> list[tuple[float, float]]:
    """The (x, y) points a no-fly zone spans: a circle's box corners, a polygon's vertices."""
    out: list[tuple[float, float]] = []
    for zone in zones:
        if zone is BAD:
            continue
        if zone.kind == "circle":
            (x, y), r = zone.center_xy_m, zone.radius_m
            out += [(x - r, y - r), (x + r, y + r)]
        else:
            out += list(zone.polygon_xy_m)
    return out


def bounds_report(bounds: Any, frame: Any, given_as: str) -> dict[str, Any]:
    """The bounds used, for the summary and ``--json``: metres, the latitude/longitude box
    that holds them, and how the scenario gave them (``metres``, ``degrees`` or ``auto``)."""
    import numpy as np  # noqa: PLC0415

    (x0, y0, z0), (x1, y1, z1) = bounds.min_m, bounds.max_m
    t = np.linspace(0.0, 1.0, _EDGE_SAMPLES)
    xs = np.concatenate([x0 + (x1 - x0) * t, x0 + (x1 - x0) * t, np.full_like(t, x0), np.full_like(t, x1)])
    ys = np.concatenate([np.full_like(t, y0), np.full_like(t, y1), y0 + (y1 - y0) * t, y0 + (y1 - y0) * t])
    lat, lon, _ = frame.to_geodetic(np.stack([xs, ys, np.zeros_like(xs)], axis=1))
    lat, lon = np.asarray(lat), np.asarray(lon)
    return {
        "given_as": given_as,
        "min_m": [round(float(v), 3) for v in bounds.min_m],
        "max_m": [round(float(v), 3) for v in bounds.max_m],
        "lat": [round(float(lat.min()), 7), round(float(lat.max()), 7)],
        "lon": [round(float(lon.min()), 7), round(float(lon.max()), 7)],
        "z_m": [round(float(z0), 3), round(float(z1), 3)],
    }


def report_line(report: dict[str, Any]) -> str:
    """The summary's line: ``x -100..1100, y -100..900, z 0..120 m (lat 47.36..., lon ...)``."""
    (x0, y0, z0), (x1, y1, z1) = report["min_m"], report["max_m"]
    (s, n), (w, e) = report["lat"], report["lon"]
    return (
        f"x {x0:.0f}..{x1:.0f}, y {y0:.0f}..{y1:.0f}, z {z0:.0f}..{z1:.0f} m "
        f"(lat {s:.6f}..{n:.6f}, lon {w:.6f}..{e:.6f}; {report['given_as']})"
    )
