"""The vehicle side's timers: an autopilot's protocol time-outs (:class:`ProtocolTimings`,
:func:`default_timings`) and the adaptive re-request timer (:class:`RequestTimer`) of the
simulated vehicle's :class:`~mavplan.sim.protocol.MissionServer`."""

from __future__ import annotations

from dataclasses import dataclass

from mavplan.dialects import Dialect, dialect_for


@dataclass(frozen=True)
class ProtocolTimings:
    """The vehicle's own timers.

    Attributes:
        request_timeout_s: re-send the pending item request after this long without the item
            (with ``adaptive``: the RTO's ceiling and the time-out before any sample).
        transfer_timeout_s: abandon a transfer after this long without a message from the GCS.
        adaptive: re-request after the measured RTO (RFC 6298) rather than the fixed time-out.
        min_rto_s: the adaptive RTO's floor, seconds.
    """

    request_timeout_s: float
    transfer_timeout_s: float
    adaptive: bool = False
    min_rto_s: float = 0.0002

    def __post_init__(self) -> None:
        if not (0 < self.request_timeout_s <= self.transfer_timeout_s):
            raise ValueError(
                f"need 0 < request_timeout_s <= transfer_timeout_s, got "
                f"{self.request_timeout_s!r} and {self.transfer_timeout_s!r}"
            )
        if not self.min_rto_s > 0:
            raise ValueError(f"min_rto_s must be positive, not {self.min_rto_s!r}")


class RequestTimer:
    """The vehicle's own re-request time-out: RFC 6298 over request -> item round trips.

    A separate implementation from the ground station's (``mavplan.sim`` does not import
    ``mavplan.link``), as a vehicle's would be. ``SRTT``/``RTTVAR`` with alpha = 1/8,
    beta = 1/4; ``RTO = SRTT + max(G, 4 * RTTVAR)``, times a back-off doubled on each time-out,
    clamped to ``[min_rto_s, ceiling]``; the ceiling before any sample. A repeated request
    gives no sample (Karn); its back-off ends with the item unless three requests in a row
    needed repeating (then the RTO is likely too short and the back-off stays).

    >>> timer = RequestTimer(min_rto_s=0.001, granularity_s=0.001)
    >>> timer.rto_s(0.25)
    0.25
    >>> timer.observe(0.02); round(timer.rto_s(0.25), 6)
    0.06
    """

    def __init__(self, *, min_rto_s: float, granularity_s: float = 0.0002) -> None:
        self.min_rto_s = min_rto_s
        self.granularity_s = granularity_s
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.backoff = 1
        self.samples = 0
        self.repeated_run = 0

    def repeated_request_done(self) -> None:
        """The item came after a repeated request: no sample; the back-off usually ends."""
        self.repeated_run += 1
        if self.repeated_run < 3:
            self.backoff = 1

    def observe(self, rtt_s: float) -> None:
        """One request -> item sample, seconds (the request was sent once)."""
        if rtt_s < 0:
            return
        self.repeated_run = 0
        if self.srtt_s is None:
            self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2
        else:
            self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - rtt_s)
            self.srtt_s = 0.875 * self.srtt_s + 0.125 * rtt_s
        self.backoff = 1
        self.samples += 1

    def back_off(self) -> None:
        """A re-request went out: double the RTO until the next clean sample."""
        self.backoff = min(self.backoff * 2, 64)

    def rto_s(self, ceiling_s: float) -> float:
        """The wait before re-requesting, seconds."""
        if self.srtt_s is None:
            return ceiling_s
        base_s = self.srtt_s + max(self.granularity_s, 4 * self.rttvar_s)
        return min(max(base_s, self.min_rto_s) * self.backoff, ceiling_s)


def default_timings(autopilot: str | Dialect) -> ProtocolTimings:
    """The real autopilot's timers (its dialect's: PX4 250 ms re-request and 5 s protocol
    time-out; ArduPilot 1 s re-request and 8 s upload time-out)."""
    timers = dialect_for(autopilot).timers
    return ProtocolTimings(timers.request_timeout_s, timers.transfer_timeout_s)
