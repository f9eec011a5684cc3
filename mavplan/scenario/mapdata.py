"""Map data as users export it: the rules the GeoJSON and OpenStreetMap readers share.

Contract section 12 (``docs/scenario-format.md``, "Map data"): heights with units (``12 m``,
``12.5``, ``40'``, ``40 ft``, ``6'6"``), lists (``25;28``: the largest, with a warning), the
Simple 3D Buildings rules (``height`` is the whole height, roof included; without it
``building:levels`` x 3 m plus ``roof:height``; the base is ``min_height``, else
``building:min_level`` x 3 m), ``default_height`` for a building with none of them, one
counted warning for the features that are not areas, ``make_valid`` repairs, and features
wholly outside ``bounds`` dropped. Features are named by their ``name``, else their
OpenStreetMap id (``way/123456``), else their index.

:func:`footprint_prism` is the one place a footprint and its heights become a
:class:`~mavplan.geometry.Prism`, so that ground heights (terrain) apply in one place.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mavplan import geometry
from mavplan.validation import fmt

#: Metres per storey (``building:levels``, ``building:min_level``), as Simple 3D Buildings.
LEVEL_HEIGHT_M = 3.0
FOOT_M = 0.3048
INCH_M = 0.0254
#: Features named in a refusal that lists features without a usable height.
LISTED_FEATURES = 10
#: Heights beyond this (metres, either sign) are a unit mistake, not a building.
MAX_HEIGHT_M = 10_000.0

_NUMBER = r"([+-]?(?:\d+(?:\.\d*)?|\.\d+))"
_METRES = re.compile(rf"^{_NUMBER}\s*(?:m|metres?|meters?)?$", re.IGNORECASE)
_FEET = re.compile(rf"^{_NUMBER}\s*(?:'|ft|feet|foot)$", re.IGNORECASE)
_FEET_INCHES = re.compile(rf"^{_NUMBER}\s*'\s*{_NUMBER}\s*(?:\"|''|in)$", re.IGNORECASE)


class Unusable(ValueError):
    """A height value that cannot be read as metres (the message says why)."""


def length_m(value: Any) -> tuple[float, str | None]:
    """A map height -> (metres, a note when several values were given, else None).

    >>> length_m("12 m"), length_m("40'")[0], round(length_m("6'6\\"")[0], 4)
    ((12.0, None), 12.192, 1.9812)
    >>> length_m("25;28")
    (28.0, 'holds several values (25;28); the largest, 28 m, is used')
    """
    if isinstance(value, bool):
        raise Unusable(f"must be a number of metres, got {value!r}")
    if isinstance(value, int | float):
        metres = float(value)
        if not math.isfinite(metres):
            raise Unusable(f"must be finite, got {value!r}")
        return metres, None
    if not isinstance(value, str):
        raise Unusable(f"must be a number of metres, got {type(value).__name__}")
    parts = [p.strip() for p in value.split(";")]
    if len(parts) > 1:
        values = [length_m(p)[0] for p in parts if p]
        if not values:
            raise Unusable(f"must be a number of metres, got {value!r}")
        top = max(values)
        return top, f"holds several values ({value}); the largest, {fmt(top)} m, is used"
    text = parts[0]
    found = _METRES.match(text)
    if found:
        return float(found.group(1)), None
    found = _FEET.match(text)
    if found:
        return float(found.group(1)) * FOOT_M, None
    found = _FEET_INCHES.match(text)
    if found:
        return float(found.group(1)) * FOOT_M + float(found.group(2)) * INCH_M, None
    raise Unusable(f"must be a number of metres (or feet: 40', 40 ft, 6'6\"), got {value!r}")


class MissingHeight(Exception):
    """A feature has no usable height and the source gives no ``default_height``."""


@dataclass(frozen=True)
class HeightRules:
    """How a source reads heights: the ``height``/``base`` keys (a property name, or a number
    that is the z itself) and ``default_height`` (metres above the ground, or None)."""

    height: Any = "height"
    base: Any = "min_height"
    default_height_m: float | None = None


def feature_heights(
    props: Mapping[str, Any], rules: HeightRules, notes: list[str]
) -> tuple[float, float]:
    """(base z, top z) of a building from its properties, Simple 3D Buildings' way.

    The top: the ``height`` property (the whole height, roof included), else
    ``building:levels`` x 3 m + ``roof:height``, else ``default_height``; each above the
    ground (z 0 without terrain). The base: the ``base`` property (``min_height``), else
    ``building:min_level`` x 3 m, else 0. A value that cannot be read counts as absent (with a
    note); several values (``25;28``) take the largest (with a note).

    Raises:
        MissingHeight: no top and no ``default_height``.
        Unusable: the base is not below the top (the message gives both).
    """
    base = _value(props, rules.base, notes)
    if base is None:
        levels = _value(props, "building:min_level", notes)
        base = 0.0 if levels is None else LEVEL_HEIGHT_M * levels
    top = _value(props, rules.height, notes)
    if top is None:
        levels = _value(props, "building:levels", notes)
        if levels is not None and levels > 0:
            roof = _value(props, "roof:height", notes)
            top = LEVEL_HEIGHT_M * levels + (roof or 0.0)
    if top is None:
        if rules.default_height_m is None:
            raise MissingHeight
        top = rules.default_height_m
        if not top > base:  # a part that starts high up: the default is its own height
            top = base + rules.default_height_m
    if not top > base:
        raise Unusable(f"its top (z {fmt(top)}) must be above its base (z {fmt(base)})")
    if max(abs(top), abs(base)) > MAX_HEIGHT_M:
        raise Unusable(
            f"heights must be within {fmt(MAX_HEIGHT_M)} m, got base {fmt(base)}, top {fmt(top)}"
        )
    return base, top


def _value(props: Mapping[str, Any], key: Any, notes: list[str]) -> float | None:
    if not isinstance(key, str):
        return float(key)  # the source's number: the z itself
    raw = props.get(key)
    if raw is None or raw == "":
        return None
    try:
        metres, note = length_m(raw)
    except Unusable as exc:
        notes.append(f"{key} {exc}; it is not used")
        return None
    if note:
        notes.append(f"{key} {note}")
    return metres


def footprint_prism(
    xy_m: Sequence[tuple[float, float]], base_m: float, top_m: float, name: str | None
) -> geometry.Prism:
    """A map footprint (local metres) and its heights (metres above the ground) -> a prism.

    The one place map data becomes geometry: with terrain, the ground under the footprint
    is added here. Raises ValueError from the geometry for an unusable footprint.
    """
    return geometry.Prism(tuple(xy_m), base_m, top_m, name)


def outlines(ring_xy_m: Sequence[tuple[float, float]]) -> tuple[list[list[tuple[float, float]]], bool]:
    """A ring's usable outlines: itself when it is simple, else the outer rings of its
    ``make_valid`` repair (holes filled, slivers without area dropped) -> (outlines, repaired).
    """
    import shapely  # noqa: PLC0415 - only map data needs it here

    if len(ring_xy_m) < 3:
        return [], False
    polygon = shapely.Polygon(ring_xy_m)
    if polygon.is_valid:
        return [list(ring_xy_m)], False
    fixed = shapely.make_valid(polygon)
    out = []
    for part in shapely.get_parts(fixed):
        if isinstance(part, shapely.MultiPolygon | shapely.GeometryCollection):
            parts = list(shapely.get_parts(part))
        else:
            parts = [part]
        for piece in parts:
            if isinstance(piece, shapely.Polygon) and piece.area > 1e-6:
                coords = [(float(x), float(y)) for x, y in piece.exterior.coords[:-1]]
                out.append(coords)
    return out, True


def outside(xy_m: Sequence[tuple[float, float]], base_m: float, top_m: float, bounds: Any) -> bool:
    """Whether a footprint's prism lies wholly outside ``bounds`` (a Bounds, or None)."""
    if bounds is None:
        return False
    xs = [p[0] for p in xy_m]
    ys = [p[1] for p in xy_m]
    (x0, y0, z0), (x1, y1, z1) = bounds.min_m, bounds.max_m
    return max(xs) < x0 or min(xs) > x1 or max(ys) < y0 or min(ys) > y1 or top_m < z0 or base_m > z1


@dataclass
class MapReport:
    """What a tolerant reader did, for one counted warning each and the one refusal.

    Attributes:
        where: how messages name the source (``obstacles[0] (city.osm.pbf)``).
    """

    where: str
    skipped: Counter = field(default_factory=Counter)
    repaired: list[str] = field(default_factory=list)
    dropped: int = 0
    missing: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def warnings(self) -> list[str]:
        out = []
        if self.skipped:
            total = sum(self.skipped.values())
            kinds = ", ".join(f"{kind}: {n:,}" for kind, n in self.skipped.most_common())
            out.append(
                f"{self.where}: {total:,} feature{'s' if total != 1 else ''} that "
                f"{'are' if total != 1 else 'is'} not an area skipped ({kinds})"
            )
        if self.repaired:
            shown = ", ".join(self.repaired[:LISTED_FEATURES])
            more = len(self.repaired) - LISTED_FEATURES
            out.append(
                f"{self.where}: {len(self.repaired):,} self-intersecting outline"
                f"{'s' if len(self.repaired) != 1 else ''} repaired (shapely make_valid): "
                f"{shown}" + (f" and {more:,} more" if more > 0 else "")
            )
        if self.dropped:
            out.append(
                f"{self.where}: {self.dropped:,} feature{'s' if self.dropped != 1 else ''} "
                "wholly outside bounds dropped"
            )
        out.extend(f"{self.where}: {note}" for note in self.notes[:LISTED_FEATURES])
        if len(self.notes) > LISTED_FEATURES:
            out.append(f"{self.where}: {len(self.notes) - LISTED_FEATURES:,} more such notes")
        return out

    def missing_problem(self, height_key: Any) -> str:
        """The refusal for features without a usable height (the first 10 and the count)."""
        n = len(self.missing)
        shown = ", ".join(self.missing[:LISTED_FEATURES])
        more = f" and {n - LISTED_FEATURES:,} more" if n > LISTED_FEATURES else ""
        what = f"{height_key!r}" if isinstance(height_key, str) else "height"
        return (
            f"has no usable height: no {what} property and no building:levels; "
            f"{n:,} feature{'s' if n != 1 else ''} in all: {shown}{more} (give default_height: "
            "METRES on the source for them, or their heights)"
        )
