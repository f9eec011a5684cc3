"""Open a MAVLink 2 connection to a vehicle, find its autopilot, keep our heartbeat going.

URLs are pymavlink's connection strings (``README.md``, "Commands"): ``udpin:HOST:PORT``,
``udpout:HOST:PORT``, ``tcp:HOST:PORT``, or a serial device path (with ``baud``). We speak
MAVLink 2 (pymavlink picks the v2.0 dialect when ``MAVLINK20`` is set; signing needs it),
send a ``MAV_TYPE_GCS`` HEARTBEAT at 1 Hz from a background thread while connected
(``udpout:`` and ``tcp:`` peers only learn where we are from our traffic), and wait for the
HEARTBEAT of an autopilot: components that are not one (``MAV_AUTOPILOT_INVALID``, other
ground stations, our own system id) are ignored.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, dialect_for
from mavplan.errors import InputError, LinkError
from mavplan.link.signing import SigningKey

log = logging.getLogger(__name__)

_NETWORK_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")
_HEARTBEAT_PERIOD_S = 1.0


class SourceAddressError(InputError):
    """Our own MAVLink address (source system / component) cannot be used (exit 2)."""

    def __init__(self, address: str, problem: str) -> None:
        super().__init__(address, "", problem)
        self.address = address


class ConnectionUrlError(InputError):
    """A connection URL or link option that cannot be opened as written (exit 2).

    The link does not know which flag a value came from; the CLI names it (``--connect``).

    Attributes:
        url: the URL (or value) refused.
        problem: what is wrong with it.
    """

    def __init__(self, url: str, problem: str) -> None:
        super().__init__(url or "<empty URL>", "", problem)
        self.url = url
        self.problem = problem


@dataclass(frozen=True)
class VehicleInfo:
    """What the vehicle's latest HEARTBEAT says.

    Attributes:
        system_id, component_id: its MAVLink address (our target).
        autopilot: ``MAV_AUTOPILOT`` (12 PX4, 3 ArduPilot).
        mav_type: ``MAV_TYPE`` (2 quad, 13 hexa, 14 octo).
        base_mode, custom_mode: raw HEARTBEAT fields.
        armed: ``MAV_MODE_FLAG_SAFETY_ARMED`` is set.
        in_mission: flying its mission (PX4 AUTO/MISSION, ArduCopter AUTO).
        signed: its HEARTBEAT carried a MAVLink 2 signature.
    """

    system_id: int
    component_id: int
    autopilot: int
    mav_type: int
    base_mode: int
    custom_mode: int
    armed: bool
    in_mission: bool
    signed: bool = False

    @property
    def dialect(self) -> Dialect:
        """The vehicle's autopilot dialect (a generic one for an autopilot we do not know)."""
        return dialect_for(self.autopilot)


