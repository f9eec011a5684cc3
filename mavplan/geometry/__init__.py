"""Obstacles, exact point/segment distances, a spatial index and the World (numpy only).

Frame: local ENU metres (x east, y north, z up) at the scenario origin.

>>> world = World(Bounds((0, 0, 0), (100, 100, 50)), [Sphere((50, 50, 20), 10)], clearance_m=5)
>>> world.segment_free((0, 50, 20), (100, 50, 20))
False
>>> world.segment_clearance((0, 50, 40), (100, 50, 40))
10.0
"""

from mavplan.geometry.heightfield import HeightField
from mavplan.geometry.kernels import TOLERANCE_M
from mavplan.geometry.obstacles import Bounds, Box, Cylinder, Obstacle, Prism, Sphere
from mavplan.geometry.pieces import ConvexPiece
from mavplan.geometry.world import World

__all__ = [
    "TOLERANCE_M",
    "Bounds",
    "Box",
    "ConvexPiece",
    "Cylinder",
    "HeightField",
    "Obstacle",
    "Prism",
    "Sphere",
    "World",
]
