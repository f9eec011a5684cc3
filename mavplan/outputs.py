"""What ``mavplan plan --formats`` writes: one registry of output formats, rendered to bytes.

Each format is a name (``plan``, ``waypoints``, ...), the file suffix it writes and a function
from a :class:`~mavplan.pipeline.PlannedMission` to the file's bytes. Rendering never touches
the disk, so a batch worker can render on one machine and the client write on another;
:func:`write_files_atomic` (:mod:`mavplan.atomic`, re-exported here) is the one place that
writes a set of files, all or nothing.

Adding a format is one :data:`FORMATS` entry. Renderers that need a heavy library (matplotlib,
plotly) import it inside the function, so ``mavplan plan`` without them starts fast.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavplan.atomic import check_file_stem, write_files_atomic

if TYPE_CHECKING:
    from mavplan.pipeline import PlannedMission

__all__ = [
    "DEFAULT_FORMATS",
    "FORMATS",
    "OutputFormat",
    "check_file_stem",
    "parse_formats",
    "render_outputs",
    "write_files_atomic",
]


@dataclass(frozen=True)
class OutputFormat:
    """One kind of file ``plan`` can write.

    Attributes:
        name: the name given to ``--formats``.
        suffix: the file's suffix, with its dot.
        render: the planned mission -> the file's whole content.
        description: one line for ``--help`` and the docs.
        also: more files the format writes, (suffix, render) each (``params`` writes
            QGroundControl's ``.params`` and Mission Planner's ``.param``).
        per_part: a mission split at its landings (``mission.split_at_landings``) is written
            as one file per part, ``<name>.1<suffix>``, ``<name>.2<suffix>``, ...
    """

    name: str
    suffix: str
    render: Callable[[PlannedMission], bytes]
    description: str
    also: tuple[tuple[str, Callable[[PlannedMission], bytes]], ...] = ()
    per_part: bool = False


def _render_plan(planned: PlannedMission) -> bytes:
    from mavplan.mission.plan_file import format_plan

    return format_plan(planned.mission).encode("utf-8")


def _render_waypoints(planned: PlannedMission) -> bytes:
    from mavplan.mission.waypoints_file import format_waypoints

    return format_waypoints(planned.mission).encode("utf-8")


def _render_geojson(planned: PlannedMission) -> bytes:
    from mavplan.views.build import view_of_planned
    from mavplan.views.geojson import geojson_text

    return geojson_text(view_of_planned(planned)).encode("utf-8")


def _render_kml(planned: PlannedMission) -> bytes:
    from mavplan.views.build import view_of_planned
    from mavplan.views.kml import kml_text

    return kml_text(view_of_planned(planned)).encode("utf-8")


def _render_png(planned: PlannedMission) -> bytes:
    from mavplan.views.build import view_of_planned
    from mavplan.views.figure import figure_png

    return figure_png(view_of_planned(planned))


def _render_html(planned: PlannedMission) -> bytes:
    from mavplan.views.build import view_of_planned
    from mavplan.views.html import html_page

    return html_page(view_of_planned(planned)).encode("utf-8")


def _requirements(planned: PlannedMission):
    from mavplan.mission.requirements import merge_requirements

    return merge_requirements(planned.vehicle_requirements)


def _render_qgc_params(planned: PlannedMission) -> bytes:
    from mavplan.mission.param_files import format_qgc_params

    return format_qgc_params(
        _requirements(planned), planned.mission.autopilot, mission_name=planned.plan.scenario.name
    ).encode("utf-8")


def _render_mp_param(planned: PlannedMission) -> bytes:
    from mavplan.mission.param_files import format_mp_param

    return format_mp_param(
        _requirements(planned), planned.mission.autopilot, mission_name=planned.plan.scenario.name
    ).encode("utf-8")


#: Every output format by name, in the order their files are listed.
FORMATS: dict[str, OutputFormat] = {
    f.name: f
    for f in (
        OutputFormat("plan", ".plan", _render_plan, "QGroundControl plan (JSON)", per_part=True),
        OutputFormat(
            "waypoints",
            ".waypoints",
            _render_waypoints,
            "Mission Planner QGC WPL 110 text",
            per_part=True,
        ),
        OutputFormat(
            "params",
            ".params",
            _render_qgc_params,
            "the vehicle parameters the mission needs: QGroundControl .params and Mission "
            "Planner / MAVProxy .param",
            also=((".param", _render_mp_param),),
        ),
        OutputFormat(
            "geojson", ".geojson", _render_geojson, "GeoJSON (RFC 7946), heights AMSL, for maps"
        ),
        OutputFormat("kml", ".kml", _render_kml, "KML for Google Earth, absolute (AMSL) altitudes"),
        OutputFormat("png", ".png", _render_png, "figure: top view, 3D view, altitude profile"),
        OutputFormat("html", ".html", _render_html, "the figure as an interactive offline page"),
    )
}

#: What ``plan`` writes when ``--formats`` is not given (README.md, "Pictures and maps").
DEFAULT_FORMATS: tuple[str, ...] = ("plan", "waypoints")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"plan,waypoints"`` -> ``("plan", "waypoints")``, in the given order, without repeats.

    Raises:
        ValueError: an empty list or an unknown name (the message lists the known ones).

    >>> parse_formats("waypoints, plan,plan")
    ('waypoints', 'plan')
    """
    names = [part.strip().lower() for part in text.split(",") if part.strip()]
    if not names:
        raise ValueError(f"no format given; choose from {', '.join(FORMATS)}")
    unknown = [n for n in names if n not in FORMATS]
    if unknown:
        raise ValueError(f"unknown format {unknown[0]!r}; choose from {', '.join(FORMATS)}")
    return tuple(dict.fromkeys(names))


def render_outputs(
    planned: PlannedMission, name: str, formats: Sequence[str] = DEFAULT_FORMATS
) -> dict[str, bytes]:
    """Render the planned mission in each format: ``{file name: content}``, nothing written.

    Every format is rendered before the caller writes any file, so one that fails (a value
    a format cannot carry) leaves the output directory as it was. A mission split at its
    landings (``planned.parts``) gives one file per part for the mission formats
    (``<name>.1.plan``, ``<name>.2.plan``, ...); the others describe the whole flight.

    Raises:
        ValueError: an unknown format, a bad ``name``, or a mission a format cannot carry.
    """
    check_file_stem(name)
    rendered = {}
    for format_name in formats:
        if format_name not in FORMATS:
            raise ValueError(f"unknown format {format_name!r}; choose from {', '.join(FORMATS)}")
        output = FORMATS[format_name]
        files = ((output.suffix, output.render), *output.also)
        if output.per_part and planned.parts:
            for k, part in enumerate(planned.parts, 1):
                one = dataclasses.replace(planned, mission=part)
                for suffix, render in files:
                    rendered[f"{name}.{k}{suffix}"] = render(one)
            continue
        for suffix, render in files:
            rendered[f"{name}{suffix}"] = render(planned)
    return rendered
