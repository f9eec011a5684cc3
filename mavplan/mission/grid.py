"""Latitude/longitude on MAVLink's 1e-7 degree grid (``MISSION_ITEM_INT``'s ``x``/``y``).

Its own module so that the mission model (:mod:`mavplan.mission.items`) and the fence values
(:mod:`mavplan.mission.fence`) share it without importing each other.
"""

from __future__ import annotations


def deg_to_e7(value_deg: float) -> int:
    """Degrees to MAVLink's 1e-7 degree integers, rounded to nearest.

    >>> deg_to_e7(24.1203)
    241203000
    """
    return int(round(value_deg * 1e7))


def e7_to_deg(value_e7: int) -> float:
    """MAVLink's 1e-7 degree integers to degrees.

    >>> e7_to_deg(241203000)
    24.1203
    """
    return value_e7 / 1e7
