"""A vehicle and a ground-station connection in one process, over a lossy in-memory link.

:class:`MemoryConnection` has the face of :class:`mavplan.link.connection.Connection` that
:class:`~mavplan.link.client.VehicleLink` uses (``send``, ``recv``, ``info``...), and behind it
the simulated vehicle's mission server (:func:`mavplan.sim.mission_server`) and its seeded fault
pipes (:class:`mavplan.sim.faults.FaultPipe`). Time is a number the connection owns: ``recv``
advances it to the next packet or timer, never sleeping, so a run depends only on the seed and
takes the same steps on an idle or a busy machine. Every message is packed and parsed as on a
real link (MAVLink 2 bytes both ways).
"""

from __future__ import annotations

from collections import deque

from pymavlink.dialects.v20 import common as M

from mavplan.dialects import dialect_for
from mavplan.link.connection import VehicleInfo
from mavplan.mission.items import HomePosition
from mavplan.sim import FaultConfig, mission_server
from mavplan.sim.faults import Direction, FaultPipe
from mavplan.sim.protocol import ProtocolTimings, default_timings
from tests.clock import FakeClock


class MemoryConnection:
    """The GCS end of an in-memory link to a simulated vehicle (system 1, component 1).

    Args:
        autopilot: ``px4`` or ``ardupilot``.
        home: the vehicle's home (also its HOME_POSITION).
        faults: loss, duplication, reordering of the link.
        seed: the faults' seed.
        latency_s: one-way delay of every packet, seconds.
        adaptive: the vehicle re-requests after its measured RTO (as ``SimVehicle``'s
            ``adaptive_timers``).
    """

    url = "memory:"
    source_system = 255
    source_component = M.MAV_COMP_ID_MISSIONPLANNER
    signing = False
    peer_signs = False

    def __init__(
        self,
        autopilot: str,
        home: HomePosition,
        *,
        faults: FaultConfig | None = None,
        seed: int = 0,
        latency_s: float = 0.0005,
        adaptive: bool = True,
    ) -> None:
        self.clock = FakeClock()
        self.latency_s = latency_s
        self.faults = faults or FaultConfig()
        dialect = dialect_for(autopilot)
        defaults = default_timings(dialect)
        self._vehicle_mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
        self._vehicle_mav.robust_parsing = True
        self._gcs_mav = M.MAVLink(None, srcSystem=255, srcComponent=self.source_component)
        self._gcs_mav.robust_parsing = True
        self.server = mission_server(
            dialect,
            self._vehicle_mav,
            self._vehicle_send,
            system_id=1,
            component_id=1,
            home=home,
            timings=ProtocolTimings(
                defaults.request_timeout_s, defaults.transfer_timeout_s, adaptive=adaptive
            ),
        )
        self.info = VehicleInfo(
            1, 1, dialect.mav_autopilot, M.MAV_TYPE_QUADROTOR, 0, 0, False, False
        )
        self.home_position = M.MAVLink_home_position_message(
            home.lat_e7,
            home.lon_e7,
            int(round(home.alt_amsl_m * 1000)),
            0,
            0,
            0,
            [1.0, 0.0, 0.0, 0.0],
            0,
            0,
            0,
        )
        self.reset_faults(seed=seed)
        self._inbox: deque = deque()
        self.messages_sent = 0

    def reset_faults(self, *, seed: int) -> None:
        """Start the faults again from ``seed`` (packets in flight are lost)."""
        self._up: FaultPipe = FaultPipe(self.faults, Direction.UP, seed)
        self._down: FaultPipe = FaultPipe(self.faults, Direction.DOWN, seed)

    @property
    def fault_events(self) -> list:
        return list(self._up.events) + list(self._down.events)

    # -- the Connection face ---------------------------------------------------------------
    def send(self, msg) -> None:
        self.messages_sent += 1
        self._up.push(bytes(msg.pack(self._gcs_mav)), msg.get_type(), self.clock.t + self.latency_s)

    def recv(self, timeout_s: float):
        """The next message for the GCS within ``timeout_s`` of simulated time, or None."""
        deadline = self.clock.t + max(0.0, timeout_s)
        while True:
            self._run_due()
            if self._inbox:
                return self._inbox.popleft()
            times = [
                t
                for t in (
                    self._up.next_release_s(),
                    self._down.next_release_s(),
                    self.server.next_timer_s(),
                )
                if t is not None
            ]
            next_s = min(times, default=None)
            if next_s is None or next_s > deadline:
                self.clock.t = max(self.clock.t, deadline)
                self._run_due()
                return self._inbox.popleft() if self._inbox else None
            # A timer due now that does nothing would loop for ever: time always moves.
            self.clock.t = max(self.clock.t + 1e-6, next_s)

    def close(self) -> None:
        pass

    # -- the vehicle side ------------------------------------------------------------------
    def _vehicle_send(self, msg) -> None:
        self._down.push(
            bytes(msg.pack(self._vehicle_mav)), msg.get_type(), self.clock.t + self.latency_s
        )

    def _run_due(self) -> None:
        now = self.clock.t
        # Each packet travels whole (a datagram), so it is decoded in one call.
        for data in self._up.pop_due(now):
            self.server.handle(self._vehicle_mav.decode(bytearray(data)), now)
        self.server.tick(now)
        for data in self._down.pop_due(now):
            self._inbox.append(self._gcs_mav.decode(bytearray(data)))
