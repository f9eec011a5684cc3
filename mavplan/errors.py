"""One small exception tree; each class carries its CLI exit status (README.md, "Commands").

Exit statuses (``docs/design.md``, "errors.py"): 0 done; 2 invalid input; 3 no
collision-free path within the limits; 4 link failure; 5 the vehicle refused the mission;
6 the vehicle is not set up for the mission (a parameter it depends on); 1 anything else.
"""

from __future__ import annotations

from typing import Any


class MavplanError(Exception):
    """Base of every error mavplan raises on purpose.

    Every subclass carries its CLI exit status (:attr:`exit_status`) and, where it has any,
    machine-readable fields (:meth:`fields`), so that a program acts on an error without
    parsing its message; :meth:`to_dict` is what a ``--json`` object and a batch result line
    carry of it.
    """

    exit_status = 1

    def fields(self) -> dict[str, Any]:
        """The error's machine-readable fields (none here; each subclass lists its own)."""
        return {}

    def reworded(self, message: str, **fields: Any) -> MavplanError:
        """The same error (its class and fields) with another message; ``fields`` set or
        replace fields (``part="fence"``). For a caller that adds what it knows."""
        return _rebuild(type(self), message, {**self.__dict__, **fields})

    def __reduce__(self):
        # Pickled whole (message and fields), so an error crosses a process boundary (a Dask
        # worker, multiprocessing) as it was raised; the default would call cls(message).
        return (_rebuild, (type(self), str(self), dict(self.__dict__)))

    def to_dict(self) -> dict[str, Any]:
        """``{"status", "exit", "error", **fields}``: the error as JSON-ready data.

        >>> PlanningError("too far", needed_wh=80.5, usable_wh=59.2).to_dict()["needed_wh"]
        80.5
        """
        return {
            "status": status_name(self),
            "exit": self.exit_status,
            "error": str(self),
            **{k: v for k, v in self.fields().items() if v is not None},
        }


class InputError(MavplanError):
    """Invalid input (a scenario or mission file, an argument). Exit status 2.

    Args:
        source: the file (or ``<string>``, or the argument's name) the input came from.
        key_path: where in it, e.g. ``obstacles[3].radius`` or ``line 4``; may be empty.
        problem: what is wrong, in words.
    """

    exit_status = 2

    def __init__(self, source: str, key_path: str, problem: str):
        self.source = str(source)
        self.key_path = key_path
        self.problem = problem
        where = f"{self.source}: {key_path}" if key_path else self.source
        super().__init__(f"{where}: {problem}")

    def fields(self) -> dict[str, Any]:
        return {"source": self.source, "key_path": self.key_path, "problem": self.problem}


class ScenarioError(InputError):
    """A scenario file that is not valid (docs/scenario-format.md)."""


class MissionFileError(InputError):
    """A .plan or .waypoints file that is not valid (docs/scenario-format.md, "Mission files")."""


class PlanningError(MavplanError):
    """No collision-free path or mission within the limits. Exit status 3.

    Args:
        message: what was tried and what stopped it.
        reason: a word for programs: ``no_path`` (default), ``timeout``, ``battery``,
            ``return_unsafe``, ``mission_check``, ``too_many_items``.
        needed_wh, usable_wh: for ``battery``: the mission's energy and the usable battery.
        obstacle: the label of the obstacle that blocks (``obstacles[3] "tower"``), if one does.
    """

    exit_status = 3

    def __init__(
        self,
        message: str,
        *,
        reason: str = "no_path",
        needed_wh: float | None = None,
        usable_wh: float | None = None,
        obstacle: str | None = None,
    ):
        super().__init__(message)
        self.reason = reason
        self.needed_wh = needed_wh
        self.usable_wh = usable_wh
        self.obstacle = obstacle

    def fields(self) -> dict[str, Any]:
        return {
            "reason": self.reason,
            "needed_wh": self.needed_wh,
            "usable_wh": self.usable_wh,
            "obstacle": self.obstacle,
        }


