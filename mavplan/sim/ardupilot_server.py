"""The vehicle side of the mission protocol as ArduPilot's ``MissionItemProtocol`` runs it.

Home at seq 0 (read back as the vehicle's own home), uploads that truncate the mission at
``MISSION_COUNT`` and overwrite it item by item, items asked for with the legacy
``MISSION_REQUEST``, an out-of-sequence item answered with ``MAV_MISSION_INVALID_SEQUENCE``
(the upload stays open), a ``MISSION_COUNT`` mid-upload that restarts it, an upload abandoned
after 8 s without an item with ``MAV_MISSION_OPERATION_CANCELLED``, downloads of any seq
(out of range: ``INVALID_SEQUENCE``), and silence towards items when no upload runs. The
fence alone is received into a buffer and written at the end if ``validate_fence`` passes
(else ``MAV_MISSION_ERROR`` and the old fence stays).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, WireItem
from mavplan.mission.items import MissionItem
from mavplan.sim.protocol import MissionServer, _Upload


class ArduPilotMissionServer(MissionServer):
    """ArduPilot's mission server (see the module docstring)."""

    dialect = ARDUPILOT

    def _upload_timed_out(self, up: _Upload) -> None:
        self._ack(up.partner, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)

    def _count_during_transfer(self, msg, partner, now_s) -> bool:
        up = self._upload
        if up is not None and partner != up.partner:
            self._ack(partner, M.MAV_MISSION_DENIED, msg.mission_type)
            return True
        return False  # from the same GCS: the upload starts again

    def _item_out_of_sequence(self, up: _Upload, item: WireItem, partner, now_s) -> None:
        # MissionItemProtocol::handle_mission_item: any other seq is INVALID_SEQUENCE (and the
        # upload stays open; the vehicle re-requests on its timer).
        self._ack(partner, M.MAV_MISSION_INVALID_SEQUENCE, up.mission_type)

    def _upload_started(self, up: _Upload) -> None:
        if self.dialect.upload_is_atomic(up.mission_type):
            return  # the fence is received into a buffer (MissionItemProtocol_Fence)
        # MissionItemProtocol::truncate: ArduPilot drops the tail beyond the new count now.
        del self._stores[up.mission_type][up.count :]

    def _keep(self, up: _Upload, seq: int, stored: MissionItem) -> None:
        if self.dialect.upload_is_atomic(up.mission_type):
            up.buffer.append(stored)  # written at the end, after validate_fence
            return
        store = self._stores[up.mission_type]
        if seq < len(store):
            store[seq] = stored
        else:
            store.append(stored)

    def _commit_store(self, up: _Upload, truncate_to: int | None) -> None:
        if self.dialect.upload_is_atomic(up.mission_type):
            super()._commit_store(up, truncate_to)
            return
        if truncate_to is not None:
            del self._stores[up.mission_type][truncate_to:]
