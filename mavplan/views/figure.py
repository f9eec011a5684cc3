"""One PNG of a mission: top view, 3D view and altitude profile (matplotlib, Agg backend).

Modelled on the paper's Figures 12 to 14 (multi-RRT path red, improved A* blue, Bezier curve
green, obstacles in 3D), with what a pilot also needs: north up at equal scale with a scale
bar, the obstacles' indices as the scenario numbers them (``obstacles[i]``), the flown legs
with each item's sequence number, and a profile of the height flown against the obstacles
under and beside the track and the ceiling (the bounds' max z). The mission's airspace is
drawn over it: inclusion fences as dashed outlines, exclusion zones hatched in a warning
magenta with their labels (in the profile as bands where the track passes over or beside
them: they have no top), rally points as diamonds with their altitude.

matplotlib is imported inside :func:`figure_png` with the Agg backend (no display needed), so
importing this module costs nothing.
"""

from __future__ import annotations

import io
import math

import numpy as np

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

#: Figure size (inches) and resolution: 1800 x 1200 pixels.
FIGURE_SIZE_IN = (15.0, 10.0)
DPI = 120
#: Above this many waypoints the top view does not print their numbers (they would pile up).
MAX_NUMBERED_WAYPOINTS = 60

_DASH = {"solid": "-", "dash": "--", "dot": ":"}


def nice_length_m(span_m: float) -> float:
    """The largest round scale-bar length (1, 2 or 5 times a power of ten) within a fifth of ``span_m``.

    >>> nice_length_m(4400), nice_length_m(260), nice_length_m(1000)
    (500.0, 50.0, 200.0)
    """
    target = max(span_m / 5.0, 1e-6)
    power = 10.0 ** math.floor(math.log10(target))
    return float(max(m * power for m in (1, 2, 5) if m * power <= target))


def _length_text(length_m: float) -> str:
    return f"{length_m / 1000:g} km" if length_m >= 1000 else f"{length_m:g} m"


def _line_kw(key: str) -> dict:
    style = STYLES[key]
    return {"color": style.color, "linewidth": style.width, "linestyle": _DASH[style.dash]}


#: The search stages' waypoints are marked, as the paper's Tables 1 to 3 list them.
_PATH_MARKERS = {"rrt": {"marker": ".", "markersize": 4}, "astar": {"marker": "o", "markersize": 5}}


def _path_kw(key: str) -> dict:
    return {**_line_kw(key), **_PATH_MARKERS.get(key, {})}


#: Obstacle labels drawn in the top view at most (nearest the track first).
MAX_TOP_LABELS = 300


def declutter(fig, labels) -> int:
    """Remove the labels (in priority order) that would overlap one placed before them or
    stick out of their axes, once the figure's layout is known; returns how many went."""
    if not labels:
        return 0
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    renderer = canvas.get_renderer()
    placed: list = []
    removed = 0
    for label in labels:
        box = label.get_window_extent(renderer)
        frame = label.axes.get_window_extent(renderer)
        inside = frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
        if not inside or any(box.overlaps(other) for other in placed):
            label.remove()
            removed += 1
            continue
        placed.append(box)
    return removed


def _label_groups(view: View, extent_m: float) -> list[tuple[np.ndarray, str]]:
    """Labels of solids whose footprints share a centre joined into one (a wind turbine's
    tower, nacelle and rotor disc), so they do not print over each other."""
    groups: list[tuple[np.ndarray, list[str]]] = []
    for solid in view.solids:
        centre = footprint_xy_m(solid.shape).mean(axis=0)
        z0, z1 = z_range_m(solid.shape)
        text = f"{solid.label} {z0:.0f}-{z1:.0f} m"
        for c, texts in groups:
            if np.linalg.norm(c - centre) < 0.03 * extent_m:
                texts.append(text)
                break
        else:
            groups.append((centre, [text]))
    return [(c, "\n".join(texts)) for c, texts in groups]


