"""The ground-station side of the MAVLink mission protocol, as pure state machines.

Nothing here opens a socket or sleeps. A transfer is given a ``send(msg)`` callable (it
receives ready-to-send pymavlink ``MAVLink_*_message`` objects) and a ``now()`` clock in
seconds; it is driven by :meth:`handle` (every message received from the link) and
:meth:`tick` (call it often; it fires the time-outs). When :attr:`done` is true,
:attr:`result` says what happened and what the vehicle now holds. The model is MAVSDK's
``MavlinkMissionTransferClient`` (an explicit ``Step``, ``retries = 5``, a fake clock in
tests) and the protocol page https://mavlink.io/en/services/mission.html:

* upload: ``MISSION_COUNT`` -> (``MISSION_REQUEST_INT`` | legacy ``MISSION_REQUEST``) ->
  ``MISSION_ITEM_INT`` ... -> ``MISSION_ACK`` from the vehicle;
* download: ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT`` -> ``MISSION_REQUEST_INT`` per
  item -> ``MISSION_ITEM_INT`` ... -> our ``MISSION_ACK`` (accepted);
* clear: ``MISSION_CLEAR_ALL`` -> ``MISSION_ACK``; set current: ``MISSION_SET_CURRENT`` ->
  ``MISSION_CURRENT`` with the requested seq.

Time-outs follow the protocol's recommendation ("Timeout (default): 1500 ms; Timeout
(mission items): 250 ms; Retries (max): 5"), made adaptive as TCP's (RFC 6298): every
exchange sent once (Karn's rule) gives a round-trip sample (COUNT -> first request, item ->
next request or the final ACK, REQUEST_LIST -> COUNT, request -> item), and we re-send after
``RTO = SRTT + max(G, 4 * RTTVAR)``, clamped between :attr:`Timeouts.min_rto_s` and the fixed
time-out of the step; before the first sample the fixed time-out is used. Each time-out
doubles the RTO (up to the fixed time-out) until a clean sample arrives. The patience before
giving up is unchanged: ``(retries + 1)`` fixed time-outs without a sign of progress.

In an upload the *vehicle* re-requests lost items; when its next request does not come
within the RTO we re-send the item we last sent (it recovers a lost item at once; PX4
ignores an item whose seq is not the one it expects, and answers a repeated last item after
the upload with its ACK again, so the re-send is harmless) or the COUNT. In a download *we*
re-request after the RTO.

Dialects: ArduPilot answers an item that is not the one it asked for with
``MISSION_ACK(MAV_MISSION_INVALID_SEQUENCE)`` but keeps its upload open and re-requests the
expected item once a second (``MissionItemProtocol::handle_mission_item`` and ``update()``),
so on ArduPilot that NACK is not fatal; on PX4 (and others) every NACK ends the transfer.
A failed PX4 upload leaves the old mission in place (PX4 swaps missions atomically); a
failed ArduPilot upload leaves a mix of the old and the new one (it truncates on
``MISSION_COUNT`` and overwrites item by item).
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import InputError
from mavplan.mission.items import MissionItem

log = logging.getLogger(__name__)

Send = Callable[[object], None]
Clock = Callable[[], float]
Progress = Callable[[int, int], None]

_ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

#: Commands that belong in a geofence / rally "mission" (MAV_CMD_NAV_FENCE_*, NAV_RALLY_POINT).
_FENCE_COMMANDS = frozenset(range(5000, 5005))
_RALLY_COMMANDS = frozenset({5100})
#: MAV_FRAME numbers a mission item may carry (file numbering; MissionItem normalises _INT).
_KNOWN_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_MISSION,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    }
)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


class MissionType(enum.IntEnum):
    """``MAV_MISSION_TYPE``: the three plans a vehicle stores separately."""

    MISSION = mavlink.MAV_MISSION_TYPE_MISSION
    FENCE = mavlink.MAV_MISSION_TYPE_FENCE
    RALLY = mavlink.MAV_MISSION_TYPE_RALLY


@dataclass(frozen=True)
class Timeouts:
    """How long to wait before re-sending, and how many times.

    Attributes:
        handshake_s: wait for the answer to COUNT / REQUEST_LIST / CLEAR_ALL / SET_CURRENT,
            and (upload) for the vehicle's next request (protocol default 1.5 s).
        item_s: wait for a requested item during a download (protocol default 0.25 s).
        retries: re-sends after the first send before giving up (protocol max 5). With
            ``adaptive`` the patience is the same, ``(retries + 1)`` fixed time-outs without
            progress, but re-sends come after the (shorter) RTO and so may be more.
        adaptive: re-send after the measured RTO (RFC 6298) instead of the fixed time-out.
        min_rto_s: the RTO's floor, seconds. A re-send that comes too early costs one
            duplicate packet (the vehicle answers or drops duplicates), so the floor only has
            to stay above timer and scheduling jitter, not above delayed acknowledgements as
            TCP's 1 s floor does.
    """

    handshake_s: float = 1.5
    item_s: float = 0.25
    retries: int = 5
    adaptive: bool = True
    min_rto_s: float = 0.0002

    def __post_init__(self) -> None:
        if not (self.handshake_s > 0 and self.item_s > 0):
            raise ValueError(
                f"time-outs must be positive, not handshake_s={self.handshake_s}, item_s={self.item_s}"
            )
        if self.retries < 0:
            raise ValueError(f"retries must be >= 0, not {self.retries}")
        if not self.min_rto_s > 0:
            raise ValueError(f"min_rto_s must be positive, not {self.min_rto_s}")

    @classmethod
    def slow_link(cls) -> Timeouts:
        """A preset for telemetry radios (SiK at 57600 baud, long range): patient, persistent."""
        return cls(handshake_s=5.0, item_s=1.5, retries=10)


DEFAULT_TIMEOUTS = Timeouts()
SLOW_LINK_TIMEOUTS = Timeouts.slow_link()


class RttEstimator:
    """One link's smoothed round-trip time and retransmission time-out (RFC 6298).

    ``SRTT`` and ``RTTVAR`` follow RFC 6298 section 2 (alpha = 1/8, beta = 1/4, K = 4); the
    RTO is ``SRTT + max(G, K * RTTVAR)`` times the back-off factor (section 5.5: doubled on
    each time-out), clamped between
    ``min_rto_s`` and the ceiling the caller gives (the protocol's fixed time-out), which is
    also the RTO before any sample. A :class:`~mavplan.link.client.VehicleLink` keeps one per
    connection, so later transfers start from what earlier ones measured.

    Karn's rule: an exchange that was re-sent gives no sample. TCP keeps the backed-off RTO
    until the next clean sample, because its losses mean congestion; a radio's losses are
    random, and carrying the back-off into the next exchange made every loss after a loss
    cost 2, 4, 8 RTOs. So the back-off restarts with each exchange, unless
    :attr:`CARRY_AFTER` exchanges in a row needed a re-send: then the RTO itself is probably
    too short (the link got slower) and the back-off is kept until a sample fixes it.

    Args:
        min_rto_s: floor of the RTO, seconds.
        granularity_s: ``G``, the clock and scheduling granularity, seconds.

    >>> rtt = RttEstimator(min_rto_s=0.001, granularity_s=0.001)
    >>> rtt.rto_s(1.5)
    1.5
    >>> rtt.observe(0.010); round(rtt.rto_s(1.5), 6)
    0.03
    >>> rtt.back_off(); round(rtt.rto_s(1.5), 6)
    0.06
    """

    ALPHA = 1 / 8
    BETA = 1 / 4
    K = 4
    MAX_BACKOFF = 64
    CARRY_AFTER = 3

    def __init__(self, *, min_rto_s: float = 0.0002, granularity_s: float = 0.0002) -> None:
        if not (min_rto_s > 0 and granularity_s >= 0):
            raise ValueError(
                f"need min_rto_s > 0 and granularity_s >= 0, not {min_rto_s}, {granularity_s}"
            )
        self.min_rto_s = min_rto_s
        self.granularity_s = granularity_s
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.backoff = 1
        self.samples = 0
        self.resent_run = 0  # exchanges in a row that needed a re-send

    def resent_exchange_done(self) -> None:
        """An exchange that was re-sent got its answer: no sample (Karn), maybe no back-off."""
        self.resent_run += 1
        if self.resent_run < self.CARRY_AFTER:
            self.backoff = 1

    def observe(self, rtt_s: float) -> None:
        """Take one round-trip sample (seconds) of an exchange that was sent only once."""
        if not (math.isfinite(rtt_s) and rtt_s >= 0):
            return
        self.resent_run = 0
        if self.srtt_s is None:
            self.srtt_s = rtt_s
            self.rttvar_s = rtt_s / 2
        else:
            self.rttvar_s = (1 - self.BETA) * self.rttvar_s + self.BETA * abs(self.srtt_s - rtt_s)
            self.srtt_s = (1 - self.ALPHA) * self.srtt_s + self.ALPHA * rtt_s
        self.backoff = 1
        self.samples += 1

    def back_off(self) -> None:
        """A time-out fired: double the RTO (RFC 6298 section 5.5) until the next sample."""
        self.backoff = min(self.backoff * 2, self.MAX_BACKOFF)

    def rto_s(self, ceiling_s: float) -> float:
        """The time-out to wait now, seconds: the RTO clamped to [min_rto_s, ceiling_s]."""
        if self.srtt_s is None:
            return ceiling_s
        base_s = self.srtt_s + max(self.granularity_s, self.K * self.rttvar_s)
        return min(max(base_s, self.min_rto_s) * self.backoff, ceiling_s)

    def __repr__(self) -> str:
        srtt = "none" if self.srtt_s is None else f"{self.srtt_s * 1e3:.3f} ms"
        return (
            f"RttEstimator(srtt={srtt}, rttvar={self.rttvar_s * 1e3:.3f} ms, "
            f"backoff={self.backoff}, samples={self.samples})"
        )


class Step(enum.Enum):
    """Where a transfer is (MAVSDK's ``Step``)."""

    NOT_STARTED = "not started"
    SEND_COUNT = "sent MISSION_COUNT, waiting for the first request"
    SEND_ITEMS = "answering item requests"
    REQUEST_LIST = "sent MISSION_REQUEST_LIST, waiting for MISSION_COUNT"
    REQUEST_ITEMS = "requesting items"
    WAIT_ACK = "sent the request, waiting for MISSION_ACK"
    WAIT_CURRENT = "sent MISSION_SET_CURRENT, waiting for MISSION_CURRENT"
    DONE = "done"


class Outcome(enum.Enum):
    """How a transfer ended."""

    SUCCESS = "success"
    REJECTED = "rejected by the vehicle"
    TIMEOUT = "timed out after retries"
    CANCELLED = "cancelled"
    PROTOCOL_ERROR = "protocol error"


class VehicleHolds(enum.Enum):
    """What the vehicle stores after the transfer, as far as the protocol tells."""

    NEW = "the new items"
    OLD = "its previous items, unchanged"
    PARTIAL = "a mix of its previous items and part of the new ones"
    EMPTY = "no items"
    UNKNOWN = "unknown (check with a download)"


def result_name(result: int) -> str:
    """The ``MAV_MISSION_RESULT`` name of ``result`` (``MAV_MISSION_NO_SPACE`` for 4).

    >>> result_name(4)
    'MAV_MISSION_NO_SPACE'
    >>> result_name(200)
    'MAV_MISSION_RESULT 200 (unknown)'
    """
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    if entry is None or entry.name.endswith("ENUM_END"):
        return f"MAV_MISSION_RESULT {result} (unknown)"
    return entry.name


@dataclass(frozen=True)
class TransferResult:
    """What a finished transfer did.

    Attributes:
        operation: ``upload``, ``download``, ``clear`` or ``set_current``.
        outcome: how it ended.
        mission_type: the ``MAV_MISSION_TYPE``.
        message: one sentence saying what happened (no key material, ever).
        vehicle_holds: what the vehicle now stores.
        ack_result: the ``MAV_MISSION_RESULT`` of the ending MISSION_ACK, if one ended it.
        ack_name: its name (``MAV_MISSION_NO_SPACE``...).
        done: items transferred (distinct items answered / received).
        total: items in the transfer (the count).
        resends: messages sent again after a time-out or a duplicate request.
        items: the downloaded items (download only), seq = index.
        elapsed_s: time from start to the end, on the injected clock.
    """

    operation: str
    outcome: Outcome
    mission_type: int
    message: str
    vehicle_holds: VehicleHolds
    ack_result: int | None = None
    ack_name: str | None = None
    done: int = 0
    total: int = 0
    resends: int = 0
    items: tuple[MissionItem, ...] = ()
    elapsed_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.SUCCESS


def item_to_message(
    item: MissionItem,
    seq: int,
    *,
    target_system: int,
    target_component: int,
    mission_type: int,
    current: bool = False,
) -> mavlink.MAVLink_mission_item_int_message:
    """``item`` as the ``MISSION_ITEM_INT`` that carries it (``_INT`` frame, lat/lon in 1e-7 deg)."""
    return mavlink.MAVLink_mission_item_int_message(
        target_system,
        target_component,
        seq,
        item.link_frame,
        item.command,
        1 if current else 0,
        1 if item.autocontinue else 0,
        *item.params,
        item.lat_e7,
        item.lon_e7,
        item.alt_m,
        mission_type,
    )


def float32_decimal(value: float) -> float:
    """The shortest decimal that is the same float32: what a float32 field really says.

    Params and altitudes travel as float32, so 584.09 arrives as 584.0900268554688; written
    to a file that way it reads as noise. The shortest decimal with the same float32 value
    is what the sender meant (and what QGroundControl writes).

    >>> float32_decimal(584.0900268554688)
    584.09
    """
    return float(str(np.float32(value)))


def item_from_message(msg) -> MissionItem:
    """A ``MISSION_ITEM_INT`` (or legacy float ``MISSION_ITEM``) as a :class:`MissionItem`."""
    if msg.get_type() == "MISSION_ITEM":
        frame = msg.frame
        global_frame = frame in (
            mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        )
        x = int(round(msg.x * 1e7)) if global_frame else int(msg.x)
        y = int(round(msg.y * 1e7)) if global_frame else int(msg.y)
    else:
        x, y = msg.x, msg.y
    return MissionItem(
        command=msg.command,
        frame=msg.frame,
        params=tuple(float32_decimal(p) for p in (msg.param1, msg.param2, msg.param3, msg.param4)),
        lat_e7=x,
        lon_e7=y,
        alt_m=float32_decimal(msg.z),
        autocontinue=bool(msg.autocontinue),
    )


def validate_items(items: Sequence[MissionItem], mission_type: int) -> None:
    """Check the items before anything is sent; seq is the index, so they are contiguous.

    Args:
        items: the link items, seq 0 first (ArduPilot's home included).
        mission_type: the ``MAV_MISSION_TYPE`` they will travel as.

    Raises:
        InputError: naming the first bad item (``seq 3``) and what is wrong with it: more
            items than MISSION_COUNT can carry, a command of another mission type, an
            unknown frame, a latitude/longitude out of range, a non-finite altitude.
    """
    try:
        mtype = MissionType(mission_type)
    except ValueError:
        raise InputError(
            "mission", "mission_type", f"unknown MAV_MISSION_TYPE {mission_type}"
        ) from None
    if len(items) > 0xFFFF:
        raise InputError("mission", "", f"{len(items)} items; MISSION_COUNT carries at most 65535")
    for seq, item in enumerate(items):
        where = f"seq {seq}"
        if not isinstance(item, MissionItem):
            raise InputError("mission", where, f"expected a MissionItem, not {type(item).__name__}")
        cmd = item.command
        if mtype is MissionType.FENCE and cmd not in _FENCE_COMMANDS:
            raise InputError("mission", where, f"command {cmd} is not a geofence item (5000-5004)")
        if mtype is MissionType.RALLY and cmd not in _RALLY_COMMANDS:
            raise InputError("mission", where, f"command {cmd} is not a rally point (5100)")
        if mtype is MissionType.MISSION and (cmd in _FENCE_COMMANDS or cmd in _RALLY_COMMANDS):
            raise InputError(
                "mission", where, f"command {cmd} is a fence/rally item in a flight mission"
            )
        if not 0 <= cmd <= 0xFFFF:
            raise InputError("mission", where, f"command {cmd} does not fit MAV_CMD (uint16)")
        if item.frame not in _KNOWN_FRAMES:
            raise InputError("mission", where, f"frame {item.frame} is not a mission frame")
        for name, value in (("lat_e7", item.lat_e7), ("lon_e7", item.lon_e7)):
            if not _INT32_MIN <= value <= _INT32_MAX:
                raise InputError("mission", where, f"{name}={value} does not fit int32")
        if item.is_global:
            if abs(item.lat_e7) > 900_000_000:
                raise InputError(
                    "mission", where, f"latitude {item.lat_deg} deg is outside [-90, 90]"
                )
            if abs(item.lon_e7) > 1_800_000_000:
                raise InputError(
                    "mission", where, f"longitude {item.lon_deg} deg is outside [-180, 180]"
                )
        if not math.isfinite(item.alt_m):
            raise InputError("mission", where, f"altitude {item.alt_m} m is not finite")


@dataclass
class _Addressing:
    """Who we talk to and who we are (to drop traffic meant for others)."""

    target_system: int
    target_component: int
    own_system: int = 255
    own_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER


class _Transfer:
    """What every transfer shares: addressing, clock, retry counting, the result."""

    operation = "transfer"

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int,
        send: Send,
        now: Clock,
        mission_type: int = MissionType.MISSION,
        timeouts: Timeouts = DEFAULT_TIMEOUTS,
        own_system: int = 255,
        own_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
        autopilot: int = mavlink.MAV_AUTOPILOT_PX4,
        rtt: RttEstimator | None = None,
    ) -> None:
        self.addr = _Addressing(target_system, target_component, own_system, own_component)
        self._send = send
        self._now = now
        self.mission_type = int(MissionType(mission_type))
        self.timeouts = timeouts
        self.autopilot = autopilot
        #: The link's round-trip estimate (shared between transfers when the caller passes one).
        self.rtt = rtt if rtt is not None else RttEstimator(min_rto_s=timeouts.min_rto_s)
        self.step = Step.NOT_STARTED
        self.result: TransferResult | None = None
        self._deadline = math.inf
        self._retries_done = 0  # consecutive time-outs on the current step
        self._give_up_at = math.inf  # (retries + 1) fixed time-outs after the last progress
        self._probe_s: float | None = None  # when the exchange awaiting a reply was sent once
        self._resends = 0
        self._started_at = 0.0

    # -- driving ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.result is not None

    def start(self) -> None:
        """Send the opening message and start the clock."""
        if self.step is not Step.NOT_STARTED:
            raise RuntimeError(f"{self.operation} already started ({self.step.value})")
        self._started_at = self._now()
        self._begin()

    def handle(self, msg) -> None:
        """Feed one received message; anything not for this transfer is ignored."""
        if self.done or self.step is Step.NOT_STARTED or msg is None:
            return
        if not self._from_target(msg):
            return
        self._on_message(msg)

    def tick(self) -> None:
        """Fire the time-out if it expired: re-send, or end with TIMEOUT after the retries."""
        if self.done or self.step is Step.NOT_STARTED:
            return
        if self._now() < self._deadline:
            return
        # The epsilon absorbs float sums: (retries + 1) fixed time-outs end the transfer.
        if self._now() >= self._give_up_at - 1e-9:
            self._finish(Outcome.TIMEOUT, self._timeout_message(), self._holds_after_failure())
            return
        self._retries_done += 1
        self._resends += 1
        self._probe_s = None  # Karn: the reply to a re-sent message is no RTT sample
        if self.timeouts.adaptive:
            self.rtt.back_off()
        log.debug(
            "%s: time-out in %s, re-send %d", self.operation, self.step.name, self._retries_done
        )
        self._on_timeout()

    def cancel(self) -> None:
        """Stop now: tell the vehicle with ``MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED)``."""
        if self.done:
            return
        if self.step is not Step.NOT_STARTED:
            self._send_msg(
                mavlink.MAVLink_mission_ack_message(
                    self.addr.target_system,
                    self.addr.target_component,
                    mavlink.MAV_MISSION_OPERATION_CANCELLED,
                    self.mission_type,
                )
            )
        self._finish(
            Outcome.CANCELLED,
            f"{self.operation} cancelled by the user ({self.step.value})",
            self._holds_after_failure(),
        )

    @property
    def seconds_to_deadline(self) -> float:
        """How long until :meth:`tick` has something to do (inf when idle/done)."""
        if self.done:
            return math.inf
        return max(0.0, self._deadline - self._now())

    # -- for subclasses ----------------------------------------------------------------------
    def _begin(self) -> None:
        raise NotImplementedError

    def _on_message(self, msg) -> None:
        raise NotImplementedError

    def _on_timeout(self) -> None:
        raise NotImplementedError

    def _timeout_message(self) -> str:
        waited_s = self.timeouts.handshake_s * (self.timeouts.retries + 1)
        return (
            f"{self.operation}: no answer from system {self.addr.target_system} while "
            f"{self.step.value}, after {self._retries_done} re-sends (~{waited_s:.1f} s)"
        )

    def _holds_after_failure(self) -> VehicleHolds:
        return VehicleHolds.OLD

    def _send_msg(self, msg) -> None:
        self._send(msg)

    def _arm(self, timeout_s: float, *, reset_retries: bool) -> None:
        """Wait for the answer: the RTO (``timeout_s`` before any sample, and at most that).

        Args:
            timeout_s: the step's fixed protocol time-out (the RTO's ceiling), seconds.
            reset_retries: progress was made; the patience starts again.
        """
        now = self._now()
        if reset_retries:
            self._retries_done = 0
            self._give_up_at = now + timeout_s * (self.timeouts.retries + 1)
        wait_s = self.rtt.rto_s(timeout_s) if self.timeouts.adaptive else timeout_s
        self._deadline = min(now + wait_s, self._give_up_at)

    def _sent_first(self) -> None:
        """The message awaiting a reply went out for the first time: time its round trip."""
        self._probe_s = self._now()

    def _sent_again(self) -> None:
        """The message awaiting a reply was sent again: its reply is no sample (Karn)."""
        self._probe_s = None

    def _replied(self) -> None:
        """The reply to the pending exchange came: one RTT sample if it was sent once."""
        if self.timeouts.adaptive:
            if self._probe_s is not None:
                self.rtt.observe(self._now() - self._probe_s)
            else:
                self.rtt.resent_exchange_done()
        self._probe_s = None

    def _finish(
        self,
        outcome: Outcome,
        message: str,
        holds: VehicleHolds,
        *,
        ack: int | None = None,
        done: int = 0,
        total: int = 0,
        items: tuple[MissionItem, ...] = (),
    ) -> None:
        self.step = Step.DONE
        self._deadline = math.inf
        self.result = TransferResult(
            operation=self.operation,
            outcome=outcome,
            mission_type=self.mission_type,
            message=message,
            vehicle_holds=holds,
            ack_result=ack,
            ack_name=None if ack is None else result_name(ack),
            done=done,
            total=total,
            resends=self._resends,
            items=items,
            elapsed_s=self._now() - self._started_at,
        )

    def _from_target(self, msg) -> bool:
        """True for a message from our vehicle that is addressed to us (or broadcast)."""
        try:
            if msg.get_srcSystem() != self.addr.target_system:
                return False
            if msg.get_srcComponent() != self.addr.target_component:
                return False
        except AttributeError:
            return False
        tsys = getattr(msg, "target_system", 0)
        tcomp = getattr(msg, "target_component", 0)
        if tsys not in (0, self.addr.own_system):
            return False
        return tcomp in (0, self.addr.own_component)

    def _type_matches(self, msg) -> bool:
        return getattr(msg, "mission_type", 0) == self.mission_type

    def _ack_is_nonfatal(self, result: int) -> bool:
        # ArduPilot: an out-of-order item gets INVALID_SEQUENCE but the upload stays open and
        # the vehicle re-requests (MissionItemProtocol::handle_mission_item / update()).
        return self.autopilot == _ARDUPILOT and result == mavlink.MAV_MISSION_INVALID_SEQUENCE


class UploadTransfer(_Transfer):
    """Upload items: COUNT, answer each request with MISSION_ITEM_INT, end on the vehicle's ACK.

    Args:
        items: the link items (``Mission.link_items()``), seq = index. Validated on creation.
        target_system, target_component: the vehicle (HEARTBEAT's sysid/compid).
        send: called with each message to transmit.
        now: monotonic clock in seconds.
        mission_type: ``MissionType``.
        timeouts: see :class:`Timeouts`.
        autopilot: ``MAV_AUTOPILOT`` of the vehicle (ArduPilot tolerates INVALID_SEQUENCE;
            what a failed upload leaves behind differs).
        progress: called with (items answered, total) whenever a new item goes out.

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
        self, items: Sequence[MissionItem], *, progress: Progress | None = None, **kwargs
    ) -> None:
        super().__init__(**kwargs)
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
            and self.autopilot != _ARDUPILOT
            and self._busy_retries < self.timeouts.retries
        ):
            # PX4 answers MISSION_COUNT with MAV_MISSION_ERROR while it is busy, e.g. still
            # serving our previous download because its final MISSION_ACK was lost (it waits
            # 5 s for it: MavlinkMissionManager::handle_mission_count). Send that ACK again
            # (PX4 ignores an ACK from anyone but its transfer partner) and retry, up to
            # ``retries`` times (the ACK may be lost too).
            self._busy_retries += 1
            log.debug("upload: MAV_MISSION_ERROR on MISSION_COUNT; ending a stale download")
            self._send_msg(
                mavlink.MAVLink_mission_ack_message(
                    self.addr.target_system,
                    self.addr.target_component,
                    mavlink.MAV_MISSION_ACCEPTED,
                    self.mission_type,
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
            and self.autopilot != _ARDUPILOT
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
        if self.autopilot != _ARDUPILOT:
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


#: MISSION_ACK results that cannot answer a download: ACCEPTED (a late re-ACK of an upload)
#: and OPERATION_CANCELLED (the vehicle abandoning an upload; ArduPilot sends it after its
#: transfer time-out, possibly while our next transfer runs). A vehicle ends a download by
#: refusing, never by cancelling.
_NOT_A_DOWNLOAD_ANSWER = frozenset(
    {mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_OPERATION_CANCELLED}
)


class DownloadTransfer(_Transfer):
    """Download items: REQUEST_LIST, COUNT, one MISSION_REQUEST_INT per item, our final ACK.

    Args: as :class:`UploadTransfer` without ``items``; ``progress`` gets (received, count).
    """

    operation = "download"

    def __init__(self, *, progress: Progress | None = None, **kwargs) -> None:
        super().__init__(**kwargs)
        self._progress = progress
        self._count: int | None = None
        self._items: list[MissionItem] = []
        self._silent_timeouts = 0  # time-outs in a row since the last item (PX4 stall check)
        self._progress_s = 0.0  # when the last item (or the count) came

    def _begin(self) -> None:
        self.step = Step.REQUEST_LIST
        self._send_list()
        self._sent_first()
        self._arm(self.timeouts.handshake_s, reset_retries=True)

    def _send_list(self) -> None:
        self._send_msg(
            mavlink.MAVLink_mission_request_list_message(
                self.addr.target_system, self.addr.target_component, self.mission_type
            )
        )

    def _request(self, seq: int) -> None:
        self._send_msg(
            mavlink.MAVLink_mission_request_int_message(
                self.addr.target_system, self.addr.target_component, seq, self.mission_type
            )
        )

    def _send_ack(self, result: int) -> None:
        self._send_msg(
            mavlink.MAVLink_mission_ack_message(
                self.addr.target_system, self.addr.target_component, result, self.mission_type
            )
        )

    def _on_message(self, msg) -> None:
        mtype = msg.get_type()
        if not self._type_matches(msg):
            return
        if mtype == "MISSION_COUNT" and self.step is Step.REQUEST_LIST:
            self._replied()
            self._count = msg.count
            if msg.count == 0:
                self._send_ack(mavlink.MAV_MISSION_ACCEPTED)
                self._finish(Outcome.SUCCESS, "the vehicle holds no items", VehicleHolds.OLD)
                return
            self.step = Step.REQUEST_ITEMS
            self._progress_s = self._now()
            if self._progress:
                self._progress(0, self._count)
            self._request(0)
            self._sent_first()
            self._arm(self.timeouts.item_s, reset_retries=True)
        elif mtype in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.step is Step.REQUEST_ITEMS:
            if msg.seq != len(self._items):
                return  # a late duplicate or out of sequence: dropped, re-requested on time-out
            self._replied()
            self._silent_timeouts = 0
            self._progress_s = self._now()
            self._items.append(item_from_message(msg))
            if self._progress:
                self._progress(len(self._items), self._count)
            if len(self._items) == self._count:
                self._send_ack(mavlink.MAV_MISSION_ACCEPTED)
                self._finish(Outcome.SUCCESS, f"downloaded {self._count} items", VehicleHolds.OLD)
                return
            self._request(len(self._items))
            self._sent_first()
            self._arm(self.timeouts.item_s, reset_retries=True)
        elif (
            mtype == "MISSION_ACK"
            and msg.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
            and (self.step is Step.REQUEST_LIST or self.autopilot == _ARDUPILOT)
        ):
            # It answers an item, not a REQUEST_LIST; ArduPilot sends it for a late duplicate
            # of an upload item (we only request seq < count, which it never NACKs so).
            log.debug("download: ignoring a stale MAV_MISSION_INVALID_SEQUENCE")
        elif mtype == "MISSION_ACK" and msg.type not in _NOT_A_DOWNLOAD_ANSWER:
            if self._count is None:
                when = "instead of the item count (MISSION_COUNT)"
            else:
                when = f"after {len(self._items)} of {self._count} items"
            self._finish(
                Outcome.REJECTED,
                f"the vehicle refused the download with {result_name(msg.type)} {when}",
                VehicleHolds.OLD,
                ack=msg.type,
            )
        elif mtype == "MISSION_ACK":
            log.debug("download: ignoring MISSION_ACK %s (not ours)", result_name(msg.type))

    #: PX4 only: re-requests in a row without any answer before a started download ends as
    #: stalled. PX4 aborts a download with MAV_MISSION_ERROR and then ignores requests; when
    #: that ACK is lost only silence remains, and the cure is to start again (the client does).
    STALL_PROBES = 8

    def tick(self) -> None:
        if (
            not self.done
            and self.step is Step.REQUEST_ITEMS
            and self.autopilot == mavlink.MAV_AUTOPILOT_PX4
            and self._now() >= self._deadline
        ):
            self._silent_timeouts += 1
            if (
                self._silent_timeouts > self.STALL_PROBES
                and self._now() - self._progress_s >= self.timeouts.item_s
            ):
                self._finish(Outcome.TIMEOUT, self._timeout_message(), self._holds_after_failure())
                return
        super().tick()

    def _on_timeout(self) -> None:
        if self.step is Step.REQUEST_LIST:
            self._send_list()
            self._arm(self.timeouts.handshake_s, reset_retries=False)
        else:
            self._request(len(self._items))
            self._arm(self.timeouts.item_s, reset_retries=False)

    def _timeout_message(self) -> str:
        if self.step is Step.REQUEST_LIST:
            waited_s = self.timeouts.handshake_s * (self.timeouts.retries + 1)
            what = "no MISSION_COUNT after MISSION_REQUEST_LIST"
        else:
            waited_s = self.timeouts.item_s * (self.timeouts.retries + 1)
            what = f"item {len(self._items)} of {self._count} never came"
        return (
            f"download timed out: {what}, from system {self.addr.target_system}, after "
            f"{self._retries_done} re-requests (~{waited_s:.1f} s)"
        )

    def _finish(self, outcome, message, holds, **kw) -> None:
        kw.setdefault("done", len(self._items))
        kw.setdefault("total", self._count or 0)
        kw.setdefault("items", tuple(self._items) if outcome is Outcome.SUCCESS else ())
        super()._finish(outcome, message, holds, **kw)


class ClearTransfer(_Transfer):
    """Clear all items of one mission type: MISSION_CLEAR_ALL -> MISSION_ACK."""

    operation = "clear"

    def _begin(self) -> None:
        self.step = Step.WAIT_ACK
        self._send_clear()
        self._arm(self.timeouts.handshake_s, reset_retries=True)

    def _send_clear(self) -> None:
        self._send_msg(
            mavlink.MAVLink_mission_clear_all_message(
                self.addr.target_system, self.addr.target_component, self.mission_type
            )
        )

    def _on_message(self, msg) -> None:
        if msg.get_type() != "MISSION_ACK" or not self._type_matches(msg):
            return
        if msg.type == mavlink.MAV_MISSION_ACCEPTED:
            self._finish(Outcome.SUCCESS, "cleared", VehicleHolds.EMPTY, ack=msg.type)
        else:
            self._finish(
                Outcome.REJECTED,
                f"the vehicle refused to clear with {result_name(msg.type)}",
                VehicleHolds.OLD,
                ack=msg.type,
            )

    def _on_timeout(self) -> None:
        self._send_clear()
        self._arm(self.timeouts.handshake_s, reset_retries=False)

    def _holds_after_failure(self) -> VehicleHolds:
        return VehicleHolds.UNKNOWN if self.step is Step.WAIT_ACK else VehicleHolds.OLD


class SetCurrentTransfer(_Transfer):
    """Make ``seq`` the current item: MISSION_SET_CURRENT -> MISSION_CURRENT(seq).

    MISSION_CURRENT is also streamed; one with another seq (sent before the vehicle saw our
    request) is ignored, and the request is re-sent on time-out.
    """

    operation = "set_current"

    def __init__(self, seq: int, **kwargs) -> None:
        super().__init__(**kwargs)
        if not 0 <= seq <= 0xFFFF:
            raise InputError("set_current", "seq", f"{seq} is not a mission sequence number")
        self.seq = seq

    def _begin(self) -> None:
        self.step = Step.WAIT_CURRENT
        self._send_set()
        self._arm(self.timeouts.handshake_s, reset_retries=True)

    def _send_set(self) -> None:
        self._send_msg(
            mavlink.MAVLink_mission_set_current_message(
                self.addr.target_system, self.addr.target_component, self.seq
            )
        )

    def _on_message(self, msg) -> None:
        if msg.get_type() == "MISSION_CURRENT" and msg.seq == self.seq:
            self._finish(Outcome.SUCCESS, f"current item is {self.seq}", VehicleHolds.OLD)

    def _on_timeout(self) -> None:
        self._send_set()
        self._arm(self.timeouts.handshake_s, reset_retries=False)

    def _timeout_message(self) -> str:
        waited_s = self.timeouts.handshake_s * (self.timeouts.retries + 1)
        return (
            f"set_current timed out: system {self.addr.target_system} never reported "
            f"MISSION_CURRENT {self.seq} (~{waited_s:.1f} s; the seq may be out of range)"
        )


__all__ = [
    "DEFAULT_TIMEOUTS",
    "SLOW_LINK_TIMEOUTS",
    "ClearTransfer",
    "DownloadTransfer",
    "MissionType",
    "Outcome",
    "RttEstimator",
    "SetCurrentTransfer",
    "Step",
    "Timeouts",
    "TransferResult",
    "UploadTransfer",
    "VehicleHolds",
    "item_from_message",
    "item_to_message",
    "result_name",
    "validate_items",
]
