"""A simulated multirotor that speaks the MAVLink mission protocol over a real link.

:class:`SimVehicle` listens (or talks) on a pymavlink connection string, sends a 1 Hz
``HEARTBEAT`` as a PX4 or ArduPilot multirotor would, and runs the vehicle side of the mission,
fence and rally transfers (:class:`~mavplan.sim.protocol.MissionServer`) with the behaviour of
the chosen autopilot. Link faults and scripted protocol failures come from a
:class:`~mavplan.sim.faults.FaultConfig`.

Example (a dry run target for ``mavplan upload --connect udpin:0.0.0.0:14550``)::

    with SimVehicle("udpout:127.0.0.1:14550", autopilot="ardupilot") as vehicle:
        ...  # upload with any ground station
        print(vehicle.mission())

Only pymavlink's connection classes are used (for the byte transport behind ``udpin:``,
``udpout:``, ``tcpin:``, ``tcp:`` and serial paths); parsing, packing and signing use one
MAVLink 2 instance of the ``common`` dialect owned by the vehicle, so nothing depends on the
``MAVLINK20`` environment variable.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import dialect_for
from mavplan.mission.items import HomePosition, MissionItem
from mavplan.sim.faults import Direction, FaultConfig, FaultEvent, FaultPipe, LinePacer
from mavplan.sim.flight import FlightModel
from mavplan.sim.params import ParamServer
from mavplan.sim.protocol import MISSION, RALLY, ProtocolTimings, default_timings
from mavplan.sim.servers import mission_server
from mavplan.vehicles import frame_profile

__all__ = ["SimVehicle", "DEFAULT_HOME"]

log = logging.getLogger(__name__)
M = mavlink

#: ArduPilot SITL's default location (CMAC, Canberra), AMSL metres.
DEFAULT_HOME = HomePosition(lat_e7=-353632610, lon_e7=1491652300, alt_amsl_m=584.09)

_CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


#: Commands the flight model answers.
_FLIGHT_COMMANDS = frozenset(
    {
        M.MAV_CMD_MISSION_START,
        M.MAV_CMD_DO_SET_MODE,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
    }
)


def check_home(home: HomePosition) -> None:
    """Refuse a home a HOME_POSITION cannot carry (lat/lon within range, altitude in int32 mm).

    Raises:
        ValueError: naming the bad value.
    """
    if not (abs(home.lat_e7) <= 900_000_000 and abs(home.lon_e7) <= 1_800_000_000):
        raise ValueError(
            f"home latitude/longitude {home.lat_deg}, {home.lon_deg} is outside [-90, 90] / [-180, 180]"
        )
    if not (math.isfinite(home.alt_amsl_m) and abs(home.alt_amsl_m) < 1e5):
        raise ValueError(
            f"home altitude {home.alt_amsl_m} m AMSL is not a finite altitude below 100 km"
        )


def parse_home(text: str) -> HomePosition:
    """``LAT,LON,ALT`` (degrees, degrees, metres AMSL) as a home the vehicle can report.

    >>> parse_home("47.3769,8.5417,408").lat_e7
    473769000

    Raises:
        ValueError: not three numbers, or a home :func:`check_home` refuses.
    """
    try:
        lat, lon, alt = (float(p) for p in text.split(","))
    except ValueError:
        raise ValueError(
            f"{text!r}: expected LAT,LON,ALT (degrees, degrees, metres AMSL)"
        ) from None
    if not all(math.isfinite(v) for v in (lat, lon)) or abs(lat) > 90 or abs(lon) > 180:
        raise ValueError(f"{text!r}: latitude in [-90, 90] and longitude in [-180, 180]")
    home = HomePosition(int(round(lat * 1e7)), int(round(lon * 1e7)), alt)
    check_home(home)
    return home


class _NoFile:
    """The encoder's ``file``: the vehicle packs messages itself and never calls ``send``."""

    def write(self, buf: bytes) -> None:  # pragma: no cover - never used
        raise RuntimeError("SimVehicle packs and writes messages itself")


