"""The vehicle's set-up for a mission over the link (contract section 10): read the parameters
its requirements name, compare, set those not met (each confirmed by its echo, then read
again), and reboot the vehicle when one takes effect only after a reboot.

The parameter exchanges are the pure machines of :mod:`mavplan.link.params`, driven here over a
:class:`~mavplan.link.connection.Connection`; several reads run at once (each answer names its
parameter), so reading twenty parameters costs about one round trip, not twenty.

What each step found is a value (:class:`RequirementCheck`, :class:`SetupReport`); a failure
is a :class:`~mavplan.errors.VehicleSetupError` (exit 6) that says which parameters were
already changed, or a :class:`~mavplan.errors.LinkError` (exit 4) when the link goes silent.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, ParamSpec, param_value_problem
from mavplan.errors import LinkError, VehicleSetupError
from mavplan.link.params import (
    ParamExchange,
    ParamOutcome,
    ParamRead,
    ParamResult,
    ParamSet,
    ParamValue,
)
from mavplan.link.timing import Timeouts
from mavplan.mission.requirements import VehicleRequirement

log = logging.getLogger(__name__)

__all__ = [
    "RequirementCheck",
    "SetupReport",
    "check_requirements",
    "machine_kwargs",
    "meet_requirements",
    "read_parameters",
    "reboot_vehicle",
    "run_exchanges",
    "set_parameter_checked",
]

Status = Literal["ok", "FAIL", "unknown"]

_POLL_S = 0.05
#: Parameter exchanges in flight at once (a telemetry radio's buffer holds a few dozen).
_IN_FLIGHT = 8
#: How long a vehicle may take to come back after MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, seconds.
REBOOT_TIMEOUT_S = 90.0
#: A gap between two heartbeats at least this long is the restart, seconds (1 Hz normally).
_REBOOT_GAP_S = 1.8
#: Before a reboot, time for the autopilot to write what was set to its storage (ArduCopter
#: SITL rebooted a few milliseconds after a PARAM_SET came back without it), seconds.
_SAVE_SETTLE_S = 1.0
#: Rounds of read-compare-set (a parameter may appear only once another is set: ArduCopter
#: shows GRIP_TYPE once GRIP_ENABLE is 1).
_ROUNDS = 4


def _number(value: float | None) -> str:
    if value is None:
        return "?"
    if math.isfinite(value) and float(value).is_integer():
        return str(int(value))
    return f"{value:g}"


@dataclass(frozen=True)
class RequirementCheck:
    """One requirement against what the vehicle reported.

    Attributes:
        requirement: what the mission needs.
        found: each parameter read -> its value (for an ``any_of`` family, each member the
            vehicle has).
        types: each parameter read -> its ``MAV_PARAM_TYPE`` as the vehicle gave it.
        missing: parameters the vehicle does not have (no answer while it kept talking).
    """

    requirement: VehicleRequirement
    found: Mapping[str, float]
    types: Mapping[str, int] = field(default_factory=dict)
    missing: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(getattr(self.requirement, "any_of", ()) or (self.requirement.param,))

    @property
    def status(self) -> Status:
        """``ok`` met; ``FAIL`` not met; ``unknown`` the vehicle has none of its parameters."""
        names = self.names
        if any(n in self.found and self.requirement.met_by(self.found[n]) for n in names):
            return "ok"
        if not any(n in self.found for n in names):
            return "unknown"
        return "FAIL"

    @property
    def settable(self) -> bool:
        """mavplan may write it: one parameter (not a wiring family) that the vehicle has."""
        return not getattr(self.requirement, "any_of", ()) and self.requirement.param in self.found

    @property
    def value(self) -> float | None:
        """The vehicle's value of the requirement's parameter (None: not read or a family)."""
        return self.found.get(self.requirement.param)

    def found_text(self) -> str:
        """What the vehicle holds, in words (``0``, ``not on the vehicle``)."""
        req = self.requirement
        if getattr(req, "any_of", ()):
            have = [f"{n} {_number(self.found[n])}" for n in self.names if n in self.found]
            return "none of them" if not have else ("; ".join(have) if len(have) <= 3 else
                                                     f"{len(have)} outputs, none {req.required_text()}")  # fmt: skip
        if req.param in self.found:
            return _number(self.found[req.param])
        return "not on the vehicle"

    def line(self) -> str:
        """``MIS_OPTIONS: on the vehicle 0, required bits 4 set (stops[1] lands and continues)``."""
        req = self.requirement
        return (
            f"{req.param}: on the vehicle {self.found_text()}, required {req.required_text()} "
            f"({req.why})"
        )

    def as_row(self) -> dict[str, object]:
        """The ``check`` row (``{check, status, expected, found, why}``, contract section 10)."""
        req = self.requirement
        found: object
        if getattr(req, "any_of", ()):
            found = {n: self.found[n] for n in self.names if n in self.found} or None
        else:
            found = self.found.get(req.param)
        return {
            "check": f"parameter {req.param}",
            "status": self.status,
            "expected": req.required_text(),
            "found": found,
            "why": req.why,
        }


@dataclass(frozen=True)
class SetupReport:
    """What the set-up step found and did.

    Attributes:
        checks: every requirement against the vehicle, as last read.
        changed: what was set, ``(name, old, new)`` each (confirmed and read again).
        rebooted: the vehicle was rebooted (and came back) after a parameter needing it.
        warnings: one sentence each (a parameter the vehicle lacks, ``--ignore-params``).
    """

    checks: tuple[RequirementCheck, ...]
    changed: tuple[tuple[str, float, float], ...] = ()
    rebooted: bool = False
    warnings: tuple[str, ...] = ()

    @property
    def unmet(self) -> tuple[RequirementCheck, ...]:
        return tuple(c for c in self.checks if c.status == "FAIL")

    @property
    def ok(self) -> bool:
        return not self.unmet

    def changed_lines(self) -> list[str]:
        """``MIS_OPTIONS 0 -> 4`` each."""
        return [f"{n} {_number(old)} -> {_number(new)}" for n, old, new in self.changed]

    def as_json(self) -> dict[str, object]:
        return {
            "checks": [c.as_row() for c in self.checks],
            "changed": [{"param": n, "old": o, "new": v} for n, o, v in self.changed],
            "rebooted": self.rebooted,
            "warnings": list(self.warnings),
        }


# -- running exchanges over the link ---------------------------------------------------------
def machine_kwargs(link, timeouts: Timeouts | None = None) -> dict:
    """The keyword arguments of a parameter machine on ``link``'s vehicle and clock."""
    timeouts = timeouts or link.timeouts
    return dict(
        target_system=link.info.system_id,
        target_component=link.info.component_id,
        send=link.connection.send,
        now=link._clock,
        timeouts=timeouts,
        autopilot=link.dialect,
        own_system=link.connection.source_system,
        own_component=link.connection.source_component,
        rtt=link.rtt,
    )


