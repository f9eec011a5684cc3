"""Real autopilots for the test suite: ArduCopter and PX4 SITL, started, watched and stopped.

The launchers are found through two environment variables (the README's "Real autopilots"
section says how to point them at your own builds):

* ``MAVPLAN_ARDUCOPTER_SITL``: ``arducopter-sitl WORKDIR --frame F --home LAT,LON,ALT,HDG
  --speedup N --instance I [--defaults FILE]``; MAVLink on TCP 5760+10*I (SERIAL0, SITL's
  clock waits for a client there: the harness takes it), 5762+10*I (SERIAL1: the product's).
* ``MAVPLAN_PX4_SITL``: ``px4-sih WORKDIR`` with ``PX4_HOME_LAT/LON/ALT``,
  ``PX4_SIM_SPEED_FACTOR`` and ``PX4_GCS_REMOTE_PORT`` in the environment; the stock GCS
  instance sends to the product's ``udpin:`` port, and the harness starts a second MAVLink
  instance of its own through ``px4-mavlink``.

Both are shared with the other engineers' runs on the machine, so every start takes the locks
everyone uses: an exclusive ``flock`` on ``/tmp/mavplan-px4-sitl.lock`` for PX4 (one instance at
a time: fixed UDP ports), and on the first free ``/tmp/mavplan-arducopter-I.lock`` (I in 0..9)
for ArduCopter, which also picks the instance and so the ports.

A started autopilot (:class:`Sitl`) runs in its own process group from a fresh working folder,
and the harness records everything the vehicle says on its link (:class:`Recorder`): the flight
judge (``judge.py``) reads that record, not the planner.
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ARDUCOPTER_ENV = "MAVPLAN_ARDUCOPTER_SITL"
PX4_ENV = "MAVPLAN_PX4_SITL"
PX4_LOCK = Path("/tmp/mavplan-px4-sitl.lock")
ARDUCOPTER_LOCK = "/tmp/mavplan-arducopter-{}.lock"
ARDUCOPTER_INSTANCES = range(10)

#: Our MAVLink ids on the harness link (the product uses 255/190).
HARNESS_SYSTEM = 246
HARNESS_COMPONENT = 191

#: ArduCopter custom modes (ArduCopter/mode.h, enum class Mode::Number).
ARDUCOPTER_MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9}
#: PX4 modes as (main, sub) (src/modules/commander/px4_custom_mode.h).
PX4_MODES = {
    "POSCTL": (3, 0),
    "TAKEOFF": (4, 2),
    "LOITER": (4, 3),
    "HOLD": (4, 3),
    "MISSION": (4, 4),
    "AUTO": (4, 4),
    "RTL": (4, 5),
    "LAND": (4, 6),
}

#: SYS_STATUS bit the autopilots set healthy when their pre-arm checks pass (both set it).
MAV_SYS_STATUS_PREARM_CHECK = 0x10000000
#: EKF_STATUS_REPORT flags (ArduPilot's EKF_STATUS_FLAGS).
EKF_POS_HORIZ_ABS = 0x10
EKF_CONST_POS_MODE = 0x80


class SitlUnavailable(Exception):
    """The launcher is not configured (the tests skip with this reason)."""


class SitlError(AssertionError):
    """The autopilot did not start, answer or do what it was told."""


@dataclass(frozen=True)
class Home:
    """Where the vehicle boots: WGS84 degrees, metres AMSL, heading in degrees."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    heading_deg: float = 0.0


def launcher(autopilot: str) -> Path:
    """The launcher for ``ardupilot`` or ``px4`` from the environment, or SitlUnavailable."""
    env = ARDUCOPTER_ENV if autopilot == "ardupilot" else PX4_ENV
    value = os.environ.get(env)
    if not value:
        raise SitlUnavailable(f"{env} is not set (point it at the {autopilot} SITL launcher)")
    path = Path(value)
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise SitlUnavailable(f"{env}={value} is not an executable file")
    return path


# ------------------------------------------------------------------------------------- locks


