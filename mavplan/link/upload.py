"""Upload: ``MISSION_COUNT`` -> (``MISSION_REQUEST_INT`` | legacy ``MISSION_REQUEST``) ->
``MISSION_ITEM_INT`` ... -> ``MISSION_ACK`` from the vehicle.

The *vehicle* re-requests lost items; when its next request does not come within the RTO we
re-send the item we last sent (it recovers a lost item at once; PX4 ignores an item whose seq is
not the one it expects, and answers a repeated last item after the upload with its ACK again, so
the re-send is harmless) or the COUNT. What a failed upload leaves on the vehicle is its
dialect's answer: an atomic one (PX4) keeps its old mission, ArduPilot a mix of old and new.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from mavplan.link.machine import Outcome, Step, Transfer, VehicleHolds
from mavplan.link.timing import Progress
from mavplan.link.wire import item_to_message, result_name, validate_items
from mavplan.mission.items import MissionItem

log = logging.getLogger(__name__)


class UploadTransfer(Transfer):
    """Upload items: COUNT, answer each request with MISSION_ITEM_INT, end on the vehicle's ACK.

    Args:
        items: the link items (``Mission.link_items()``), seq = index. Validated on creation.
        target_system, target_component: the vehicle (HEARTBEAT's sysid/compid).
        send: called with each message to transmit.
        now: monotonic clock in seconds.
        mission_type: ``MissionType``.
        timeouts: see :class:`Timeouts`.
        autopilot: ``MAV_AUTOPILOT`` of the vehicle, or its dialect (ArduPilot tolerates
            INVALID_SEQUENCE; what a failed upload leaves behind differs).
        progress: called with (items answered, total) whenever a new item goes out.
        stale_download_type: the ``MAV_MISSION_TYPE`` of our own download that ended just
            before (its final ACK may have been lost, leaving PX4 busy): the ACK re-sent
            on a busy answer carries this type, as PX4 only takes an ACK of the type it
            is sending. None: this upload's type.

    Raises:
        InputError: the items fail :func:`validate_items`.
    """

    operation = "upload"

    #: Time-outs in a row without any answer, after every item went out, before the upload
    #: ends as "no final ACK" (the client then reads the mission back to find out).
    FINAL_ACK_PROBES = 8
    #: Time-outs in a row without a request after a PX4 MAV_MISSION_ERROR mid-upload before
    #: the error is taken as an abort (PX4 also answers a late duplicate MISSION_COUNT so).
    ERROR_PROBES = 3

    def __init__(
        self,
        items: Sequence[MissionItem],
        *,
        progress: Progress | None = None,
        stale_download_type: int | None = None,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self._stale_type = self.mission_type if stale_download_type is None else stale_download_type
        validate_items(items, self.mission_type)
        self.items = tuple(items)
        self._messages: list[mavlink.MAVLink_mission_item_int_message | None] = [None] * len(
            self.items
        )
        self._progress = progress
        self._highest_sent = -1  # highest seq answered so far
        self._last_seq = -1  # seq of the last item sent (for the re-send on time-out)
        self._last_request = -1  # seq of the vehicle's latest request we answered
        self._requests_seen = False
        self._busy_retries = 0  # COUNTs re-sent after a "busy" MAV_MISSION_ERROR
        self._silent_timeouts = 0  # time-outs in a row with no message from the vehicle
        self._ahead_requests = 0  # requests beyond the items sent so far (ignored)
        self._ahead_seq = -1  # the latest such request's seq
        self._pending_error: int | None = None  # a PX4 MAV_MISSION_ERROR not yet fatal
        self._last_item_sent_s = math.nan  # when the last item (seq count - 1) first went out

    @property
    def count(self) -> int:
        return len(self.items)

    @property
    def all_sent(self) -> bool:
        """Every item went out at least once."""
        return self.count > 0 and self._highest_sent + 1 == self.count

    def _begin(self) -> None:
        self.step = Step.SEND_COUNT
        self._send_count()
        self._sent_first()
        self._arm(self.timeouts.handshake_s, reset_retries=True)
        if self._progress:
            self._progress(0, self.count)

    def _send_count(self) -> None:
        self._send_msg(
            mavlink.MAVLink_mission_count_message(
                self.addr.target_system, self.addr.target_component, self.count, self.mission_type
            )
        )

    def _send_item(self, seq: int) -> None:
        msg = self._messages[seq]
        if msg is None:  # built once: a re-send repeats the same message object
            msg = self._messages[seq] = item_to_message(
                self.items[seq],
                seq,
                target_system=self.addr.target_system,
                target_component=self.addr.target_component,
                mission_type=self.mission_type,
                current=(seq == 0),
                frame=self.dialect.link_frame(self.items[seq], self.mission_type),
            )
        self._send_msg(msg)
        self._last_seq = seq

    def _on_message(self, msg) -> None:
        mtype = msg.get_type()
        if mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if self._type_matches(msg):
                self._on_request(msg.seq)
        elif mtype == "MISSION_ACK" and self._type_matches(msg):
            self._on_ack(msg.type)

    def _on_request(self, seq: int) -> None:
        if seq >= self.count:
            log.debug("upload: ignoring request for seq %d of %d", seq, self.count)
            return
        if seq > self._highest_sent + 1:
            # Ahead of what we sent: the vehicle skipped an item (a faulty or confused
            # vehicle). MAVSDK ignores it ("sequence incorrect"); answering would let a vehicle
            # that keeps asking for the wrong item hold the upload open for ever. Our time-out
            # re-sends the item it should have asked for; the patience is not renewed.
            self._ahead_requests += 1
            self._ahead_seq = seq
            self._requests_seen = True  # it got our COUNT (ArduPilot truncated its mission)
            self._retries_done += 1
            log.debug("upload: ignoring request for seq %d ahead of %d", seq, self._highest_sent)
            return
        self.step = Step.SEND_ITEMS
        self._requests_seen = True
        self._silent_timeouts = 0
        self._pending_error = None  # the vehicle is still in the upload
        new_item = seq > self._highest_sent
        # The vehicle asks for the next item once it stored the one before: progress, and
        # the patience starts again. A repeated or backward request (our item was lost, a
        # late duplicate, ArduPilot restarting after a late MISSION_COUNT) is answered but
        # counts as a retry and does not renew the patience: a vehicle stuck on one item
        # ends the upload after (retries + 1) fixed time-outs, as one that went silent.
        advanced = seq > self._last_request
        self._last_request = seq
        if new_item:
            if (
                self._probe_s is not None
                and self._now() - self._probe_s >= self.dialect.timers.request_timeout_s
            ):
                # As long as the vehicle's own re-request timer: this request may be its
                # repeat of one that was lost (ArduPilot's comes 1 s later), which times the
                # vehicle's timer, not the link. No sample (as Karn's rule for our re-sends):
                # one such sample made the next read-back wait its RTO ceilings.
                self._sent_again()
            self._replied()  # the answer to our COUNT or to the previous item
        else:
            self._resends += 1
            self._retries_done += 1
            self._sent_again()
        self._send_item(seq)
        if new_item:
            self._sent_first()
            if seq == self.count - 1:
                self._last_item_sent_s = self._now()
        self._highest_sent = max(self._highest_sent, seq)
        self._arm(self.timeouts.handshake_s, reset_retries=advanced)
        if new_item and self._progress:
            self._progress(self._highest_sent + 1, self.count)

    def _on_ack(self, result: int) -> None:
        done = self._highest_sent + 1
        if result == mavlink.MAV_MISSION_ACCEPTED:
            if done == self.count:
                self._replied()
                self._finish(
                    Outcome.SUCCESS,
                    f"uploaded {self.count} items",
                    VehicleHolds.NEW,
                    ack=result,
                    done=done,
                    total=self.count,
                )
            else:
                # The vehicle says it stored a mission although items are missing: it flies
                # something other than what was sent (the client reads it back to say what).
                self._finish(
                    Outcome.PROTOCOL_ERROR,
                    f"the vehicle accepted the upload after only {done} of {self.count} items "
                    f"(MISSION_ACK accepted before items {done}..{self.count - 1} were "
                    f"requested); it holds a mission other than the one sent",
                    VehicleHolds.UNKNOWN,
                    ack=result,
                    done=done,
                    total=self.count,
                )
            return
        if self._ack_is_nonfatal(result):
            log.debug("upload: ArduPilot %s, waiting for its re-request", result_name(result))
            return
        if (
            result == mavlink.MAV_MISSION_ERROR
            and self.step is Step.SEND_COUNT
            and self.dialect.error_ack_may_be_busy
            and self._busy_retries < self.timeouts.retries
        ):
            # PX4 answers MISSION_COUNT with MAV_MISSION_ERROR while it is busy, e.g. still
            # serving our previous download because its final MISSION_ACK was lost (it waits
            # 5 s for it: MavlinkMissionManager::handle_mission_count). Send that ACK again
            # (PX4 takes it only from its transfer partner and with the mission type it is
            # sending: handle_mission_ack) and retry, up to ``retries`` times (the ACK may
            # be lost too).
            self._busy_retries += 1
            log.debug("upload: MAV_MISSION_ERROR on MISSION_COUNT; ending a stale download")
            self._send_msg(
                mavlink.MAVLink_mission_ack_message(
                    self.addr.target_system,
                    self.addr.target_component,
                    mavlink.MAV_MISSION_ACCEPTED,
                    self._stale_type,
                )
            )
            self._send_count()
            self._resends += 1
            self._sent_again()
            self._arm(self.timeouts.handshake_s, reset_retries=False)
            return
        if (
            result == mavlink.MAV_MISSION_ERROR
            and self.step is Step.SEND_ITEMS
            and self.dialect.error_ack_may_be_busy
            and self._pending_error is None
        ):
            # PX4 answers a late duplicate MISSION_COUNT mid-upload with MAV_MISSION_ERROR
            # ("WPM: REJ. CMD: Busy") and keeps the upload open; an abort sends the same
            # result. Wait: a request proves the upload goes on, a second error or silence
            # (ERROR_PROBES time-outs) makes it an abort.
            self._pending_error = result
            self._silent_timeouts = 0
            return
        holds = self._holds_after_failure(refused=True)
        self._finish(
            Outcome.REJECTED,
            f"the vehicle refused the upload with {result_name(result)} after {done} of "
            f"{self.count} items were sent; it now holds {holds.value}",
            holds,
            ack=result,
            done=done,
            total=self.count,
        )

    def tick(self) -> None:
        if self.done or self.step is Step.NOT_STARTED or self._now() < self._deadline:
            return
        self._silent_timeouts += 1
        if self._pending_error is not None and self._silent_timeouts > self.ERROR_PROBES:
            holds = self._holds_after_failure(refused=True)
            self._finish(
                Outcome.REJECTED,
                f"the vehicle aborted the upload with {result_name(self._pending_error)} after "
                f"{self._highest_sent + 1} of {self.count} items were sent; it now holds "
                f"{holds.value}",
                holds,
                ack=self._pending_error,
            )
            return
        if (
            self.all_sent
            and self._silent_timeouts > self.FINAL_ACK_PROBES
            and self._now() - self._last_item_sent_s >= self.timeouts.item_s
        ):
            # Every item went out and the last one was re-sent FINAL_ACK_PROBES times, each
            # after a (backed-off) RTO, without a word: the vehicle stored the mission and its
            # ACK was lost (ArduPilot does not answer a repeated last item), or it is gone.
            # Waiting out the full patience would not tell which; a read-back does.
            self._finish(Outcome.TIMEOUT, self._timeout_message(), self._holds_after_failure())
            return
        super().tick()

    def _on_timeout(self) -> None:
        if self.step is Step.SEND_COUNT:
            self._send_count()
        elif self._last_seq >= 0:
            self._send_item(self._last_seq)
        self._arm(self.timeouts.handshake_s, reset_retries=False)

    def _holds_after_failure(self, *, refused: bool = False) -> VehicleHolds:
        """What the vehicle stores after a failed upload.

        Args:
            refused: the vehicle ended it with an error MISSION_ACK (else: silence/cancel).
        """
        if self.dialect.upload_is_atomic(self.mission_type):
            # PX4 stores the new mission only when the last item arrived and then accepts;
            # a refusal or an abort leaves the old one (atomic swap). With every item sent
            # and no ACK at all it may have committed: unknown.
            if self.all_sent and not refused:
                return VehicleHolds.UNKNOWN
            return VehicleHolds.OLD
        if self.all_sent:
            return VehicleHolds.UNKNOWN  # overwritten item by item, then refused or silent
        if self._requests_seen:
            return VehicleHolds.PARTIAL  # truncated at MISSION_COUNT, partly overwritten
        return VehicleHolds.UNKNOWN if self.step is Step.SEND_COUNT else VehicleHolds.OLD

    def _timeout_message(self) -> str:
        holds = self._holds_after_failure()
        if self._ahead_requests and self._highest_sent + 1 < self.count:
            due = self._highest_sent + 1
            what = (
                f"the vehicle kept requesting item {self._ahead_seq} where item {due} was due "
                f"({self._ahead_requests} requests ahead of sequence ignored; "
                f"{self._highest_sent + 1} of {self.count} items sent)"
            )
        elif self.step is Step.SEND_COUNT:
            what = f"no MISSION_REQUEST after MISSION_COUNT({self.count})"
        elif self.all_sent:
            what = f"sent all {self.count} items but no MISSION_ACK came"
        else:
            what = (
                f"no request after item {self._last_seq} "
                f"({self._highest_sent + 1} of {self.count} items sent)"
            )
        waited_s = self._now() - self._started_at
        return (
            f"upload timed out: {what}, from system {self.addr.target_system}, after "
            f"{self._retries_done} retries ({waited_s:.1f} s); the vehicle holds {holds.value}"
        )

    def _finish(self, outcome, message, holds, **kw) -> None:
        kw.setdefault("done", self._highest_sent + 1)
        kw.setdefault("total", self.count)
        super()._finish(outcome, message, holds, **kw)


__all__ = ["UploadTransfer"]
