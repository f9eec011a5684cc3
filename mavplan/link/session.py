"""Running the link's state machines over a connection: the base every client part shares.

:class:`LinkSession` holds the connection, the default time-outs and the round-trip
estimator; it drives a pure state machine (:mod:`mavplan.link.machine`) to its end, starts a
PX4 transfer again after an abort, and turns a failed result into the exception of
:mod:`mavplan.errors`."""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import Self

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect
from mavplan.errors import LinkError, MissionRejectedError
from mavplan.link.connection import Connection, VehicleInfo
from mavplan.link.download import DownloadTransfer
from mavplan.link.machine import Outcome, TransferResult
from mavplan.link.timing import RttEstimator, Timeouts

#: The client parts' logger (one name for all of them, as when they were one module).
log = logging.getLogger("mavplan.link.client")

_POLL_S = 0.05  # longest receive wait between ticks
#: Times a PX4 transfer aborted by MAV_MISSION_ERROR mid-way is started again (see _restartable).
_RESTARTS = 20
#: ... unless it is aborted this many times at the same item (then the vehicle means it).
_SAME_ABORT_LIMIT = 3
#: Before starting again, discard what the aborted transfer left in flight (late duplicates,
#: its error ACK): the link must have been quiet this long, seconds.
_DRAIN_QUIET_S = 0.02


