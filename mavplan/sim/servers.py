"""Which mission server class simulates which autopilot: one table entry per dialect."""

from __future__ import annotations

from mavplan.dialects import ARDUPILOT, BY_NAME, GENERIC, PX4, Dialect, dialect_for
from mavplan.sim.ardupilot_server import ArduPilotMissionServer
from mavplan.sim.generic_server import GenericMissionServer
from mavplan.sim.protocol import MissionServer
from mavplan.sim.px4_server import Px4MissionServer

SERVERS: dict[str, type[MissionServer]] = {
    PX4.name: Px4MissionServer,
    ARDUPILOT.name: ArduPilotMissionServer,
    GENERIC.name: GenericMissionServer,
}


def mission_server(autopilot: str | int | Dialect, *args, **kwargs) -> MissionServer:
    """A mission server that behaves as ``autopilot`` (name, MAV_AUTOPILOT or dialect);
    the other arguments are :class:`~mavplan.sim.protocol.MissionServer`'s.

    Raises:
        ValueError: no simulated vehicle of that autopilot.
    """
    dialect = BY_NAME.get(autopilot) if isinstance(autopilot, str) else dialect_for(autopilot)
    name = dialect.name if dialect is not None else str(autopilot)
    # (a name no dialect has is reported below, with the simulator's choices)
    try:
        cls = SERVERS[name]
    except KeyError:
        raise ValueError(
            f"unknown autopilot {autopilot!r}; expected one of {sorted(SERVERS)}"
        ) from None
    return cls(*args, **kwargs)


__all__ = ["SERVERS", "mission_server"]
