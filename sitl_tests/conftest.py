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


# ------------------------------------------------------------------ real autopilots (SITL)

_SITLS = pytest.StashKey[list]()


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    """A failed SITL test carries the autopilot's STATUSTEXT and stdout tail in its report,
    and a copy of its logs next to the test's tmp_path (``sitl-logs-N``)."""
    outcome = yield
    report = outcome.get_result()
    sitls = item.stash.get(_SITLS, [])
    if report.failed and sitls:
        from sitl_tests.sitl import keep_logs

        for number, vehicle in enumerate(sitls):
            kept = keep_logs(vehicle, vehicle.workdir.parent / f"sitl-logs-{number}")
            report.sections.append(
                (f"sitl {vehicle.autopilot} ({report.when})", f"logs kept in {kept}\n" + vehicle.log_text())
            )


@pytest.fixture
def start_sitl(request: pytest.FixtureRequest, tmp_path) -> Iterator[Callable[..., object]]:
    """Factory: ``start_sitl("ardupilot" | "px4", home, **options)`` -> a ready ``sitl.Sitl``.

    Options: ArduCopter ``frame``, ``speedup``, ``defaults`` (a ``--defaults`` file's
    NAME VALUE pairs); PX4 ``speedup``, ``params`` (set through ``px4-param``). Skips, saying
    why, when the autopilot's launcher variable is unset. Every started SITL is stopped (its
    process group) after the test; its logs are kept when the test fails.
    """
    from sitl_tests import sitl as layer

    started: list = []
    request.node.stash[_SITLS] = started

    def start(autopilot: str, home: layer.Home, **options):
        try:
            layer.launcher(autopilot)
        except layer.SitlUnavailable as reason:
            pytest.skip(str(reason))
        workdir = tmp_path / f"{autopilot}-{len(started)}"
        if autopilot == "ardupilot":
            vehicle = layer.start_arducopter(workdir, home, **options)
        else:
            vehicle = layer.start_px4(workdir, home, **options)
        started.append(vehicle)
        return vehicle

    yield start
    for vehicle in started:
        vehicle.stop()
