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
from dataclasses import dataclass, replace
from typing import Literal

__all__ = ["NEEDS", "MissionFeatures", "Need", "VehicleRequirement", "merge_requirements"]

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
        any_of: when not empty, the requirement is met when ANY of these parameters meets it
            (``param`` is then the family's name, ``SERVOn_FUNCTION``: a gripper needs at least
            one output set to it, and which one is the vehicle's wiring, not the mission's);
            mavplan never sets such a requirement (:meth:`met_by_any`).
    """

    param: str
    need: Need
    value: float
    set_to: float
    why: str
    reboot: bool = False
    any_of: tuple[str, ...] = ()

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

    def met_by_any(self, values: dict[str, float]) -> bool:
        """Whether the vehicle's ``values`` (name -> value) meet it: ``param``'s value, or for
        an ``any_of`` family, any one member's.

        >>> r = VehicleRequirement("SERVOn_FUNCTION", "equals", 28, 28, "release",
        ...     any_of=("SERVO1_FUNCTION", "SERVO2_FUNCTION"))
        >>> r.met_by_any({"SERVO1_FUNCTION": 33, "SERVO2_FUNCTION": 28})
        True
        """
        names = self.any_of or (self.param,)
        return any(name in values and self.met_by(values[name]) for name in names)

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
            **({"any_of": list(self.any_of)} if self.any_of else {}),
        }


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def merge_requirements(requirements) -> tuple[VehicleRequirement, ...]:
    """One requirement per (parameter, need), in first-seen order: ``bits set`` ORs the bits,
    ``at least`` / ``zero or at least`` keep the larger bound (and its ``set_to``), ``at most``
    the smaller; ``equals`` keeps the first value (a later, different one stays a separate
    entry: the two features cannot both be met, and ``check`` shows both). ``why`` lists every
    feature, ``; ``-separated.

    >>> a = VehicleRequirement("FENCE_RADIUS", "at least", 300, 310, "the route")
    >>> b = VehicleRequirement("FENCE_RADIUS", "at least", 812, 820, "the fence")
    >>> merge_requirements([a, b])[0].value, merge_requirements([a, b])[0].why
    (812, 'the route; the fence')
    """
    out: list[VehicleRequirement] = []
    for req in requirements:
        for n, have in enumerate(out):
            if (have.param, have.need, have.any_of) != (req.param, req.need, req.any_of):
                continue
            if have.need == "equals" and abs(have.value - req.value) > _FLOAT_SLACK * max(
                1.0, abs(have.value)
            ):
                continue
            why = have.why if req.why in have.why.split("; ") else f"{have.why}; {req.why}"
            if have.need == "bits set":
                bits = int(have.value) | int(req.value)
                merged = replace(have, value=bits, set_to=int(have.set_to) | int(req.set_to))
            elif have.need in ("at least", "zero or at least"):
                merged = have if have.value >= req.value else req
            elif have.need == "at most":
                merged = have if have.value <= req.value else req
            else:
                merged = have
            out[n] = replace(merged, why=why, reboot=have.reboot or req.reboot)
            break
        else:
            out.append(req)
    return tuple(out)


@dataclass(frozen=True)
class MissionFeatures:
    """What a mission does that a vehicle's parameters decide, each with the words naming it
    (the ``why`` of the requirements it leads to). A dialect turns it into requirements
    (``Dialect.requirements``); the mission layer derives it from a scenario's plan or from a
    mission file's items (``mavplan.mission.setup``).

    Attributes:
        land_and_continue: one ``why`` per landing followed by a takeoff.
        ground_wait_s: the longest wait on the ground between such a landing and its takeoff
            (a NAV_DELAY), seconds; 0 without one.
        releases: one ``why`` per gripper release.
        return_alt_m: the return altitude the plan assumed, metres above the return's
            destination (home, or a rally point), or None when no return is planned or
            the altitude is not known (a mission file).
        returns: one ``why`` per return the plan relies on (``end: rtl at 40 m``).
        rally: the ``why`` of the rally points, or None without any.
        fence: the ``why`` of the uploaded fence, or None without one.
        farthest_m, farthest_why: the largest horizontal distance from home of anything flown
            or fenced in (route, returns, rally points, inclusion zones), metres, and its words.
        highest_m, highest_why: the highest point above home flown (route and returns).
        cruise_m_s: the horizontal mission speed; ``cruise_written``: a DO_CHANGE_SPEED sets
            it (else the vehicle flies its own default, which must then equal it).
        climb_m_s, descent_m_s: the vertical speeds the estimate used; ``vertical_written``:
            DO_CHANGE_SPEED items set them.
        speed_why: the words for the speed requirements.
        terrain: the ``why`` of items in the terrain frame, or None.
    """

    land_and_continue: tuple[str, ...] = ()
    ground_wait_s: float = 0.0
    releases: tuple[str, ...] = ()
    return_alt_m: float | None = None
    returns: tuple[str, ...] = ()
    rally: str | None = None
    fence: str | None = None
    farthest_m: float = 0.0
    farthest_why: str = ""
    highest_m: float = 0.0
    highest_why: str = ""
    cruise_m_s: float | None = None
    cruise_written: bool = True
    climb_m_s: float | None = None
    descent_m_s: float | None = None
    vertical_written: bool = True
    speed_why: str = "the estimate's speeds"
    terrain: str | None = None
