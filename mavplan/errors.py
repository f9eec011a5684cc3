"""One small exception tree; each class carries its CLI exit status (README.md, "Commands").

Exit statuses (``shared/spec/scenario.md`` section 3): 0 done; 2 invalid input; 3 no
collision-free path within the limits; 4 link failure; 5 the vehicle refused the mission;
6 the vehicle is not set up for the mission (a parameter it depends on); 1 anything else.
"""

from __future__ import annotations


class MavplanError(Exception):
    """Base of every error mavplan raises on purpose."""

    exit_status = 1


class InputError(MavplanError):
    """Invalid input (a scenario or mission file, an argument). Exit status 2.

    Args:
        source: the file (or ``<string>``) the input came from.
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


class ScenarioError(InputError):
    """A scenario file that is not valid (docs/scenario-format.md)."""


class MissionFileError(InputError):
    """A .plan or .waypoints file that is not valid (docs/scenario-format.md, "Mission files")."""


class PlanningError(MavplanError):
    """No collision-free path or mission within the limits. Exit status 3."""

    exit_status = 3


class LinkError(MavplanError):
    """The link failed: no heartbeat, time-out after retries. Exit status 4."""

    exit_status = 4


class MissionRejectedError(MavplanError):
    """The vehicle refused the mission (its MISSION_ACK code is named). Exit status 5."""

    exit_status = 5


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

    def details(self) -> dict[str, object]:
        """The machine-readable fields of ``--json`` (beside ``status`` and ``error``)."""
        return {
            "unmet": [dict(row) for row in self.unmet],
            "changed": [{"param": n, "old": old, "new": new} for n, old, new in self.changed],
            "reboot": list(self.reboot),
        }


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
