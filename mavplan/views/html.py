"""The same view as the PNG, as one interactive HTML page that opens offline (plotly).

The page carries plotly's JavaScript inline (``include_plotlyjs=True``, about 4.5 MB), so it
needs no network: it can be mailed, put on a field laptop or opened from a USB stick. It has
the top view (north up, equal scale), a 3D view to turn with the mouse, and the altitude
profile; hovering a waypoint shows its sequence number, command, latitude, longitude and
altitudes; clicking a legend entry hides that layer in all three panels. The mission's
airspace is drawn as in the PNG: inclusion fences dashed, exclusion zones hatched in the
warning magenta (walls in 3D, bands in the profile where the track passes them), rally points
as diamonds with their altitudes.

plotly is imported inside :func:`html_page`.
"""

from __future__ import annotations

import html as html_escape

import numpy as np

from mavplan.views.figure import (
    _fence_label_groups,
    _label_groups,
    inclusion_label_xy_m,
    notes_text,
)
from mavplan.views.scene import (
    STYLES,
    View,
    footprint_xy_m,
    polygon_distance_m,
    resample_track,
    solid_mesh,
    vertical_extent_m,
    z_range_m,
)

#: The id of the plot's <div>, for tests and for pages that embed it.
PLOT_DIV_ID = "mavplan-view"


def _segments_with_gaps(segments_m: np.ndarray) -> np.ndarray:
    """(m, 2, 3) segments -> (3m, 3) points with a NaN row after each, one trace for all."""
    m = len(segments_m)
    out = np.full((m, 3, 3), np.nan)
    out[:, :2] = segments_m
    return out.reshape(-1, 3)


def _none_gaps(values: np.ndarray) -> list:
    return [None if not np.isfinite(v) else float(v) for v in values]