class SimVehicle:
    """A simulated PX4 or ArduPilot multirotor's MAVLink mission server.

    Args:
        url: pymavlink connection string the vehicle uses: ``udpout:HOST:PORT`` (sends to a GCS
            listening there, as SITL does), ``udpin:HOST:PORT`` (listens; answers whoever
            spoke last), ``tcpin:HOST:PORT`` (TCP server for a GCS using ``tcp:HOST:PORT``),
            ``tcp:HOST:PORT``, or a serial / pty device path (with ``baud``).
        frame: ``quad``, ``hexa`` or ``octo`` (the HEARTBEAT's MAV_TYPE).
        autopilot: ``px4`` or ``ardupilot`` (protocol behaviour and the HEARTBEAT's autopilot),
            or ``generic`` (the mission protocol as written, ``MAV_AUTOPILOT_GENERIC``).
        capacity: most mission items accepted (ArduPilot: counting home at seq 0); None is the
            autopilot's default (PX4 2000, ArduPilot 700). Fence and rally keep their defaults.
        faults: link faults and scripted failures, or None for a clean link.
        seed: seed of every fault decision (same seed, same faults).
        system_id: MAVLink system id.
        component_id: MAVLink component id.
        signing_key: 32-byte MAVLink 2 signing key (bytes, or an object with a ``secret``
            attribute such as ``mavplan.link.signing.SigningKey``); outgoing messages are signed.
        require_signing: accept only correctly signed messages (needs ``signing_key``).
        baud: serial baud rate (serial paths only).
        home: the vehicle's home position (default: ArduPilot SITL's CMAC field).
        request_timeout_s: re-request timeout for a missing item (default: the autopilot's,
            PX4 0.25 s, ArduPilot 1 s).
        transfer_timeout_s: abandon a transfer after this long without a message (default:
            PX4 5 s, ArduPilot 8 s).
        heartbeat_period_s: HEARTBEAT (and MISSION_CURRENT) period.
        clock: monotonic clock in seconds (injected for tests).
        adaptive_timers: re-request a missing item after the measured RTO (RFC 6298, floor
            ``min_rto_s``, ceiling ``request_timeout_s``) instead of the autopilot's fixed
            timer. Off by default: PX4 and ArduPilot use fixed timers.
        min_rto_s: the adaptive RTO's floor, seconds.
        on_upload: called (on the vehicle's thread) with (mission type, items held) after each
            completed upload, e.g. to log it.
        parameters: start values of the simulated parameters (name -> value) instead of the
            autopilot's SITL defaults (:func:`mavplan.sim.params.parameter_facts`); they
            answer ``PARAM_REQUEST_READ``, ``PARAM_REQUEST_LIST`` and ``PARAM_SET`` in the
            autopilot's encoding (:mod:`mavplan.sim.params`) and decide how it flies.
        speedup: vehicle seconds per wall-clock second of the flight (as SITL's --speedup).
        telemetry_period_s: GLOBAL_POSITION_INT period while armed (wall seconds); idle, it
            goes out with each HEARTBEAT.
        mission_types: the ``MAV_MISSION_TYPE``s it keeps (default mission, fence and rally);
            the others are refused with ``MAV_MISSION_UNSUPPORTED``.
        ignore_unsupported_types: stay silent instead (no answer at all to a fence or rally
            ``MISSION_REQUEST_LIST``, ``MISSION_COUNT`` or ``MISSION_CLEAR_ALL`` of a type not
            in ``mission_types``), as an old mission-only vehicle does.
        line_rate_bps: emulate a serial line of this many bits/s (8N1, 10 bits a byte) in
            both directions, on any transport: received bytes reach the vehicle, and its
            packets leave, no faster than the line carries them. None: no limit. (``baud``
            only configures a real serial port; a pty ignores it.)

    Raises:
        KeyError: unknown frame or autopilot (the message lists the choices).
        ValueError: a signing key that is not 32 bytes, ``require_signing`` without a key,
            a negative capacity, a home a HOME_POSITION cannot carry, or bad timeouts.
    """

    def __init__(
        self,
        url: str,
        *,
        frame: str = "quad",
        autopilot: str = "px4",
        capacity: int | None = None,
        faults: FaultConfig | None = None,
        seed: int = 0,
        system_id: int = 1,
        component_id: int = 1,
        signing_key: bytes | None = None,
        require_signing: bool = False,
        baud: int = 57600,
        home: HomePosition | None = None,
        request_timeout_s: float | None = None,
        transfer_timeout_s: float | None = None,
        heartbeat_period_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        adaptive_timers: bool = False,
        min_rto_s: float = 0.0002,
        line_rate_bps: float | None = None,
        on_upload: Callable[[int, int], None] | None = None,
        parameters: dict[str, float] | None = None,
        mission_types: tuple[int, ...] = (0, 1, 2),
        ignore_unsupported_types: bool = False,
        speedup: float = 1.0,
        telemetry_period_s: float = 0.2,
    ):
        self.url = url
        self.frame = frame_profile(frame)
        # Any dialect the simulator has a server for (also "generic": the protocol as written).
        self.dialect = dialect_for(autopilot)  # KeyError: the choices
        if signing_key is not None and not isinstance(signing_key, bytes | bytearray):
            # mavplan.link.signing.SigningKey (duck-typed: sim does not import link).
            signing_key = getattr(signing_key, "secret", signing_key)
        if signing_key is not None and len(signing_key) != 32:
            raise ValueError(f"a MAVLink 2 signing key is 32 bytes, not {len(signing_key)}")
        if require_signing and signing_key is None:
            raise ValueError("require_signing needs a signing_key")
        if capacity is not None and capacity < 0:
            raise ValueError(f"capacity is a number of items >= 0, not {capacity!r}")
        home = home or DEFAULT_HOME
        check_home(home)
        defaults = default_timings(self.dialect)
        self.timings = ProtocolTimings(
            request_timeout_s if request_timeout_s is not None else defaults.request_timeout_s,
            transfer_timeout_s if transfer_timeout_s is not None else defaults.transfer_timeout_s,
            adaptive=adaptive_timers,
            min_rto_s=min_rto_s,
        )
        self.faults = faults or FaultConfig()
        self.seed = seed
        self.system_id = system_id
        self.component_id = component_id
        self.baud = baud
        self.heartbeat_period_s = heartbeat_period_s
        self._clock = clock
        if not (math.isfinite(speedup) and speedup > 0):
            raise ValueError(f"speedup must be a positive number, not {speedup!r}")
        self.speedup = float(speedup)
        self.telemetry_period_s = telemetry_period_s
        self._armed = False
        self._flying_mission = False

        self._mav = mavlink.MAVLink(_NoFile(), srcSystem=system_id, srcComponent=component_id)
        self._mav.robust_parsing = True
        if signing_key is not None:
            self._setup_signing(bytes(signing_key), require_signing)
        self._server = mission_server(
            self.dialect,
            self._mav,
            self._send,
            system_id=system_id,
            component_id=component_id,
            home=home,
            capacity=None if capacity is None else {MISSION: capacity},
            timings=self.timings,
            script=self.faults.script,
            error_ack=self.faults.error_ack,
            on_upload=on_upload,
            mission_types=tuple(mission_types),
            ignore_unsupported_types=ignore_unsupported_types,
        )
        self._params = ParamServer(
            self.dialect,
            self._mav,
            self._send,
            system_id=system_id,
            component_id=component_id,
            values=parameters,
        )
        rules = self.dialect.flight_rules
        #: The flight (None for a dialect that does not fly: generic).
        self.flight: FlightModel | None = None
        if rules is not None:
            self.flight = FlightModel(
                rules,
                home,
                self._params.get,
                boot_param=self._params.get_at_boot,
                mission=lambda: self._server.items(MISSION),
                rally=lambda: self._server.items(RALLY),
                return_model=self.dialect.return_model,
                home_in_mission=self.dialect.home_in_mission,
            )
        self._clock_origin_s: float | None = None
        self._last_reached: int | None = None
        self._rebooting_until_s: float | None = None
        self._next_telemetry_s = 0.0
        self._up: FaultPipe = FaultPipe(self.faults, Direction.UP, seed)
        self._down: FaultPipe = FaultPipe(self.faults, Direction.DOWN, seed)
        self._pipes_lock = threading.Lock()
        self._line_up = LinePacer(line_rate_bps) if line_rate_bps is not None else None
        self._line_down = LinePacer(line_rate_bps) if line_rate_bps is not None else None
        #: Bytes read from / written to the link (after the line emulation, before faults).
        self.bytes_received = 0
        self.bytes_sent = 0
        self._conn = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._next_heartbeat_s = 0.0
        self.messages_received = 0
        self.rejected_unsigned = 0

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> SimVehicle:
        """Open the link and run the vehicle in a background thread.

        Returns:
            self, so that ``vehicle = SimVehicle(...).start()`` works.

        Raises:
            OSError: the link could not be opened (e.g. the UDP/TCP port is taken).
            RuntimeError: already started.
        """
        if self._thread is not None:
            raise RuntimeError("SimVehicle already started")
        self._open()
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, name=f"SimVehicle({self.url})", daemon=True
        )
        self._thread.start()
        return self

    def wait_ready(self, timeout_s: float = 5.0) -> bool:
        """Wait until the vehicle has sent its first HEARTBEAT; False after ``timeout_s``."""
        return self._ready.wait(timeout_s)

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the thread and close the link (idempotent)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout_s)
        self._close()

    def open(self) -> SimVehicle:
        """Open the link now (bind its UDP/TCP port, open its serial device), so that a
        caller can say the vehicle runs only once it does; :meth:`run_forever` and
        :meth:`start` use the link already open.

        Raises:
            OSError: the link could not be opened (e.g. the port is taken).
        """
        self._open()
        return self

    def run_forever(self) -> None:
        """Run in the calling thread until KeyboardInterrupt (for ``mavplan sim``)."""
        self._open()
        try:
            while not self._stop.is_set():
                self._step()
        except KeyboardInterrupt:
            pass
        finally:
            self._close()

    def __enter__(self) -> SimVehicle:
        self.start()
        if not self.wait_ready():
            self.stop()
            raise RuntimeError(f"SimVehicle on {self.url} did not start")
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def error(self) -> BaseException | None:
        """The exception that ended the background thread, if one did."""
        return self._error

    # -- state --------------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        """Reflected in the HEARTBEAT: base_mode's SAFETY_ARMED flag and system_status."""
        return self.flight.armed if self.flight is not None else self._armed

    @armed.setter
    def armed(self, value: bool) -> None:
        # Set by hand (tests): the state only, no arming checks and no flight.
        with self._server.lock:
            if self.flight is not None:
                self.flight.armed = bool(value)
            self._armed = bool(value)

    @property
    def flying_mission(self) -> bool:
        """In the mission mode (PX4 AUTO.MISSION, ArduCopter AUTO): HEARTBEAT, MISSION_CURRENT."""
        if self.flight is not None:
            return self.flight.mode == "auto"
        return self._flying_mission

    @flying_mission.setter
    def flying_mission(self, value: bool) -> None:
        with self._server.lock:
            if self.flight is not None:
                self.flight.mode = "auto" if value else self.flight.rules.idle_mode
            self._flying_mission = bool(value)

    def vehicle_time_s(self) -> float:
        """Seconds of vehicle time since it started (wall time x ``speedup``)."""
        if self._clock_origin_s is None:
            return 0.0
        return (self._clock() - self._clock_origin_s) * self.speedup

    def mission(self, mission_type: int = MISSION) -> list[MissionItem]:
        """What the vehicle holds for ``mission_type`` (0 mission, 1 fence, 2 rally).

        The items are exactly what a download returns, in sequence order: on ArduPilot item 0
        is the vehicle's own home and every item shows the autopilot's read-back habits.
        Thread-safe.
        """
        return self._server.items(mission_type)

    def parameter(self, name: str) -> float:
        """The value of a simulated parameter (``KeyError`` for one it does not have)."""
        with self._server.lock:
            return self._params.values[name]

    def set_parameter(self, name: str, value: float) -> None:
        """Set a parameter as a ground station's PARAM_SET would (saved; a reboot-only one
        acts after :meth:`reboot`).

        Raises:
            ValueError: a name the vehicle does not have, or a value its type cannot hold.
        """
        from mavplan.sim.params import parameter_problem

        problem = parameter_problem(self.dialect, name, float(value))
        if problem is not None:
            raise ValueError(problem)
        with self._server.lock:
            self._params.values[name] = float(value)

    @property
    def parameters(self) -> dict[str, float]:
        """Every simulated parameter and its value."""
        with self._server.lock:
            return dict(self._params.values)

    @property
    def home(self) -> HomePosition:
        """The vehicle's home position."""
        return self._server.home

    @property
    def current_seq(self) -> int:
        """The current mission item (MISSION_SET_CURRENT / MAV_CMD_DO_SET_MISSION_CURRENT)."""
        return self._server.current_seq

    @property
    def completed_uploads(self) -> int:
        """How many uploads the vehicle has stored (the final item received and accepted)."""
        return self._server.completed_uploads

    @property
    def busy(self) -> bool:
        """Whether a mission transfer is in progress."""
        return self._server.busy

    @property
    def fault_events(self) -> list[FaultEvent]:
        """Every link fault injected so far, up then down, in order."""
        with self._pipes_lock:
            return list(self._up.events) + list(self._down.events)

    @property
    def request_timer(self):
        """The adaptive re-request timer (:class:`~mavplan.sim.protocol.RequestTimer`)."""
        return self._server.request_timer

    def reset_faults(self, faults: FaultConfig | None = None, *, seed: int | None = None) -> None:
        """Start the link faults again from ``seed`` (and ``faults``), keeping the link open.

        Packets still queued in the old fault pipes are dropped; the events list restarts.
        A soak test uses it to run many seeded uploads over one connection.

        Args:
            faults: the new configuration (None keeps the current one); its scripted failure
                applies from now on.
            seed: the new seed (None keeps the current one).
        """
        with self._pipes_lock, self._server.lock:
            if faults is not None:
                self.faults = faults
                self._server.script = faults.script
                self._server.error_ack = faults.error_ack
            if seed is not None:
                self.seed = seed
            self._up = FaultPipe(self.faults, Direction.UP, self.seed)
            self._down = FaultPipe(self.faults, Direction.DOWN, self.seed)

    # -- link ---------------------------------------------------------------------------------

    def _setup_signing(self, key: bytes, require: bool) -> None:
        signing = self._mav.signing
        signing.secret_key = key
        signing.sign_outgoing = True
        signing.link_id = 0
        # 10 us units since 2015-01-01, as the MAVLink signing spec and pymavlink set it.
        signing.timestamp = int((max(time.time(), 1420070400) - 1420070400) * 100_000)
        if require:
            signing.allow_unsigned_callback = self._reject_unsigned
        else:
            signing.allow_unsigned_callback = lambda _mav, _msgid: True

    def _reject_unsigned(self, _mav, _msgid: int) -> bool:
        self.rejected_unsigned += 1
        return False

    def _open(self) -> None:
        if self._conn is None:
            self._conn = mavutil.mavlink_connection(
                self.url,
                baud=self.baud,
                source_system=self.system_id,
                source_component=self.component_id,
                input=True,
            )

    def _close(self) -> None:
        conn, self._conn = self._conn, None
        if conn is not None:
            with contextlib.suppress(OSError):  # closing an already dead socket
                conn.close()

    def _send(self, msg) -> None:
        """Pack ``msg`` (sequence number, signature) and hand it to the downlink fault pipe."""
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        with self._pipes_lock:
            self._down.push(bytes(buf), msg.get_type(), self._clock())

    # -- the loop -----------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._step()
        except BaseException as exc:  # pragma: no cover - reported through .error
            self._error = exc
            log.exception("SimVehicle on %s stopped", self.url)
            if isinstance(exc, KeyboardInterrupt):
                raise

    def _next_event_s(self) -> float | None:
        """The earliest time a queued packet, a line or a protocol timer needs the loop."""
        with self._pipes_lock:
            times = [self._up.next_release_s(), self._down.next_release_s()]
        times.append(self._server.next_timer_s())
        for line in (self._line_up, self._line_down):
            if line is not None:
                times.append(line.next_release_s())
        return min((t for t in times if t is not None), default=None)

    def _parse(self, data: bytes, now: float) -> None:
        self.bytes_received += len(data)
        msgs = self._mav.parse_buffer(data) or []
        with self._pipes_lock:
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    continue
                self._up.push(msg, msg.get_type(), now)

    def _step(self) -> None:
        conn = self._conn
        if conn is None:
            raise RuntimeError("SimVehicle's link is not open")
        now = self._clock()
        if self._clock_origin_s is None:
            self._clock_origin_s = now
        if self._rebooting_until_s is not None:
            if now < self._rebooting_until_s:
                conn.select(min(0.01, self._rebooting_until_s - now))
                while conn.recv(4096):
                    pass  # a rebooting vehicle hears nothing
                return
            self._rebooting_until_s = None
            self._next_heartbeat_s = now
        self._fly(now)
        if now >= self._next_heartbeat_s:
            self._send_heartbeat()
            self._next_heartbeat_s = now + self.heartbeat_period_s
            self._ready.set()
        if self.flight is not None and self.armed and now >= self._next_telemetry_s:
            self._send_position()
            self._next_telemetry_s = now + self.telemetry_period_s
        wait_s = min(0.01, max(0.0, self._next_heartbeat_s - now))
        event_s = self._next_event_s()
        if event_s is not None:
            wait_s = min(wait_s, max(0.0, event_s - now))
        conn.select(wait_s)
        while True:
            data = conn.recv(4096)
            if not data:
                break
            if isinstance(data, str):  # pragma: no cover - old pymavlink returns "" / str
                data = data.encode("latin-1")
            if self._line_up is not None:
                self._line_up.push(data, self._clock())
            else:
                self._parse(data, self._clock())
        if self._line_up is not None:
            now = self._clock()
            for chunk in self._line_up.pop_due(now):
                self._parse(chunk, now)
        now = self._clock()
        with self._pipes_lock:
            due = self._up.pop_due(now)
        for msg in due:
            self.messages_received += 1
            self._handle(msg, now)
        self._server.tick(now)
        with self._pipes_lock:
            out = self._down.pop_due(self._clock())
        if self._line_down is not None:
            for buf in out:
                self._line_down.push(buf, self._clock())
            out = self._line_down.pop_due(self._clock())
        for buf in out:
            self.bytes_sent += len(buf)
            conn.write(buf)

    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            with self._server.lock:
                self._on_command(msg)
        elif kind == "SET_MODE":
            with self._server.lock:
                if msg.target_system == self.system_id and self.flight is not None:
                    self._set_custom_mode(msg.custom_mode)
        elif kind.startswith("PARAM_"):
            with self._server.lock:
                self._params.handle(msg)
        else:
            self._server.handle(msg, now)

    # -- telemetry and commands ---------------------------------------------------------------

    def _mode(self) -> tuple[int, int]:
        """(base_mode, custom_mode) as the autopilot reports them (its dialect's modes)."""
        flight = self.flight
        if flight is None:
            return self.dialect.heartbeat_mode(armed=self.armed, flying_mission=self.flying_mission)
        idle = flight.mode == flight.rules.idle_mode or flight.mode == "manual"
        base, _ = self.dialect.heartbeat_mode(armed=flight.armed, flying_mission=not idle)
        return base, flight.rules.modes[flight.mode]

    def _send_heartbeat(self) -> None:
        with self._server.lock:
            base_mode, custom_mode = self._mode()
            status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
            self._send(
                self._mav.heartbeat_encode(
                    self.frame.mav_type, self.dialect.mav_autopilot, base_mode, custom_mode, status, 3
                )
            )
            self._send(self._mission_current())
            if self.flight is not None:
                if self.flight.rules.reached_latest_only and self._last_reached is not None:
                    self._send(self._mav.mission_item_reached_encode(self._last_reached))
                if not self.armed:
                    self._send_position()
                if self.flight.rules.gripper.output_function is not None:
                    self._send_servos()

    # -- the flight -----------------------------------------------------------------------------

    def _mission_current(self):
        if self.flight is not None:
            self._server.current_seq = self.flight.current_seq
        return self._server.mission_current_message(flying=self.flying_mission)

    def _fly(self, now: float) -> None:
        """Advance the flight model to now and tell the ground station what happened."""
        flight = self.flight
        if flight is None:
            return
        with self._server.lock:
            flight.step(self.vehicle_time_s())
            events = flight.drain_events()
            if flight.rules.reached_latest_only:
                reached = [e for e in events if e.kind == "reached"]
                events = [e for e in events if e.kind != "reached" or e is reached[-1]]
            for event in events:
                if event.kind == "text":
                    self._send(
                        self._mav.statustext_encode(event.severity, event.text.encode()[:50])
                    )
                elif event.kind == "reached":
                    self._last_reached = event.seq
                    self._send(self._mav.mission_item_reached_encode(event.seq))
                elif event.kind == "current":
                    self._send(self._mission_current())
                elif event.kind == "servo":
                    self._send_servos()
                elif event.kind in ("armed", "mode"):
                    self._next_heartbeat_s = min(self._next_heartbeat_s, now)

    def _send_position(self) -> None:
        flight = self.flight
        assert flight is not None
        lat_e7, lon_e7 = flight.lat_lon_e7()
        north, east, up = flight.position_m
        vx, vy, vz = flight.velocity_m_s()
        self._send(
            self._mav.global_position_int_encode(
                int(self.vehicle_time_s() * 1000) & 0xFFFFFFFF,
                lat_e7,
                lon_e7,
                int(round((self.home.alt_amsl_m + up) * 1000)),
                int(round(up * 1000)),
                int(round(vx * 100)),
                int(round(vy * 100)),
                int(round(-vz * 100)),
                int(round(flight.heading_deg() * 100)) % 36000,
            )
        )

    def _send_servos(self) -> None:
        flight = self.flight
        assert flight is not None
        pwm = flight.servo_outputs()
        self._send(
            self._mav.servo_output_raw_encode(
                int(self.vehicle_time_s() * 1e6) & 0xFFFFFFFF, 0, *pwm
            )
        )

    def _set_custom_mode(self, custom_mode: int) -> bool:
        flight = self.flight
        if flight is None:
            return False
        for name, number in flight.rules.modes.items():
            if number == custom_mode:
                return flight.set_mode(name)
        return False

    def reboot(self) -> None:
        """Restart the vehicle (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN): silent for the autopilot's
        reboot pause, then heartbeats again from home, with the saved parameters in effect."""
        with self._server.lock:
            self._params.reboot()
            self._last_reached = None
            if self.flight is not None:
                self.flight.reboot()
                pause_s = self.flight.rules.reboot_pause_s / self.speedup
            else:
                pause_s = 1.0
            self._rebooting_until_s = self._clock() + pause_s
            self._ready.clear()

    def _home_position_message(self):
        home = self.home
        return self._mav.home_position_encode(
            home.lat_e7,
            home.lon_e7,
            int(round(home.alt_amsl_m * 1000)),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
        )

    def _capabilities(self) -> int:
        # The parameter encoding the autopilot announces (PX4 bytewise, ArduPilot C cast).
        encoding = (
            M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            if self.dialect.param_bytewise
            else M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        )
        kept = self._server.mission_types
        missing = (
            0 if M.MAV_MISSION_TYPE_FENCE in kept else M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        ) | (0 if M.MAV_MISSION_TYPE_RALLY in kept else M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
        return (_CAPABILITIES | encoding) & ~missing

    def _autopilot_version_message(self):
        return self._mav.autopilot_version_encode(
            self._capabilities(), 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.system_id
        )

    def _on_command(self, msg) -> None:
        if msg.target_system not in (0, self.system_id) or msg.target_component not in (
            0,
            self.component_id,
        ):
            return
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        command = msg.command
        result = M.MAV_RESULT_ACCEPTED
        follow_up = None
        if command == M.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(msg.param1)
            if wanted == M.MAVLINK_MSG_ID_HOME_POSITION:
                follow_up = self._home_position_message()
            elif wanted == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                follow_up = self._autopilot_version_message()
            elif wanted == M.MAVLINK_MSG_ID_MISSION_CURRENT:
                follow_up = self._mission_current()
            else:
                result = M.MAV_RESULT_UNSUPPORTED
        elif command == M.MAV_CMD_SET_MESSAGE_INTERVAL and self.flight is not None:
            # Only the position stream's rate is modelled (vehicle-time interval, as SITL).
            if int(msg.param1) == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT and msg.param2 > 0:
                self.telemetry_period_s = max(0.01, msg.param2 / 1e6 / self.speedup)
        elif command == M.MAV_CMD_GET_HOME_POSITION:
            follow_up = self._home_position_message()
        elif command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            follow_up = self._autopilot_version_message()
        elif command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            if self._server.set_current(int(msg.param1)):
                if self.flight is not None:
                    self.flight.jump_to(self._server.current_seq)
                follow_up = self._mission_current()
            else:
                result = M.MAV_RESULT_DENIED
        elif command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if self.flight is None:
                self._armed = msg.param1 >= 0.5
            elif msg.param1 >= 0.5:
                result = M.MAV_RESULT_ACCEPTED if self.flight.arm() else M.MAV_RESULT_FAILED
            elif not self.flight.disarm() and int(msg.param2) != 21196:
                result = M.MAV_RESULT_FAILED
            elif self.flight.armed:
                self.flight.landed = True  # forced: the motors stop where it is
                self.flight.disarm()
        elif self.flight is not None and command in _FLIGHT_COMMANDS:
            result = self._flight_command(command, msg)
        else:
            result = M.MAV_RESULT_UNSUPPORTED
        self._send(self._mav.command_ack_encode(command, result, 0, 0, partner[0], partner[1]))
        if follow_up is not None:
            self._send(follow_up)
        if command == M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and result == M.MAV_RESULT_ACCEPTED:
            self.reboot()

    def _flight_command(self, command: int, msg) -> int:
        flight = self.flight
        assert flight is not None
        ok = True
        if command == M.MAV_CMD_MISSION_START:
            ok = flight.start_mission()
        elif command == M.MAV_CMD_DO_SET_MODE:
            ok = self._set_custom_mode(int(msg.param2))
        elif command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ok = flight.set_mode("rtl")
        elif command == M.MAV_CMD_NAV_LAND:
            ok = flight.set_mode("land")
        elif command == M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            # Only param1 1 (reboot the autopilot), and not in flight.
            ok = int(msg.param1) == 1 and not flight.armed
        return M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED
