"""What an upload reports, part by part (mission, fence, rally), and whether the vehicle will
act on its fence."""

from __future__ import annotations

from dataclasses import dataclass, field

from mavplan.link.machine import TransferResult
from mavplan.link.wire import MissionType
from mavplan.mission.items import MissionItem

#: The parts of a mission on the vehicle, in upload order, and their MAV_MISSION_TYPEs.
PARTS: tuple[str, ...] = ("mission", "fence", "rally")
PART_TYPES: dict[str, int] = {
    "mission": MissionType.MISSION,
    "fence": MissionType.FENCE,
    "rally": MissionType.RALLY,
}
PART_OF_TYPE: dict[int, str] = {t: name for name, t in PART_TYPES.items()}
_WHAT_PART_HOLDS = {"mission": "mission", "fence": "fence", "rally": "rally points"}


@dataclass(frozen=True)
class PartReport:
    """What the upload of one part (mission, fence or rally points) did.

    Attributes:
        part: ``mission``, ``fence`` or ``rally``.
        items: link items sent (ArduPilot's home included in the mission).
        mission_type: ``MAV_MISSION_TYPE``.
        elapsed_s: upload time, seconds (without the read-back).
        resends: messages sent again (time-outs, duplicate requests).
        verified: the read-back matched (False when ``verify=False``).
        verify_s: read-back time, seconds (0 without it).
        transfer: the state machine's result.
        read_back: the items the vehicle returned on read-back (seq order, ArduPilot's home
            first), or None without it.
        warnings: what went wrong but did not change the outcome, one sentence each (e.g.
            the final MISSION_ACK was lost and the read-back proved the upload complete,
            the vehicle's home is not the planned home, the vehicle check was skipped).
    """

    part: str
    items: int
    mission_type: int
    elapsed_s: float
    resends: int
    verified: bool
    verify_s: float
    transfer: TransferResult
    read_back: tuple[MissionItem, ...] | None = None
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class FenceCheck:
    """Whether the vehicle will act on the fence just uploaded (its parameters).

    Attributes:
        parameters: the values read (after any change), name -> value; a parameter the
            vehicle did not answer for is missing.
        problems: why it will not act on the fence (empty: it will, as far as these
            parameters tell), e.g. "fence uploaded but not enabled (FENCE_ENABLE 0)".
        changed: what ``enable_fence`` set, name -> (old value, new value), each confirmed
            by the vehicle's PARAM_VALUE.
        unread: parameters the vehicle did not answer for.
    """

    parameters: dict[str, float]
    problems: tuple[str, ...] = ()
    changed: dict[str, tuple[float, float]] = field(default_factory=dict)
    unread: tuple[str, ...] = ()

    @property
    def active(self) -> bool | None:
        """True: it will act on the fence; False: it will not; None: unknown (unread)."""
        if self.problems:
            return False
        return None if self.unread else True


@dataclass(frozen=True)
class UploadReport:
    """What an upload did: one :class:`PartReport` per part sent, in upload order.

    The attributes of a single-part upload (``items``, ``elapsed_s``, ``verified``,
    ``read_back`` ...) are those of its main part: the mission when it was sent, else the
    one part sent.

    Attributes:
        parts: the parts sent, in order (mission, fence, rally).
        left_alone: parts the mission has nothing for (or ``only`` left out): not sent, the
            vehicle keeps what it had there.
        fence: after a fence upload, whether the vehicle will act on it (None: no fence
            was sent, or ``check_fence=False``, or the autopilot has no such parameters).
        notes: warnings about the whole upload (capacity, the fence parameters).
    """

    parts: tuple[PartReport, ...]
    left_alone: tuple[str, ...] = ()
    fence: FenceCheck | None = None
    notes: tuple[str, ...] = ()

    def part(self, name: str) -> PartReport | None:
        """The report of part ``name`` (``mission``, ``fence``, ``rally``), None if not sent."""
        return next((p for p in self.parts if p.part == name), None)

    @property
    def main(self) -> PartReport:
        return self.part("mission") or self.parts[0]

    @property
    def items(self) -> int:
        return self.main.items

    @property
    def mission_type(self) -> int:
        return self.main.mission_type

    @property
    def elapsed_s(self) -> float:
        return self.main.elapsed_s

    @property
    def resends(self) -> int:
        return self.main.resends

    @property
    def verified(self) -> bool:
        """Every part sent was read back and matched."""
        return all(p.verified for p in self.parts)

    @property
    def verify_s(self) -> float:
        return self.main.verify_s

    @property
    def transfer(self) -> TransferResult:
        return self.main.transfer

    @property
    def read_back(self) -> tuple[MissionItem, ...] | None:
        return self.main.read_back

    @property
    def warnings(self) -> tuple[str, ...]:
        """Every part's warnings, then the upload's notes."""
        return tuple(w for p in self.parts for w in p.warnings) + self.notes


def airspace_counts(airspace) -> tuple[int, int]:
    """(fence items, rally points) an airspace makes on the link (a polygon is one item per
    vertex, a circle and the return point one each)."""
    fence = sum(len(p.vertices_lat_lon_deg) for p in airspace.polygons) + len(airspace.circles)
    fence += airspace.breach_return is not None
    return fence, len(airspace.rally_points)