def _line(key: str) -> dict:
    style = STYLES[key]
    return {"color": style.color, "width": max(style.width * 1.5, 1.0), "dash": style.dash}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[(start, stop), ...] of the True runs of a boolean array.

    >>> _runs(np.array([False, True, True, False, True]))
    [(1, 3), (4, 5)]
    """
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(
        zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True)
    )


def _fence_hover(fence) -> str:
    text = html_escape.escape(fence.label)
    if fence.center_lat_lon_deg is not None:
        lat, lon = fence.center_lat_lon_deg
        text += f"<br>centre {lat:.7f}, {lon:.7f}"
    return text + ("<br>stay inside" if fence.inclusion else "<br>no-fly at any height")


def _add_fences(fig, view: View, legend) -> None:
    """Fence zones: outlines (inclusion, dashed) and hatched areas (exclusion), top and 3D."""
    import plotly.graph_objects as go

    top = view.airspace_top_m()
    for fence in view.fences:
        style = STYLES[fence.key]
        ring = np.vstack([fence.outline_xy_m, fence.outline_xy_m[:1]])
        name = "inclusion fence (stay inside)" if fence.inclusion else "exclusion zones (no-fly)"
        kw = legend(fence.key, name)
        area = (
            {}
            if fence.inclusion
            else {
                "fill": "toself",
                "fillcolor": "rgba(0,0,0,0)",
                "fillpattern": {"shape": "/", "fgcolor": style.color, "solidity": 0.25},
                "hoveron": "fills+points",
            }
        )
        fig.add_trace(
            go.Scatter(
                x=ring[:, 0],
                y=ring[:, 1],
                mode="lines",
                line=_line(fence.key),
                text=_fence_hover(fence),
                hoverinfo="text",
                **area,
                **kw,
            ),
            1,
            1,
        )
        rings = [np.column_stack([ring, np.full(len(ring), z)]) for z in (0.0, top)]
        wire = np.vstack([np.vstack([r, np.full((1, 3), np.nan)]) for r in rings])
        fig.add_trace(
            go.Scatter3d(
                x=_none_gaps(wire[:, 0]),
                y=_none_gaps(wire[:, 1]),
                z=_none_gaps(wire[:, 2]),
                mode="lines",
                line=_line(fence.key),
                hoverinfo="skip",
                **{**kw, "showlegend": False},
            ),
            1,
            2,
        )
        if not fence.inclusion:  # walls from the ground to the top: the zone has no top
            k = len(fence.outline_xy_m)
            walls = np.vstack(
                [
                    np.column_stack([fence.outline_xy_m, np.zeros(k)]),
                    np.column_stack([fence.outline_xy_m, np.full(k, top)]),
                ]
            )
            a = np.arange(k)
            b = (a + 1) % k
            fig.add_trace(
                go.Mesh3d(
                    x=walls[:, 0],
                    y=walls[:, 1],
                    z=walls[:, 2],
                    i=np.concatenate([a, a]),
                    j=np.concatenate([b, k + b]),
                    k=np.concatenate([k + b, k + a]),
                    color=style.color,
                    opacity=0.15,
                    flatshading=True,
                    hovertext=_fence_hover(fence),
                    hoverinfo="text",
                    **{**kw, "showlegend": False},
                ),
                1,
                2,
            )


def _add_fence_labels(fig, view: View) -> None:
    for fence in view.fences:
        if fence.inclusion:
            x, y = inclusion_label_xy_m(fence)
            fig.add_annotation(
                x=x,
                y=y,
                text=html_escape.escape(fence.label),
                showarrow=False,
                yshift=8,
                font={"size": 9, "color": STYLES[fence.key].color},
                row=1,
                col=1,
            )
    for centre, text in _fence_label_groups(view):
        fig.add_annotation(
            x=centre[0],
            y=centre[1],
            text="<br>".join(f"<b>{html_escape.escape(t)}</b>" for t in text.split("\n")),
            showarrow=False,
            font={"size": 9, "color": STYLES["fence_exclusion"].color},
            row=1,
            col=1,
        )


def _add_labelled_points(
    fig, xyz: np.ndarray, *, labels, textposition, textfont, hovertext, marker, marker_3d, legend_kw
) -> None:
    """Points labelled in the top view (panel 1) and the same points in the 3D view (panel 2,
    one legend entry for both)."""
    import plotly.graph_objects as go

    fig.add_trace(
        go.Scatter(
            x=xyz[:, 0],
            y=xyz[:, 1],
            mode="markers+text",
            text=labels,
            textposition=textposition,
            textfont=textfont,
            hovertext=hovertext,
            hoverinfo="text",
            marker=marker,
            **legend_kw,
        ),
        1,
        1,
    )
    fig.add_trace(
        go.Scatter3d(
            x=xyz[:, 0],
            y=xyz[:, 1],
            z=xyz[:, 2],
            mode="markers",
            hovertext=hovertext,
            hoverinfo="text",
            marker=marker_3d,
            **{**legend_kw, "showlegend": False},
        ),
        1,
        2,
    )


def _add_airspace_points(fig, view: View, legend) -> None:
    """Rally points (diamonds) and the fence return point (a cross), with their altitudes."""

    names = {"rally": "rally points (altitude)", "fence_return": "fence return point"}
    symbols = {"rally": "diamond", "fence_return": "x"}
    for kind in ("rally", "fence_return"):
        points = [p for p in view.airspace_points if p.kind == kind]
        if not points:
            continue
        xyz = np.stack([p.position_m for p in points])
        texts = [
            f"{html_escape.escape(p.label)}<br>{p.lat_deg:.7f}, {p.lon_deg:.7f}<br>"
            f"{p.alt_rel_m:.1f} m above home, {p.alt_amsl_m:.1f} m AMSL"
            for p in points
        ]
        kw = legend(kind, names[kind])
        marker = {
            "size": 12,
            "color": STYLES[kind].color,
            "symbol": symbols[kind],
            "line": {"color": "black", "width": 1},
        }
        _add_labelled_points(
            fig,
            xyz,
            labels=[html_escape.escape(p.label) for p in points],
            textposition="bottom right",
            textfont={"size": 9, "color": STYLES[kind].color},
            hovertext=texts,
            marker=marker,
            marker_3d={**marker, "size": 5, "line": {"color": "black", "width": 1}},
            legend_kw=kw,
        )


def _add_fence_bands(fig, view: View, legend, s: np.ndarray, xyz: np.ndarray) -> None:
    """Profile bands, ground to the top, where the track passes beside or over an exclusion
    zone (as the PNG draws them)."""
    import plotly.graph_objects as go

    color = STYLES["fence_exclusion"].color
    top = max(view.airspace_top_m(), float(xyz[:, 2].max())) * 1.08 + 1
    bottom = min(0.0, float(xyz[:, 2].min()))
    placed: list[float] = []
    for fence in view.exclusion_zones:
        distance = polygon_distance_m(xyz[:, :2], fence.outline_xy_m)
        near = distance <= view.corridor_m + 1e-9
        if near.any():  # its label over the middle of its band, as in the PNG
            k = int(np.flatnonzero(near)[near.sum() // 2])
            row = sum(abs(s[k] - x) < 0.15 * max(float(s[-1]), 1e-9) for x in placed)
            placed.append(float(s[k]))
            fig.add_annotation(
                x=float(s[k]),
                y=top,
                yanchor="top",
                yshift=-14 * row,
                text=f"<b>{html_escape.escape(fence.label)}</b>",
                showarrow=False,
                font={"size": 9, "color": color},
                row=2,
                col=1,
            )
        bands = [(0.0, "fence_over", "over an exclusion zone")]
        if view.corridor_m > 0:
            bands.insert(
                0, (view.corridor_m, "fence_near", f"exclusion zones within {view.corridor_m:g} m")
            )
        for within, group, name in bands:
            for a, b in _runs(distance <= within + 1e-9):
                kw = legend(group, name)
                x0, x1 = float(s[a]), float(s[b - 1])
                fig.add_trace(
                    go.Scatter(
                        x=[x0, x1, x1, x0, x0],
                        y=[bottom, bottom, top, top, bottom],
                        mode="lines",
                        fill="toself",
                        fillcolor="rgba(0,0,0,0)" if group == "fence_near" else color,
                        fillpattern={"shape": "/", "fgcolor": color, "solidity": 0.3}
                        if group == "fence_near"
                        else None,
                        opacity=0.8 if group == "fence_near" else 0.35,
                        line={"width": 0},
                        text=html_escape.escape(fence.label),
                        hoverinfo="text",
                        hoveron="fills",
                        **kw,
                    ),
                    2,
                    1,
                )


def build_figure(view: View):
    """The plotly Figure of a view (three panels, legend groups shared between them)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(
        rows=2,
        cols=2,
        specs=[[{"type": "xy"}, {"type": "scene"}], [{"type": "xy", "colspan": 2}, None]],
        row_heights=[0.64, 0.36],
        column_widths=[0.5, 0.5],
        subplot_titles=("top view (north up)", "3D view (unit: m)", "altitude profile"),
        vertical_spacing=0.08,
        horizontal_spacing=0.06,
    )
    seen: set[str] = set()

    def legend(group: str, name: str) -> dict:
        first = group not in seen
        seen.add(group)
        return {"legendgroup": group, "name": name, "showlegend": first}

    for boundary in view.boundaries:
        ring = np.vstack([boundary.polygon_xy_m, boundary.polygon_xy_m[:1]])
        kw = legend(boundary.key, boundary.label)
        fig.add_trace(
            go.Scatter(
                x=ring[:, 0],
                y=ring[:, 1],
                mode="lines",
                line=_line(boundary.key),
                hoverinfo="skip",
                **kw,
            ),
            1,
            1,
        )
        walls = [
            np.column_stack([ring, np.full(len(ring), z)])
            for z in (boundary.z_min_m, boundary.z_max_m)
        ]
        for x, y in boundary.polygon_xy_m:
            walls.append(np.array([[x, y, boundary.z_min_m], [x, y, boundary.z_max_m]]))
        wire = np.vstack([np.vstack([w, np.full((1, 3), np.nan)]) for w in walls])
        fig.add_trace(
            go.Scatter3d(
                x=_none_gaps(wire[:, 0]),
                y=_none_gaps(wire[:, 1]),
                z=_none_gaps(wire[:, 2]),
                mode="lines",
                line=_line(boundary.key),
                hoverinfo="skip",
                **{**kw, "showlegend": False},
            ),
            1,
            2,
        )

    _add_fences(fig, view, legend)
    _add_fence_labels(fig, view)
    for solid in view.solids:
        style = STYLES[solid.group]
        ring = footprint_xy_m(solid.shape)
        ring = np.vstack([ring, ring[:1]])
        z0, z1 = z_range_m(solid.shape)
        hover = f"{solid.label}<br>{z0:g} to {z1:g} m above home"
        kw = legend(solid.group, f"{solid.group}s")
        fig.add_trace(
            go.Scatter(
                x=ring[:, 0],
                y=ring[:, 1],
                mode="lines",
                fill="toself",
                fillcolor=style.color,
                opacity=0.45,
                line={"color": "#444444", "width": 1},
                text=hover,
                hoverinfo="text",
                hoveron="fills",
                **kw,
            ),
            1,
            1,
        )
        vertices, triangles = solid_mesh(solid.shape)
        fig.add_trace(
            go.Mesh3d(
                x=vertices[:, 0],
                y=vertices[:, 1],
                z=vertices[:, 2],
                i=triangles[:, 0],
                j=triangles[:, 1],
                k=triangles[:, 2],
                color=style.color,
                opacity=0.3,
                flatshading=True,
                hovertext=hover,
                hoverinfo="text",
                **{**kw, "showlegend": False},
            ),
            1,
            2,
        )
    if view.solids:
        xy = np.vstack([footprint_xy_m(s.shape) for s in view.solids])
        for centre, text in _label_groups(view, float(np.ptp(xy, axis=0).max()) or 1.0):
            fig.add_annotation(
                x=centre[0],
                y=centre[1],
                text=text.replace("\n", "<br>"),
                showarrow=False,
                font={"size": 9},
                row=1,
                col=1,
            )

    for tree in view.trees:
        points = _segments_with_gaps(tree.segments_m)
        kw = legend(tree.key, tree.label)
        fig.add_trace(
            go.Scatter(
                x=_none_gaps(points[:, 0]),
                y=_none_gaps(points[:, 1]),
                mode="lines",
                line=_line(tree.key),
                hoverinfo="skip",
                **kw,
            ),
            1,
            1,
        )
        fig.add_trace(
            go.Scatter3d(
                x=_none_gaps(points[:, 0]),
                y=_none_gaps(points[:, 1]),
                z=_none_gaps(points[:, 2]),
                mode="lines",
                line=_line(tree.key),
                hoverinfo="skip",
                **{**kw, "showlegend": False},
            ),
            1,
            2,
        )

    for path in view.paths:
        p = path.points_m
        kw = legend(path.key, path.label)
        fig.add_trace(
            go.Scatter(
                x=p[:, 0], y=p[:, 1], mode="lines", line=_line(path.key), hoverinfo="skip", **kw
            ),
            1,
            1,
        )
        fig.add_trace(
            go.Scatter3d(
                x=p[:, 0],
                y=p[:, 1],
                z=p[:, 2],
                mode="lines",
                line=_line(path.key),
                hoverinfo="skip",
                **{**kw, "showlegend": False},
            ),
            1,
            2,
        )

    flown = view.flown.points_m
    kw = legend("flown", view.flown.label)
    fig.add_trace(
        go.Scatter(
            x=flown[:, 0], y=flown[:, 1], mode="lines", line=_line("flown"), hoverinfo="skip", **kw
        ),
        1,
        1,
    )
    fig.add_trace(
        go.Scatter3d(
            x=flown[:, 0],
            y=flown[:, 1],
            z=flown[:, 2],
            mode="lines",
            line=_line("flown"),
            hoverinfo="skip",
            **{**kw, "showlegend": False},
        ),
        1,
        2,
    )
    if view.waypoints:
        wp = np.stack([w.position_m for w in view.waypoints])
        texts = [
            f"item {w.seq} {w.command}<br>{w.lat_deg:.7f}, {w.lon_deg:.7f}<br>"
            f"{w.alt_rel_m:.1f} m above home, {w.alt_amsl_m:.1f} m AMSL"
            for w in view.waypoints
        ]
        kw = legend("waypoints", "mission items")
        marker = {"size": 5, "color": "#111111"}
        _add_labelled_points(
            fig,
            wp,
            labels=[str(w.seq) for w in view.waypoints],
            textposition="top right",
            textfont={"size": 9},
            hovertext=texts,
            marker=marker,
            marker_3d={**marker, "size": 3},
            legend_kw=kw,
        )

    symbols = {"start": "triangle-up", "home": "triangle-up", "goal": "star", "end": "square"}
    for m in view.markers:
        kw = legend(m.key, m.label)
        color = STYLES[m.key].color
        fig.add_trace(
            go.Scatter(
                x=[m.position_m[0]],
                y=[m.position_m[1]],
                mode="markers",
                marker={
                    "size": 14,
                    "color": color,
                    "symbol": symbols.get(m.key, "circle"),
                    "line": {"color": "black", "width": 1},
                },
                hovertext=m.label,
                hoverinfo="text",
                **kw,
            ),
            1,
            1,
        )
        fig.add_trace(
            go.Scatter3d(
                x=[m.position_m[0]],
                y=[m.position_m[1]],
                z=[m.position_m[2]],
                mode="markers",
                marker={"size": 6, "color": color},
                hovertext=m.label,
                hoverinfo="text",
                **{**kw, "showlegend": False},
            ),
            1,
            2,
        )

    _add_airspace_points(fig, view, legend)

    # The altitude profile.
    s, xyz = resample_track(flown)
    _add_fence_bands(fig, view, legend, s, xyz)
    for solid in view.solids:
        style = STYLES[solid.group]
        for within, opacity, group, name in (
            (
                view.corridor_m,
                0.8,
                "beside",
                f"obstacles within {view.corridor_m:g} m beside the track",
            ),
            (0.0, 0.7, "under", "obstacles under the track"),
        ):
            lo, hi = vertical_extent_m(solid.shape, xyz[:, :2], within)
            for a, b in _runs(np.isfinite(lo)):
                kw = legend(group, name)
                fig.add_trace(
                    go.Scatter(
                        x=np.concatenate([s[a:b], s[a:b][::-1]]),
                        y=np.concatenate([hi[a:b], lo[a:b][::-1]]),
                        mode="lines",
                        fill="toself",
                        fillcolor=style.color if group == "under" else "rgba(0,0,0,0)",
                        # Hatched beside the track, as in the PNG: overlaps stay light.
                        fillpattern=None
                        if group == "under"
                        else {"shape": "/", "fgcolor": style.color, "solidity": 0.3},
                        opacity=opacity,
                        line={"width": 0},
                        text=solid.label,
                        hoverinfo="text",
                        hoveron="fills",
                        **kw,
                    ),
                    2,
                    1,
                )
    kw = legend("height", f"height flown (max {xyz[:, 2].max():.0f} m)")
    fig.add_trace(
        go.Scatter(
            x=s,
            y=xyz[:, 2],
            mode="lines",
            line={"color": "#111111", "width": 2},
            customdata=xyz[:, 2] + view.frame.alt_amsl_m,
            hovertemplate="%{x:.0f} m along, z %{y:.1f} m, %{customdata:.1f} m AMSL<extra></extra>",
            **kw,
        ),
        2,
        1,
    )
    if view.ceiling_m is not None:
        kw = legend("ceiling", f"ceiling (bounds max z) {view.ceiling_m:g} m")
        fig.add_trace(
            go.Scatter(
                x=[0, s[-1]],
                y=[view.ceiling_m] * 2,
                mode="lines",
                line={"color": "#d62728", "dash": "dash"},
                hoverinfo="name",
                **kw,
            ),
            2,
            1,
        )

    title = f"{html_escape.escape(view.title)}: {html_escape.escape(view.subtitle)}"
    if view.notes:
        lines = notes_text(view.notes, "\n").split("\n")
        title += "<br><sup>" + "<br>".join(html_escape.escape(line) for line in lines) + "</sup>"
    fig.update_layout(
        title={"text": title, "x": 0.5},
        height=1000,
        legend={"orientation": "h", "y": -0.08, "font": {"size": 11}},
        scene={
            "aspectmode": "data",
            "camera": {"eye": {"x": 0.9, "y": -1.7, "z": 0.8}},
            "xaxis_title": "east (m)",
            "yaxis_title": "north (m)",
            "zaxis_title": "up (m)",
        },
        hovermode="closest",
        margin={"l": 60, "r": 30, "t": 90, "b": 40},
    )
    fig.add_annotation(
        text="N ↑",
        xref="x domain",
        yref="y domain",
        x=0.02,
        y=0.98,
        showarrow=False,
        font={"size": 16},
    )
    fig.update_xaxes(title_text="east of home (m)", row=1, col=1)
    fig.update_yaxes(title_text="north of home (m)", scaleanchor="x", scaleratio=1, row=1, col=1)
    fig.update_xaxes(title_text="horizontal distance along the track (m)", row=2, col=1)
    fig.update_yaxes(
        title_text="height above home (m)" if view.home_z_m == 0.0 else "z, above the origin (m)",
        row=2,
        col=1,
    )
    return fig


def html_page(view: View) -> str:
    """A self-contained HTML page of the view: plotly's JavaScript inline, no network needed."""
    from mavplan.extras import require

    require("plotly", extra="plot", feature="an HTML page (--formats html)")
    fig = build_figure(view)
    page = fig.to_html(
        include_plotlyjs=True,
        full_html=True,
        div_id=PLOT_DIV_ID,
        config={"responsive": True, "displaylogo": False},
    )
    # An empty inline icon: served over HTTP, a browser would otherwise ask for /favicon.ico.
    head = (
        f'<title>{html_escape.escape(view.title)}: mavplan</title><link rel="icon" href="data:,">'
    )
    return page.replace("<head>", f"<head>{head}", 1)
