"""The MAVLink parameter protocol (https://mavlink.io/en/services/parameter.html) as pure state
machines, the ground station's side: read one by name, set one and check its echo, list all.

Like the mission transfers (:mod:`mavplan.link.machine`) each machine is given a ``send(msg)``
callable and a ``now()`` clock, is driven by :meth:`ParamExchange.handle` (every message the
link received) and :meth:`ParamExchange.tick` (fires the time-outs), and ends with a
:class:`ParamResult`. Re-sends come after the link's RTO (:mod:`mavplan.link.timing`), the
patience is ``(retries + 1)`` handshake time-outs without progress.

* :class:`ParamRead`: ``PARAM_REQUEST_READ`` by name (``param_index`` -1) until a
  ``PARAM_VALUE`` of that name comes. Both autopilots stay silent for a name they do not have
  (ArduPilot ``GCS_Param.cpp:225-261``, PX4 ``mavlink_parameters.cpp``), so silence while the
  vehicle keeps talking (its HEARTBEAT, other traffic) ends as :attr:`ParamOutcome.UNKNOWN`
  ("the vehicle has no parameter X"), silence of the whole link as :attr:`ParamOutcome.TIMEOUT`.
* :class:`ParamSet`: ``PARAM_SET`` with the value in the autopilot's encoding and the
  parameter's own type (PX4 drops a PARAM_SET whose type is not the parameter's, without an
  answer, ``mavlink_parameters.cpp:123-135``), until the ``PARAM_VALUE`` echo carries the value
  as the vehicle stores it, compared in its encoding (ArduPilot: a float cast, an integer type
  rounded; PX4: an INT32's bytes). An echo of another value may be a late answer to an earlier
  read, so the set is sent again; the same other value :attr:`ParamSet.REJECT_AFTER` times is
  the vehicle's answer (:attr:`ParamOutcome.REJECTED`: ArduPilot constrains an AP_Int8 to 127
  and answers a read-only parameter with its old value).
* :class:`ParamList`: ``PARAM_REQUEST_LIST``, every ``PARAM_VALUE`` kept by index; when the
  stream pauses, the missing indexes are asked for one by one (``PARAM_REQUEST_READ`` by
  index), as QGroundControl's ParameterManager does.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, dialect_for
from mavplan.dialects.base import f32
from mavplan.link.timing import DEFAULT_TIMEOUTS, Clock, RttEstimator, Send, Timeouts

__all__ = [
    "ParamExchange",
    "ParamList",
    "ParamOutcome",
    "ParamRead",
    "ParamResult",
    "ParamSet",
    "ParamValue",
    "param_id_text",
    "stored_value",
]

#: PARAM_REQUEST_READs sent at once for the missing indexes of a list.
_LIST_BATCH = 10


class ParamOutcome(enum.Enum):
    """How a parameter exchange ended."""

    SUCCESS = "success"
    UNKNOWN = "the vehicle has no such parameter"
    REJECTED = "the vehicle holds another value"
    TIMEOUT = "timed out after retries"
    CANCELLED = "cancelled"


class ParamValue(NamedTuple):
    """One parameter as a ``PARAM_VALUE`` reported it.

    Attributes:
        name: its id.
        value: its value, decoded in the autopilot's encoding.
        param_type: the ``MAV_PARAM_TYPE`` the vehicle gave.
        param_index: ``param_index`` (-1: ArduPilot's answer to a read by name, 65535 on the wire).
        param_count: ``param_count``, the vehicle's number of parameters.
        raw: the ``param_value`` float as it travelled.
    """

    name: str
    value: float
    param_type: int
    param_index: int
    param_count: int
    raw: float


@dataclass(frozen=True)
class ParamResult:
    """What a finished parameter exchange did.

    Attributes:
        operation: ``read``, ``set`` or ``list``.
        outcome: how it ended.
        name: the parameter (None for a list).
        message: one sentence saying what happened.
        value: the parameter as the vehicle last reported it (a read's or set's answer;
            for a rejected set the other value it holds), or None.
        values: a list's parameters by name (those received when it failed).
        count: the vehicle's ``param_count`` (0 when none came).
        sends: messages sent (first sends and re-sends).
        resends: messages sent again.
        elapsed_s: time from the start to the end, on the injected clock.
    """

    operation: str
    outcome: ParamOutcome
    name: str | None
    message: str
    value: ParamValue | None = None
    values: Mapping[str, ParamValue] = field(default_factory=lambda: MappingProxyType({}))
    count: int = 0
    sends: int = 0
    resends: int = 0
    elapsed_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.outcome is ParamOutcome.SUCCESS


def param_id_text(param_id) -> str:
    """A ``param_id`` field as text (pymavlink gives str or bytes; 16 characters have no NUL).

    >>> param_id_text(b"RTL_ALT\\x00\\x00"), param_id_text("MIS_OPTIONS")
    ('RTL_ALT', 'MIS_OPTIONS')
    """
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", "replace")
    return str(param_id).split("\0", 1)[0]


def stored_value(dialect: Dialect, value: float, param_type: int) -> float:
    """What the vehicle holds, and so echoes, after a ``PARAM_SET`` of ``value`` of its type.

    An integer type holds the whole number (ArduPilot ``AP_Param::set_float`` rounds and
    constrains; PX4 takes the INT32 as sent), a float type the float32.

    >>> from mavplan.dialects import ARDUPILOT
    >>> stored_value(ARDUPILOT, 0.3, mavlink.MAV_PARAM_TYPE_REAL32)
    0.30000001192092896
    >>> stored_value(ARDUPILOT, 4, mavlink.MAV_PARAM_TYPE_INT16)
    4.0
    """
    if param_type in (mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_REAL64):
        return f32(float(value))
    return float(round(value))


class ParamExchange:
    """What the parameter machines share: addressing, clock, re-sends, patience, the result.

    Args (keyword only):
        target_system, target_component: the vehicle (its HEARTBEAT's sysid/compid).
        send: called with each message to transmit.
        now: monotonic clock, seconds.
        timeouts: re-send and patience (:class:`~mavplan.link.timing.Timeouts`).
        autopilot: the vehicle's ``MAV_AUTOPILOT``, dialect name or dialect (its encoding).
        own_system, own_component: our address (traffic for others is ignored).
        rtt: the link's round-trip estimator (shared with the mission transfers).
    """

    operation = "parameter"

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int,
        send: Send,
        now: Clock,
        timeouts: Timeouts = DEFAULT_TIMEOUTS,
        autopilot: int | str | Dialect = mavlink.MAV_AUTOPILOT_PX4,
        own_system: int = 255,
        own_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
        rtt: RttEstimator | None = None,
    ) -> None:
        self.target_system = target_system
        self.target_component = target_component
        self.own_system = own_system
        self.own_component = own_component
        self._send = send
        self._now = now
        self.timeouts = timeouts
        self.dialect = dialect_for(autopilot)
        self.rtt = rtt if rtt is not None else RttEstimator(min_rto_s=timeouts.min_rto_s)
        self.result: ParamResult | None = None
        self._started = False
        self._started_at = 0.0
        self._deadline = math.inf
        self._give_up_at = math.inf
        self._probe_s: float | None = None
        self._sends = 0
        self._resends = 0
        #: Messages from the vehicle since the start (it is alive, whether or not it answers).
        self.heard = 0

    # -- driving -----------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.result is not None

    def start(self) -> None:
        """Send the request and start the clock."""
        if self._started:
            raise RuntimeError(f"{self.operation} already started")
        self._started = True
        self._started_at = self._now()
        self._give_up_at = self._started_at + self._patience_s()
        self._send_request(first=True)

    def handle(self, msg) -> None:
        """Feed one received message; anything not from the vehicle is ignored."""
        if self.done or not self._started or msg is None:
            return
        try:
            if (msg.get_srcSystem(), msg.get_srcComponent()) != (
                self.target_system,
                self.target_component,
            ):
                return
        except AttributeError:
            return
        self.heard += 1
        if msg.get_type() == "PARAM_VALUE":
            self._on_value(self._value_of(msg))

    def tick(self) -> None:
        """Fire the time-out if it expired: re-send, or end after the patience."""
        if self.done or not self._started or self._now() < self._deadline:
            return
        if self._now() >= self._give_up_at - 1e-9:
            self._give_up()
            return
        self._probe_s = None  # Karn: the answer to a re-send is no sample
        if self.timeouts.adaptive:
            self.rtt.back_off()
        self._send_request(first=False)

    def cancel(self) -> None:
        """Stop now (the parameter protocol has nothing to tell the vehicle)."""
        if not self.done:
            self._finish(ParamOutcome.CANCELLED, f"{self._what()}: cancelled by the user")

    @property
    def seconds_to_deadline(self) -> float:
        """How long until :meth:`tick` has something to do (inf when done)."""
        if self.done:
            return math.inf
        return max(0.0, self._deadline - self._now())

    # -- for subclasses ----------------------------------------------------------------------
    def _message(self):
        raise NotImplementedError

    def _on_value(self, value: ParamValue) -> None:
        raise NotImplementedError

    def _give_up(self) -> None:
        raise NotImplementedError

    def _what(self) -> str:
        raise NotImplementedError

    def _patience_s(self) -> float:
        return self.timeouts.handshake_s * (self.timeouts.retries + 1)

    def _send_request(self, *, first: bool) -> None:
        self._send(self._message())
        self._sends += 1
        if first:
            self._probe_s = self._now()
        else:
            self._resends += 1
            self._probe_s = None
        self._arm()

    def _arm(self) -> None:
        wait_s = self.timeouts.handshake_s
        if self.timeouts.adaptive:
            wait_s = self.rtt.rto_s(wait_s)
        self._deadline = min(self._now() + wait_s, self._give_up_at)

    def _progress(self) -> None:
        """An answer came: one RTT sample if the request went once; the patience renews."""
        if self.timeouts.adaptive:
            if self._probe_s is not None:
                self.rtt.observe(self._now() - self._probe_s)
            else:
                self.rtt.resent_exchange_done()
        self._probe_s = None
        self._give_up_at = self._now() + self._patience_s()

    def _silence(self) -> ParamOutcome:
        """Why no answer came: the vehicle is there but has no answer, or the link is silent."""
        return ParamOutcome.UNKNOWN if self.heard else ParamOutcome.TIMEOUT

    def _waited(self) -> str:
        return f"{self._sends} requests over {self._now() - self._started_at:.1f} s"

    def _value_of(self, msg) -> ParamValue:
        param_type = int(msg.param_type)
        index = int(msg.param_index)
        return ParamValue(
            name=param_id_text(msg.param_id),
            value=self.dialect.decode_param(msg.param_value, param_type),
            param_type=param_type,
            param_index=-1 if index == 0xFFFF else index,  # uint16 on the wire
            param_count=int(msg.param_count),
            raw=float(msg.param_value),
        )

    def _finish(
        self,
        outcome: ParamOutcome,
        message: str,
        *,
        name: str | None = None,
        value: ParamValue | None = None,
        values: Mapping[str, ParamValue] | None = None,
        count: int = 0,
    ) -> None:
        self._deadline = math.inf
        self.result = ParamResult(
            operation=self.operation,
            outcome=outcome,
            name=name,
            message=message,
            value=value,
            values=MappingProxyType(dict(values or {})),
            count=count,
            sends=self._sends,
            resends=self._resends,
            elapsed_s=self._now() - self._started_at,
        )


def _check_name(name: str) -> str:
    if not name or len(name) > 16 or not name.isascii():
        raise ValueError(f"a parameter name is 1 to 16 ASCII characters, not {name!r}")
    return name


class ParamRead(ParamExchange):
    """Read one parameter by name.

    Args:
        name: the parameter id (at most 16 characters).
        **kwargs: see :class:`ParamExchange`.
    """

    operation = "read"

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.name = _check_name(name)

    def _message(self):
        return mavlink.MAVLink_param_request_read_message(
            self.target_system, self.target_component, self.name.encode("ascii"), -1
        )

    def _what(self) -> str:
        return f"read {self.name}"

    def _on_value(self, value: ParamValue) -> None:
        if value.name != self.name:
            return  # another parameter (a list in progress, another ground station's set)
        self._progress()
        self._finish(
            ParamOutcome.SUCCESS,
            f"{self.name} = {value.value:g}",
            name=self.name,
            value=value,
            count=value.param_count,
        )

    def _give_up(self) -> None:
        outcome = self._silence()
        if outcome is ParamOutcome.UNKNOWN:
            message = (
                f"the vehicle has no parameter {self.name} (no PARAM_VALUE for it after "
                f"{self._waited()}, while it kept sending)"
            )
        else:
            message = f"no answer from the vehicle to reading {self.name} after {self._waited()}"
        self._finish(outcome, message, name=self.name)


class ParamSet(ParamExchange):
    """Set one parameter and check the vehicle's echo.

    Args:
        name: the parameter id.
        value: the value to write, in the parameter's units.
        param_type: its ``MAV_PARAM_TYPE`` as the vehicle reports it (PX4 drops a PARAM_SET of
            another type; read the parameter first when unknown).
        **kwargs: see :class:`ParamExchange`.
    """

    operation = "set"
    #: Sends of ours answered with another value before that is the vehicle's answer.
    REJECT_AFTER = 3

    def __init__(self, name: str, value: float, param_type: int, **kwargs) -> None:
        super().__init__(**kwargs)
        self.name = _check_name(name)
        if not math.isfinite(value):
            raise ValueError(f"{name}: a parameter value must be finite, not {value}")
        self.value = float(value)
        self.param_type = int(param_type)
        #: What the vehicle will hold and echo (compared in its encoding).
        self.expected = stored_value(self.dialect, self.value, self.param_type)
        self._wire_value = self.dialect.encode_param(self.value, self.param_type)
        self._other: ParamValue | None = None
        self._others = 0
        self._other_since_send = False

    def _message(self):
        self._other_since_send = False
        return mavlink.MAVLink_param_set_message(
            self.target_system,
            self.target_component,
            self.name.encode("ascii"),
            self._wire_value,
            self.param_type,
        )

    def _what(self) -> str:
        return f"set {self.name} to {self.value:g}"

    def _on_value(self, value: ParamValue) -> None:
        if value.name != self.name:
            return
        if value.value == self.expected or (
            math.isnan(value.value) and math.isnan(self.expected)
        ):
            self._progress()
            self._finish(
                ParamOutcome.SUCCESS,
                f"{self.name} set to {value.value:g}",
                name=self.name,
                value=value,
                count=value.param_count,
            )
            return
        # Another value: a late answer to an earlier read, or the vehicle's own answer. Count
        # it once per send of ours (a duplicating link repeats it); the time-out sends again.
        self._other = value
        if self._other_since_send:
            return
        self._other_since_send = True
        self._others += 1
        if self._others >= self.REJECT_AFTER:
            self._finish(
                ParamOutcome.REJECTED,
                f"set {self.name} to {self.value:g}, but the vehicle answers "
                f"{self.name} = {value.value:g} ({self._others} times)",
                name=self.name,
                value=value,
                count=value.param_count,
            )

    def _give_up(self) -> None:
        if self._other is not None:
            self._finish(
                ParamOutcome.REJECTED,
                f"set {self.name} to {self.value:g}, but the vehicle answers "
                f"{self.name} = {self._other.value:g}",
                name=self.name,
                value=self._other,
                count=self._other.param_count,
            )
            return
        outcome = self._silence()
        if outcome is ParamOutcome.UNKNOWN:
            message = (
                f"set {self.name} to {self.value:g}: the vehicle never echoed it after "
                f"{self._waited()} (it has no parameter {self.name}, or refuses the value "
                f"or its type {self.param_type})"
            )
        else:
            message = f"no answer from the vehicle to setting {self.name} after {self._waited()}"
        self._finish(outcome, message, name=self.name)


class ParamList(ParamExchange):
    """Read every parameter (``PARAM_REQUEST_LIST``, then the missing ones by index).

    Args:
        **kwargs: see :class:`ParamExchange`. The stream may pause ``timeouts.handshake_s``
            before the missing indexes are asked for.
    """

    operation = "list"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._by_index: dict[int, ParamValue] = {}
        self._by_name: dict[str, ParamValue] = {}
        self._count: int | None = None
        self._listed = False  # the REQUEST_LIST got an answer: ask for gaps by index

    def _message(self):
        return mavlink.MAVLink_param_request_list_message(
            self.target_system, self.target_component
        )

    def _send_request(self, *, first: bool) -> None:
        missing = self._missing()
        if not (self._listed and missing):
            super()._send_request(first=first)  # the list request (again)
            return
        for index in missing[:_LIST_BATCH]:
            self._send(
                mavlink.MAVLink_param_request_read_message(
                    self.target_system, self.target_component, b"", index
                )
            )
            self._sends += 1
            self._resends += 1
        self._probe_s = None
        self._arm()

    def _arm(self) -> None:
        if not self._listed:
            super()._arm()
            return
        # The stream's own pace, not a round trip, spaces the values: wait at least an item
        # time-out before asking for the gaps (each then costs a request and an answer).
        wait_s = self.timeouts.item_s
        if self.timeouts.adaptive:
            wait_s = max(wait_s, self.rtt.rto_s(self.timeouts.handshake_s))
        self._deadline = min(self._now() + wait_s, self._give_up_at)

    def _missing(self) -> list[int]:
        if self._count is None:
            return []
        return [i for i in range(self._count) if i not in self._by_index]

    def _what(self) -> str:
        return "list the parameters"

    def _on_value(self, value: ParamValue) -> None:
        if value.param_count <= 0 or not 0 <= value.param_index < value.param_count:
            return  # an answer to someone's read by name (index -1), not part of the list
        self._count = value.param_count if self._count is None else max(self._count, value.param_count)
        self._listed = True
        new = value.param_index not in self._by_index
        self._by_index[value.param_index] = value
        self._by_name[value.name] = value
        if not new:
            return
        self._progress()
        if len(self._by_index) >= self._count:
            self._finish(
                ParamOutcome.SUCCESS,
                f"{self._count} parameters",
                values=self._by_name,
                count=self._count,
            )
            return
        self._arm()  # the stream goes on; a pause of the RTO asks for the gaps

    def _give_up(self) -> None:
        outcome = ParamOutcome.TIMEOUT
        have = len(self._by_index)
        if self._count is None:
            message = f"no parameter came from the vehicle after {self._waited()}"
        else:
            message = (
                f"got {have} of {self._count} parameters; the vehicle did not send "
                f"{self._count - have} after {self._waited()}"
            )
        self._finish(outcome, message, values=self._by_name, count=self._count or 0)
