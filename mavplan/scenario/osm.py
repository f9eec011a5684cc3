"""``type: osm`` obstacles: the buildings of an OpenStreetMap file (.osm.pbf or .osm XML).

Contract section 12 (``docs/scenario-format.md``, "OpenStreetMap files"): buildings
(``building=*``, ``building:part=*``) from closed ways and from multipolygon relations become
prisms (holes filled, one prism per outer ring), read with pyosmium (the ``osm`` extra, loaded
only here). Heights, names, non-areas, repairs and ``bounds`` follow the rules shared with the
GeoJSON reader (:mod:`mavplan.scenario.mapdata`). ``strict: true`` refuses every building
the tolerant reader would skip, repair or give ``default_height``.

Features are named by their ``name`` tag and their id: ``way/123456 "Kunsthaus"``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import mavplan.scenario.mapdata as mapdata
from mavplan.errors import ScenarioError
from mavplan.inputs import FileProblem, read_regular_file
from mavplan.scenario.geojson import GeoJsonObstacles, resolve_file

#: An OpenStreetMap file's size, bytes (a city's extract; a country's is refused).
MAX_OSM_BYTES = 512 * 1024 * 1024
_BUILDING_KEYS = ("building", "building:part")


def read_map_file(path: Path, where: str, scenario_source: str, limit: int) -> bytes:
    """The bytes of a map file, at most ``limit``: the one place map files are opened
    (:func:`mavplan.inputs.read_regular_file`: a regular file, bounded while reading).

    Raises:
        ScenarioError: missing, unreadable, not a regular file, or larger than ``limit``.
    """
    try:
        return read_regular_file(path, max_bytes=limit, what="an OpenStreetMap file")
    except FileProblem as exc:
        words = f"cannot read {path}: {exc.os_reason}" if exc.os_reason else f"{path} {exc.problem}"
        raise ScenarioError(scenario_source, where, words) from None


def _format(path: Path) -> str:
    """pyosmium's format name for the file (by its name, as osmium does)."""
    name = path.name.lower()
    for suffix, kind in (
        (".osm.pbf", "pbf"),
        (".pbf", "pbf"),
        (".osm.bz2", "osm.bz2"),
        (".osm.gz", "osm.gz"),
        (".osm", "osm"),
        (".xml", "osm"),
    ):
        if name.endswith(suffix):
            return kind
    return "pbf"


def load_osm_obstacles(
    spec: dict[str, Any],
    key_path: str,
    scenario_source: str,
    base_dir: Path | None,
    frame: Any,
    bounds: Any = None,
    raw: bytes | None = None,
) -> GeoJsonObstacles:
    """Read the OpenStreetMap file of an obstacle entry and build its buildings.

    Args:
        spec: the entry's checked keys: ``file``, ``name``, ``default_height``, ``strict``.
        key_path: the entry's key path (``obstacles[2]``).
        scenario_source: the scenario file (relative ``file`` paths start at its folder).
        base_dir: overrides that folder.
        frame: the scenario's :class:`~mavplan.geodesy.LocalFrame`.
        bounds: features wholly outside are dropped (not with ``strict``); None keeps all.
        raw: the file's bytes when the caller has them (a batch worker); else it is read.

    Raises:
        ScenarioError: the file is missing, unreadable or not OpenStreetMap data, or a building
            is refused (no usable height without ``default_height``; anything the tolerant
            reader would skip, with ``strict``); exit status 2.
    """
    path = resolve_file(spec["file"], scenario_source, base_dir)
    if raw is None:
        raw = read_map_file(path, f"{key_path}.file", scenario_source, MAX_OSM_BYTES)
    try:
        import osmium  # noqa: PLC0415 - the optional `osm` extra
    except ImportError:
        raise ScenarioError(
            scenario_source,
            f"{key_path}.type",
            "osm obstacles need pyosmium: pip install 'mavplan[osm]'",
        ) from None
    return _OsmReader(path, key_path, spec, frame, bounds).read(osmium, raw)


