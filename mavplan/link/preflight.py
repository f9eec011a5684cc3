"""The checks before an upload: the mission is for this vehicle (frame, autopilot), the vehicle
is not flying one, and its home is where the mission was planned."""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import named_dialect
from mavplan.errors import InputError, MissionRejectedError
from mavplan.link.session import _POLL_S, LinkSession
from mavplan.link.timing import Timeouts
from mavplan.link.wire import MissionType
from mavplan.mission.items import HomePosition, Mission
from mavplan.vehicles import FRAME_OF_MAV_TYPE

#: Beyond these a vehicle's home is "not the planned home" (GPS home is good to a few metres
#: horizontally, and GPS altitude wanders by several metres).
HOME_HORIZONTAL_TOLERANCE_M = 10.0
HOME_VERTICAL_TOLERANCE_M = 10.0
#: Beyond this the vehicle is not where the mission was planned at all (another field, another
#: continent: a default SITL home): the upload is refused unless forced. A mission flown from
#: 1 km away starts with an unplanned kilometre-long leg over unchecked ground.
HOME_REFUSE_DISTANCE_M = 1000.0
_HOME_REQUEST_INTERVAL_S = 0.1


def _describe(mav_type: int, autopilot: int) -> str:
    frame = FRAME_OF_MAV_TYPE.get(mav_type)
    dialect = named_dialect(autopilot)
    frame_s = f"{frame.name} (MAV_TYPE {mav_type})" if frame else f"MAV_TYPE {mav_type}"
    ap_s = dialect.name if dialect else f"MAV_AUTOPILOT {autopilot}"
    return f"{frame_s} on {ap_s}"


class PreflightChecks(LinkSession):
    """What is checked on the vehicle before a mission is sent to it."""

    # -- checks before an upload -----------------------------------------------------------
    def check_mission_fits(
        self, mission: Mission, *, force: bool = False, flight_items: bool = True
    ) -> None:
        """Refuse a mission made for another frame/autopilot, or replacing one being flown.

        Args:
            flight_items: its flight items are to be sent (else only its fence or rally
                points: an empty flight mission is no reason to refuse).

        Raises:
            InputError: a flight mission without items (it would clear the vehicle's
                mission), unless ``force``.
            MissionRejectedError: unless ``force``.
        """
        if force:
            return
        if flight_items and not mission.items and mission.mission_type == MissionType.MISSION:
            raise InputError(
                "mission",
                "",
                "the mission has no items: uploading it would clear the vehicle's mission "
                "(force=True, or --force on the command line, clears it)",
            )
        info = self.info
        # A .waypoints file read without --frame/--autopilot says neither (GENERIC): nothing to check.
        frame_differs = mission.vehicle_type not in (mavlink.MAV_TYPE_GENERIC, info.mav_type)
        autopilot_differs = mission.autopilot not in (mavlink.MAV_AUTOPILOT_GENERIC, info.autopilot)
        if frame_differs or autopilot_differs:
            raise MissionRejectedError(
                f"the mission is for a {_describe(mission.vehicle_type, mission.autopilot)} "
                f"but vehicle {info.system_id} reports a {_describe(info.mav_type, info.autopilot)}; "
                f"refusing to upload (force=True, or --force, uploads anyway)",
                check="vehicle_mismatch",
            )
        if info.armed and info.in_mission:
            raise MissionRejectedError(
                f"vehicle {info.system_id} is armed and flying its mission; refusing to replace "
                f"it in flight (force=True, or --force, replaces it anyway)",
                check="in_flight",
            )

    def _home_warnings(
        self, planned: HomePosition, timeouts: Timeouts, *, refuse: bool = False
    ) -> list[str]:
        """Warn when the vehicle's home is not the home the mission was planned from.

        Waypoints are absolute latitudes/longitudes, but the vehicle takes off where it
        stands and home-relative altitudes count from its own home: a vehicle 30 m from the
        planned launch point flies an unplanned first leg, one on higher ground flies every
        relative altitude higher.

        Raises:
            MissionRejectedError: with ``refuse``, the vehicle's home is more than
                :data:`HOME_REFUSE_DISTANCE_M` from the planned home.
        """
        if not planned.known:
            return []
        hp = self._home_position(replace(timeouts, handshake_s=min(timeouts.handshake_s, 0.5)))
        if hp is None:
            return [
                "the vehicle did not report its home position: check that it stands at the "
                f"planned home {planned.lat_deg:.7f}, {planned.lon_deg:.7f}"
            ]
        actual = HomePosition(hp.latitude, hp.longitude, hp.altitude / 1000.0)
        horizontal_m, vertical_m = planned.offset_m(actual)
        if refuse and horizontal_m > HOME_REFUSE_DISTANCE_M:
            raise MissionRejectedError(
                f"the vehicle's home {actual.lat_deg:.7f}, {actual.lon_deg:.7f} is "
                f"{horizontal_m / 1000:.1f} km from the planned home {planned.lat_deg:.7f}, "
                f"{planned.lon_deg:.7f} (more than {HOME_REFUSE_DISTANCE_M:.0f} m): it would "
                "take off there and fly an unplanned leg to the first waypoint; refusing to "
                "upload (force=True, or --force, uploads anyway)",
                check="home_too_far",
            )
        warnings = []
        if horizontal_m > HOME_HORIZONTAL_TOLERANCE_M:
            warnings.append(
                f"the vehicle's home {actual.lat_deg:.7f}, {actual.lon_deg:.7f} is "
                f"{horizontal_m:.0f} m from the planned home {planned.lat_deg:.7f}, "
                f"{planned.lon_deg:.7f}: it will take off there and fly an unplanned leg to "
                "the first waypoint"
            )
        if abs(vertical_m) > HOME_VERTICAL_TOLERANCE_M:
            warnings.append(
                f"the vehicle's home is {vertical_m:+.1f} m AMSL from the planned home: "
                "home-relative altitudes will be flown that much higher or lower"
            )
        return warnings

    def _home_position(self, timeouts: Timeouts):
        """The vehicle's HOME_POSITION, asked for (again every 0.1 s: a request or its answer
        may be lost) until ``timeouts.handshake_s``; None when it never comes."""
        if self.connection.home_position is not None:
            return self.connection.home_position
        request = mavlink.MAVLink_command_long_message(
            self.info.system_id,
            self.info.component_id,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            0,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION,
            0,
            0,
            0,
            0,
            0,
            0,
        )
        deadline = self._clock() + timeouts.handshake_s
        next_request = self._clock()
        while self._clock() < deadline and self.connection.home_position is None:
            if self._clock() >= next_request:
                self.connection.send(request)
                next_request = self._clock() + _HOME_REQUEST_INTERVAL_S
            wait = min(_POLL_S, next_request - self._clock(), deadline - self._clock())
            self.connection.recv(max(0.0, wait))
        return self.connection.home_position
