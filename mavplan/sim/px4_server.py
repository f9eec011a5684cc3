"""The vehicle side of the mission protocol as PX4's ``MavlinkMissionManager`` runs it.

Atomic uploads (the new mission replaces the old one when the last item is stored), items
asked for with ``MISSION_REQUEST_INT`` (the legacy ``MISSION_REQUEST`` after a float item), an
out-of-sequence item ignored (also the repeated last item: ``handle_mission_item_both``), a
repeated last item after the upload acknowledged again, a ``MISSION_COUNT`` mid-upload answered
with a re-request of item 0 if none came yet (else ``MAV_MISSION_ERROR``), a download that must
request seq n or n - 1 (else ``MAV_MISSION_ERROR``) and is abandoned after 5 s of silence (or
ended by the GCS's ACK of its type; meanwhile a list request of another type is ignored).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from mavplan.dialects import PX4, WireItem
from mavplan.mission.items import MissionItem
from mavplan.sim.protocol import MissionServer, _Upload


class Px4MissionServer(MissionServer):
    """PX4's mission server (see the module docstring)."""

    dialect = PX4
    download_times_out = True
    set_current_when_busy = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._int_mode = True  # PX4 switches to float mode when the GCS speaks MISSION_ITEM

    def _upload_timed_out(self, up: _Upload) -> None:
        self._statustext(M.MAV_SEVERITY_CRITICAL, "Operation timeout")

    def _count_during_transfer(self, msg, partner, now_s) -> bool:
        mission_type = msg.mission_type
        if self._download is not None:
            self._statustext(M.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")
            self._ack(partner, M.MAV_MISSION_ERROR, mission_type)
            return True
        up = self._upload
        if up is None:
            return False
        if partner != up.partner:
            self._ack(partner, M.MAV_MISSION_ERROR, mission_type)
            return True
        up.last_recv_s = now_s
        if up.next_seq == 0:
            # "looks like our MISSION_REQUEST was lost, try again"
            self._request_item(up, 0, now_s, again=True)
        else:
            self._statustext(M.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
            self._ack(partner, M.MAV_MISSION_ERROR, mission_type)
        return True

    def _request_with_int(self) -> bool:
        return self._int_mode

    def _item_arrived(self, item: WireItem) -> None:
        self._int_mode = item.is_int

    def _item_without_upload(self, item: WireItem, partner) -> None:
        last = self._last_upload
        if (
            last is not None
            and last[0] == partner
            and last[1] == item.mission_type
            and item.seq == last[2] - 1
        ):
            # The GCS missed our final ACK and re-sent the last item: PX4 acks again.
            self._ack(partner, M.MAV_MISSION_ACCEPTED, item.mission_type)
        else:
            self._statustext(M.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
            self._ack(partner, M.MAV_MISSION_ERROR, item.mission_type)

    def _item_from_stranger(self, item: WireItem, partner) -> None:
        self._statustext(M.MAV_SEVERITY_CRITICAL, "REJ. MIS ITEM: partner id mismatch")

    def _item_out_of_sequence(self, up: _Upload, item: WireItem, partner, now_s) -> None:
        up.last_recv_s = now_s  # PX4 counts it as traffic, then ignores it

    def _list_during_download(self, partner, mission_type: int) -> bool:
        # handle_mission_request_list: only idle, or sending the same type, starts a download.
        down = self._download
        if down is not None and (partner != down.partner or mission_type != down.mission_type):
            self._statustext(
                M.MAV_SEVERITY_CRITICAL, "Mission download request ignored, already active"
            )
            return True
        return False

    def _list_during_upload(self, partner, mission_type: int) -> None:
        self._statustext(M.MAV_SEVERITY_INFO, "Mission download request ignored, already active")

    def _accept_request(self, msg, partner, now_s) -> bool:
        self._int_mode = msg.get_type() == "MISSION_REQUEST_INT"
        down = self._download
        if down is None:
            return False  # "Silently ignore this as some OSDs have buggy mission protocol implementations"
        if partner != down.partner or msg.mission_type != down.mission_type:
            return False
        down.last_recv_s = now_s
        seq = msg.seq
        if seq == down.next_seq and seq < down.count:
            down.next_seq += 1
        elif seq != down.next_seq - 1:
            self._download = None
            self._statustext(M.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
            self._ack(partner, M.MAV_MISSION_ERROR, msg.mission_type)
            return False
        return True

    def _request_out_of_range(self, partner, mission_type: int) -> None:
        self._ack(partner, M.MAV_MISSION_ERROR, mission_type)
        self._download = None

    def _answer_int_frames(self, as_int: bool) -> bool:
        return as_int

    def _clear_while_busy(self, partner, mission_type: int) -> bool:
        if self._upload is not None or self._download is not None:
            self._statustext(M.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
            return True
        return False

    def _keep(self, up: _Upload, seq: int, stored: MissionItem) -> None:
        up.buffer.append(stored)  # swapped in at the end (update_active_mission)