def run_exchanges(link, machines: Sequence[ParamExchange]) -> list[ParamResult]:
    """Drive parameter ``machines`` over ``link`` (a :class:`~mavplan.link.client.VehicleLink`),
    at most ``_IN_FLIGHT`` at once; every received message goes to each running one.

    Returns:
        Their results, in order. Ctrl-C cancels them and re-raises.
    """
    pending = list(machines)
    running: list[ParamExchange] = []
    try:
        while pending or running:
            while pending and len(running) < _IN_FLIGHT:
                machine = pending.pop(0)
                machine.start()
                running.append(machine)
            wait_s = min([m.seconds_to_deadline for m in running] + [_POLL_S])
            msg = link.connection.recv(wait_s)
            for machine in running:
                machine.handle(msg)
                machine.tick()
            running = [m for m in running if not m.done]
    except KeyboardInterrupt:
        for machine in list(running) + pending:
            machine.cancel()
        raise
    return [m.result for m in machines]  # type: ignore[misc]


def read_parameters(
    link, names: Iterable[str], *, timeouts: Timeouts | None = None
) -> dict[str, ParamValue | None]:
    """Read ``names`` by name; None for a parameter the vehicle does not have.

    Raises:
        LinkError: the vehicle went silent (nothing at all came while waiting).
    """
    wanted = list(dict.fromkeys(names))
    kwargs = machine_kwargs(link, timeouts)
    results = run_exchanges(link, [ParamRead(name, **kwargs) for name in wanted])
    out: dict[str, ParamValue | None] = {}
    for name, result in zip(wanted, results, strict=True):
        if result.outcome is ParamOutcome.TIMEOUT:
            raise LinkError(f"{link.connection.url}: {result.message}")
        out[name] = result.value if result.ok else None
    return out