def _draw_top(ax, view: View) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    all_xy = [view.flown.points_m[:, :2]]
    for boundary in view.boundaries:
        ring = np.vstack([boundary.polygon_xy_m, boundary.polygon_xy_m[:1]])
        ax.plot(ring[:, 0], ring[:, 1], label=boundary.label, **_line_kw(boundary.key))
        all_xy.append(boundary.polygon_xy_m)
    _draw_fences_top(ax, view)
    all_xy += [fence.outline_xy_m for fence in view.fences]
    all_xy += [p.position_m[None, :2] for p in view.airspace_points]
    for i, solid in enumerate(view.solids):
        style = STYLES[solid.group]
        ax.add_patch(
            Polygon(
                footprint_xy_m(solid.shape),
                closed=True,
                facecolor=style.color,
                edgecolor="#444444",
                alpha=0.35,
                linewidth=style.width,
                label=f"{solid.group}s (footprints)" if i == 0 else None,
            )
        )
        all_xy.append(footprint_xy_m(solid.shape))
    xy = np.vstack(all_xy)
    extent = float(np.ptp(xy, axis=0).max()) or 1.0
    groups = _label_groups(view, extent)
    # Nearest the track first: those are the labels a pilot reads; the rest give way where
    # they would overlap (:func:`declutter`), and beyond MAX_TOP_LABELS are not drawn.
    track = view.flown.points_m[:, :2]
    order = sorted(
        range(len(groups)),
        key=lambda g: float(np.min(np.hypot(*(track - groups[g][0]).T))) if len(track) else 0.0,
    )
    labels = []
    for g in order[:MAX_TOP_LABELS]:
        centre, text = groups[g]
        labels.append(
            ax.annotate(text, centre, ha="center", va="center", fontsize=7, color="#222222")
        )
    ax._mavplan_labels = labels  # read by build_png_figure's declutter
    for tree in view.trees:
        ax.add_collection(
            LineCollection(list(tree.segments_m[:, :, :2]), label=tree.label, **_line_kw(tree.key))
        )
    for path in view.paths:
        ax.plot(path.points_m[:, 0], path.points_m[:, 1], label=path.label, **_path_kw(path.key))
    flown = view.flown.points_m
    ax.plot(
        flown[:, 0],
        flown[:, 1],
        marker=".",
        markersize=4,
        label=view.flown.label,
        **_line_kw("flown"),
    )
    if len(view.waypoints) <= MAX_NUMBERED_WAYPOINTS:
        for wp in view.waypoints:
            ax.annotate(
                str(wp.seq),
                wp.position_m[:2],
                xytext=(3, 3),
                textcoords="offset points",
                fontsize=6,
            )
    _draw_markers(ax, view, extent)
    _draw_airspace_points(ax, view)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("east of home (m)")
    ax.set_ylabel("north of home (m)")
    ax.set_title("top view (north up)", fontsize=10)
    ax.grid(True, linewidth=0.3, alpha=0.5)
    bar = nice_length_m(extent)
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            bar,
            _length_text(bar),
            "lower right",
            pad=0.6,
            frameon=True,
            size_vertical=extent / 300,
        )
    )
    ax.annotate(
        "N",
        xy=(0.04, 0.95),
        xytext=(0.04, 0.85),
        xycoords="axes fraction",
        ha="center",
        fontsize=11,
        fontweight="bold",
        arrowprops={"arrowstyle": "-|>", "color": "black"},
    )


#: The hatch of exclusion zones, in the PNG's top view and profile.
EXCLUSION_HATCH = "//"


def _exclusion_patch_kw() -> dict:
    color = STYLES["fence_exclusion"].color
    return {
        "facecolor": (*_rgb(color), 0.12),
        "edgecolor": color,
        "hatch": EXCLUSION_HATCH,
        "linewidth": STYLES["fence_exclusion"].width,
    }


def _rgb(hex_rgb: str) -> tuple[float, float, float]:
    return tuple(int(hex_rgb[i : i + 2], 16) / 255 for i in (1, 3, 5))  # type: ignore[return-value]


