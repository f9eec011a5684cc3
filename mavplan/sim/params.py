"""The vehicle side of the MAVLink parameter protocol, for the few parameters the link reads.

Only the parameters that decide whether an uploaded fence is acted on (each dialect's
``fence_parameters``: ArduCopter ``FENCE_ENABLE`` 0 and ``FENCE_TYPE`` 7, PX4 ``GF_ACTION`` 2)
with the firmware's defaults and its value encoding (``docs/airspace.md``, "Parameters"):

* ``PARAM_REQUEST_READ`` by name or index -> ``PARAM_VALUE``; an unknown name gets no answer
  (both autopilots stay silent).
* ``PARAM_SET`` -> the parameter is set and its new value echoed in ``PARAM_VALUE``.
  ArduPilot takes the float and rounds it to the integer type (``AP_Param::set_float`` adds
  0.01 before truncating); PX4 copies the field's four bytes into the parameter
  (``param_set(param, &set.param_value)``), so a float sent for an INT32 lands as its bit
  pattern, as on the real vehicle.
* ``PARAM_REQUEST_LIST`` -> every parameter once.

No sockets here: :class:`ParamServer` takes decoded messages and sends through a callable.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect

M = mavlink

__all__ = ["ParamServer", "parameter_problem"]

_INT_LIMITS = {
    M.MAV_PARAM_TYPE_UINT8: (0, 0xFF),
    M.MAV_PARAM_TYPE_INT8: (-128, 127),
    M.MAV_PARAM_TYPE_UINT16: (0, 0xFFFF),
    M.MAV_PARAM_TYPE_INT16: (-32768, 32767),
    M.MAV_PARAM_TYPE_UINT32: (0, 0xFFFFFFFF),
    M.MAV_PARAM_TYPE_INT32: (-(2**31), 2**31 - 1),
}


def parameter_problem(dialect: Dialect, name: str, value: float) -> str | None:
    """Why ``name = value`` cannot start a simulated ``dialect`` vehicle, or None.

    The name must be one of the dialect's ``fence_parameters``; an integer parameter takes a
    whole number its type can hold (ArduCopter's int8 ``FENCE_TYPE`` tops out at 127).

    >>> from mavplan.dialects import BY_NAME
    >>> parameter_problem(BY_NAME["ardupilot"], "FENCE_ENABLE", 1) is None
    True
    >>> parameter_problem(BY_NAME["px4"], "FENCE_ENABLE", 1)
    "px4 simulates no parameter 'FENCE_ENABLE'; it has GF_ACTION"
    """
    specs = {spec.name: spec for spec in dialect.fence_parameters}
    if name not in specs:
        have = ", ".join(specs) if specs else "none"
        return f"{dialect.name} simulates no parameter {name!r}; it has {have}"
    if not math.isfinite(value):
        return f"{name} must be a finite number, not {value}"
    limits = _INT_LIMITS.get(specs[name].param_type)
    if limits is not None and (value != int(value) or not limits[0] <= value <= limits[1]):
        return f"{name} is an integer in [{limits[0]}, {limits[1]}], not {value:g}"
    return None


class ParamServer:
    """One vehicle's parameters (its dialect's ``fence_parameters``) and their protocol.

    Args:
        dialect: the autopilot (defaults and encoding).
        encoder: a pymavlink ``MAVLink`` instance used to build messages.
        send: called with each message to send.
        system_id, component_id: the vehicle's address (messages for others are ignored).
        values: start values (name -> value) instead of the defaults.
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
        self._specs = {spec.name: spec for spec in dialect.fence_parameters}
        self._names = list(self._specs)
        self.values: dict[str, float] = {name: float(s.default) for name, s in self._specs.items()}
        for name, value in (values or {}).items():
            problem = parameter_problem(dialect, name, float(value))
            if problem is not None:
                raise ValueError(problem)
            self.values[name] = float(value)
        #: PARAM_SET messages that changed nothing (an unknown name).
        self.ignored_sets = 0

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
                self._send_value(each)
        elif kind == "PARAM_REQUEST_READ":
            wanted = self._name_of(msg.param_id, msg.param_index)
            if wanted is not None:
                self._send_value(wanted)
        else:
            target = self._name_of(msg.param_id, -1)
            if target is None or math.isnan(msg.param_value) or math.isinf(msg.param_value):
                self.ignored_sets += 1
                return True
            self.values[target] = self._received_value(target, msg.param_value)
            self._send_value(target)
        return True

    def _name_of(self, param_id, index: int) -> str | None:
        if index >= 0:
            return self._names[index] if index < len(self._names) else None
        if isinstance(param_id, bytes):
            param_id = param_id.decode("ascii", "replace")
        name = str(param_id).split("\0", 1)[0]
        return name if name in self._specs else None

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

    def _send_value(self, name: str) -> None:
        spec = self._specs[name]
        self._send(
            self._mav.param_value_encode(
                name.encode("ascii"),
                self.dialect.encode_param(self.values[name], spec.param_type),
                spec.param_type,
                len(self._names),
                self._names.index(name),
            )
        )
