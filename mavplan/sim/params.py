"""The vehicle side of the MAVLink parameter protocol, with each autopilot's stock parameters.

The store holds the parameters of the simulated autopilot's fact table
(:func:`parameter_facts`: name, ``MAV_PARAM_TYPE``, the SITL's multicopter default, whether it
takes effect only after a reboot), and answers as that autopilot does (``docs/design.md``,
"sim/"; each answer read from the autopilot's source):

* ``PARAM_REQUEST_READ`` by name (index -1) or by index -> ``PARAM_VALUE``; an unknown name or
  index gets no answer (both autopilots stay silent). ArduPilot answers a read by name with
  index -1 (65535 on the wire, ``GCS_Param.cpp:225-261``); PX4 with the parameter's index.
* ``PARAM_SET`` -> the parameter is set and its new value echoed in ``PARAM_VALUE``.
  ArduPilot ignores the ``param_type`` and takes the float (``AP_Param::set_float``: an
  integer type gets the value plus 0.01 away from zero, constrained, truncated); a NaN or
  infinite value or an unknown name gets no reply; the echo carries index -1 (it is the
  broadcast of ``save()``). PX4 drops without an answer a set whose ``param_type`` is not the
  parameter's (INT32 <-> 6, FLOAT <-> 9, ``mavlink_parameters.cpp:123-135``) or whose name it
  does not know; otherwise it copies the field's four bytes into an INT32 parameter (the
  bytewise encoding), so a float sent typed INT32 lands as its bit pattern, as on the real
  vehicle.
* ``PARAM_REQUEST_LIST`` -> every parameter once, by index.
* Values persist across a simulated reboot (EEPROM / ``parameters.bson``); the values "at
  boot" (:attr:`ParamServer.boot_values`) are what reboot-only parameters act on.

No sockets here: :class:`ParamServer` takes decoded messages and sends through a callable.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, ParamSpec
from mavplan.dialects.base import param_value_problem

M = mavlink

__all__ = ["ParamServer", "parameter_facts", "parameter_problem", "reboot_parameters"]

_INT_LIMITS = {
    M.MAV_PARAM_TYPE_UINT8: (0, 0xFF),
    M.MAV_PARAM_TYPE_INT8: (-128, 127),
    M.MAV_PARAM_TYPE_UINT16: (0, 0xFFFF),
    M.MAV_PARAM_TYPE_INT16: (-32768, 32767),
    M.MAV_PARAM_TYPE_UINT32: (0, 0xFFFFFFFF),
    M.MAV_PARAM_TYPE_INT32: (-(2**31), 2**31 - 1),
}
#: PARAM_VALUE's param_index for "no index" (-1 as the uint16 field carries it).
NO_INDEX = 0xFFFF


def parameter_facts(dialect: Dialect) -> tuple[ParamSpec, ...]:
    """The parameters a simulated ``dialect`` vehicle has, in index order (by name): its
    dialect's parameter table (``Dialect.parameters``, each row with the SITL's default) and
    its ``fence_parameters``; a name in both is the table's."""
    seen: dict[str, ParamSpec] = {}
    for spec in dialect.parameters.values():
        seen.setdefault(spec.name, spec)
    for spec in dialect.fence_parameters:
        seen.setdefault(spec.name, spec)
    return tuple(sorted(seen.values(), key=lambda s: s.name))


def reboot_parameters(dialect: Dialect) -> frozenset[str]:
    """The names of ``dialect``'s parameters that take effect only after a reboot."""
    out = {spec.name for spec in dialect.parameters.values() if spec.reboot}
    rules = dialect.flight_rules
    if rules is not None:
        out.add(rules.gripper.enable)
    return frozenset(out)


def parameter_problem(dialect: Dialect, name: str, value: float) -> str | None:
    """Why ``name = value`` cannot start a simulated ``dialect`` vehicle, or None.

    The name must be one of the vehicle's parameters; an integer parameter takes a whole
    number its type can hold (ArduCopter's int8 ``FENCE_TYPE`` tops out at 127).

    >>> from mavplan.dialects import BY_NAME
    >>> parameter_problem(BY_NAME["ardupilot"], "FENCE_ENABLE", 1) is None
    True
    >>> parameter_problem(BY_NAME["ardupilot"], "FENCE_TYPE", 300)
    'FENCE_TYPE is an integer in [-128, 127], not 300'
    """
    specs = {spec.name: spec for spec in parameter_facts(dialect)}
    if name not in specs:
        close = sorted(n for n in specs if n.split("_")[0] == name.split("_")[0])[:6]
        hint = f" (it has {', '.join(close)}, ...)" if close else ""
        return f"{dialect.name} simulates no parameter {name!r}{hint}"
    return param_value_problem(specs[name], value)