def _draw_fences_top(ax, view: View) -> None:
    """Inclusion fences dashed, exclusion zones hatched and labelled (top view)."""
    from matplotlib.patches import Polygon

    labelled: set[str] = set()
    for fence in view.fences:
        ring = np.vstack([fence.outline_xy_m, fence.outline_xy_m[:1]])
        first = fence.key not in labelled
        labelled.add(fence.key)
        if fence.inclusion:
            ax.plot(
                ring[:, 0],
                ring[:, 1],
                label="inclusion fence (stay inside)" if first else None,
                zorder=2,
                **_line_kw(fence.key),
            )
            ax.annotate(
                fence.label,
                inclusion_label_xy_m(fence),
                xytext=(0, 3),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
                color=STYLES[fence.key].color,
                zorder=6,
            )
            continue
        ax.add_patch(
            Polygon(
                fence.outline_xy_m,
                closed=True,
                label="exclusion zones (no-fly, any height)" if first else None,
                zorder=2,
                **_exclusion_patch_kw(),
            )
        )
    for centre, text in _fence_label_groups(view):
        ax.annotate(
            text,
            centre,
            ha="center",
            va="center",
            fontsize=7,
            color=STYLES["fence_exclusion"].color,
            fontweight="bold",
            zorder=6,
        )


def inclusion_label_xy_m(fence) -> np.ndarray:
    """Where an inclusion fence's label goes: above its northernmost vertex (its outline is
    all there is to label; the inside is where the vehicle flies)."""
    outline = fence.outline_xy_m
    return outline[int(np.argmax(outline[:, 1]))]


def _fence_label_groups(view: View) -> list[tuple[np.ndarray, str]]:
    """The exclusion zones' labels at their centres, those of zones sharing a centre (within
    3 % of the drawing) joined into one, so they do not print over each other."""
    zones = view.exclusion_zones
    if not zones:
        return []
    extent = float(np.ptp(np.vstack([z.outline_xy_m for z in zones]), axis=0).max()) or 1.0
    groups: list[tuple[np.ndarray, list[str]]] = []
    for zone in zones:
        centre = zone.outline_xy_m.mean(axis=0)
        for c, texts in groups:
            if np.linalg.norm(c - centre) < 0.03 * extent:
                texts.append(zone.label)
                break
        else:
            groups.append((centre, [zone.label]))
    return [(c, "\n".join(texts)) for c, texts in groups]


def _draw_airspace_points(ax, view: View) -> None:
    """Rally points (diamonds) and the fence return point (a cross), with their altitudes."""
    shapes = {"rally": "D", "fence_return": "X"}
    legend = {"rally": "rally points (altitude)", "fence_return": "fence return point"}
    labelled: set[str] = set()
    for point in view.airspace_points:
        p = point.position_m
        ax.plot(
            p[0],
            p[1],
            shapes[point.kind],
            color=STYLES[point.kind].color,
            markersize=8,
            markeredgecolor="black",
            label=None if point.kind in labelled else legend[point.kind],
            zorder=5,
        )
        labelled.add(point.kind)
        ax.annotate(
            point.label,
            p[:2],
            xytext=(6, -8),
            textcoords="offset points",
            fontsize=7,
            color=STYLES[point.kind].color,
            zorder=6,
        )


def _draw_markers(ax, view: View, extent_m: float) -> None:
    shapes = {"start": "^", "home": "^", "goal": "*", "end": "s"}
    for marker in view.markers:
        color = STYLES[marker.key].color
        p = marker.position_m
        ax.plot(
            p[0],
            p[1],
            shapes.get(marker.key, "o"),
            color=color,
            markersize=11,
            markeredgecolor="black",
            label=marker.label,
            zorder=5,
        )
        if marker.heading_deg is not None:
            h = math.radians(marker.heading_deg)
            length = 0.06 * extent_m
            ax.annotate(
                "",
                xy=(p[0] + length * math.sin(h), p[1] + length * math.cos(h)),
                xytext=(p[0], p[1]),
                arrowprops={"arrowstyle": "-|>", "color": color, "linewidth": 1.5},
                zorder=5,
            )


