"""Shared fixtures for tests over real sockets and pseudo-terminals.

* ``free_udp_port`` / ``free_tcp_port``: a loopback port nothing listens on right now.
* ``pty_pair``: a pseudo-terminal; the vehicle (or the GCS) opens ``slave_path`` as a serial
  device, the test reads and writes ``master_fd``.
* ``sim_vehicle``: ``sim_vehicle(url, **SimVehicle kwargs)`` starts a :class:`SimVehicle` with
  short protocol timeouts and stops it after the test.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import pytest

from mavplan import sim
from mavplan.sim import SimVehicle

#: Short vehicle timers so failure paths finish quickly (the real ones are 0.25-1 s / 5-8 s).
FAST_VEHICLE = {"request_timeout_s": 0.1, "transfer_timeout_s": 2.0, "heartbeat_period_s": 0.5}


@pytest.fixture
def free_udp_port() -> int:
    """A loopback UDP port that was free a moment ago."""
    return sim.free_udp_port()


@pytest.fixture
def free_tcp_port() -> int:
    """A loopback TCP port that was free a moment ago."""
    return sim.free_tcp_port()


@dataclass(frozen=True)
class PtyPair:
    """A pseudo-terminal: ``slave_path`` acts as a serial device, ``master_fd`` is its far end."""

    master_fd: int
    slave_path: str


@pytest.fixture
def pty_pair() -> Iterator[PtyPair]:
    """A fresh pty; both ends are closed after the test."""
    master_fd, slave_fd = os.openpty()
    pair = PtyPair(master_fd, os.ttyname(slave_fd))
    try:
        yield pair
    finally:
        os.close(master_fd)
        os.close(slave_fd)


@pytest.fixture
def sim_vehicle() -> Iterator[Callable[..., SimVehicle]]:
    """Factory: ``sim_vehicle(url, **kwargs)`` -> a started SimVehicle (stopped at teardown)."""
    started: list[SimVehicle] = []

    def start(url: str, **kwargs) -> SimVehicle:
        vehicle = SimVehicle(url, **{**FAST_VEHICLE, **kwargs}).start()
        started.append(vehicle)
        assert vehicle.wait_ready(5.0), f"SimVehicle on {url} did not start"
        return vehicle

    yield start
    for vehicle in started:
        vehicle.stop()