class LinkError(MavplanError):
    """The link failed: no heartbeat, time-out after retries. Exit status 4.

    Args:
        message: what was sent, what did not come back, and what the vehicle now holds.
        part: the part of an upload or download that failed (``mission``, ``fence``,
            ``rally``), if any.
        holds: what the vehicle holds now, in words, when known.
    """

    exit_status = 4

    def __init__(self, message: str, *, part: str | None = None, holds: str | None = None):
        super().__init__(message)
        self.part = part
        self.holds = holds

    def fields(self) -> dict[str, Any]:
        return {"part": self.part, "holds": self.holds}


class MissionRejectedError(MavplanError):
    """The vehicle refused the mission (its MISSION_ACK code is named), or the read-back
    differs, or a check before sending refused it. Exit status 5.

    Args:
        message: the vehicle's answer, or the check, in words.
        mav_result: the ``MAV_MISSION_RESULT`` number the vehicle answered with, if it did.
        part: the part of an upload that was refused (``mission``, ``fence``, ``rally``).
        check: for a refusal before sending, which check (``vehicle_mismatch``,
            ``in_flight``, ``home_too_far``), or ``readback_differs``.
        holds: what the vehicle holds now, in words, when known.
    """

    exit_status = 5

    def __init__(
        self,
        message: str,
        *,
        mav_result: int | None = None,
        part: str | None = None,
        check: str | None = None,
        holds: str | None = None,
    ):
        super().__init__(message)
        self.mav_result = mav_result
        self.part = part
        self.check = check
        self.holds = holds

    @property
    def mav_result_name(self) -> str | None:
        """The ``MAV_MISSION_RESULT`` enum's name (``MAV_MISSION_NO_SPACE``), if known."""
        if self.mav_result is None:
            return None
        from pymavlink.dialects.v20 import common as mavlink

        entry = mavlink.enums["MAV_MISSION_RESULT"].get(self.mav_result)
        return entry.name if entry is not None else str(self.mav_result)

    def fields(self) -> dict[str, Any]:
        return {
            "mav_result": self.mav_result,
            "mav_result_name": self.mav_result_name,
            "part": self.part,
            "check": self.check,
            "holds": self.holds,
        }


class VehicleSetupError(MavplanError):
    """The vehicle is not set up for the mission: a parameter it depends on is not as
    required, or could not be set (contract section 10). Exit status 6.

    Args:
        message: what is wrong, one line per parameter.
        unmet: the parameters not as required, each ``{param, found, required, why}``
            (``found`` None: the vehicle did not report it), as ``--json`` gives them.
        changed: what was set before the failure, ``(name, old, new)`` each, in order.
        reboot: parameters set that take effect only after a reboot.
    """

    exit_status = 6

    def __init__(
        self,
        message: str,
        *,
        unmet: tuple[dict[str, object], ...] = (),
        changed: tuple[tuple[str, float, float], ...] = (),
        reboot: tuple[str, ...] = (),
    ):
        self.unmet = tuple(unmet)
        self.changed = tuple(changed)
        self.reboot = tuple(reboot)
        super().__init__(message)

    def fields(self) -> dict[str, Any]:
        return {
            "unmet": [dict(row) for row in self.unmet],
            "changed": [{"param": n, "old": old, "new": new} for n, old, new in self.changed],
            "reboot": list(self.reboot),
        }

    def details(self) -> dict[str, Any]:
        """The machine-readable fields of ``--json`` (beside ``status`` and ``error``)."""
        return self.fields()


#: ``status`` of a ``--json`` object (and of a batch result line) for each error class.
STATUS_OF_ERROR: tuple[tuple[type[MavplanError], str], ...] = (
    (InputError, "invalid_input"),
    (PlanningError, "no_path"),
    (LinkError, "link_failure"),
    (MissionRejectedError, "rejected"),
    (VehicleSetupError, "not_set_up"),
)


def status_name(error: BaseException) -> str:
    """The ``--json`` ``status`` of an error: ``invalid_input``, ``no_path``, ... or ``error``.

    >>> status_name(PlanningError("no path"))
    'no_path'
    """
    for cls, name in STATUS_OF_ERROR:
        if isinstance(error, cls):
            return name
    return "error"


def _rebuild(cls: type[MavplanError], message: str, state: dict[str, Any]) -> MavplanError:
    error = cls.__new__(cls)
    Exception.__init__(error, message)
    error.__dict__.update(state)
    return error
