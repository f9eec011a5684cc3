"""Shared fixtures of the unit tests (``sitl_tests/conftest.py`` has the socket-level ones).

* ``free_udp_port`` / ``free_tcp_port``: a loopback port nothing uses right now (the same
  helpers as the link tests': :func:`mavplan.sim.free_udp_port`).
* ``fake_clock``: a monotonic clock that moves only when the test says (``advance``).
"""

from __future__ import annotations

import pytest

from mavplan import sim
from tests.clock import FakeClock


@pytest.fixture
def free_udp_port() -> int:
    """A loopback UDP port that was free a moment ago."""
    return sim.free_udp_port()


@pytest.fixture
def free_tcp_port() -> int:
    """A loopback TCP port that was free a moment ago."""
    return sim.free_tcp_port()


@pytest.fixture
def fake_clock() -> FakeClock:
    return FakeClock()
