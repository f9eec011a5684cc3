"""The core of the vehicle side of the MAVLink mission protocol, shared by every autopilot.

No sockets here: :class:`MissionServer` takes decoded messages (:meth:`MissionServer.handle`),
is ticked with the time (:meth:`MissionServer.tick`) and sends through a callable, so the same
code runs behind any transport. :class:`~mavplan.sim.vehicle.SimVehicle` wires it to a link.
Where autopilots differ the core calls a hook, answered by one class per autopilot
(:mod:`~mavplan.sim.px4_server`, :mod:`~mavplan.sim.ardupilot_server`,
:mod:`~mavplan.sim.generic_server`; the table is :mod:`~mavplan.sim.servers`), and what a
vehicle stores of an item is its dialect's read-back model (:mod:`mavplan.dialects`).

Where the two autopilots differ (both read from their sources):

=============================  ==========================================  ==========================================
                               PX4 (``MavlinkMissionManager``)             ArduPilot (``MissionItemProtocol``)
=============================  ==========================================  ==========================================
home                           not in the mission                          seq 0; read back as the vehicle's own home
upload                         atomic: the old mission stays until the     overwrites as it goes (``truncate`` at the
                               last item is stored                         count, then ``replace``/``append``)
asks for items with            ``MISSION_REQUEST_INT`` (legacy             legacy ``MISSION_REQUEST``
                               ``MISSION_REQUEST`` after a float item)
re-request timeout             250 ms, until 5 s without a message         1 s, until 8 s without an item, then
                                                                           ``MISSION_ACK`` OPERATION_CANCELLED
item out of sequence           ignored (also the repeated last item:       ``MISSION_ACK`` INVALID_SEQUENCE
                               no re-request, ``handle_mission_item_both``)
``MISSION_COUNT`` mid-upload   re-request item 0 if none received yet,     restart the upload
                               else ``MISSION_ACK`` ERROR
download                       must request seq n or n-1, else ERROR       any seq; out of range: INVALID_SEQUENCE
=============================  ==========================================  ==========================================

With ``ProtocolTimings(adaptive=True)`` the re-request timer is adaptive instead (not what
either firmware does): the vehicle measures request -> item round trips and re-requests after
``RTO = SRTT + max(G, 4 * RTTVAR)`` (RFC 6298, Karn's rule, doubled per time-out), clamped
between ``min_rto_s`` and ``request_timeout_s`` (also the time-out before any sample).

Both answer ``MISSION_COUNT`` beyond their capacity with ``MAV_MISSION_NO_SPACE`` and reject
commands they do not fly (PX4: ``MAV_CMD_NAV_SPLINE_WAYPOINT``) with ``MAV_MISSION_UNSUPPORTED``.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import DIALECTS, Dialect, WireItem, f32
from mavplan.mission.items import HomePosition, MissionItem
from mavplan.sim.faults import ScriptedFailure
from mavplan.sim.timings import ProtocolTimings, RequestTimer, default_timings

__all__ = [
    "MissionServer",
    "item_to_wire",
    "ProtocolTimings",
    "RequestTimer",
    "default_timings",
    "DEFAULT_CAPACITY",
]

log = logging.getLogger(__name__)
M = mavlink
S = ScriptedFailure
MISSION, FENCE, RALLY = (
    M.MAV_MISSION_TYPE_MISSION,
    M.MAV_MISSION_TYPE_FENCE,
    M.MAV_MISSION_TYPE_RALLY,
)
MISSION_TYPES = (MISSION, FENCE, RALLY)

#: Items each autopilot holds per mission type unless ``capacity`` says otherwise (its
#: dialect's ``capacity``: PX4's dataman sizes, ArduPilot's of a 16 KiB FRAM board).
DEFAULT_CAPACITY: dict[str, dict[int, int]] = {name: d.capacity for name, d in DIALECTS.items()}


def item_to_wire(
    item: MissionItem, *, int_frames: bool, int_message: bool
) -> dict[str, float | int]:
    """The ``MISSION_ITEM(_INT)`` fields (frame, params, x, y, z, autocontinue) for a stored item.

    Args:
        item: the stored item.
        int_frames: answer with the ``_INT`` frame numbers (PX4 in INT mode); ArduPilot never does.
        int_message: fill x/y for ``MISSION_ITEM_INT`` (1e-7 deg) rather than ``MISSION_ITEM`` (deg).
    """
    frame = item.link_frame if int_frames else item.frame
    if int_message:
        x: float | int = item.lat_e7
        y: float | int = item.lon_e7
    elif item.is_global:
        x, y = f32(item.lat_e7 * 1e-7), f32(item.lon_e7 * 1e-7)
    else:
        x, y = float(item.lat_e7), float(item.lon_e7)
    return {
        "frame": frame,
        "param1": item.params[0],
        "param2": item.params[1],
        "param3": item.params[2],
        "param4": item.params[3],
        "x": x,
        "y": y,
        "z": item.alt_m,
        "autocontinue": int(item.autocontinue),
    }


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    started_s: float
    last_recv_s: float
    last_request_s: float
    next_seq: int = 0
    request_repeated: bool = False  # the pending request went out more than once (Karn)
    current_seq: int = -1  # the item flagged current, if any
    buffer: list[MissionItem] = field(default_factory=list)


@dataclass
class _Download:
    mission_type: int
    count: int
    partner: tuple[int, int]
    last_recv_s: float
    next_seq: int = 0  # PX4's _transfer_seq: the request it expects next


class MissionServer:
    """One vehicle's mission, fence and rally stores and its side of the transfer protocol:
    the core both autopilots share. Where they differ, the core calls a hook that
    :class:`~mavplan.sim.px4_server.Px4MissionServer` and
    :class:`~mavplan.sim.ardupilot_server.ArduPilotMissionServer` answer; what the vehicle
    stores of an item is its dialect's read-back model (:meth:`mavplan.dialects.Dialect.store`).
    Build one with :func:`mavplan.sim.servers.mission_server`.

    Args:
        encoder: a pymavlink v2 ``MAVLink`` instance used only to build messages (``*_encode``).
        send: called with each message to send (the vehicle packs, faults and writes it).
        system_id: this vehicle's MAVLink system id (messages for other systems are ignored).
        component_id: its component id.
        home: the vehicle's home position (ArduPilot's seq 0 on read-back).
        capacity: items per mission type; missing types use the dialect's capacity.
        timings: re-request and transfer timeouts (default: the dialect's).
        script: a scripted failure, or None.
        error_ack: the ``MAV_MISSION_RESULT`` the scripted error ACKs carry.
        on_upload: called with (mission type, items stored) after each completed upload.
        mission_types: the mission types it keeps (default all three); uploads, downloads
            and ``MISSION_CLEAR_ALL`` of the others are refused with
            ``MAV_MISSION_UNSUPPORTED`` (a vehicle without fence or rally support); a clear
            of ``MAV_MISSION_TYPE_ALL`` clears the kept ones.
        ignore_unsupported_types: do not answer at all the messages of the mission types it
            does not keep (no ``MAV_MISSION_UNSUPPORTED``): an old mission-only vehicle,
            whose firmware predates the fence and rally mission types, stays silent.
    """

    #: The autopilot this server behaves as (set by each subclass).
    dialect: Dialect

    def __init__(
        self,
        encoder,
        send: Callable[[object], None],
        *,
        system_id: int,
        component_id: int,
        home: HomePosition,
        capacity: dict[int, int] | None = None,
        timings: ProtocolTimings | None = None,
        script: ScriptedFailure | None = None,
        error_ack: int = M.MAV_MISSION_ERROR,
        on_upload: Callable[[int, int], None] | None = None,
        mission_types: tuple[int, ...] = MISSION_TYPES,
        ignore_unsupported_types: bool = False,
    ):
        self.autopilot = self.dialect.name
        self._mav = encoder
        self._send = send
        self.system_id = system_id
        self.component_id = component_id
        self.home = home
        self.capacity = {**self.dialect.capacity, **(capacity or {})}
        self.timings = timings or default_timings(self.dialect)
        #: The adaptive re-request timer (used when ``timings.adaptive``); kept across uploads.
        self.request_timer = RequestTimer(min_rto_s=self.timings.min_rto_s)
        self.script = script
        self.error_ack = error_ack
        self.on_upload = on_upload
        self.mission_types = tuple(mission_types)
        self.ignore_unsupported_types = ignore_unsupported_types
        self.lock = threading.RLock()
        # What each store holds, in link sequence order. ArduPilot's mission keeps a slot at
        # seq 0 (whatever was uploaded there); reads replace it with the vehicle's home.
        self._stores: dict[int, list[MissionItem]] = {
            t: self._empty_store(t) for t in MISSION_TYPES
        }
        self.current_seq = 0
        self._upload: _Upload | None = None
        self._download: _Download | None = None
        self._last_upload: tuple[tuple[int, int], int, int] | None = None  # partner, type, count
        # QGC-style "first" failures: armed flags, re-armed after each pass.
        self._first_armed: dict[ScriptedFailure, bool] = {
            S.READ_LIST_FIRST_NO_RESPONSE: True,
            S.READ_REQUEST_1_FIRST_NO_RESPONSE: True,
            S.WRITE_COUNT_FIRST_NO_RESPONSE: True,
            S.WRITE_REQUEST_1_FIRST_NO_RESPONSE: True,
        }
        self.completed_uploads = 0

    # -- hooks: where the autopilots differ (the defaults are the protocol as written) -------

    #: The vehicle abandons a download after ``transfer_timeout_s`` of silence.
    download_times_out = False
    #: ``MISSION_SET_CURRENT`` is refused while a transfer runs.
    set_current_when_busy = True

    def _empty_store(self, mission_type: int) -> list[MissionItem]:
        """What a cleared store holds (ArduPilot keeps a home slot at seq 0)."""
        if self.dialect.home_in_mission and mission_type == MISSION:
            return [self.home.as_item()]
        return []

    def _upload_timed_out(self, up: _Upload) -> None:
        """The GCS went silent for ``transfer_timeout_s`` during an upload."""

    def _count_during_transfer(self, msg, partner, now_s) -> bool:
        """A ``MISSION_COUNT`` while a transfer runs; True when it was dealt with."""
        return False

    def _upload_started(self, up: _Upload) -> None:
        """The upload was accepted (capacity checked) and item 0 is about to be asked for."""

    def _request_with_int(self) -> bool:
        """Ask with ``MISSION_REQUEST_INT`` (else the legacy ``MISSION_REQUEST``)."""
        return self.dialect.requests_with_int

    def _item_arrived(self, item: WireItem) -> None:
        """Any ``MISSION_ITEM(_INT)`` arrived for us (before any check)."""

    def _item_without_upload(self, item: WireItem, partner) -> None:
        """An item came while no upload runs."""

    def _item_from_stranger(self, item: WireItem, partner) -> None:
        """An item from another GCS than the upload's partner."""
        self._ack(partner, M.MAV_MISSION_DENIED, item.mission_type)

    def _item_out_of_sequence(self, up: _Upload, item: WireItem, partner, now_s) -> None:
        """An item whose seq is not the one asked for: a repeat of one already stored is
        ignored (the GCS re-sent it; our request for the next one is on its way), one ahead
        of sequence is refused with ``INVALID_SEQUENCE``."""
        up.last_recv_s = now_s
        if item.seq > up.next_seq:
            self._ack(partner, M.MAV_MISSION_INVALID_SEQUENCE, up.mission_type)

    def _keep(self, up: _Upload, seq: int, stored: MissionItem) -> None:
        """Keep an accepted item (in the upload's buffer, or straight into the store)."""
        up.buffer.append(stored)

    def _commit_store(self, up: _Upload, truncate_to: int | None) -> None:
        """The upload ended (``truncate_to``: accepted early, keeping that many items)."""
        items = up.buffer if truncate_to is None else up.buffer[:truncate_to]
        self._stores[up.mission_type] = list(items)
        if up.mission_type == MISSION:
            self.current_seq = max(up.current_seq, 0)

    def _list_during_download(self, partner, mission_type: int) -> bool:
        """A ``MISSION_REQUEST_LIST`` while a download runs; True when it was ignored (else
        the download starts again)."""
        return False

    def _list_during_upload(self, partner, mission_type: int) -> None:
        """A ``MISSION_REQUEST_LIST`` while an upload runs."""
        self._ack(partner, M.MAV_MISSION_DENIED, mission_type)

    def _accept_request(self, msg, partner, now_s) -> bool:
        """Whether to answer a ``MISSION_REQUEST(_INT)`` (False: ignored or refused here)."""
        if self._upload is not None:
            self._ack(partner, M.MAV_MISSION_DENIED, msg.mission_type)
            return False
        return True

    def _request_out_of_range(self, partner, mission_type: int) -> None:
        """A request for a seq beyond the count."""
        self._ack(partner, M.MAV_MISSION_INVALID_SEQUENCE, mission_type)

    def _answer_int_frames(self, as_int: bool) -> bool:
        """Answer with the ``_INT`` frame numbers."""
        return False

    def _clear_while_busy(self, partner, mission_type: int) -> bool:
        """``MISSION_CLEAR_ALL`` during a transfer; True when it was refused."""
        if self._upload is not None:
            self._ack(partner, M.MAV_MISSION_ERROR, mission_type)
            return True
        return False

    # -- public reads -------------------------------------------------------------------------

    def items(self, mission_type: int = MISSION) -> list[MissionItem]:
        """What the vehicle holds, as a download would return it (ArduPilot: home at seq 0)."""
        with self.lock:
            return [self._read_item(mission_type, seq) for seq in range(self._count(mission_type))]

    @property
    def busy(self) -> bool:
        """Whether a transfer is in progress."""
        with self.lock:
            return self._upload is not None or self._download is not None

    # -- helpers ------------------------------------------------------------------------------

    def _count(self, mission_type: int) -> int:
        return len(self._stores.get(mission_type, []))

    def _home_slot(self, mission_type: int, seq: int) -> bool:
        return self.dialect.home_in_mission and mission_type == MISSION and seq == 0

    def _read_item(self, mission_type: int, seq: int) -> MissionItem:
        if self._home_slot(mission_type, seq):
            home = self.home
            return MissionItem(*self.dialect.home_item(home.lat_e7, home.lon_e7, home.alt_amsl_m))
        return self._stores[mission_type][seq]

    def _for_us(self, msg) -> bool:
        target_system = getattr(msg, "target_system", 0)
        target_component = getattr(msg, "target_component", 0)
        return target_system in (0, self.system_id) and target_component in (
            0,
            self.component_id,
            M.MAV_COMP_ID_MISSIONPLANNER,
        )

    def _ack(self, partner: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(self._mav.mission_ack_encode(partner[0], partner[1], result, mission_type))

    def _statustext(self, severity: int, text: str) -> None:
        self._send(self._mav.statustext_encode(severity, text.encode("ascii")[:50]))

    def _first_time(self, failure: ScriptedFailure) -> bool:
        """QGC's alternating "first" failures: True (fail) then False (pass, and re-arm)."""
        if self._first_armed[failure]:
            self._first_armed[failure] = False
            return True
        self._first_armed[failure] = True
        return False

    # -- entry points -------------------------------------------------------------------------

    def handle(self, msg, now_s: float) -> None:
        """Process one message from the GCS at time ``now_s`` (seconds, monotonic)."""
        kind = msg.get_type()
        handler = self._HANDLERS.get(kind)
        if handler is None or not self._for_us(msg):
            return
        mission_type = getattr(msg, "mission_type", MISSION)
        if (
            self.ignore_unsupported_types
            and mission_type not in self.mission_types
            and mission_type != M.MAV_MISSION_TYPE_ALL
        ):
            return  # an old vehicle that knows no such mission type: no answer at all
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        with self.lock:
            handler(self, msg, partner, now_s)

    def _request_wait_s(self) -> float:
        if self.timings.adaptive:
            return self.request_timer.rto_s(self.timings.request_timeout_s)
        return self.timings.request_timeout_s

    def next_timer_s(self) -> float | None:
        """When :meth:`tick` next has something to do (monotonic seconds), or None."""
        with self.lock:
            times = []
            up = self._upload
            if up is not None:
                times.append(up.last_request_s + self._request_wait_s())
                times.append(up.last_recv_s + self.timings.transfer_timeout_s)
            if self._download is not None and self.download_times_out:
                times.append(self._download.last_recv_s + self.timings.transfer_timeout_s)
            return min(times) if times else None

    def tick(self, now_s: float) -> None:
        """Run the vehicle's timers: re-request a missing item, abandon a silent transfer."""
        with self.lock:
            up = self._upload
            if up is not None:
                if now_s - up.last_recv_s > self.timings.transfer_timeout_s:
                    self._upload = None
                    self._upload_timed_out(up)
                elif now_s - up.last_request_s > self._request_wait_s():
                    if self.timings.adaptive:
                        self.request_timer.back_off()
                    self._request_item(up, up.next_seq, now_s, again=True)
            down = self._download
            if (
                down is not None
                and self.download_times_out
                and now_s - down.last_recv_s > self.timings.transfer_timeout_s
            ):
                self._download = None

    # -- upload (GCS -> vehicle) ----------------------------------------------------------------

    def _on_count(self, msg, partner, now_s) -> None:
        mission_type = msg.mission_type
        count = msg.count
        if mission_type not in self.mission_types:
            self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if self._count_during_transfer(msg, partner, now_s):
            return
        if count > self.capacity[mission_type]:
            self._upload = None
            self._statustext(
                M.MAV_SEVERITY_WARNING, f"Only {self.capacity[mission_type]} items are supported"
            )
            self._ack(partner, M.MAV_MISSION_NO_SPACE, mission_type)
            return
        if count == 0:
            self._upload = None
            self._clear(mission_type)
            self._ack(partner, M.MAV_MISSION_ACCEPTED, mission_type)
            return
        if self.script is S.WRITE_COUNT_NO_RESPONSE:
            return
        if self.script is S.WRITE_COUNT_FIRST_NO_RESPONSE and self._first_time(self.script):
            return
        self._first_armed[S.WRITE_REQUEST_1_FIRST_NO_RESPONSE] = True
        self._upload = _Upload(
            mission_type=mission_type,
            count=count,
            partner=partner,
            started_s=now_s,
            last_recv_s=now_s,
            last_request_s=now_s,
        )
        self._upload_started(self._upload)
        self._request_item(self._upload, 0, now_s)

    def _request_item(self, up: _Upload, seq: int, now_s: float, *, again: bool = False) -> None:
        """Ask for item ``seq`` (or misbehave as the script says); ``again``: a repeat."""
        up.last_request_s = now_s
        up.request_repeated = again
        script = self.script
        if script is S.WRITE_REQUEST_1_NO_RESPONSE and seq == 1:
            return
        if script is S.WRITE_REQUEST_1_FIRST_NO_RESPONSE and seq == 1 and self._first_armed[script]:
            self._first_armed[script] = False
            return
        wire_seq = seq
        if (script is S.WRITE_REQUEST_0_WRONG_SEQUENCE and seq == 0) or (
            script is S.WRITE_REQUEST_1_WRONG_SEQUENCE and seq == 1
        ):
            wire_seq = seq + 1
        if (script is S.WRITE_REQUEST_0_ERROR_ACK and seq == 0) or (
            script is S.WRITE_REQUEST_1_ERROR_ACK and seq == 1
        ):
            self._upload = None
            self._ack(up.partner, self.error_ack, up.mission_type)
            return
        encode = (
            self._mav.mission_request_int_encode
            if self._request_with_int()
            else self._mav.mission_request_encode
        )
        self._send(encode(up.partner[0], up.partner[1], wire_seq, up.mission_type))

    def _on_item(self, msg, partner, now_s) -> None:
        item = WireItem.from_message(msg)
        self._item_arrived(item)
        up = self._upload
        if up is None:
            self._item_without_upload(item, partner)
            return
        if partner != up.partner:
            self._item_from_stranger(item, partner)
            return
        if item.mission_type != up.mission_type:
            self._ack(partner, M.MAV_MISSION_ERROR, item.mission_type)
            return
        if item.seq != up.next_seq:
            self._item_out_of_sequence(up, item, partner, now_s)
            return
        if self.timings.adaptive:
            if up.request_repeated:
                self.request_timer.repeated_request_done()
            else:
                self.request_timer.observe(now_s - up.last_request_s)
        up.last_recv_s = now_s
        result, stored = self.dialect.store(item)
        if result != M.MAV_MISSION_ACCEPTED or stored is None:
            self._upload = None
            self._statustext(
                M.MAV_SEVERITY_CRITICAL, f"Mission item {item.seq} rejected: cmd {item.command}"
            )
            self._ack(partner, result, up.mission_type)
            return
        self._keep(up, item.seq, MissionItem(*stored))
        if item.current:
            up.current_seq = item.seq
        up.next_seq += 1
        if up.next_seq >= up.count:
            self._finish_upload(up, partner)
            return
        if self.script is S.WRITE_FINAL_ACK_MISSING_REQUESTS and up.next_seq == 3:
            # QGC's FailWriteFinalAckMissingRequests: accepted too early. The vehicle now
            # holds only the first three items.
            self._commit(up, truncate_to=up.next_seq)
            self._ack(partner, M.MAV_MISSION_ACCEPTED, up.mission_type)
            return
        self._request_item(up, up.next_seq, now_s)

    def _commit(self, up: _Upload, *, truncate_to: int | None = None) -> None:
        self._upload = None
        self._commit_store(up, truncate_to)
        self._last_upload = (up.partner, up.mission_type, up.count)
        self.completed_uploads += 1
        if self.on_upload is not None:
            self.on_upload(up.mission_type, self._count(up.mission_type))

    def _finish_upload(self, up: _Upload, partner) -> None:
        problem = self.dialect.validate_fence(up.buffer) if up.mission_type == FENCE else None
        if problem is not None:
            # ArduPilot's write_fence: the whole fence is refused, the old one stays.
            self._upload = None
            self._statustext(M.MAV_SEVERITY_WARNING, problem)
            self._ack(partner, M.MAV_MISSION_ERROR, up.mission_type)
            return
        if self.script is S.WRITE_FINAL_ACK_ERROR:
            # The vehicle failed to commit: PX4 keeps its old mission; ArduPilot has already
            # overwritten its store item by item.
            self._upload = None
            self._ack(partner, M.MAV_MISSION_ERROR, up.mission_type)
            return
        self._commit(up)
        if self.script is S.WRITE_FINAL_ACK_NO_RESPONSE:
            return
        self._ack(partner, M.MAV_MISSION_ACCEPTED, up.mission_type)

    # -- download (vehicle -> GCS) --------------------------------------------------------------

    def _on_request_list(self, msg, partner, now_s) -> None:
        mission_type = msg.mission_type
        if mission_type not in self.mission_types:
            self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        self._first_armed[S.READ_REQUEST_1_FIRST_NO_RESPONSE] = True
        if self.script is S.READ_LIST_NO_RESPONSE:
            return
        if self.script is S.READ_LIST_FIRST_NO_RESPONSE and self._first_time(self.script):
            return
        if self.script is S.READ_LIST_ERROR_ACK:
            self._ack(partner, self.error_ack, mission_type)
            return
        if self._upload is not None:
            self._list_during_upload(partner, mission_type)
            return
        if self._download is not None and self._list_during_download(partner, mission_type):
            return
        count = self._count(mission_type)
        # An empty list is answered with MISSION_COUNT(0) and nothing begins (PX4 stays idle:
        # "WPM: mission is empty"), so no final ACK is awaited.
        self._download = _Download(mission_type, count, partner, now_s) if count else None
        self._send(self._mav.mission_count_encode(partner[0], partner[1], count, mission_type))

    def _on_request(self, msg, partner, now_s) -> None:
        as_int = msg.get_type() == "MISSION_REQUEST_INT"
        mission_type = msg.mission_type
        seq = msg.seq
        if not self._accept_request(msg, partner, now_s):
            return
        script = self.script
        if (script is S.READ_REQUEST_0_NO_RESPONSE and seq == 0) or (
            script is S.READ_REQUEST_1_NO_RESPONSE and seq == 1
        ):
            return
        if script is S.READ_REQUEST_1_FIRST_NO_RESPONSE and seq == 1 and self._first_armed[script]:
            self._first_armed[script] = False
            return
        if (script is S.READ_REQUEST_0_WRONG_SEQUENCE and seq == 0) or (
            script is S.READ_REQUEST_1_WRONG_SEQUENCE and seq == 1
        ):
            seq += 1
        if (script is S.READ_REQUEST_0_ERROR_ACK and seq == 0) or (
            script is S.READ_REQUEST_1_ERROR_ACK and seq == 1
        ):
            self._ack(partner, self.error_ack, mission_type)
            return
        count = self._count(mission_type)
        if seq >= count:
            if script in (S.READ_REQUEST_0_WRONG_SEQUENCE, S.READ_REQUEST_1_WRONG_SEQUENCE):
                item = MissionItem(command=0, frame=M.MAV_FRAME_GLOBAL)  # QGC sends a blank item
            else:
                self._request_out_of_range(partner, mission_type)
                return
        else:
            item = self._read_item(mission_type, seq)
        fields = item_to_wire(item, int_frames=self._answer_int_frames(as_int), int_message=as_int)
        # A home slot (ArduPilot's seq 0) is never flagged as the current item.
        current = int(
            mission_type == MISSION
            and seq == self.current_seq
            and not self._home_slot(MISSION, seq)
        )
        encode = self._mav.mission_item_int_encode if as_int else self._mav.mission_item_encode
        self._send(
            encode(
                partner[0],
                partner[1],
                seq,
                fields["frame"],
                item.command,
                current,
                fields["autocontinue"],
                fields["param1"],
                fields["param2"],
                fields["param3"],
                fields["param4"],
                fields["x"],
                fields["y"],
                fields["z"],
                mission_type,
            )
        )

    def _on_ack(self, msg, partner, now_s) -> None:
        down = self._download
        if down is not None and partner == down.partner and msg.mission_type == down.mission_type:
            self._download = None

    # -- clear / set current ----------------------------------------------------------------------

    def _clear(self, mission_type: int) -> None:
        types = self.mission_types if mission_type == M.MAV_MISSION_TYPE_ALL else (mission_type,)
        for t in types:
            self._stores[t] = self._empty_store(t)
            if t == MISSION:
                self.current_seq = 0

    def _on_clear_all(self, msg, partner, now_s) -> None:
        mission_type = msg.mission_type
        # A type it does not keep is refused like its uploads and downloads: an ACCEPTED
        # would tell the ground station that a fence it never had is now cleared.
        if mission_type not in (*self.mission_types, M.MAV_MISSION_TYPE_ALL):
            self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if self._clear_while_busy(partner, mission_type):
            return
        self._clear(mission_type)
        self._ack(partner, M.MAV_MISSION_ACCEPTED, mission_type)

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current mission item; False when it is not in the mission."""
        with self.lock:
            if 0 <= seq < self._count(MISSION) and (self.set_current_when_busy or not self.busy):
                self.current_seq = seq
                return True
            return False

    def _on_set_current(self, msg, partner, now_s) -> None:
        if not self.set_current(msg.seq):
            self._statustext(M.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")
        self._send(self.mission_current_message())

    def mission_current_message(self, *, flying: bool = False):
        """A ``MISSION_CURRENT`` for the mission as it stands."""
        with self.lock:
            count = self._count(MISSION)
            flight_items = count - (1 if self.dialect.home_in_mission else 0)
            if flight_items <= 0:
                state = M.MISSION_STATE_NO_MISSION
            elif flying:
                state = M.MISSION_STATE_ACTIVE
            else:
                state = M.MISSION_STATE_NOT_STARTED
            total = count if count > 0 else 0xFFFF
            return self._mav.mission_current_encode(self.current_seq, total, state, int(flying))

    _HANDLERS: dict[str, Callable] = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_ACK": _on_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current,
    }