def flight_state(
    autopilot: int, mav_type: int, base_mode: int, custom_mode: int
) -> tuple[bool, bool]:
    """(armed, flying a mission) from HEARTBEAT fields.

    >>> flight_state(12, 2, 128 | 1, (4 << 16) | (4 << 24))
    (True, True)
    >>> flight_state(3, 2, 1, 3)
    (False, True)
    """
    armed = bool(base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return armed, False
    return armed, dialect_for(autopilot).in_mission(mav_type, custom_mode)


def check_url(url: str) -> str:
    """Return ``url`` if pymavlink can open it, else raise :class:`ConnectionUrlError`.

    >>> check_url("udpin:127.0.0.1:14550")
    'udpin:127.0.0.1:14550'
    """
    if not url:
        raise ConnectionUrlError(url, "empty connection URL")
    for prefix in _NETWORK_PREFIXES:
        if url.startswith(prefix):
            host, sep, port = url[len(prefix) :].rpartition(":")
            if not sep or not port.isdigit() or not 0 < int(port) < 65536:
                raise ConnectionUrlError(url, f"expected {prefix}HOST:PORT with a port 1-65535")
            return url
    if ":" in url.split("/")[0] and not url.startswith("/"):
        raise ConnectionUrlError(
            url, "unknown scheme; use udpin:, udpout:, tcp: or a serial device path"
        )
    return url


class Connection:
    """A pymavlink connection with our GCS heartbeat and the target vehicle's state.

    Sends are serialised with a lock (the heartbeat thread and the transfer share the link);
    receiving happens on the caller's thread only.
    """

    def __init__(self, url: str, mav, *, source_system: int, source_component: int, signing: bool):
        self.url = url
        self._mav = mav
        self.source_system = source_system
        self.source_component = source_component
        self.signing = signing
        self.info: VehicleInfo | None = None
        self.home_position = None  # the latest HOME_POSITION from the target
        #: HEARTBEATs heard from the target: a transfer that got no answer can tell a
        #: vehicle that ignores the request (still beating) from a dead link.
        self.heartbeats_heard = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def peer_signs(self) -> bool:
        """True once a signed MAVLink 2 packet arrived (counted even without our key)."""
        return getattr(self._mav.mav.signing, "sig_count", 0) > 0

    # -- sending ---------------------------------------------------------------------------
    def send(self, msg) -> None:
        """Send one pymavlink message (signed when a key is set)."""
        with self._lock:
            self._mav.mav.send(msg)

    def send_heartbeat(self) -> None:
        self.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
                3,
            )
        )

    def start_heartbeats(self) -> None:
        """Send our HEARTBEAT now and then at 1 Hz until :meth:`close`."""
        if self._thread is not None:
            return

        def beat() -> None:
            while not self._stop.is_set():
                try:
                    self.send_heartbeat()
                except OSError as exc:  # a closed or unplugged link: the transfer reports it
                    log.debug("heartbeat send failed: %s", exc)
                self._stop.wait(_HEARTBEAT_PERIOD_S)

        self._thread = threading.Thread(target=beat, name="mavplan-gcs-heartbeat", daemon=True)
        self._thread.start()

    # -- receiving -------------------------------------------------------------------------
    def recv(self, timeout_s: float):
        """The next message within ``timeout_s`` seconds, or None; tracks the target's state."""
        # recv_msg() parses what is buffered; only when nothing is, wait on the port with
        # select(). (recv_match() does the same with more bookkeeping per call: polling
        # hooks, type filters, two clock reads; a transfer calls this once per message.)
        mav = self._mav
        try:
            msg = mav.recv_msg()
            if msg is None and timeout_s > 0:
                mav.select(timeout_s)
                msg = mav.recv_msg()
        except OSError as exc:
            raise LinkError(f"{self.url}: link failed while receiving: {exc}") from exc
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if self.info is not None and msg.get_srcSystem() == self.info.system_id:
            mtype = msg.get_type()
            if mtype == "HEARTBEAT" and msg.get_srcComponent() == self.info.component_id:
                self.info = self._info_from(msg)
                self.heartbeats_heard += 1
            elif mtype == "HOME_POSITION":
                self.home_position = msg
        return msg

    def _info_from(self, hb) -> VehicleInfo:
        armed, in_mission = flight_state(hb.autopilot, hb.type, hb.base_mode, hb.custom_mode)
        return VehicleInfo(
            system_id=hb.get_srcSystem(),
            component_id=hb.get_srcComponent(),
            autopilot=hb.autopilot,
            mav_type=hb.type,
            base_mode=hb.base_mode,
            custom_mode=hb.custom_mode,
            armed=armed,
            in_mission=in_mission,
            signed=bool(getattr(hb, "_signed", False)),
        )

    def is_autopilot_heartbeat(self, msg) -> bool:
        """A HEARTBEAT from an autopilot other than us (not a GCS, not a companion, not ours)."""
        return (
            msg is not None
            and msg.get_type() == "HEARTBEAT"
            and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and msg.type != mavlink.MAV_TYPE_GCS
            and msg.get_srcSystem() != self.source_system
        )

    def wait_for_vehicle(self, timeout_s: float, clock=time.monotonic) -> VehicleInfo:
        """Block until an autopilot's HEARTBEAT arrives; learn its address and state.

        Raises:
            LinkError: none within ``timeout_s`` (naming the URL and the wait).
        """
        start = clock()
        heard_others = 0
        while True:
            left = timeout_s - (clock() - start)
            if left <= 0:
                break
            msg = self.recv(min(left, 0.25))
            if msg is None:
                continue
            if self.is_autopilot_heartbeat(msg):
                self.info = self._info_from(msg)
                log.info(
                    "vehicle %d/%d: autopilot %d, MAV_TYPE %d",
                    self.info.system_id,
                    self.info.component_id,
                    self.info.autopilot,
                    self.info.mav_type,
                )
                return self.info
            if msg.get_type() == "HEARTBEAT":
                heard_others += 1
        hint = (
            f" (heard {heard_others} heartbeats from non-autopilot components)"
            if heard_others
            else ""
        )
        if self.signing:
            hint += "; signing is on, so unsigned or wrongly signed messages are dropped"
        raise LinkError(f"no autopilot HEARTBEAT on {self.url} within {timeout_s:.1f} s{hint}")

    @contextlib.contextmanager
    def restarting(self, reconnect_delay_s: float = 0.2):
        """While the vehicle restarts (a reboot): a TCP link that the vehicle closes is opened
        again as it listens once more (ArduPilot SITL re-executes itself), and pymavlink's
        notes about it go to stderr, not to our stdout (``--json``)."""
        mav = self._mav
        saved = {k: getattr(mav, k) for k in ("autoreconnect", "reconnect_delay", "retries")
                 if hasattr(mav, k)}  # fmt: skip
        if "autoreconnect" in saved:
            mav.autoreconnect, mav.reconnect_delay, mav.retries = True, reconnect_delay_s, 1
        try:
            with contextlib.redirect_stdout(sys.stderr):
                yield
        finally:
            for key, value in saved.items():
                setattr(mav, key, value)

    def close(self) -> None:
        """Stop the heartbeat thread and close the port (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2 * _HEARTBEAT_PERIOD_S)
            self._thread = None
        with self._lock, contextlib.suppress(OSError):
            self._mav.close()


_ENVIRONMENT_LOCK = threading.Lock()


@contextlib.contextmanager
def _mavlink2_environment():
    """``MAVLINK20=1`` for the duration of one ``mavlink_connection`` call, then as it was.

    pymavlink picks a connection's wire protocol from that environment variable when the
    connection sets its dialect; setting it for good would change what every other pymavlink
    user in the process (a MAVProxy module, a test harness speaking MAVLink 1) gets.
    """
    with _ENVIRONMENT_LOCK:
        before = os.environ.get("MAVLINK20")
        os.environ["MAVLINK20"] = "1"
        try:
            yield
        finally:
            if before is None:
                os.environ.pop("MAVLINK20", None)
            else:
                os.environ["MAVLINK20"] = before


def open_connection(
    url: str,
    *,
    baud: int = 57600,
    source_system: int = 255,
    source_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
    signing_key: SigningKey | None = None,
) -> Connection:
    """Open ``url`` as MAVLink 2 (signed if a key is given) and start our heartbeat.

    Raises:
        ConnectionUrlError: a malformed URL.
        SourceAddressError: a source system/component out of range.
        LinkError: the port or socket cannot be opened.
    """
    check_url(url)
    if not 1 <= source_system <= 255 or not 0 <= source_component <= 255:
        raise SourceAddressError(
            f"{source_system}/{source_component}",
            "our MAVLink system/component id is out of range (system 1-255, component 0-255)",
        )
    from pymavlink import mavutil  # imported here: mavutil has import-time side effects

    try:
        with _mavlink2_environment():
            mav = mavutil.mavlink_connection(
                url,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                dialect="common",
                autoreconnect=False,
                retries=1,
            )
    except (OSError, ValueError) as exc:
        raise LinkError(f"cannot open {url}: {exc}") from exc
    except Exception as exc:  # pyserial's SerialException is not an OSError
        raise LinkError(f"cannot open {url}: {exc}") from exc
    if getattr(mav.mav, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
        mav.close()
        raise LinkError(f"{url}: pymavlink opened a MAVLink 1 link; MAVLink 2 is required")
    if signing_key is not None:
        mav.setup_signing(signing_key.secret, sign_outgoing=True)
    conn = Connection(
        url,
        mav,
        source_system=source_system,
        source_component=source_component,
        signing=signing_key is not None,
    )
    conn.start_heartbeats()
    return conn


__all__ = [
    "Connection",
    "ConnectionUrlError",
    "SourceAddressError",
    "VehicleInfo",
    "check_url",
    "flight_state",
    "open_connection",
]