class _Lock:
    """An exclusive flock on a file, held until released (or the process ends)."""

    def __init__(self, path: Path, handle: Any):
        self.path = path
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None


def _try_lock(path: Path) -> _Lock | None:
    handle = open(path, "a")  # noqa: SIM115 - held open as long as the lock
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return _Lock(path, handle)


def lock_px4(timeout_s: float = 1800.0) -> _Lock:
    """Wait for the machine's one PX4 SITL slot (other engineers and xdist workers share it)."""
    deadline = time.monotonic() + timeout_s
    while True:
        lock = _try_lock(PX4_LOCK)
        if lock is not None:
            return lock
        if time.monotonic() > deadline:
            raise SitlError(f"{PX4_LOCK} stayed locked for {timeout_s:.0f} s")
        time.sleep(0.5)


def lock_arducopter(timeout_s: float = 1800.0) -> tuple[int, _Lock]:
    """The first free ArduCopter instance I (0..9) and its lock; waits while all are taken."""
    deadline = time.monotonic() + timeout_s
    while True:
        for instance in ARDUCOPTER_INSTANCES:
            lock = _try_lock(Path(ARDUCOPTER_LOCK.format(instance)))
            if lock is None:
                continue
            if _tcp_ports_free([5760 + 10 * instance + k for k in (0, 2, 3)]):
                return instance, lock
            lock.release()  # someone runs it without the lock: leave that instance alone
        if time.monotonic() > deadline:
            raise SitlError(f"no free ArduCopter instance 0-9 for {timeout_s:.0f} s")
        time.sleep(0.5)


def _tcp_ports_free(ports: Iterable[int]) -> bool:
    for port in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


# -------------------------------------------------------------------------------- recording


@dataclass
class Recorder:
    """Everything the vehicle sends on the harness link, in order, as dicts.

    Each record is the message's ``to_dict()`` plus ``_t`` (monotonic wall seconds when it
    arrived). ``wait(predicate)`` blocks until a record (new since ``since``) satisfies it.
    """

    records: list[dict[str, Any]] = field(default_factory=list)
    _cond: threading.Condition = field(default_factory=threading.Condition)

    def add(self, record: dict[str, Any]) -> None:
        with self._cond:
            self.records.append(record)
            self._cond.notify_all()

    def mark(self) -> int:
        with self._cond:
            return len(self.records)

    def since(self, index: int = 0) -> list[dict[str, Any]]:
        with self._cond:
            return list(self.records[index:])

    def of_type(self, *types: str, since: int = 0) -> list[dict[str, Any]]:
        return [r for r in self.since(since) if r["mavpackettype"] in types]

    def last(self, mtype: str) -> dict[str, Any] | None:
        with self._cond:
            for record in reversed(self.records):
                if record["mavpackettype"] == mtype:
                    return record
        return None

    def wait(
        self,
        predicate: Callable[[dict[str, Any]], bool],
        timeout_s: float,
        since: int | None = None,
        what: str = "a message",
    ) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            index = len(self.records) if since is None else since
            while True:
                while index < len(self.records):
                    record = self.records[index]
                    index += 1
                    if predicate(record):
                        return record
                left = deadline - time.monotonic()
                if left <= 0:
                    raise SitlError(f"timed out after {timeout_s:.0f} s waiting for {what}")
                self._cond.wait(min(left, 0.5))

    def statustexts(self, since: int = 0) -> list[str]:
        return [str(r["text"]) for r in self.of_type("STATUSTEXT", since=since)]


# ------------------------------------------------------------------------------------ vehicle


