"""``type: geojson`` obstacles: building footprints from an RFC 7946 file, as prisms and cylinders.

The rules (``docs/scenario-format.md``, "GeoJSON obstacles"): a FeatureCollection in lon, lat
order; Polygon and MultiPolygon features become prisms (holes filled: a courtyard is flown
over, never into; one prism per part), Point features with a ``radius`` property become
cylinders, other Points (and features without a geometry) are ignored with a warning. ``height`` and ``base`` name a property or
give a number (defaults ``height`` and ``min_height``, else 0); a feature without a height uses
``building:levels`` x 3 m above its base, else it is refused. Heights are z, metres above the
origin. The structure is checked explicitly on plain ``json`` data; footprints are checked and
their holes dropped with shapely; positions convert with the scenario's
:class:`mavplan.geodesy.LocalFrame` (aeqd).

Real exports are read as contract section 12 says (:mod:`mavplan.scenario.mapdata`, shared with
the OpenStreetMap reader): heights with units and lists, Simple 3D Buildings' levels and roof
heights, ``default_height``, non-areas skipped with one counted warning, self-intersecting
outlines repaired, features wholly outside ``bounds`` dropped. ``strict: true`` on the source
keeps the first reader's rules: every such feature is refused.

Every refusal is a :class:`~mavplan.errors.ScenarioError` naming the GeoJSON file, the feature
(``features[17] "Kunsthaus"``, else its OpenStreetMap id ``features[17] way/123456``) and the
problem, and the scenario key that loads it.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mavplan.scenario.mapdata as mapdata
from mavplan import geometry
from mavplan.errors import ScenarioError
from mavplan.inputs import FileProblem, read_regular_file
from mavplan.scenario.text import load_json
from mavplan.validation import describe, fmt

#: Metres per storey for ``building:levels`` when a feature has no height.
LEVEL_HEIGHT_M = 3.0
#: A GeoJSON file's size, characters (a town, not a country).
MAX_GEOJSON_CHARS = 50_000_000
_HEIGHT_TEXT = re.compile(r"^\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+))\s*(?:m|metres|meters)?\s*$")


@dataclass(frozen=True)
class GeoJsonObstacles:
    """What one ``type: geojson`` entry became.

    Attributes:
        obstacles: the prisms and cylinders, in feature order (parts in order).
        labels: how messages name each (``obstacles[2] (town.geojson) features[17]
            "Kunsthaus" (prism)``).
        warnings: features ignored (Points without ``radius``), in words.
    """

    obstacles: tuple[Any, ...]
    labels: tuple[str, ...]
    warnings: tuple[str, ...]


def resolve_file(file: str, scenario_source: str, base_dir: Path | None) -> Path:
    """The GeoJSON file's path: relative paths are relative to the scenario file's folder."""
    path = Path(file)
    if path.is_absolute():
        return path
    if base_dir is None:
        base_dir = Path(".") if scenario_source.startswith("<") else Path(scenario_source).parent
    return base_dir / path


def load_geojson_obstacles(
    spec: dict[str, Any],
    key_path: str,
    scenario_source: str,
    base_dir: Path | None,
    frame: Any,
    text: str | None = None,
    bounds: Any = None,
) -> GeoJsonObstacles:
    """Read the GeoJSON file of an obstacle entry and build its obstacles.

    Args:
        spec: the entry's checked keys: ``file``, ``height``, ``base``, ``name``.
        key_path: the entry's key path (``obstacles[2]``).
        scenario_source: the scenario file (relative ``file`` paths start at its folder).
        base_dir: overrides that folder.
        frame: the scenario's :class:`~mavplan.geodesy.LocalFrame`.
        text: the file's contents when the caller has them (a batch worker); else it is read.
        bounds: the scenario's :class:`~mavplan.geometry.Bounds`: features wholly outside
            are dropped (not with ``strict``); None keeps them all.

    Raises:
        ScenarioError: the file is missing, not JSON, not a FeatureCollection, or a feature is
            wrong (see the module docstring); exit status 2.
    """
    path = resolve_file(spec["file"], scenario_source, base_dir)
    where = f"{key_path}.file"
    if text is None:
        try:
            raw = read_regular_file(path, max_bytes=MAX_GEOJSON_CHARS, what="a GeoJSON file")
        except FileProblem as exc:
            words = f"cannot read {path}: {exc.os_reason}" if exc.os_reason else f"{path} {exc.problem}"
            raise ScenarioError(scenario_source, where, words) from None
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ScenarioError(
                str(path), "", f"is not UTF-8 text (offset {exc.start}; loaded by {key_path})"
            ) from None

    def no_constant(name: str) -> Any:
        raise ValueError(f"{name} is not a number GeoJSON allows")

    try:
        data = load_json(text, str(path), parse_constant=no_constant)
    except ScenarioError as exc:
        raise ScenarioError(
            str(path), exc.key_path, f"is not JSON: {exc.problem} (loaded by {key_path})"
        ) from None
    return _Reader(path, key_path, spec, frame, bounds).read(data)


_OSM_ID = re.compile(r"^(node|way|relation)/\d+$")


class _Reader:
    def __init__(
        self, path: Path, key_path: str, spec: dict[str, Any], frame: Any, bounds: Any = None
    ):
        self.path, self.key_path, self.spec, self.frame = path, key_path, spec, frame
        self.file = path.name
        self.strict = bool(spec.get("strict", False))
        self.bounds = None if self.strict else bounds
        self.rules = mapdata.HeightRules(
            spec["height"], spec["base"], spec.get("default_height")
        )
        self.report = mapdata.MapReport(f"{path}")

    def fail(self, at: str, problem: str) -> ScenarioError:
        return ScenarioError(str(self.path), at, f"{problem} (loaded by {self.key_path})")

    def read(self, data: Any) -> GeoJsonObstacles:
        if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
            got = data.get("type") if isinstance(data, dict) else describe(data)
            raise self.fail("type", f"must be a FeatureCollection (RFC 7946), got {got!r}")
        features = data.get("features")
        if not isinstance(features, list):
            raise self.fail("features", f"must be a list of features, got {describe(features)}")
        obstacles: list[Any] = []
        labels: list[str] = []
        warnings: list[str] = []
        first_missing = ""
        for n, feature in enumerate(features):
            try:
                made = self.feature(n, feature, warnings)
            except mapdata.MissingHeight:
                first_missing = first_missing or self.feature_at(n, feature)
                self.report.missing.append(self.feature_at(n, feature))
                continue
            for part, obstacle in made:
                obstacles.append(obstacle)
                labels.append(self.label(n, feature, part, obstacle))
        if self.report.missing:
            raise self.fail(first_missing, self.report.missing_problem(self.spec["height"]))
        warnings.extend(f"{w} (loaded by {self.key_path})" for w in self.report.warnings())
        return GeoJsonObstacles(tuple(obstacles), tuple(labels), tuple(warnings))

    # -------------------------------------------------------------- names

    def name_of(self, feature: Any) -> str | None:
        props = feature.get("properties") if isinstance(feature, dict) else None
        value = props.get(self.spec["name"]) if isinstance(props, dict) else None
        if value is None or isinstance(value, dict | list):
            return None
        text = str(value).strip()
        return text[:100] or None

    def osm_id(self, feature: Any) -> str | None:
        """The feature's OpenStreetMap id (``way/123456``) as Overpass (``id``, ``@id``) or
        QGIS (``osm_type`` + ``osm_id``) exports write it, else None."""
        if not isinstance(feature, dict):
            return None
        props = feature.get("properties")
        props = props if isinstance(props, dict) else {}
        for value in (feature.get("id"), props.get("@id"), props.get("id")):
            if isinstance(value, str) and _OSM_ID.match(value):
                return value
        kind, number = props.get("osm_type"), props.get("osm_id")
        if kind in ("node", "way", "relation") and str(number).isdigit():
            return f"{kind}/{number}"
        return None

    def feature_at(self, n: int, feature: Any) -> str:
        name = self.name_of(feature)
        if name:
            return f"features[{n}] {json.dumps(name, ensure_ascii=False)}"
        osm = None if self.strict else self.osm_id(feature)
        return f"features[{n}]" + (f" {osm}" if osm else "")

    def label(self, n: int, feature: Any, part: int | None, obstacle: Any) -> str:
        which = "" if part is None else f" part {part}"
        return (
            f"{self.key_path} ({self.file}) {self.feature_at(n, feature)}{which} ({obstacle.kind})"
        )

    # -------------------------------------------------------------- features

    def feature(self, n: int, feature: Any, warnings: list[str]) -> list[tuple[int | None, Any]]:
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            raise self.fail(f"features[{n}]", f"must be a Feature, got {describe(feature)}")
        at = self.feature_at(n, feature)
        props = feature.get("properties")
        if props is None:
            props = {}
        if not isinstance(props, dict):
            raise self.fail(f"{at}.properties", f"must be an object, got {describe(props)}")
        geom = feature.get("geometry")
        if geom is None and not self.strict:
            self.report.skipped["without a geometry"] += 1
            return []
        if geom is None:  # RFC 7946 3.2: an unlocated feature
            warnings.append(
                f"{self.path}: {at}: a feature without a geometry is ignored "
                f"(loaded by {self.key_path})"
            )
            return []
        if not isinstance(geom, dict) or not isinstance(geom.get("type"), str):
            raise self.fail(f"{at}.geometry", f"must be a geometry object, got {describe(geom)}")
        kind = geom["type"]
        coords = geom.get("coordinates")
        if kind == "Point":
            lon, lat = self.position(coords, f"{at}.geometry.coordinates")
            if "radius" not in props and not self.strict:
                self.report.skipped["Points without a radius"] += 1
                return []
            if "radius" not in props:
                warnings.append(
                    f"{self.path}: {at}: a Point without a radius property is ignored "
                    f"(loaded by {self.key_path})"
                )
                return []
            radius = props["radius"]
            if isinstance(radius, bool) or not isinstance(radius, int | float):
                radius = self.number_text(radius, f"{at}.properties.radius")
            if not (math.isfinite(radius) and 0 < radius <= 100_000):
                raise self.fail(f"{at}.properties.radius", f"must be > 0 metres, got {fmt(radius)}")
            base, top = self.heights(at, props)
            x, y = self.xy([(lon, lat)])[0]
            box = [(x - radius, y - radius), (x + radius, y + radius)]
            if mapdata.outside(box, base, top, self.bounds):
                self.report.dropped += 1
                return []
            return [(None, geometry.Cylinder((x, y), radius, base, top, self.name_of(feature)))]
        if kind == "Polygon":
            polygons = [coords]
        elif kind == "MultiPolygon":
            if not isinstance(coords, list) or not coords:
                raise self.fail(
                    f"{at}.geometry.coordinates",
                    f"must be a list of polygons, got {describe(coords)}",
                )
            polygons = coords
        elif not self.strict:
            self.report.skipped[f"{kind}s" if isinstance(kind, str) else "others"] += 1
            return []
        else:
            raise self.fail(
                f"{at}.geometry.type",
                f"{kind!r} is not an obstacle footprint: give a Polygon, a MultiPolygon, or a "
                "Point with a radius property",
            )
        base, top = self.heights(at, props)
        out: list[tuple[int | None, Any]] = []
        many = kind == "MultiPolygon"
        for k, polygon in enumerate(polygons):
            here = f"{at}.geometry.coordinates" + (f"[{k}]" if many else "")
            ring = self.exterior(polygon, here)
            if self.strict:
                parts = [self.footprint(ring, here)]
            else:
                parts, repaired = mapdata.outlines(self.distinct(self.xy(ring[:-1])))
                if repaired:
                    self.report.repaired.append(at + (f" part {k}" if many else ""))
                if not parts:
                    self.report.skipped["outlines without area"] += 1
                many = many or len(parts) > 1
            for vertices in parts:
                if mapdata.outside(vertices, base, top, self.bounds):
                    self.report.dropped += 1
                    continue
                try:
                    prism = mapdata.footprint_prism(vertices, base, top, self.name_of(feature))
                except ValueError as exc:
                    raise self.fail(here, f"is not a usable footprint: {exc}") from None
                out.append((len(out) if many else None, prism))
        return out

    def position(self, value: Any, at: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) not in (2, 3):
            raise self.fail(
                at, f"must be a position [lon, lat] (or [lon, lat, alt]), got {describe(value)}"
            )
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise self.fail(at, f"must hold numbers, got {describe(v)}")
        lon, lat = float(value[0]), float(value[1])
        if not -180.0 <= lon <= 180.0 or not -90.0 <= lat <= 90.0:
            raise self.fail(
                at,
                f"[{fmt(lon)}, {fmt(lat)}] is outside [-180, 180] x [-90, 90] (GeoJSON is lon, lat)",
            )
        return lon, lat

    def exterior(self, polygon: Any, at: str) -> list[tuple[float, float]]:
        """The outer ring's positions, checked (RFC 7946 3.1.6); the holes are checked too, and
        dropped: a building with a courtyard is an obstacle over its whole outline."""
        if not isinstance(polygon, list) or not polygon:
            raise self.fail(at, f"must be a list of linear rings, got {describe(polygon)}")
        rings = []
        for r, ring in enumerate(polygon):
            where = f"{at}[{r}]"
            if not isinstance(ring, list):
                raise self.fail(
                    where, f"must be a linear ring (a list of positions), got {describe(ring)}"
                )
            if len(ring) < 4:
                raise self.fail(where, f"a linear ring needs at least 4 positions, got {len(ring)}")
            positions = [self.position(p, f"{where}[{i}]") for i, p in enumerate(ring)]
            if positions[0] != positions[-1]:
                raise self.fail(
                    where, "is not closed: its last position must equal its first (RFC 7946)"
                )
            rings.append(positions)
        return rings[0]

    def xy(self, lonlat: list[tuple[float, float]]) -> list[tuple[float, float]]:
        import numpy as np  # noqa: PLC0415 - numpy is loaded by the geometry anyway

        lons = np.array([p[0] for p in lonlat])
        lats = np.array([p[1] for p in lonlat])
        enu = self.frame.to_enu(lats, lons, np.full(len(lons), self.frame.alt_amsl_m))
        return [(float(x), float(y)) for x, y, _ in enu]

    def footprint(self, ring: list[tuple[float, float]], at: str) -> list[tuple[float, float]]:
        import shapely  # noqa: PLC0415 - only scenes with GeoJSON need it
        from shapely.validation import explain_validity  # noqa: PLC0415

        xy = self.xy(ring[:-1])
        outline = shapely.Polygon(xy)
        if not outline.is_valid:
            raise self.fail(at, f"is not a simple polygon: {explain_validity(outline)}")
        return self.distinct(xy)

    @staticmethod
    def distinct(xy: list[tuple[float, float]]) -> list[tuple[float, float]]:
        """Consecutive duplicates (a GIS export's habit) go; the geometry wants distinct
        vertices."""
        out: list[tuple[float, float]] = []
        for v in xy:
            if not out or v != out[-1]:
                out.append(v)
        while len(out) > 1 and out[-1] == out[0]:
            out.pop()
        return out

    # -------------------------------------------------------------- heights

    def number_text(self, value: Any, at: str) -> float:
        if isinstance(value, str):
            found = _HEIGHT_TEXT.match(value)
            if found:
                return float(found.group(1))
        raise self.fail(at, f"must be a number of metres, got {describe(value)}")

    def height_value(self, props: dict, spec: Any, at: str) -> float | None:
        """A number spec is the value; a property name spec reads it (None when absent)."""
        if not isinstance(spec, str):
            return float(spec)
        if spec not in props or props[spec] is None:
            return None
        value = props[spec]
        if isinstance(value, bool) or not isinstance(value, int | float):
            value = self.number_text(value, f"{at}.properties.{spec}")
        if not math.isfinite(value):
            raise self.fail(f"{at}.properties.{spec}", f"must be finite, got {value!r}")
        return float(value)

    def heights(self, at: str, props: dict) -> tuple[float, float]:
        if not self.strict:
            notes: list[str] = []
            try:
                heights = mapdata.feature_heights(props, self.rules, notes)
            except mapdata.Unusable as exc:
                raise self.fail(at, str(exc)) from None
            self.report.notes.extend(f"{at}: {note}" for note in notes)
            return heights
        base = self.height_value(props, self.spec["base"], at)
        base = 0.0 if base is None else base
        top = self.height_value(props, self.spec["height"], at)
        if top is None:
            levels = props.get("building:levels")
            if levels is None:
                what = self.spec["height"]
                raise self.fail(
                    at,
                    f"has no usable height: no {what!r} property and no building:levels "
                    f"(give the obstacle's height: key a number or another property)",
                )
            if isinstance(levels, bool) or not isinstance(levels, int | float):
                levels = self.number_text(levels, f"{at}.properties.building:levels")
            if not (math.isfinite(levels) and levels > 0):
                raise self.fail(
                    f"{at}.properties.building:levels", f"must be > 0, got {fmt(levels)}"
                )
            top = base + LEVEL_HEIGHT_M * float(levels)
        if not top > base:
            raise self.fail(at, f"its top (z {fmt(top)}) must be above its base (z {fmt(base)})")
        if abs(top) > 10_000 or abs(base) > 10_000:
            raise self.fail(
                at, f"heights must be within 10,000 m, got base {fmt(base)}, top {fmt(top)}"
            )
        return base, top
