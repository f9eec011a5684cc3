"""A generic MAVLink vehicle: the mission protocol as https://mavlink.io/en/services/mission.html
writes it, for an autopilot no other dialect knows (``MAV_AUTOPILOT_GENERIC`` and unknown
numbers, e.g. MAVSDK's mission server or a companion computer).

It stores what it is sent, as float32 (the base :class:`~mavplan.dialects.base.Dialect`), keeps
home outside the mission, swaps missions atomically and is not restarted after an abort: we do
not know that starting again is harmless on it. Not offered in scenarios or on the command line
(it is what an unknown vehicle is treated as).
"""

from __future__ import annotations

from mavplan.dialects.base import Dialect, M
from mavplan.dialects.px4 import PX4


class Generic(Dialect):
    name = "generic"
    display_name = "generic"
    mav_autopilot = M.MAV_AUTOPILOT_GENERIC
    # Fence and rally items as QGroundControl and MAVSDK send them (PX4's rules).
    airspace = PX4.airspace

    def after_cancelled_upload(self) -> str:
        # Not known which autopilot it is: what either of the two known ones would hold.
        return "PX4 keeps its previous mission and ArduPilot may hold part of the new one"


GENERIC = Generic()