@dataclass
class Sitl:
    """One running autopilot: its process, the product's URL and the harness link."""

    autopilot: str  # "ardupilot" | "px4"
    workdir: Path
    home: Home
    product_url: str
    process: subprocess.Popen
    stdout_path: Path
    recorder: Recorder
    speedup: float
    instance: int = 0
    _link: Any = None
    _lock: _Lock | None = None
    _reader: threading.Thread | None = None
    _stop: threading.Event = field(default_factory=threading.Event)
    _send_lock: threading.Lock = field(default_factory=threading.Lock)
    target_system: int = 1
    target_component: int = 1
    px4_build: Path | None = None

    # ---- links

    def _start_reader(self) -> None:
        def run() -> None:
            while not self._stop.is_set():
                try:
                    msg = self._link.recv_match(blocking=True, timeout=0.2)
                except Exception:  # noqa: BLE001 - a closed socket at stop
                    if self._stop.is_set():
                        return
                    time.sleep(0.05)
                    continue
                if msg is None or msg.get_type() == "BAD_DATA":
                    continue
                record = msg.to_dict()
                record["_t"] = time.monotonic()
                record["_src"] = (msg.get_srcSystem(), msg.get_srcComponent())
                self.recorder.add(record)

        self._reader = threading.Thread(target=run, name=f"sitl-{self.autopilot}", daemon=True)
        self._reader.start()

    def send(self, name: str, *args: Any) -> None:
        """Send ``MAVLink.<name>_send(*args)`` on the harness link."""
        with self._send_lock:
            getattr(self._link.mav, f"{name}_send")(*args)

    def command(
        self,
        command: int,
        *params: float,
        timeout_s: float = 5.0,
        retries: int = 3,
        accept: Iterable[int] = (0,),
    ) -> int:
        """COMMAND_LONG with up to 7 params; the COMMAND_ACK result (raises if not accepted)."""
        values = list(params) + [0.0] * (7 - len(params))
        result = -1
        for _attempt in range(retries):
            mark = self.recorder.mark()
            self.send(
                "command_long",
                self.target_system,
                self.target_component,
                command,
                0,
                *values,
            )
            try:
                ack = self.recorder.wait(
                    lambda r: r["mavpackettype"] == "COMMAND_ACK" and r["command"] == command,
                    timeout_s,
                    since=mark,
                    what=f"COMMAND_ACK of command {command}",
                )
            except SitlError:
                continue
            result = int(ack["result"])
            if result in tuple(accept):
                return result
            if result != 1:  # 1 TEMPORARILY_REJECTED: try again
                break
            time.sleep(0.5)
        raise SitlError(
            f"{self.autopilot} refused command {command} (result {result}); "
            f"recent STATUSTEXT: {self.recorder.statustexts()[-5:]}"
        )

    def request_messages(self, rates_hz: Mapping[str, float]) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL for each named message (both autopilots take it)."""
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        for name, rate in rates_hz.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            with contextlib.suppress(SitlError):
                self.command(511, msg_id, 1e6 / rate, timeout_s=2.0, retries=2)

    # ---- state

    def heartbeat(self) -> dict[str, Any]:
        hb = self.recorder.wait(
            lambda r: r["mavpackettype"] == "HEARTBEAT" and r["_src"][1] == self.target_component,
            10.0,
            what="a heartbeat",
        )
        return hb

    def armed(self) -> bool:
        return bool(self.heartbeat()["base_mode"] & 128)

    def mode_number(self, name: str) -> int:
        if self.autopilot == "ardupilot":
            return ARDUCOPTER_MODES[name]
        main, sub = PX4_MODES[name]
        return (main << 16) | (sub << 24)

    def in_mode(self, record: dict[str, Any], name: str) -> bool:
        if self.autopilot == "ardupilot":
            return int(record["custom_mode"]) == ARDUCOPTER_MODES[name]
        main, sub = PX4_MODES[name]
        custom = int(record["custom_mode"])
        return (custom >> 16) & 0xFF == main and (custom >> 24) & 0xFF == sub

    # ---- actions

    def set_mode(self, name: str, timeout_s: float = 10.0) -> None:
        """MAV_CMD_DO_SET_MODE to ``name`` (ARDUCOPTER_MODES / PX4_MODES), confirmed."""
        if self.autopilot == "ardupilot":
            self.command(176, 1, ARDUCOPTER_MODES[name])
        else:
            main, sub = PX4_MODES[name]
            self.command(176, 1, main, sub)
        self.recorder.wait(
            lambda r: (
                r["mavpackettype"] == "HEARTBEAT"
                and r["_src"][1] == self.target_component
                and self.in_mode(r, name)
            ),
            timeout_s,
            what=f"mode {name}",
        )

    def arm(self, timeout_s: float = 120.0) -> None:
        """Arm, retrying while pre-arm checks still fail (PX4 refuses for ~35 s after boot)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.command(400, 1, timeout_s=3.0, retries=1)
                break
            except SitlError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(1.0)
        self.recorder.wait(
            lambda r: r["mavpackettype"] == "HEARTBEAT"
            and r["_src"][1] == self.target_component
            and bool(r["base_mode"] & 128),
            10.0,
            what="the armed flag",
        )

    def mission_start(self) -> None:
        """MAV_CMD_MISSION_START from the first item."""
        self.command(300, 0, 0)

    def start_mission(self, timeout_s: float = 120.0) -> int:
        """Arm and fly the uploaded mission in AUTO; returns the record index it started at.

        ArduCopter arms in GUIDED (AUTO does not arm on the ground), then AUTO and
        MISSION_START; PX4 arms in its hold mode and MISSION_START switches it to MISSION.
        """
        mark = self.recorder.mark()
        if self.autopilot == "ardupilot":
            self.set_mode("GUIDED")
            self.arm(timeout_s)
            self.set_mode("AUTO")
            self.mission_start()
        else:
            self.arm(timeout_s)
            self.mission_start()
            self.recorder.wait(
                lambda r: r["mavpackettype"] == "HEARTBEAT"
                and r["_src"][1] == self.target_component
                and self.in_mode(r, "MISSION"),
                10.0,
                since=mark,
                what="mode MISSION",
            )
        return mark

    def wait_disarmed(self, timeout_s: float, since: int) -> dict[str, Any]:
        """Until the vehicle reports disarmed after having been armed (the flight is over)."""
        armed_seen = [False]

        def over(r: dict[str, Any]) -> bool:
            if r["mavpackettype"] != "HEARTBEAT" or r["_src"][1] != self.target_component:
                return False
            armed = bool(r["base_mode"] & 128)
            armed_seen[0] = armed_seen[0] or armed
            return armed_seen[0] and not armed

        return self.recorder.wait(over, timeout_s, since=since, what="landed and disarmed")

    def set_param(self, name: str, value: float) -> None:
        """Set a parameter on the vehicle for the harness (not the product's parameter code).

        ArduPilot: PARAM_SET with the float value and its echo; PX4: ``px4-param set`` through
        its shell (the typed value, no float-encoding questions).
        """
        if self.autopilot == "px4":
            self.px4_shell("param", "set", name, _px4_value(value))
            return
        mark = self.recorder.mark()
        self.send(
            "param_set",
            self.target_system,
            self.target_component,
            name.encode(),
            float(value),
            9,
        )
        self.recorder.wait(
            lambda r: r["mavpackettype"] == "PARAM_VALUE"
            and r["param_id"] == name
            and math.isclose(float(r["param_value"]), float(value), rel_tol=1e-6, abs_tol=1e-6),
            10.0,
            since=mark,
            what=f"the echo of {name}={value}",
        )

    def px4_shell(self, module: str, *args: str, timeout_s: float = 30.0) -> str:
        """Run ``px4/bin/px4-<module> --instance 0 ARGS`` (PX4 only); its output."""
        if self.autopilot != "px4":
            raise SitlError("px4_shell needs PX4")
        build = self.px4_build or _px4_build(launcher("px4"))
        client = build / "bin" / f"px4-{module}"
        done = subprocess.run(
            [str(client), "--instance", "0", *args],
            cwd=self.workdir,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
        if done.returncode != 0:
            raise SitlError(f"px4-{module} {' '.join(args)}: {done.stdout}{done.stderr}")
        return done.stdout

    # ---- end

    def stop(self) -> None:
        """Stop the reader, the link and the whole process group; release the lock."""
        self._stop.set()
        if self._link is not None:
            with contextlib.suppress(Exception):
                self._link.close()
        if self._reader is not None:
            self._reader.join(2.0)
        _kill_group(self.process)
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def log_text(self, tail_lines: int = 200) -> str:
        """The autopilot's stdout tail and every STATUSTEXT, for a failure report."""
        try:
            lines = self.stdout_path.read_text(errors="replace").splitlines()[-tail_lines:]
        except OSError:
            lines = ["(no stdout)"]
        texts = self.recorder.statustexts()
        return (
            f"{self.autopilot} SITL in {self.workdir} (product {self.product_url})\n"
            "--- STATUSTEXT ---\n" + "\n".join(texts) + "\n--- stdout (tail) ---\n" + "\n".join(lines)
        )


def _px4_value(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def _px4_build(launcher_path: Path) -> Path:
    build = os.environ.get("PX4_BUILD")
    return Path(build) if build else launcher_path.parent / "px4"


def _px4_bin(launcher_path: Path) -> Path:
    return _px4_build(launcher_path) / "bin"


def px4_build_overlay(build: Path, dest: Path) -> Path | None:
    """A PX4 build folder whose ``px4-*`` clients are symlinks to ``px4`` again, or None.

    PX4's clients (``px4-param``, ``px4-mavlink``, the ones rcS calls) are symlinks to the
    multi-call ``px4`` binary, which dispatches on its name. A copy that flattened them into
    3-byte text files "px4" without the execute bit (the shared build of this machine) makes
    rcS fail with "px4-param: Permission denied"; the overlay links every entry back (bin/ and
    etc/ as links, nothing copied) and is passed to the launcher as ``PX4_BUILD``.
    """
    bin_dir = build / "bin"
    flattened = [
        entry
        for entry in bin_dir.iterdir()
        if entry.name.startswith("px4-")
        and entry.is_file()
        and not entry.is_symlink()
        and not os.access(entry, os.X_OK)
        and entry.stat().st_size < 64
        and entry.read_text(errors="replace").strip() == "px4"
    ]
    if not flattened:
        return None
    (dest / "bin").mkdir(parents=True, exist_ok=True)
    for entry in bin_dir.iterdir():
        link = dest / "bin" / entry.name
        if link.is_symlink() or link.exists():
            continue
        link.symlink_to(bin_dir / "px4" if entry in flattened else entry)
    if not (dest / "etc").exists():
        (dest / "etc").symlink_to(build / "etc")
    return dest


def _kill_group(process: subprocess.Popen) -> None:
    if process.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(5.0)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(5.0)


def _connect(url: str, timeout_s: float) -> Any:
    from pymavlink import mavutil

    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return mavutil.mavlink_connection(
                url,
                source_system=HARNESS_SYSTEM,
                source_component=HARNESS_COMPONENT,
                autoreconnect=False,
            )
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def write_defaults(path: Path, params: Mapping[str, float]) -> Path:
    """An ArduPilot ``--defaults`` file: ``NAME VALUE`` lines."""
    path.write_text("".join(f"{name} {value}\n" for name, value in params.items()))
    return path


# ----------------------------------------------------------------------------------- starting

#: What the judge and the helpers read, at these rates (Hz of the vehicle's clock).
STREAMS_HZ = {
    "GLOBAL_POSITION_INT": 10.0,
    "MISSION_CURRENT": 2.0,
    "SERVO_OUTPUT_RAW": 5.0,
    "SYS_STATUS": 1.0,
    "HOME_POSITION": 0.5,
    "GPS_RAW_INT": 1.0,
    "STATUSTEXT": 20.0,  # PX4's extra instance sends none unless asked
}


def start_arducopter(
    workdir: Path,
    home: Home,
    *,
    frame: str = "quad",
    speedup: float = 5.0,
    defaults: Mapping[str, float] | None = None,
    ready_timeout_s: float = 120.0,
) -> Sitl:
    """ArduCopter SITL from a fresh ``workdir`` at ``home``, ready to arm (or SitlError)."""
    exe = launcher("ardupilot")
    workdir.mkdir(parents=True, exist_ok=True)
    instance, lock = lock_arducopter()
    args = [
        str(exe),
        str(workdir),
        "--frame",
        frame,
        "--home",
        f"{home.lat_deg!r},{home.lon_deg!r},{home.alt_amsl_m!r},{home.heading_deg!r}",
        "--speedup",
        str(speedup),
        "--instance",
        str(instance),
    ]
    if defaults:
        args += ["--defaults", str(write_defaults(workdir / "mavplan-test.parm", defaults))]
    stdout_path = workdir / "sitl-stdout.txt"
    try:
        with open(stdout_path, "wb") as out:
            process = subprocess.Popen(
                args, stdout=out, stderr=subprocess.STDOUT, start_new_session=True, cwd=workdir
            )
    except BaseException:
        lock.release()
        raise
    base = 5760 + 10 * instance
    sitl = Sitl(
        autopilot="ardupilot",
        workdir=workdir,
        home=home,
        product_url=f"tcp:127.0.0.1:{base + 2}",
        process=process,
        stdout_path=stdout_path,
        recorder=Recorder(),
        speedup=speedup,
        instance=instance,
        _lock=lock,
    )
    try:
        # SERIAL0 first: SITL's clock runs only once a client is there.
        sitl._link = _connect(f"tcp:127.0.0.1:{base}", 30.0)
        sitl._start_reader()
        _wait_ready(sitl, ready_timeout_s)
    except BaseException:
        sitl.stop()
        raise
    return sitl


def start_px4(
    workdir: Path,
    home: Home,
    *,
    speedup: float = 4.0,
    params: Mapping[str, float] | None = None,
    ready_timeout_s: float = 180.0,
) -> Sitl:
    """PX4 SITL (SIH quadrotor) from a fresh ``workdir`` at ``home``, ready to arm.

    ``params`` are set through ``px4-param`` once PX4 runs (before the product connects).
    """
    exe = launcher("px4")
    workdir.mkdir(parents=True, exist_ok=True)
    lock = lock_px4()
    product_port = free_udp_port()
    overlay = px4_build_overlay(_px4_build(exe), workdir.parent / f"{workdir.name}-px4-build")
    env = {
        **os.environ,
        **({"PX4_BUILD": str(overlay)} if overlay is not None else {}),
        "PX4_HOME_LAT": repr(home.lat_deg),
        "PX4_HOME_LON": repr(home.lon_deg),
        "PX4_HOME_ALT": repr(home.alt_amsl_m),
        "PX4_SIM_SPEED_FACTOR": str(speedup),
        "PX4_GCS_REMOTE_PORT": str(product_port),
    }
    stdout_path = workdir / "sitl-stdout.txt"
    try:
        with open(stdout_path, "wb") as out:
            process = subprocess.Popen(
                [str(exe), str(workdir)],
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                cwd=workdir,
                env=env,
            )
    except BaseException:
        lock.release()
        raise
    sitl = Sitl(
        autopilot="px4",
        workdir=workdir,
        home=home,
        product_url=f"udpin:127.0.0.1:{product_port}",
        process=process,
        stdout_path=stdout_path,
        recorder=Recorder(),
        speedup=speedup,
        _lock=lock,
        px4_build=overlay or _px4_build(exe),
    )
    try:
        _wait_text(sitl, "Startup script returned successfully", 60.0)
        harness_port = free_udp_port()
        px4_port = free_udp_port()
        sitl._link = _connect(f"udpin:127.0.0.1:{harness_port}", 5.0)
        sitl.px4_shell(
            "mavlink", "start", "-u", str(px4_port), "-o", str(harness_port), "-r", "4000000"
        )
        sitl._start_reader()
        for name, value in (params or {}).items():
            sitl.set_param(name, value)
        _wait_ready(sitl, ready_timeout_s)
    except BaseException:
        sitl.stop()
        raise
    return sitl


def _wait_text(sitl: Sitl, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        with contextlib.suppress(OSError):
            if text in sitl.stdout_path.read_text(errors="replace"):
                return
        if sitl.process.poll() is not None:
            raise SitlError(f"{sitl.autopilot} SITL exited ({sitl.process.returncode})")
        if time.monotonic() > deadline:
            raise SitlError(f"{sitl.autopilot} SITL did not print {text!r} in {timeout_s:.0f} s")
        time.sleep(0.2)


def _wait_ready(sitl: Sitl, timeout_s: float) -> None:
    """Heartbeat, then streams, a 3D fix, a home, a position and the pre-arm bit healthy."""
    deadline = time.monotonic() + timeout_s

    def left() -> float:
        if sitl.process.poll() is not None:
            raise SitlError(f"{sitl.autopilot} SITL exited ({sitl.process.returncode})")
        return max(1.0, deadline - time.monotonic())

    hb = sitl.recorder.wait(
        lambda r: r["mavpackettype"] == "HEARTBEAT" and r["type"] not in (6, 18, 26, 27),
        left(),
        since=0,
        what="the autopilot's heartbeat",
    )
    sitl.target_system, sitl.target_component = hb["_src"]
    sitl.request_messages(STREAMS_HZ)
    sitl.recorder.wait(
        lambda r: r["mavpackettype"] == "GPS_RAW_INT" and r["fix_type"] >= 3,
        left(),
        since=0,
        what="a 3D GPS fix",
    )
    while True:
        with contextlib.suppress(SitlError):
            sitl.command(410, timeout_s=2.0, retries=1)  # MAV_CMD_GET_HOME_POSITION
        try:
            sitl.recorder.wait(
                lambda r: r["mavpackettype"] == "HOME_POSITION", 3.0, since=0, what="home"
            )
            break
        except SitlError:
            left()
    if sitl.autopilot == "ardupilot":
        # ArduPilot reports pre-arm healthy before its EKF has a position ("PreArm: Need
        # Position Estimate"): wait for the EKF's absolute horizontal position too.
        sitl.request_messages({"EKF_STATUS_REPORT": 2.0})
        sitl.recorder.wait(
            lambda r: r["mavpackettype"] == "EKF_STATUS_REPORT"
            and bool(r["flags"] & EKF_POS_HORIZ_ABS)
            and not r["flags"] & EKF_CONST_POS_MODE,
            left(),
            since=0,
            what="the EKF's absolute position",
        )
    sitl.recorder.wait(
        lambda r: r["mavpackettype"] == "SYS_STATUS"
        and bool(r["onboard_control_sensors_health"] & MAV_SYS_STATUS_PREARM_CHECK),
        left(),
        since=sitl.recorder.mark(),
        what="pre-arm checks passing",
    )


# ------------------------------------------------------------------------------ product side


def run_cli(*args: str, timeout_s: float = 180.0, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``python -m mavplan.cli ARGS`` as a user runs it (this tree first on the path)."""
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run(
        [sys.executable, "-m", "mavplan.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env=env,
        cwd=cwd,
    )


@contextlib.contextmanager
def running(start: Callable[[], Sitl]) -> Iterator[Sitl]:
    sitl = start()
    try:
        yield sitl
    finally:
        sitl.stop()


def keep_logs(sitl: Sitl, dest: Path) -> Path:
    """Copy the working folder's logs and stdout to ``dest`` (for a failed test)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("sitl-stdout.txt", "mavplan-test.parm"):
        src = sitl.workdir / name
        if src.exists():
            shutil.copy2(src, dest / name)
    for sub in ("logs", "log"):
        src = sitl.workdir / sub
        if src.is_dir():
            shutil.copytree(src, dest / sub, dirs_exist_ok=True)
    (dest / "telemetry.txt").write_text(sitl.log_text(400))
    return dest
