"""What a person sees of a mission: a figure (PNG), an offline HTML page, GeoJSON and KML.

Every output is drawn from one :class:`~mavplan.views.scene.View`: generic layers (keep-out
solids, polylines, segment sets, markers, waypoints) in local ENU metres with the geodetic
frame beside them. :func:`~mavplan.views.build.view_of_planned` builds one from a planned
mission (obstacles, both RRT trees, the A* path, the Bezier curve, the flown legs);
:func:`~mavplan.views.build.view_of_mission` from any mission file alone (no obstacles). Both
draw the mission's airspace (``Mission.airspace``: fence zones, rally points), so a .plan
from any ground station shows its fence. A new layer of an existing kind is a new entry in a
View, and every renderer draws it.

The renderers import their heavy libraries (matplotlib, plotly, simplekml) inside the
functions that need them, so importing this package, or ``mavplan plan`` without a figure,
stays fast. See ``docs/design.md`` ("Views").
"""