class ParamServer:
    """One vehicle's parameters (:func:`parameter_facts`) and their protocol.

    Args:
        dialect: the autopilot (parameters, defaults and encoding).
        encoder: a pymavlink ``MAVLink`` instance used to build messages.
        send: called with each message to send.
        system_id, component_id: the vehicle's address (messages for others are ignored).
        values: start values (name -> value) instead of the defaults (as if set before boot).

    Raises:
        ValueError: a start value :func:`parameter_problem` refuses.
    """

    def __init__(
        self,
        dialect: Dialect,
        encoder,
        send: Callable[[object], None],
        *,
        system_id: int,
        component_id: int,
        values: dict[str, float] | None = None,
    ) -> None:
        self.dialect = dialect
        self._mav = encoder
        self._send = send
        self.system_id = system_id
        self.component_id = component_id
        self._specs = {spec.name: spec for spec in parameter_facts(dialect)}
        self._names = list(self._specs)
        self._index = {name: i for i, name in enumerate(self._names)}
        self.reboot_names = reboot_parameters(dialect)
        self.values: dict[str, float] = {name: float(s.default) for name, s in self._specs.items()}
        for name, value in (values or {}).items():
            problem = parameter_problem(dialect, name, float(value))
            if problem is not None:
                raise ValueError(problem)
            self.values[name] = self._stored(name, float(value))
        #: The values at the last boot: what reboot-only parameters act on.
        self.boot_values: dict[str, float] = dict(self.values)
        #: PARAM_SET messages that changed nothing (an unknown name, a NaN, a wrong type).
        self.ignored_sets = 0

    def get(self, name: str) -> float | None:
        """The current value, or None for a parameter the vehicle does not have."""
        return self.values.get(name)

    def get_at_boot(self, name: str) -> float | None:
        """The value at the last boot (reboot-only parameters act on it)."""
        return self.boot_values.get(name)

    def reboot(self) -> None:
        """The vehicle restarted: what was saved is what it now runs with."""
        self.boot_values = dict(self.values)

    def handle(self, msg) -> bool:
        """Process a parameter message; True when it was one."""
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_READ", "PARAM_SET", "PARAM_REQUEST_LIST"):
            return False
        if msg.target_system not in (0, self.system_id) or msg.target_component not in (
            0,
            self.component_id,
        ):
            return True
        if kind == "PARAM_REQUEST_LIST":
            for each in self._names:
                self._send_value(each, self._index[each])
        elif kind == "PARAM_REQUEST_READ":
            by_name = msg.param_index < 0
            wanted = self._name_of(msg.param_id, msg.param_index)
            if wanted is not None:
                echo = self._name_reply_index(wanted) if by_name else self._index[wanted]
                self._send_value(wanted, echo)
        else:
            self._on_set(msg)
        return True

    def _on_set(self, msg) -> None:
        target = self._name_of(msg.param_id, -1)
        raw = msg.param_value
        if target is None or math.isnan(raw) or math.isinf(raw):
            self.ignored_sets += 1
            return
        spec = self._specs[target]
        if self.dialect.param_bytewise and msg.param_type != _wire_type(spec.param_type):
            # PX4: "param types mismatch", logged, no PARAM_VALUE.
            self.ignored_sets += 1
            return
        self.values[target] = self._received_value(target, raw)
        self._send_value(target, self._set_reply_index(target))

    def _name_reply_index(self, name: str) -> int:
        # ArduPilot answers a read by name with index -1; PX4 with the index.
        return self._index[name] if self.dialect.param_bytewise else NO_INDEX

    def _set_reply_index(self, name: str) -> int:
        # ArduPilot's echo is save()'s broadcast, index -1; PX4 sends the parameter's index.
        return self._index[name] if self.dialect.param_bytewise else NO_INDEX

    def _name_of(self, param_id, index: int) -> str | None:
        if index >= 0:
            return self._names[index] if index < len(self._names) else None
        if isinstance(param_id, bytes):
            param_id = param_id.decode("ascii", "replace")
        name = str(param_id).split("\0", 1)[0]
        return name if name in self._specs else None

    def _stored(self, name: str, value: float) -> float:
        """A value as the parameter's type holds it (float32, or the integer)."""
        limits = _INT_LIMITS.get(self._specs[name].param_type)
        if limits is None:
            return struct.unpack("<f", struct.pack("<f", value))[0]
        return float(int(value))

    def _received_value(self, name: str, raw: float) -> float:
        param_type = self._specs[name].param_type
        limits = _INT_LIMITS.get(param_type)
        if limits is None:
            return raw
        if self.dialect.param_bytewise:
            # PX4: the four bytes become the parameter, whatever the sender meant.
            (value,) = struct.unpack("<i", struct.pack("<f", raw))
            return float(value)
        # ArduPilot's AP_Param::set_float: add 0.01 (away from zero), constrain, truncate.
        nudged = raw + (0.01 if raw >= 0 else -0.01)
        low, high = limits
        return float(int(max(low, min(high, nudged))))

    def _send_value(self, name: str, index: int) -> None:
        spec = self._specs[name]
        wire_type = _wire_type(spec.param_type) if self.dialect.param_bytewise else spec.param_type
        self._send(
            self._mav.param_value_encode(
                name.encode("ascii"),
                self.dialect.encode_param(self.values[name], spec.param_type),
                wire_type,
                len(self._names),
                index,
            )
        )


def _wire_type(param_type: int) -> int:
    """PX4 knows only INT32 and REAL32 (``mavlink_parameters.cpp:520-534``)."""
    return M.MAV_PARAM_TYPE_REAL32 if param_type == M.MAV_PARAM_TYPE_REAL32 else M.MAV_PARAM_TYPE_INT32
