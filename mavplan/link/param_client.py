"""The parameter part of :class:`~mavplan.link.client.VehicleLink`: read and set one
parameter (PARAM_REQUEST_READ / PARAM_SET and the PARAM_VALUE echo), and the fence check
built on them."""

from __future__ import annotations

from mavplan.errors import LinkError, MissionRejectedError
from mavplan.link.params import ParamList, ParamOutcome, ParamRead, ParamSet, ParamValue
from mavplan.link.reports import FenceCheck
from mavplan.link.session import LinkSession
from mavplan.link.timing import Timeouts


class ParamClient(LinkSession):
    """Parameters: read, set (checked against the echo), and the fence check."""

    # -- parameters ------------------------------------------------------------------------
    # The exchanges are the pure machines of mavplan.link.params (ParamRead, ParamSet), run by
    # mavplan.link.param_setup; the set-up of a mission's requirements is there too.
    def read_parameter(self, name: str, *, timeouts: Timeouts | None = None) -> tuple[float, int]:
        """A parameter's value and ``MAV_PARAM_TYPE`` (PARAM_REQUEST_READ by name, re-sent after
        the RTO until ``(retries + 1)`` handshake time-outs passed without an answer), decoded
        in the autopilot's encoding (PX4 bytewise, ArduPilot C cast).

        Raises:
            LinkError: no PARAM_VALUE for it (the parameter named, and whether the vehicle
                kept talking: then it has no such parameter).
        """
        from mavplan.link.param_setup import machine_kwargs, run_exchanges

        timeouts = timeouts or self.timeouts
        (result,) = run_exchanges(self, [ParamRead(name, **machine_kwargs(self, timeouts))])
        if not result.ok or result.value is None:
            raise LinkError(
                f"{self.connection.url}: no PARAM_VALUE for {name} after "
                f"{timeouts.retries + 1} requests ({result.message})"
            )
        return result.value.value, result.value.param_type

    def set_parameter(
        self,
        name: str,
        value: float,
        *,
        param_type: int | None = None,
        timeouts: Timeouts | None = None,
    ) -> float:
        """Set a parameter (PARAM_SET) and check the value the vehicle echoes (PARAM_VALUE),
        compared as the vehicle stores it (a float32, or the whole number of an integer type).

        The PARAM_SET is re-sent after the RTO until the echo shows the value; an echo of
        another value (a late answer to an earlier read) does not end it, the same answer to
        :attr:`~mavplan.link.params.ParamSet.REJECT_AFTER` sends does.

        Args:
            param_type: its ``MAV_PARAM_TYPE`` (read from the vehicle when None: PX4 drops a
                PARAM_SET of another type without an answer).

        Returns:
            The value the vehicle now holds.

        Raises:
            LinkError: no PARAM_VALUE came back (the parameter named).
            MissionRejectedError: the vehicle echoes another value (both named).
        """
        from mavplan.link.param_setup import machine_kwargs, run_exchanges

        if param_type is None:
            _, param_type = self.read_parameter(name, timeouts=timeouts)
        machine = ParamSet(name, value, param_type, **machine_kwargs(self, timeouts))
        (result,) = run_exchanges(self, [machine])
        if result.outcome is ParamOutcome.REJECTED:
            raise MissionRejectedError(result.message)
        if not result.ok or result.value is None:
            raise LinkError(
                f"{self.connection.url}: set {name} to {value:g}, but no PARAM_VALUE came back "
                f"({result.message})"
            )
        return result.value.value

    def list_parameters(self, *, timeouts: Timeouts | None = None) -> dict[str, ParamValue]:
        """Every parameter of the vehicle (PARAM_REQUEST_LIST; the indexes that did not come
        asked for one by one), name -> :class:`~mavplan.link.params.ParamValue`.

        Raises:
            LinkError: the list stayed incomplete after the retries (how many came named).
        """
        from mavplan.link.param_setup import machine_kwargs, run_exchanges

        (result,) = run_exchanges(self, [ParamList(**machine_kwargs(self, timeouts))])
        if not result.ok:
            raise LinkError(f"{self.connection.url}: {result.message}")
        return dict(result.values)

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