def set_parameter_checked(
    link, name: str, value: float, param_type: int, *, timeouts: Timeouts | None = None
) -> ParamValue:
    """Set ``name`` (PARAM_SET in the autopilot's encoding and the parameter's type) and return
    the echo.

    Raises:
        VehicleSetupError: the vehicle echoes another value, or never echoes it.
        LinkError: the link went silent.
    """
    (result,) = run_exchanges(
        link, [ParamSet(name, value, param_type, **machine_kwargs(link, timeouts))]
    )
    if result.ok and result.value is not None:
        return result.value
    if result.outcome is ParamOutcome.TIMEOUT:
        raise LinkError(f"{link.connection.url}: {result.message}")
    raise VehicleSetupError(result.message)


# -- requirements -----------------------------------------------------------------------------
def check_requirements(
    link, requirements: Sequence[VehicleRequirement], *, timeouts: Timeouts | None = None
) -> tuple[RequirementCheck, ...]:
    """Read every parameter ``requirements`` name (by name, all at once) and compare.

    Raises:
        LinkError: the vehicle went silent.
    """
    names: list[str] = []
    for req in requirements:
        names.extend(getattr(req, "any_of", ()) or (req.param,))
    values = read_parameters(link, names, timeouts=timeouts)
    out = []
    for req in requirements:
        members = tuple(getattr(req, "any_of", ()) or (req.param,))
        read = {n: v for n in members if (v := values.get(n)) is not None}
        found = {n: v.value for n, v in read.items()}
        types = {n: v.param_type for n, v in read.items()}
        missing = tuple(n for n in members if n not in read)
        out.append(RequirementCheck(req, found, types, missing))
    return tuple(out)


def missing_warnings(checks: Iterable[RequirementCheck], dialect: Dialect) -> list[str]:
    """A sentence for each requirement none of whose parameters the vehicle has."""
    out = []
    for check in checks:
        if check.status != "unknown":
            continue
        spec = dialect.parameter(check.requirement.param)
        hint = f" ({spec.note})" if spec is not None and spec.note else ""
        out.append(
            f"{check.requirement.param}: the vehicle has no such parameter{hint}; "
            f"required {check.requirement.required_text()} ({check.requirement.why}) "
            "is not checked"
        )
    return out


def _needs_reboot(check: RequirementCheck, dialect: Dialect) -> bool:
    spec = dialect.parameter(check.requirement.param)
    return check.requirement.reboot or bool(spec is not None and spec.reboot)


def _value_problem(check: RequirementCheck, value: float, dialect: Dialect) -> str | None:
    name = check.requirement.param
    spec = dialect.parameter(name)
    param_type = check.types[name]
    if spec is None or spec.param_type != param_type:
        spec = ParamSpec(name, 0.0, param_type)  # the vehicle's own type decides
    return param_value_problem(spec, value)


