"""``mavplan show``: draw any mission file, including ones mavplan did not write.

A QGroundControl ``.plan`` or a Mission Planner ``.waypoints`` holds the items and the home
but no obstacles, trees or curves, so the drawing is the track between the items, their
numbers and altitudes, and the file's fence and rally points when it has them (a ``.plan``'s
``geoFence`` and ``rallyPoints``, whichever ground station wrote it;
:func:`~mavplan.views.build.view_of_mission`), in the output chosen by its suffix.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mavplan.views.scene import View


def _png(view: View) -> bytes:
    from mavplan.views.figure import figure_png

    return figure_png(view)


def _html(view: View) -> bytes:
    from mavplan.views.html import html_page

    return html_page(view).encode("utf-8")


def _geojson(view: View) -> bytes:
    from mavplan.views.geojson import geojson_text

    return geojson_text(view).encode("utf-8")


def _kml(view: View) -> bytes:
    from mavplan.views.kml import kml_text

    return kml_text(view).encode("utf-8")


#: Output suffix -> renderer of a view.
RENDERERS: dict[str, Callable[[View], bytes]] = {
    ".png": _png,
    ".html": _html,
    ".geojson": _geojson,
    ".kml": _kml,
}


def default_output(mission_path: str | Path) -> Path:
    """Where ``show FILE`` writes without ``-o``: beside the file, ``FILE.png``.

    >>> default_output("out/a.plan").as_posix()
    'out/a.plan.png'
    """
    path = Path(mission_path)
    return path.with_name(path.name + ".png")


def render_view(view: View, output: str | Path) -> bytes:
    """The view in the format of ``output``'s suffix.

    Raises:
        ValueError: a suffix that is none of :data:`RENDERERS`.
    """
    suffix = Path(output).suffix.lower()
    if suffix not in RENDERERS:
        raise ValueError(
            f"unknown output type {suffix or '(none)'!r}; expected {', '.join(RENDERERS)}"
        )
    return RENDERERS[suffix](view)
