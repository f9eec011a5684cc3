"""The HTML view renders in a real headless Chromium, offline, without a console error.

CI installs Debian's ``chromium`` (``.ci/run``); elsewhere these tests skip when it is absent.
"""

from __future__ import annotations

import functools
import http.server
import os
import threading
from pathlib import Path

import pytest

from mavplan.outputs import render_outputs
from mavplan.pipeline import plan_mission
from mavplan.scenario import load_scenario
from mavplan.views.html import PLOT_DIV_ID
from tests.browser import find_chromium, open_page
from tests.test_shipped_missions import MISSIONS
from tests.test_views_airspace import planned_with_airspace

# Skipped only where no browser is installed, and never in CI, which installs one: there a
# missing chromium fails the tests instead of hiding them.
pytestmark = pytest.mark.skipif(
    find_chromium() is None and os.environ.get("CI") != "true",
    reason="chromium is not installed (apt-get install chromium; .ci/run installs it)",
)

#: True once plotly drew all three panels: its SVG layers, the 3D view's WebGL canvas and the
#: legend (plotly builds them one after another; waiting for all keeps a busy machine honest).
READY_JS = " && ".join(
    f"document.querySelectorAll('#{PLOT_DIV_ID} {selector}').length > 0"
    for selector in (".main-svg", ".gl-container canvas", ".legend .traces")
)

#: What a person would see, read from the DOM after the scripts ran.
PROBE_JS = f"""(() => {{
  const div = document.getElementById('{PLOT_DIV_ID}');
  return {{
    containers: div.querySelectorAll('.plot-container').length,
    svgs: div.querySelectorAll('.main-svg').length,
    lines_2d: div.querySelectorAll('.scatterlayer .trace .js-line').length,
    fills_2d: div.querySelectorAll('.scatterlayer .trace .js-fill').length,
    gl_canvases: div.querySelectorAll('.gl-container canvas').length,
    scene: Boolean(div._fullLayout && div._fullLayout.scene && div._fullLayout.scene._scene),
    legend_entries: Array.from(div.querySelectorAll('.legend .traces .legendtext')).map(e => e.textContent),
    title: document.title,
    plotly: typeof window.Plotly,
    traces: div.data ? div.data.length : 0,
  }};
}})()"""


@pytest.fixture(scope="module")
def page_file(tmp_path_factory) -> Path:
    planned = plan_mission(load_scenario(MISSIONS / "paper-case-2.yaml"))
    out = tmp_path_factory.mktemp("html")
    ((name, content),) = render_outputs(planned, "paper-case-2", ("html",)).items()
    path = out / name
    path.write_bytes(content)
    return path


def assert_rendered(report) -> None:
    assert report.ready, report.values
    values = report.values
    assert values["plotly"] == "object"
    assert values["containers"] == 1
    assert values["svgs"] >= 2  # the 2D panels' SVG and the hover/annotation layer
    assert values["lines_2d"] >= 10  # bounds, trees, paths, flown legs, ceiling...
    assert values["fills_2d"] >= 5  # the five obstacles' footprints (and profile bands)
    assert values["scene"] and values["gl_canvases"] >= 1  # the 3D view's WebGL canvas
    legend = " | ".join(values["legend_entries"])
    for entry in (
        "multi-RRT path",
        "improved A* path",
        "Bezier curve",
        "flown legs",
        "obstacles",
        "ceiling",
    ):
        assert entry in legend
    assert values["title"] == "paper-case-2: mavplan"
    assert report.exceptions == []
    assert report.console_errors == []


def test_html_view_renders_offline_from_a_file_url(page_file, tmp_path):
    shot = tmp_path / "page.png"
    report = open_page(page_file.as_uri(), ready_js=READY_JS, probe_js=PROBE_JS, screenshot=shot)
    assert_rendered(report)
    # Offline: the page asked for nothing but itself.
    assert report.requested_urls == [page_file.as_uri()]
    assert shot.stat().st_size > 50_000  # a page with content, not a blank one


def test_html_view_renders_served_over_loopback_http(page_file):
    handler = functools.partial(
        http.server.SimpleHTTPRequestHandler, directory=str(page_file.parent)
    )
    handler.log_message = lambda *args: None
    with http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler) as server:
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            url = f"http://127.0.0.1:{server.server_address[1]}/{page_file.name}"
            report = open_page(url, ready_js=READY_JS, probe_js=PROBE_JS)
        finally:
            server.shutdown()
    assert_rendered(report)
    assert report.requested_urls == [url]  # no CDN script, no favicon: nothing but the page


def test_html_view_with_airspace_renders_its_fences_and_rally_points(tmp_path):
    planned = planned_with_airspace(plan_mission(load_scenario(MISSIONS / "paper-case-2.yaml")))
    ((name, content),) = render_outputs(planned, "paper-case-2", ("html",)).items()
    page = tmp_path / name
    page.write_bytes(content)
    report = open_page(page.as_uri(), ready_js=READY_JS, probe_js=PROBE_JS)
    assert_rendered(report)
    legend = report.values["legend_entries"]
    for entry in (
        "inclusion fence (stay inside)",
        "exclusion zones (no-fly)",
        "rally points (altitude)",
        "exclusion zones within 90 m",
    ):
        assert entry in legend
    # paper-case-2 alone draws 9 fills (five footprints, four profile bands); the two
    # hatched zones and the band beside the circle add three.
    assert report.values["fills_2d"] >= 9 + 3


def test_the_browser_check_catches_a_page_whose_script_fails(tmp_path):
    """The harness is not blind: a page that throws, logs an error or never draws fails it."""
    page = tmp_path / "broken.html"
    page.write_text(
        f"<html><head><title>x</title></head><body><div id='{PLOT_DIV_ID}'></div>"
        "<script>console.error('plot data missing'); Plotly.newPlot('x', []);</script></body></html>"
    )
    report = open_page(page.as_uri(), ready_js=READY_JS, probe_js=PROBE_JS, timeout_s=5.0)
    assert not report.ready
    assert report.console_errors == ["plot data missing"]
    assert any("Plotly is not defined" in e for e in report.exceptions)
    with pytest.raises(AssertionError):
        assert_rendered(report)