def unmet_rows(checks: Iterable[RequirementCheck]) -> tuple[dict[str, object], ...]:
    """The ``VehicleSetupError.unmet`` rows of the failing checks."""
    return tuple(
        {
            "param": c.requirement.param,
            "found": c.value,
            "required": c.requirement.required_text(),
            "why": c.requirement.why,
        }
        for c in checks
        if c.status == "FAIL"
    )


def _changed_text(changed: Sequence[tuple[str, float, float]]) -> str:
    if not changed:
        return "nothing was changed on the vehicle"
    done = ", ".join(f"{n} {_number(o)} -> {_number(v)}" for n, o, v in changed)
    return f"already changed on the vehicle: {done}"


def meet_requirements(
    link,
    requirements: Sequence[VehicleRequirement],
    *,
    set_params: bool = False,
    reboot: bool = False,
    ignore: bool = False,
    timeouts: Timeouts | None = None,
    reboot_timeout_s: float = REBOOT_TIMEOUT_S,
) -> SetupReport:
    """Check ``requirements`` on the vehicle; with ``set_params`` set those not met.

    Every value to write is checked against its parameter's type before the first PARAM_SET,
    and a round that needs a reboot without ``reboot`` writes nothing. After setting, the
    parameters are read again (a parameter may appear only once another is set); a parameter
    needing a reboot is followed by MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, the vehicle's heartbeat
    and home, and one more reading.

    Args:
        set_params: write the values that meet the requirements (``--set-params``).
        reboot: reboot the vehicle when a parameter set needs it (``--reboot``).
        ignore: report unmet requirements as warnings instead of failing (``--ignore-params``).

    Returns:
        What was found and done (its ``checks`` after the last reading).

    Raises:
        VehicleSetupError: a requirement not met (without ``set_params`` / ``ignore``), a
            value its type cannot hold, one the vehicle does not take, a reboot needed but not
            allowed, or a requirement still unmet after setting. Its ``changed`` lists what
            was set before.
        LinkError: the link went silent.
    """
    dialect = link.dialect
    changed: list[tuple[str, float, float]] = []
    rebooted = False
    pending_reboot: list[str] = []
    reboots_left = 2 if reboot else 0
    checks = check_requirements(link, requirements, timeouts=timeouts)
    for _ in range(_ROUNDS + 2):
        unmet = [c for c in checks if c.status == "FAIL"]
        if not unmet or not set_params:
            break
        todo = [c for c in unmet if c.settable]
        if not todo:
            break  # only families mavplan never sets (the vehicle's wiring) remain
        values = {c.requirement.param: float(c.requirement.value_to_set(c.value)) for c in todo}
        problems = [
            p
            for c in todo
            if (p := _value_problem(c, values[c.requirement.param], dialect)) is not None
        ]
        if problems:
            raise VehicleSetupError(
                "cannot set the vehicle up for this mission: "
                + "; ".join(problems)
                + f"; {_changed_text(changed)}",
                unmet=unmet_rows(checks),
                changed=tuple(changed),
            )
        needing = [c.requirement.param for c in todo if _needs_reboot(c, dialect)]
        if needing and not reboot:
            lines = [
                f"{c.requirement.param} {_number(c.value)} -> "
                f"{_number(values[c.requirement.param])}"
                + (" (takes effect after a reboot)" if c.requirement.param in needing else "")
                for c in todo
            ]
            raise VehicleSetupError(
                f"{', '.join(needing)} take{'s' if len(needing) == 1 else ''} effect only after "
                "the vehicle reboots: run again with --reboot (mavplan reboots it, waits for it "
                "and reads again), or set and reboot by hand. Would set: "
                + "; ".join(lines)
                + f"; {_changed_text(changed)}",
                unmet=unmet_rows(checks),
                changed=tuple(changed),
                reboot=tuple(needing),
            )
        for check in todo:
            name = check.requirement.param
            old = check.value
            assert old is not None  # settable: read
            try:
                echo = set_parameter_checked(
                    link, name, values[name], check.types[name], timeouts=timeouts
                )
            except VehicleSetupError as exc:
                raise VehicleSetupError(
                    f"{exc}; {_changed_text(changed)}; nothing was uploaded",
                    unmet=unmet_rows(checks),
                    changed=tuple(changed),
                ) from exc
            changed.append((name, old, echo.value))
            log.debug("%s %s -> %s", name, _number(old), _number(echo.value))
        pending_reboot.extend(n for n in needing if n not in pending_reboot)
        checks = check_requirements(link, requirements, timeouts=timeouts)
        if pending_reboot and not [c for c in checks if c.status == "FAIL" and c.settable]:
            if reboots_left <= 0:
                break
            reboots_left -= 1
            _wait(link, _SAVE_SETTLE_S)
            try:
                reboot_vehicle(link, timeout_s=reboot_timeout_s, timeouts=timeouts)
            except VehicleSetupError as exc:
                raise VehicleSetupError(
                    f"{exc} ({', '.join(pending_reboot)} take effect only after a reboot: "
                    f"reboot it by hand and run again); {_changed_text(changed)}; "
                    "nothing was uploaded",
                    unmet=unmet_rows(checks),
                    changed=tuple(changed),
                    reboot=tuple(pending_reboot),
                ) from exc
            rebooted = True
            pending_reboot = []
            checks = check_requirements(link, requirements, timeouts=timeouts)
            lost = [
                c
                for c in checks
                if c.status == "FAIL" and any(n == c.requirement.param for n, _, _ in changed)
            ]
            if lost:
                raise VehicleSetupError(
                    "the vehicle did not keep what was set across its reboot: "
                    + "; ".join(f"{c.requirement.param} is {c.found_text()} again" for c in lost)
                    + f"; {_changed_text(changed)}; nothing was uploaded",
                    unmet=unmet_rows(checks),
                    changed=tuple(changed),
                )
    if pending_reboot:
        raise VehicleSetupError(
            f"{', '.join(pending_reboot)} set but not yet in effect: the vehicle needs "
            f"another reboot; {_changed_text(changed)}; nothing was uploaded",
            unmet=unmet_rows(checks),
            changed=tuple(changed),
            reboot=tuple(pending_reboot),
        )
    warnings = missing_warnings(checks, dialect)
    unmet = [c for c in checks if c.status == "FAIL"]
    if unmet and not ignore:
        intro = "the vehicle is not set up for this mission"
        if set_params and any(not c.settable for c in unmet):
            intro += " (mavplan does not set the vehicle's wiring)"
        raise VehicleSetupError(
            intro + ":\n  " + "\n  ".join(c.line() for c in unmet) + f"\n{_changed_text(changed)}",
            unmet=unmet_rows(checks),
            changed=tuple(changed),
        )
    if unmet:
        warnings = [f"--ignore-params: {c.line()}" for c in unmet] + warnings
    return SetupReport(tuple(checks), tuple(changed), rebooted, tuple(warnings))