class LinkSession:
    """A connected vehicle and the running of transfers on it (no protocol of its own).

    Args:
        connection: an open :class:`~mavplan.link.connection.Connection` whose vehicle is known.
        timeouts: the default :class:`~mavplan.link.transfer.Timeouts` (per call overridable).
        clock: monotonic clock, seconds.

    Attributes:
        rtt: the link's :class:`~mavplan.link.transfer.RttEstimator`, shared by every transfer
            on this connection (the first transfer's COUNT waits the fixed time-out; later
            ones start from the measured round trip).
    """

    def __init__(
        self, connection: Connection, *, timeouts: Timeouts | None = None, clock=time.monotonic
    ):
        if connection.info is None:
            raise ValueError("the connection has not seen the vehicle's HEARTBEAT yet")
        self.connection = connection
        self.timeouts = timeouts or Timeouts()
        self._clock = clock
        self.rtt = RttEstimator(min_rto_s=self.timeouts.min_rto_s)
        self._busy_wait_s: float | None = None
        # (mission type, end time) of our last download that got items, until the next
        # transfer: PX4 may still serve it if our final ACK was lost.
        self._last_download: tuple[int, float] | None = None

    @property
    def info(self) -> VehicleInfo:
        """The vehicle as its latest HEARTBEAT describes it."""
        info = self.connection.info
        assert info is not None  # checked in __init__; a HEARTBEAT only ever replaces it
        return info

    @property
    def dialect(self) -> Dialect:
        """The vehicle's autopilot dialect, from its HEARTBEAT."""
        return self.info.dialect

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop our heartbeat and close the link."""
        self.connection.close()

    # -- running a state machine -----------------------------------------------------------
    def _machine_kwargs(self, mission_type: int, timeouts: Timeouts | None) -> dict:
        self.rtt.min_rto_s = (timeouts or self.timeouts).min_rto_s
        return dict(
            target_system=self.info.system_id,
            target_component=self.info.component_id,
            send=self.connection.send,
            now=self._clock,
            mission_type=int(mission_type),
            timeouts=timeouts or self.timeouts,
            own_system=self.connection.source_system,
            own_component=self.connection.source_component,
            autopilot=self.dialect,
            rtt=self.rtt,
        )

    def _run(self, machine) -> TransferResult:
        """Drive ``machine`` until it is done; Ctrl-C cancels it on the vehicle too."""
        # Whatever arrived before this transfer (a late ACK of the previous one, ArduPilot's
        # OPERATION_CANCELLED for an upload it gave up on) cannot answer it: drop it unread.
        self._drain(0.0, limit_s=0.2)
        stale = self._stale_download_type()
        if isinstance(machine, DownloadTransfer) and stale not in (None, machine.mission_type):
            # PX4 ignores a list request of another type while it still sends our previous
            # download (its final ACK may have been lost): end that one first, once more.
            self.connection.send(
                mavlink.MAVLink_mission_ack_message(
                    self.info.system_id,
                    self.info.component_id,
                    mavlink.MAV_MISSION_ACCEPTED,
                    stale,
                )
            )
        try:
            machine.start()
            while not machine.done:
                wait_s = min(machine.seconds_to_deadline, _POLL_S)
                machine.handle(self.connection.recv(wait_s))
                machine.tick()
        except KeyboardInterrupt:
            machine.cancel()
            raise
        result = machine.result
        if isinstance(machine, DownloadTransfer) and result.ok and result.total > 0:
            self._last_download = (result.mission_type, self._clock())
        else:
            self._last_download = None
        return result

    def _restartable(self, result: TransferResult) -> bool:
        """A PX4 transfer the vehicle aborted with MAV_MISSION_ERROR after it had begun.

        PX4 aborts a transfer with MAV_MISSION_ERROR when a stale packet arrives late: a
        download request that is neither the expected seq nor the one before it, or a
        MISSION_COUNT repeated after the items began (a reordering link). It is then idle and
        an upload left its old mission in place (atomic swap), so starting again is safe. A
        download that stalls after it began (that MAV_MISSION_ERROR lost: PX4 ignores requests
        when idle) is started again too; a read changes nothing on the vehicle.
        """
        if not self.dialect.restarts_after_abort:
            return False
        read = result.operation == "download"
        aborted = (
            result.outcome is Outcome.REJECTED and result.ack_result == mavlink.MAV_MISSION_ERROR
        )
        # A read refused with MAV_MISSION_ERROR before the count: PX4 busy, or a late copy of
        # the previous attempt's abort ACK (a duplicating link). Reading again is harmless;
        # a vehicle that means it refuses the same way _SAME_ABORT_LIMIT times.
        if read and aborted:
            return True
        if result.done == 0 and not (read and result.total > 0):
            return False  # nothing had begun (COUNT refused, no answer): a refusal to report
        stalled_read = result.outcome is Outcome.TIMEOUT and read
        return aborted or stalled_read

    def _drain(self, quiet_s: float, limit_s: float = 1.0) -> None:
        """Read and drop messages until none came for ``quiet_s`` (at most ``limit_s``)."""
        end = self._clock() + limit_s
        while self._clock() < end and self.connection.recv(quiet_s) is not None:
            pass

    def _run_restarting(self, make_machine) -> TransferResult:
        """Run a transfer, starting it again after a PX4 abort (see :meth:`_restartable`).

        On a link that duplicates and reorders, PX4 aborts about half of the 300-item reads
        (a late copy of an old request), each attempt independently: ``_RESTARTS`` restarts
        leave a chance of about 0.5 ** 21 that a read never completes. An abort at the same
        item ``_SAME_ABORT_LIMIT`` times is no link accident: the vehicle's answer, reported
        at once. A transfer that still fails says so: its message ends with the number of
        restarts and the reasons.
        """
        result = self._run(make_machine())
        reasons: list[str] = []
        while self._restartable(result):
            what = result.ack_name or result.outcome.value
            reason = f"{what} after {result.done} of {result.total} items"
            reasons.append(reason)
            if len(reasons) > _RESTARTS or reasons.count(reason) >= _SAME_ABORT_LIMIT:
                shown = "; ".join(f"{r} (x{reasons.count(r)})" for r in dict.fromkeys(reasons))
                return replace(
                    result,
                    message=f"{result.message} (gave up after {len(reasons) - 1} restarts from "
                    f"the beginning; the vehicle aborted each: {shown})",
                )
            log.info(
                "%s aborted by the vehicle (%s); starting again", result.operation, result.message
            )
            self._drain(_DRAIN_QUIET_S)
            result = self._run(make_machine())
        return result

    def _raise_for(self, result: TransferResult) -> None:
        if result.outcome is Outcome.SUCCESS:
            return
        if result.outcome is Outcome.REJECTED and (
            result.ack_result != mavlink.MAV_MISSION_OPERATION_CANCELLED
        ):
            raise MissionRejectedError(result.message, mav_result=result.ack_result)
        hint = ""
        if result.outcome is Outcome.TIMEOUT:
            if self.connection.peer_signs and not self.connection.signing:
                hint = (
                    "; the vehicle signs its messages (MAVLink 2 signing) and ignores our "
                    "unsigned ones: pass --signing-key"
                )
            elif self.connection.signing:
                hint = "; signing is on: check that the vehicle has the same key"
        raise LinkError(f"{self.connection.url}: {result.message}{hint}")

    @property
    def busy_wait_s(self) -> float:
        """How long after our last download PX4 may still be busy with it: its transfer
        time-out (5 s) plus a margin. Settable (a simulator with a shorter time-out)."""
        if self._busy_wait_s is not None:
            return self._busy_wait_s
        return self.dialect.timers.transfer_timeout_s + 0.5

    @busy_wait_s.setter
    def busy_wait_s(self, value: float | None) -> None:
        self._busy_wait_s = value

    def _stale_download_type(self) -> int | None:
        """The type of our download that just ended, if the vehicle may still be serving it."""
        if self._last_download is None or not self.dialect.error_ack_may_be_busy:
            return None
        kind, ended_s = self._last_download
        return kind if self._clock() - ended_s < self.busy_wait_s else None

    def _wait(self, seconds: float) -> None:
        """Keep receiving (and dropping) for ``seconds``."""
        end = self._clock() + seconds
        while (left := end - self._clock()) > 0:
            self.connection.recv(min(_POLL_S, left))