def _draw_3d(ax, view: View) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    points = [view.flown.points_m]
    for solid in view.solids:
        vertices, triangles = solid_mesh(solid.shape)
        ax.add_collection3d(
            Poly3DCollection(
                vertices[triangles], facecolor=STYLES[solid.group].color, alpha=0.22, linewidth=0
            )
        )
        points.append(vertices)
        centre = footprint_xy_m(solid.shape).mean(axis=0)
        ax.text(centre[0], centre[1], z_range_m(solid.shape)[1], f"[{solid.index}]", fontsize=7)
    for boundary in view.boundaries:
        ring = np.vstack([boundary.polygon_xy_m, boundary.polygon_xy_m[:1]])
        kw = _line_kw(boundary.key)
        for z in (boundary.z_min_m, boundary.z_max_m):
            ax.plot(ring[:, 0], ring[:, 1], np.full(len(ring), z), **kw)
        for x, y in boundary.polygon_xy_m:
            ax.plot([x, x], [y, y], [boundary.z_min_m, boundary.z_max_m], **kw)
        points.append(
            np.column_stack([boundary.polygon_xy_m, np.full(len(ring) - 1, boundary.z_max_m)])
        )
    if view.fences or view.airspace_points:
        top = view.airspace_top_m()
        for fence in view.fences:
            outline = fence.outline_xy_m
            ring = np.vstack([outline, outline[:1]])
            kw = _line_kw(fence.key)
            for z in (0.0, top):
                ax.plot(ring[:, 0], ring[:, 1], np.full(len(ring), z), **kw)
            if not fence.inclusion:  # translucent walls: the zone has no top
                walls = [
                    [[*ring[i], 0.0], [*ring[i + 1], 0.0], [*ring[i + 1], top], [*ring[i], top]]
                    for i in range(len(outline))
                ]
                ax.add_collection3d(
                    Poly3DCollection(
                        walls, facecolor=STYLES[fence.key].color, alpha=0.08, linewidth=0
                    )
                )
            points.append(np.column_stack([outline, np.full(len(outline), top)]))
        for point in view.airspace_points:
            ax.scatter(
                *point.position_m,
                color=STYLES[point.kind].color,
                marker="D" if point.kind == "rally" else "X",
                s=40,
                edgecolor="black",
                depthshade=False,
            )
            points.append(point.position_m[None])
    for tree in view.trees:
        ax.add_collection3d(Line3DCollection(tree.segments_m, **_line_kw(tree.key)))
    for path in view.paths:
        ax.plot(*path.points_m.T, **_path_kw(path.key))
    ax.plot(*view.flown.points_m.T, marker=".", markersize=3, **_line_kw("flown"))
    for marker in view.markers:
        ax.scatter(
            *marker.position_m,
            color=STYLES[marker.key].color,
            s=60,
            edgecolor="black",
            depthshade=False,
        )
    allp = np.vstack(points)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    # A track along one axis would squash the box flat: give each horizontal axis at least a
    # quarter of the largest span, around its centre.
    least = 0.25 * float((hi - lo)[:2].max())
    for axis in (0, 1):
        grow = max(least - (hi[axis] - lo[axis]), 0.0) / 2
        lo[axis], hi[axis] = lo[axis] - grow, hi[axis] + grow
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(min(lo[2], 0.0), hi[2])
    span = np.maximum(hi - np.array([lo[0], lo[1], min(lo[2], 0.0)]), 1e-6)
    ax.set_box_aspect(tuple(span / span.max()), zoom=0.9)
    ax.view_init(elev=22, azim=-60)
    ax.set_xlabel("east (m)", fontsize=8)
    ax.set_ylabel("north (m)", fontsize=8)
    ax.set_zlabel("up (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("3D view (unit: m)", fontsize=10)


def _draw_profile(ax, view: View) -> None:
    s, xyz = resample_track(view.flown.points_m)
    home_amsl = view.frame.alt_amsl_m
    near_label = f"obstacles within {view.corridor_m:g} m beside the track"
    labels: list = []
    ax._mavplan_labels = labels  # read by build_png_figure's declutter
    for i, solid in enumerate(view.solids):
        style = STYLES[solid.group]
        if view.corridor_m > 0:
            lo, hi = vertical_extent_m(solid.shape, xyz[:, :2], view.corridor_m)
            ok = np.isfinite(lo)
            ax.fill_between(
                s,
                np.where(ok, lo, 0),
                np.where(ok, hi, 0),
                where=ok,
                # Hatched, not shaded: two neighbours' bands overlapping must not look like
                # the dark "under the track" band.
                facecolor="none",
                edgecolor=style.color,
                hatch="////",
                linewidth=0,
                label=near_label if i == 0 else None,
            )
        lo, hi = vertical_extent_m(solid.shape, xyz[:, :2], 0.0)
        ok = np.isfinite(lo)
        ax.fill_between(
            s,
            np.where(ok, lo, 0),
            np.where(ok, hi, 0),
            where=ok,
            color=style.color,
            alpha=0.7,
            linewidth=0,
            label="obstacles under the track" if i == 0 else None,
        )
        shown = np.isfinite(vertical_extent_m(solid.shape, xyz[:, :2], view.corridor_m)[1])
        if shown.any():
            top = vertical_extent_m(solid.shape, xyz[:, :2], view.corridor_m)[1]
            tops = np.where(shown, top, -np.inf)
            highest = np.flatnonzero(tops >= tops.max() - 1e-9)
            k = int(highest[len(highest) // 2])  # the middle of its highest stretch
            labels.append(
                ax.annotate(
                    solid.label,
                    (s[k], top[k]),
                    xytext=(0, 2),
                    textcoords="offset points",
                    ha="center",
                    fontsize=7,
                )
            )
    _draw_fences_profile(ax, view, s, xyz)
    ax.plot(
        s,
        xyz[:, 2],
        label=f"height flown (max {xyz[:, 2].max():.0f} m)",
        **{**_line_kw("flown"), "linewidth": 1.6},
    )
    wp_s = (
        np.interp(
            [np.argmin(np.linalg.norm(xyz - wp.position_m, axis=1)) for wp in view.waypoints],
            np.arange(len(s)),
            s,
        )
        if view.waypoints
        else []
    )
    ax.plot(wp_s, [wp.position_m[2] for wp in view.waypoints], ".", color="black", markersize=5)
    if view.ceiling_m is not None:
        ax.axhline(
            view.ceiling_m,
            color="#d62728",
            linestyle="--",
            linewidth=1.0,
            label=f"ceiling (bounds max z) {view.ceiling_m:g} m",
        )
    if view.home_z_m == 0.0:
        ax.axhline(0.0, color="#8b5a2b", linewidth=1.0, label="home level (ground)")
    else:  # the start is the home, and it is not at the origin's height
        ax.axhline(0.0, color="#8b5a2b", linewidth=1.0, label="the origin's level (z = 0)")
        ax.axhline(view.home_z_m, color="#2ca02c", linestyle=":", label="home (start) level")
    ax.set_xlim(0, max(s[-1], 1e-6))
    top = max(xyz[:, 2].max(), view.ceiling_m or 0.0)
    ax.set_ylim(min(0.0, xyz[:, 2].min()) - 0.03 * top, top * 1.08 + 1)
    ax.set_xlabel("horizontal distance along the track (m)")
    ax.set_ylabel("height above home (m)" if view.home_z_m == 0.0 else "z, above the origin (m)")
    right = ax.secondary_yaxis(
        "right", functions=(lambda z: z + home_amsl, lambda a: a - home_amsl)
    )
    right.set_ylabel("altitude AMSL (m)")
    ax.set_title("altitude profile", fontsize=10)
    ax.grid(True, linewidth=0.3, alpha=0.5)
    # Its entries join the figure's legend below: one inside would hide an obstacle's band.


def _draw_fences_profile(ax, view: View, s: np.ndarray, xyz: np.ndarray) -> None:
    """Exclusion zones along the track: hatched from the ground to the top of the plot where
    the track passes within the corridor of one, darker where it is over one."""
    transform = ax.get_xaxis_transform()  # x in data, y in axes fraction: the whole height
    color = STYLES["fence_exclusion"].color
    first_near = first_over = True
    placed: list[float] = []
    for fence in view.exclusion_zones:
        distance = polygon_distance_m(xyz[:, :2], fence.outline_xy_m)
        near = distance <= view.corridor_m + 1e-9
        if not near.any():
            continue
        if view.corridor_m > 0:
            ax.fill_between(
                s,
                0,
                1,
                where=near,
                transform=transform,
                facecolor="none",
                edgecolor=color,
                hatch=EXCLUSION_HATCH,
                linewidth=0,
                label=f"exclusion zones within {view.corridor_m:g} m" if first_near else None,
            )
            first_near = False
        over = distance <= 1e-9
        if over.any():
            ax.fill_between(
                s,
                0,
                1,
                where=over,
                transform=transform,
                color=color,
                alpha=0.35,
                linewidth=0,
                label="over an exclusion zone" if first_over else None,
            )
            first_over = False
        k = int(np.flatnonzero(near)[near.sum() // 2])
        # Zones passed at the same place: each label a line lower than the last.
        row = sum(abs(s[k] - x) < 0.15 * max(s[-1], 1e-9) for x in placed)
        placed.append(s[k])
        ax.annotate(
            fence.label,
            (s[k], 0.97 - 0.07 * row),
            xycoords=transform,
            ha="center",
            va="top",
            fontsize=7,
            color=color,
            fontweight="bold",
        )


#: Characters of a line of notes under the title that fit the figure's width.
NOTES_LINE_CHARS = 180


def notes_text(notes: tuple[str, ...], newline: str) -> str:
    """The notes joined with "; ", broken into lines that fit the figure's width.

    >>> notes_text(("a" * 100, "b" * 100), "|") == "a" * 100 + ";|" + "b" * 100
    True
    """
    import textwrap

    lines = textwrap.wrap("; ".join(notes), NOTES_LINE_CHARS, break_on_hyphens=False)
    return newline.join(lines)


def figure_png(view: View) -> bytes:
    """The PNG of a view: top view and 3D view side by side, the altitude profile below."""
    fig = build_png_figure(view)
    stream = io.BytesIO()
    # PNG text chunks (the PNG specification's Title and Description keywords), so a tool
    # that reads them (exiftool, an image viewer, a pipeline) finds the mission and its
    # figures without reading the picture.
    metadata = {"Software": "mavplan", "Title": view.title, "Description": view.subtitle}
    fig.savefig(stream, format="png", dpi=DPI, metadata=metadata)
    return stream.getvalue()


def build_png_figure(view: View):
    """The matplotlib Figure of :func:`figure_png` (axes: top view, 3D view, profile)."""
    from mavplan.extras import require

    matplotlib = require("matplotlib", extra="plot", feature="a PNG picture (--formats png)")

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    # A Figure without pyplot: no global state, nothing left open between calls.
    fig = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI, layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=[3, 1.6], width_ratios=[1, 1.15])
    top = fig.add_subplot(grid[0, 0])
    three_d = fig.add_subplot(grid[0, 1], projection="3d")
    profile = fig.add_subplot(grid[1, :])
    _draw_top(top, view)
    _draw_3d(three_d, view)
    _draw_profile(profile, view)
    handles, labels = top.get_legend_handles_labels()
    more_handles, more_labels = profile.get_legend_handles_labels()
    fig.legend(
        handles + more_handles,
        labels + more_labels,
        loc="outside lower center",
        ncol=6,
        fontsize=8,
        frameon=False,
    )
    title = f"{view.title}: {view.subtitle}"
    if view.notes:
        title += "\n" + notes_text(view.notes, "\n")
    fig.suptitle(title, fontsize=11)
    declutter(fig, [*getattr(top, "_mavplan_labels", []), *getattr(profile, "_mavplan_labels", [])])
    return fig
