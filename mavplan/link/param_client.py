"""The parameter part of :class:`~mavplan.link.client.VehicleLink`: read and set one
parameter (PARAM_REQUEST_READ / PARAM_SET and the PARAM_VALUE echo), and the fence check
built on them."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import LinkError, MissionRejectedError
from mavplan.link.reports import FenceCheck
from mavplan.link.session import _POLL_S, LinkSession
from mavplan.link.timing import Timeouts


class ParamClient(LinkSession):
    """Parameters: read, set (checked against the echo), and the fence check."""

    # -- parameters ------------------------------------------------------------------------
    def read_parameter(self, name: str, *, timeouts: Timeouts | None = None) -> tuple[float, int]:
        """A parameter's value and ``MAV_PARAM_TYPE`` (PARAM_REQUEST_READ, re-sent after the
        RTO until ``(retries + 1)`` handshake time-outs passed), decoded in the autopilot's
        encoding (PX4 bytewise, ArduPilot C cast).

        Raises:
            LinkError: no PARAM_VALUE for it (the parameter named).
        """
        request = mavlink.MAVLink_param_request_read_message(
            self.info.system_id, self.info.component_id, name.encode("ascii"), -1
        )
        answer = self._param_exchange(request, name, lambda value: True, timeouts)
        if answer is None:
            raise LinkError(
                f"{self.connection.url}: no PARAM_VALUE for {name} after "
                f"{(timeouts or self.timeouts).retries + 1} requests"
            )
        return answer

    def set_parameter(
        self,
        name: str,
        value: float,
        *,
        param_type: int | None = None,
        timeouts: Timeouts | None = None,
    ) -> float:
        """Set a parameter (PARAM_SET) and check the value the vehicle echoes (PARAM_VALUE).

        The PARAM_SET is re-sent until the echo shows ``value`` (a lost message, or a late
        answer to an earlier request carrying the old value) or the patience runs out.

        Args:
            param_type: its ``MAV_PARAM_TYPE`` (read from the vehicle when None).

        Returns:
            The value the vehicle now holds.

        Raises:
            LinkError: no PARAM_VALUE came back (the parameter named).
            MissionRejectedError: the vehicle echoes another value (both named).
        """
        if param_type is None:
            _, param_type = self.read_parameter(name, timeouts=timeouts)
        message = mavlink.MAVLink_param_set_message(
            self.info.system_id,
            self.info.component_id,
            name.encode("ascii"),
            self.dialect.encode_param(value, param_type),
            param_type,
        )
        answer = self._param_exchange(message, name, lambda got: got == value, timeouts)
        if answer is None:
            raise LinkError(
                f"{self.connection.url}: set {name} to {value:g}, but no PARAM_VALUE came back"
            )
        if answer[0] != value:
            raise MissionRejectedError(
                f"set {name} to {value:g}, but the vehicle answers {name} = {answer[0]:g}"
            )
        return answer[0]

    def _param_exchange(self, message, name: str, good, timeouts: Timeouts | None):
        """Send ``message`` until a PARAM_VALUE for ``name`` passes ``good(value)``.

        Returns:
            (value, type) of the good answer, else of the last answer, else None.
        """
        timeouts = timeouts or self.timeouts
        deadline = self._clock() + (timeouts.retries + 1) * timeouts.handshake_s
        last = None
        next_send = self._clock()
        sent_at = None
        while self._clock() < deadline:
            now = self._clock()
            if now >= next_send:
                self.connection.send(message)
                sent_at = now if sent_at is None else math.inf  # Karn: a re-send gives no sample
                next_send = now + self.rtt.rto_s(timeouts.handshake_s)
            msg = self.connection.recv(min(_POLL_S, max(0.0, next_send - self._clock())))
            if (
                msg is None
                or msg.get_type() != "PARAM_VALUE"
                or msg.get_srcSystem() != self.info.system_id
                or str(msg.param_id).split("\0", 1)[0] != name
            ):
                continue
            value = self.dialect.decode_param(msg.param_value, msg.param_type)
            last = (value, int(msg.param_type))
            if good(value):
                if sent_at is not None and math.isfinite(sent_at):
                    self.rtt.observe(self._clock() - sent_at)
                return last
        return last

    def fence_check(self, *, enable: bool = False, timeouts: Timeouts | None = None) -> FenceCheck:
        """Whether the vehicle will act on an uploaded fence, from its parameters
        (the dialect's ``fence_parameters``); with ``enable``, set them so that it does.

        Raises:
            LinkError: with ``enable``, a parameter that does not answer (named).
            MissionRejectedError: with ``enable``, a parameter that does not take its value.
        """
        values: dict[str, float] = {}
        types: dict[str, int] = {}
        unread: list[str] = []
        for spec in self.dialect.fence_parameters:
            try:
                values[spec.name], types[spec.name] = self.read_parameter(
                    spec.name, timeouts=timeouts
                )
            except LinkError:
                if enable:
                    raise
                unread.append(spec.name)
        changed: dict[str, tuple[float, float]] = {}
        if enable:
            for name, value in self.dialect.fence_enable_values(values).items():
                old = values[name]
                values[name] = self.set_parameter(
                    name, value, param_type=types[name], timeouts=timeouts
                )
                changed[name] = (old, values[name])
        return FenceCheck(
            parameters=values,
            problems=tuple(self.dialect.fence_problems(values)),
            changed=changed,
            unread=tuple(unread),
        )