class _OsmReader:
    def __init__(self, path: Path, key_path: str, spec: dict[str, Any], frame: Any, bounds: Any):
        self.path, self.key_path, self.spec, self.frame = path, key_path, spec, frame
        self.strict = bool(spec.get("strict", False))
        self.bounds = None if self.strict else bounds
        self.rules = mapdata.HeightRules("height", "min_height", spec.get("default_height"))
        self.report = mapdata.MapReport(str(path))

    def fail(self, at: str, problem: str) -> ScenarioError:
        return ScenarioError(str(self.path), at, f"{problem} (loaded by {self.key_path})")

    def name_of(self, tags: dict[str, str]) -> str | None:
        text = (tags.get(self.spec["name"]) or "").strip()
        return text[:100] or None

    def at(self, kind: str, osm_id: int, tags: dict[str, str]) -> str:
        name = self.name_of(tags)
        return f"{kind}/{osm_id}" + (f" {json.dumps(name, ensure_ascii=False)}" if name else "")

    def skip(self, what: str, at: str) -> None:
        if self.strict:
            raise self.fail(at, f"is a building that is not an area ({what}); strict refuses it")
        self.report.skipped[what] += 1

    # -------------------------------------------------------------- reading

    def collect(self, osmium: Any, raw: bytes) -> list[tuple[str, list, dict[str, str]]]:
        """(where, outer rings as [(lon, lat), ...], tags) of every building, in file order."""
        keys = osmium.filter.KeyFilter(*_BUILDING_KEYS)
        buildings: list[tuple[str, list, dict[str, str]]] = []
        relations: dict[int, tuple[str, dict[str, str]]] = {}
        assembled: set[int] = set()
        source = osmium.io.FileBuffer(raw, _format(self.path))
        processor = osmium.FileProcessor(source).with_areas(keys).with_filter(keys)
        for obj in processor:
            if obj.is_area():
                if obj.from_way():
                    continue  # the closed way itself is read below, with its own id
                rel = obj.orig_id()
                assembled.add(rel)
                rings = [[(n.lon, n.lat) for n in ring] for ring in obj.outer_rings()]
                buildings.append((relations.get(rel, (f"relation/{rel}", {}))[0], rings, dict(obj.tags)))
                continue
            tags = dict(obj.tags)
            if obj.is_node():
                self.skip("nodes", self.at("node", obj.id, tags))
            elif obj.is_way():
                nodes = obj.nodes
                at = self.at("way", obj.id, tags)
                if len(nodes) < 4 or nodes[0].ref != nodes[-1].ref:
                    self.skip("ways that are not closed", at)
                    continue
                if not all(n.location.valid() for n in nodes):
                    self.skip("ways with nodes missing from the file", at)
                    continue
                buildings.append((at, [[(n.lon, n.lat) for n in nodes]], tags))
            elif obj.is_relation():
                at = self.at("relation", obj.id, tags)
                if tags.get("type") in ("multipolygon", "boundary"):
                    relations[obj.id] = (at, tags)
                else:  # type=building groups parts drawn as their own ways
                    self.skip(f"relations of type {tags.get('type', '(none)')}", at)
        for rel, (at, _tags) in relations.items():
            if rel not in assembled:
                self.skip("multipolygons that could not be assembled (members missing)", at)
        return buildings

    def read(self, osmium: Any, raw: bytes) -> GeoJsonObstacles:
        try:
            buildings = self.collect(osmium, raw)
        except RuntimeError as exc:  # libosmium's parse errors
            raise ScenarioError(
                str(self.path), "", f"is not OpenStreetMap data osmium can read: {exc} (loaded by {self.key_path})"
            ) from None
        xy_rings = self.to_xy([ring for _at, rings, _tags in buildings for ring in rings])
        obstacles: list[Any] = []
        labels: list[str] = []
        first_missing = ""
        k = 0
        for at, rings, tags in buildings:
            mine = xy_rings[k : k + len(rings)]
            k += len(rings)
            notes: list[str] = []
            try:
                base, top = mapdata.feature_heights(tags, self.rules, notes)
            except mapdata.MissingHeight:
                first_missing = first_missing or at
                self.report.missing.append(at)
                continue
            except mapdata.Unusable as exc:
                raise self.fail(at, str(exc)) from None
            if notes and self.strict:
                raise self.fail(at, f"{notes[0]}; strict refuses it")
            self.report.notes.extend(f"{at}: {note}" for note in notes)
            parts: list[list[tuple[float, float]]] = []
            for ring in mine:
                outlines, repaired = mapdata.outlines(ring)
                if repaired and self.strict:
                    raise self.fail(at, "is not a simple polygon (self-intersecting); strict refuses it")
                if repaired:
                    self.report.repaired.append(at)
                parts.extend(outlines)
            if not parts:
                self.skip("outlines without area", at)
                continue
            for n, outline in enumerate(parts):
                if mapdata.outside(outline, base, top, self.bounds):
                    self.report.dropped += 1
                    continue
                try:
                    prism = mapdata.footprint_prism(outline, base, top, self.name_of(tags))
                except ValueError as exc:
                    raise self.fail(at, f"is not a usable footprint: {exc}") from None
                obstacles.append(prism)
                part = f" part {n}" if len(parts) > 1 else ""
                labels.append(f"{self.key_path} ({self.path.name}) {at}{part} (prism)")
        if self.report.missing:
            raise self.fail(first_missing, self.report.missing_problem("height"))
        warnings = [f"{w} (loaded by {self.key_path})" for w in self.report.warnings()]
        return GeoJsonObstacles(tuple(obstacles), tuple(labels), tuple(warnings))

    def to_xy(self, rings: list[list[tuple[float, float]]]) -> list[list[tuple[float, float]]]:
        """Rings of (lon, lat) -> rings of local (x, y) metres, in one projection call; the
        closing vertex and consecutive repeats dropped."""
        import numpy as np  # noqa: PLC0415

        if not rings:
            return []
        flat = np.array([p for ring in rings for p in ring], dtype=float)
        enu = self.frame.to_enu(flat[:, 1], flat[:, 0], np.full(len(flat), self.frame.alt_amsl_m))
        xy = np.asarray(enu)[:, :2].tolist()
        out = []
        at = 0
        for ring in rings:
            points = [(float(x), float(y)) for x, y in xy[at : at + len(ring)]]
            at += len(ring)
            distinct: list[tuple[float, float]] = []
            for p in points:
                if not distinct or p != distinct[-1]:
                    distinct.append(p)
            while len(distinct) > 1 and distinct[-1] == distinct[0]:
                distinct.pop()
            out.append(distinct)
        return out
