"""A null-modem cable between two pseudo-terminals, for serial dry runs and tests.

``NullModemCable()`` opens two pty pairs and relays bytes between their master ends in two
threads, so a vehicle opens ``vehicle_path`` and a ground station ``gcs_path`` exactly as they
would open ``/dev/ttyUSB0`` (pymavlink treats a pty path as a serial device)::

    with NullModemCable() as cable:
        SimVehicle(cable.vehicle_path, ...)           # the vehicle end
        connect(cable.gcs_path, baud=57600)           # the ground-station end
"""

from __future__ import annotations

import contextlib
import os
import select
import threading


class NullModemCable:
    """Two pseudo-terminals joined by relay threads; open one path at each end.

    Attributes:
        vehicle_path: the pty the vehicle opens.
        gcs_path: the pty the ground station opens.
    """

    _CHUNK_BYTES = 4096
    _POLL_S = 0.05

    def __init__(self) -> None:
        self._pairs = [os.openpty() for _ in range(2)]  # (master, slave) each
        self.vehicle_path, self.gcs_path = (os.ttyname(slave) for _, slave in self._pairs)
        self._stop = threading.Event()
        (a, _), (b, _) = self._pairs
        self._threads = [
            threading.Thread(target=self._relay, args=ends, daemon=True)
            for ends in ((a, b), (b, a))
        ]
        for thread in self._threads:
            thread.start()

    def _relay(self, src: int, dst: int) -> None:
        while not self._stop.is_set():
            if select.select([src], [], [], self._POLL_S)[0]:
                try:
                    os.write(dst, os.read(src, self._CHUNK_BYTES))
                except OSError:  # the other end was closed: the cable is unplugged
                    return

    def close(self) -> None:
        """Stop the relays and close all four file descriptors."""
        self._stop.set()
        for thread in self._threads:
            thread.join(1.0)
        for master, slave in self._pairs:
            for fd in (master, slave):
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._pairs = []

    def __enter__(self) -> NullModemCable:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
