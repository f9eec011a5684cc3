"""Vehicle profiles (quad, hexa, octo) and the autopilots a mission can be made for.

What differs between autopilots lives in :mod:`mavplan.dialects`; this module names them.

Numbers are pymavlink's enums: ``MAV_TYPE_QUADROTOR`` 2, ``MAV_TYPE_HEXAROTOR`` 13,
``MAV_TYPE_OCTOROTOR`` 14; ``MAV_AUTOPILOT_PX4`` 12, ``MAV_AUTOPILOT_ARDUPILOTMEGA`` 3.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import DIALECTS, Dialect


@dataclass(frozen=True)
class FrameProfile:
    """What a mission needs to know about a multirotor frame.

    Attributes:
        name: ``quad``, ``hexa`` or ``octo`` (the scenario's ``vehicle.frame``).
        mav_type: the ``MAV_TYPE`` the vehicle reports in its HEARTBEAT.
        cruise_speed_m_s: default horizontal mission speed.
        climb_rate_m_s: default climb rate (reported; autopilots use their own params).
        max_speed_m_s: largest cruise speed accepted for the frame.
    """

    name: str
    mav_type: int
    cruise_speed_m_s: float
    climb_rate_m_s: float
    max_speed_m_s: float


FRAMES: dict[str, FrameProfile] = {
    "quad": FrameProfile("quad", mavlink.MAV_TYPE_QUADROTOR, 10.0, 3.0, 20.0),
    "hexa": FrameProfile("hexa", mavlink.MAV_TYPE_HEXAROTOR, 8.0, 2.5, 18.0),
    "octo": FrameProfile("octo", mavlink.MAV_TYPE_OCTOROTOR, 7.0, 2.0, 16.0),
}

#: The autopilots a scenario or the command line can name (see :mod:`mavplan.dialects`).
AUTOPILOTS: dict[str, Dialect] = DIALECTS

FRAME_OF_MAV_TYPE = {p.mav_type: p for p in FRAMES.values()}


def frame_profile(name: str) -> FrameProfile:
    """The profile of ``quad``, ``hexa`` or ``octo``; ``KeyError`` names the choices."""
    try:
        return FRAMES[name]
    except KeyError:
        raise KeyError(f"unknown frame {name!r}; expected one of {sorted(FRAMES)}") from None

