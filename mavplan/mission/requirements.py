"""What a vehicle's parameters must be for it to fly a mission as planned (contract section 10).

A mission is flown by the vehicle's parameters as much as by its items: the same
``NAV_LAND -> NAV_TAKEOFF`` lands and carries on, or lands and disarms on the roof, depending
on one bit of ArduCopter's ``MIS_OPTIONS``. A :class:`VehicleRequirement` says what one
parameter must be, what mavplan writes to meet it and which feature of the mission needs it.
Planning derives them (from a scenario, or from a mission file's items); ``upload`` and
``check`` compare them with what the vehicle reports; ``--formats params`` writes them.

Values are in the parameter's own units as the autopilot stores it (ArduCopter ``RTL_ALT`` in
centimetres, PX4 ``RTL_RETURN_ALT`` in metres): what a ground station shows and sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["NEEDS", "Need", "VehicleRequirement"]

Need = Literal["equals", "bits set", "at least", "at most", "zero or at least"]
NEEDS: tuple[Need, ...] = ("equals", "bits set", "at least", "at most", "zero or at least")

# A float32 parameter read back is within this of the value set (ArduPilot casts to float).
_FLOAT_SLACK = 1e-4


@dataclass(frozen=True)
class VehicleRequirement:
    """One parameter's requirement.

    Attributes:
        param: the parameter's name on the autopilot (``MIS_OPTIONS``).
        need: how the vehicle's value is compared with ``value``.
        value: the bound, the exact value, or the bits (for ``bits set``).
        set_to: what ``upload --set-params`` writes when the vehicle's value does not meet it
            (for ``bits set``: the bits to OR in; see :meth:`value_to_set`).
        why: the feature of this mission that needs it (``stops[1] lands and continues``).
        reboot: the parameter takes effect only after the vehicle reboots.
    """

    param: str
    need: Need
    value: float
    set_to: float
    why: str
    reboot: bool = False

    def __post_init__(self) -> None:
        if self.need not in NEEDS:
            raise ValueError(f"need must be one of {NEEDS}, not {self.need!r}")

    def met_by(self, found: float) -> bool:
        """Whether a vehicle whose parameter is ``found`` meets this requirement.

        >>> VehicleRequirement("MIS_OPTIONS", "bits set", 4, 4, "a land stop").met_by(5)
        True
        >>> VehicleRequirement("MIS_OPTIONS", "bits set", 4, 4, "a land stop").met_by(3)
        False
        >>> VehicleRequirement("FENCE_RADIUS", "zero or at least", 812, 900, "fence").met_by(0)
        True
        """
        if not math.isfinite(found):
            return False
        slack = _FLOAT_SLACK * max(1.0, abs(self.value))
        if self.need == "equals":
            return abs(found - self.value) <= slack
        if self.need == "bits set":
            bits = int(self.value)
            return (int(round(found)) & bits) == bits
        if self.need == "at least":
            return found >= self.value - slack
        if self.need == "at most":
            return found <= self.value + slack
        return abs(found) <= slack or found >= self.value - slack  # zero or at least

    def value_to_set(self, found: float | None) -> float:
        """What to write when the vehicle holds ``found`` (None: unknown): for ``bits set``
        the vehicle's other bits are kept; otherwise :attr:`set_to`.

        >>> VehicleRequirement("MIS_OPTIONS", "bits set", 4, 4, "a land stop").value_to_set(1)
        5
        """
        if self.need == "bits set":
            return int(round(found or 0)) | int(self.set_to)
        return self.set_to

    def required_text(self) -> str:
        """The requirement in words: ``bit 4 set``, ``= 1500``, ``>= 812``."""
        if self.need == "bits set":
            return f"bits {_number(self.value)} set"
        symbol = {"equals": "=", "at least": ">=", "at most": "<=", "zero or at least": "0 or >="}
        return f"{symbol[self.need]} {_number(self.value)}"

    def as_json(self) -> dict[str, object]:
        """The ``--json`` ``vehicle_requirements`` entry."""
        return {
            "param": self.param,
            "need": self.need,
            "value": self.value,
            "set_to": self.set_to,
            "why": self.why,
            "reboot": self.reboot,
        }


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))