# -- reboot -----------------------------------------------------------------------------------
def reboot_vehicle(
    link, *, timeout_s: float = REBOOT_TIMEOUT_S, timeouts: Timeouts | None = None
) -> None:
    """Reboot the autopilot (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, param1 1) and wait until it is
    back: its COMMAND_ACK, then a ``time_boot_ms`` that went backwards (SYSTEM_TIME, asked for
    twice a second) or a gap in its heartbeat (the reboot happened), its heartbeat, and its
    home position.

    A TCP link the vehicle closes as it restarts is opened again
    (:meth:`~mavplan.link.connection.Connection.restarting`).

    Raises:
        VehicleSetupError: the vehicle refuses the reboot (its MAV_RESULT named).
        LinkError: no answer to the command, or it does not come back within ``timeout_s``.
    """
    conn = link.connection
    clock = link._clock
    timeouts = timeouts or link.timeouts
    target = (link.info.system_id, link.info.component_id)

    def command_long(command: int, *params: float):
        return mavlink.MAVLink_command_long_message(
            *target, command, 0, *params, *([0.0] * (7 - len(params)))
        )

    reboot = command_long(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    ask_time = command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME)
    deadline = clock() + timeout_s
    boot_ms: float = -1.0  # the largest time_boot_ms heard before the reboot
    # The clock to compare with after the reboot: asked for until it comes (a vehicle without
    # SYSTEM_TIME leaves the heartbeat gap to tell the restart).
    asks, next_ask = 0, clock()
    while boot_ms < 0 and asks <= timeouts.retries and clock() < deadline:
        if clock() >= next_ask:
            _send_quietly(conn, ask_time)
            asks += 1
            next_ask = clock() + timeouts.handshake_s
        msg = _recv_quietly(conn, _POLL_S)
        if msg is not None and msg.get_srcSystem() == target[0]:
            boot_ms = max(boot_ms, float(getattr(msg, "time_boot_ms", -1)))
    with conn.restarting():
        acked, sends, next_send = False, 0, clock()
        while not acked and clock() < deadline and sends <= timeouts.retries:
            if clock() >= next_send:
                conn.send(reboot)
                sends += 1
                next_send = clock() + timeouts.handshake_s
            msg = _recv_quietly(conn, _POLL_S)
            if msg is None or msg.get_srcSystem() != target[0]:
                continue
            boot_ms = max(boot_ms, float(getattr(msg, "time_boot_ms", -1)))
            if (
                msg.get_type() == "COMMAND_ACK"
                and msg.command == mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
            ):
                if msg.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
                    raise VehicleSetupError(
                        f"the vehicle refused to reboot: {_result_name(msg.result)}"
                    )
                acked = True
        if not acked:
            raise LinkError(f"{conn.url}: no answer to the reboot command after {sends} sends")
        log.info("reboot acknowledged; waiting for the vehicle to come back")
        back = False
        next_ask = clock()
        beats, last_beat_s = conn.heartbeats_heard, clock()
        while clock() < deadline and not back:
            if clock() >= next_ask:
                _send_quietly(conn, ask_time)
                next_ask = clock() + 0.5
            msg = _recv_quietly(conn, _POLL_S)
            if conn.heartbeats_heard != beats:
                # A gap in its 1 Hz heartbeat is the restart (when no clock tells it).
                back = clock() - last_beat_s >= _REBOOT_GAP_S
                beats, last_beat_s = conn.heartbeats_heard, clock()
            if msg is None or msg.get_srcSystem() != target[0]:
                continue
            now_ms = getattr(msg, "time_boot_ms", None)
            back = back or (now_ms is not None and boot_ms >= 0 and float(now_ms) < boot_ms)
        if not back:
            raise LinkError(f"{conn.url}: the vehicle did not come back within {timeout_s:.0f} s")
        beats = conn.heartbeats_heard
        while clock() < deadline and conn.heartbeats_heard == beats:
            _recv_quietly(conn, _POLL_S)
    conn.home_position = None
    while clock() < deadline and link._home_position(timeouts) is None:
        pass
    if conn.home_position is None:
        raise LinkError(f"{conn.url}: the vehicle came back but reports no home position")
    log.info("the vehicle is back after its reboot")


def _wait(link, seconds: float) -> None:
    """Let ``seconds`` pass, reading (and so keeping the link's state up to date)."""
    end = link._clock() + seconds
    while link._clock() < end:
        _recv_quietly(link.connection, min(_POLL_S, max(0.0, end - link._clock())))


def _recv_quietly(conn, timeout_s: float):
    try:
        return conn.recv(timeout_s)
    except LinkError:
        return None  # the link drops while the vehicle restarts


def _send_quietly(conn, msg) -> None:
    with contextlib.suppress(OSError):  # the link drops while the vehicle restarts
        conn.send(msg)


def _result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT {result}"
