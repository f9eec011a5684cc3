"""Upload, download, clear and set-current over a real connection.

:class:`VehicleLink` runs the pure state machines of :mod:`mavplan.link.transfer` over a
:class:`~mavplan.link.connection.Connection`: it receives with short time-outs and calls
``tick()`` between messages. Every failure is an exception of :mod:`mavplan.errors`:
``MissionRejectedError`` (exit 5) when the vehicle refuses (its MAV_MISSION_RESULT named) or
reads back something else, ``LinkError`` (exit 4) when it stops answering. Ctrl-C during a
transfer sends ``MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED)`` and re-raises.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, dialect_for
from mavplan.errors import InputError, LinkError, MissionRejectedError
from mavplan.link.commands import ClearTransfer, SetCurrentTransfer
from mavplan.link.connection import Connection, VehicleInfo, open_connection
from mavplan.link.download import DownloadTransfer
from mavplan.link.machine import Outcome, TransferResult, VehicleHolds
from mavplan.link.signing import SigningKey
from mavplan.link.timing import Progress, RttEstimator, Timeouts
from mavplan.link.upload import UploadTransfer
from mavplan.link.wire import MissionType, item_to_message, validate_items
from mavplan.mission.compare import ItemDifference, compare_items
from mavplan.mission.items import HomePosition, Mission, MissionItem, mission_speed_m_s
from mavplan.vehicles import AUTOPILOT_OF_NUMBER, FRAME_OF_MAV_TYPE

log = logging.getLogger(__name__)

#: Beyond these a vehicle's home is "not the planned home" (GPS home is good to a few metres
#: horizontally, and GPS altitude wanders by several metres).
HOME_HORIZONTAL_TOLERANCE_M = 10.0
HOME_VERTICAL_TOLERANCE_M = 10.0
#: Beyond this the vehicle is not where the mission was planned at all (another field, another
#: continent: a default SITL home): the upload is refused unless forced. A mission flown from
#: 1 km away starts with an unplanned kilometre-long leg over unchecked ground.
HOME_REFUSE_DISTANCE_M = 1000.0

_POLL_S = 0.05  # longest receive wait between ticks
_HOME_REQUEST_INTERVAL_S = 0.1
#: Times a PX4 transfer aborted by MAV_MISSION_ERROR mid-way is started again (see _restartable).
_RESTARTS = 20
#: ... unless it is aborted this many times at the same item (then the vehicle means it).
_SAME_ABORT_LIMIT = 3
#: Before starting again, discard what the aborted transfer left in flight (late duplicates,
#: its error ACK): the link must have been quiet this long, seconds.
_DRAIN_QUIET_S = 0.02
_MAX_LISTED_DIFFERENCES = 10
#: Read-backs after a lost final ACK that ArduPilot may refuse (still receiving) before we stop.
_READ_BACK_TRIES = 3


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


class _PartFailed(Exception):
    """Internal: a part's upload failed; carries what the vehicle holds in that part."""

    def __init__(self, error: LinkError | MissionRejectedError, holds: str):
        super().__init__(str(error))
        self.error = error
        self.holds = holds


def _describe(mav_type: int, autopilot: int) -> str:
    frame = FRAME_OF_MAV_TYPE.get(mav_type)
    dialect = AUTOPILOT_OF_NUMBER.get(autopilot)
    frame_s = f"{frame.name} (MAV_TYPE {mav_type})" if frame else f"MAV_TYPE {mav_type}"
    ap_s = dialect.name if dialect else f"MAV_AUTOPILOT {autopilot}"
    return f"{frame_s} on {ap_s}"


class VehicleLink:
    """A connected vehicle: mission upload/download/clear/set-current.

    Args:
        connection: an open :class:`~mavplan.link.connection.Connection` whose vehicle is known.
        timeouts: the default :class:`~mavplan.link.transfer.Timeouts` (per call overridable).
        clock: monotonic clock, seconds.

    Attributes:
        rtt: the link's :class:`~mavplan.link.transfer.RttEstimator`, shared by every transfer
            on this connection (the first transfer's COUNT waits the fixed time-out; later
            ones start from the measured round trip).
    """

    def __init__(
        self, connection: Connection, *, timeouts: Timeouts | None = None, clock=time.monotonic
    ):
        if connection.info is None:
            raise ValueError("the connection has not seen the vehicle's HEARTBEAT yet")
        self.connection = connection
        self.timeouts = timeouts or Timeouts()
        self._clock = clock
        self.rtt = RttEstimator(min_rto_s=self.timeouts.min_rto_s)
        self._busy_wait_s: float | None = None
        # (mission type, end time) of our last download that got items, until the next
        # transfer: PX4 may still serve it if our final ACK was lost.
        self._last_download: tuple[int, float] | None = None

    @property
    def info(self) -> VehicleInfo:
        """The vehicle as its latest HEARTBEAT describes it."""
        info = self.connection.info
        assert info is not None  # checked in __init__; a HEARTBEAT only ever replaces it
        return info

    @property
    def dialect(self) -> Dialect:
        """The vehicle's autopilot dialect, from its HEARTBEAT."""
        return self.info.dialect

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> VehicleLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop our heartbeat and close the link."""
        self.connection.close()

    # -- running a state machine -----------------------------------------------------------
    def _machine_kwargs(self, mission_type: int, timeouts: Timeouts | None) -> dict:
        self.rtt.min_rto_s = (timeouts or self.timeouts).min_rto_s
        return dict(
            target_system=self.info.system_id,
            target_component=self.info.component_id,
            send=self.connection.send,
            now=self._clock,
            mission_type=int(mission_type),
            timeouts=timeouts or self.timeouts,
            own_system=self.connection.source_system,
            own_component=self.connection.source_component,
            autopilot=self.dialect,
            rtt=self.rtt,
        )

    def _run(self, machine) -> TransferResult:
        """Drive ``machine`` until it is done; Ctrl-C cancels it on the vehicle too."""
        # Whatever arrived before this transfer (a late ACK of the previous one, ArduPilot's
        # OPERATION_CANCELLED for an upload it gave up on) cannot answer it: drop it unread.
        self._drain(0.0, limit_s=0.2)
        stale = self._stale_download_type()
        if isinstance(machine, DownloadTransfer) and stale not in (None, machine.mission_type):
            # PX4 ignores a list request of another type while it still sends our previous
            # download (its final ACK may have been lost): end that one first, once more.
            self.connection.send(
                mavlink.MAVLink_mission_ack_message(
                    self.info.system_id,
                    self.info.component_id,
                    mavlink.MAV_MISSION_ACCEPTED,
                    stale,
                )
            )
        try:
            machine.start()
            while not machine.done:
                wait_s = min(machine.seconds_to_deadline, _POLL_S)
                machine.handle(self.connection.recv(wait_s))
                machine.tick()
        except KeyboardInterrupt:
            machine.cancel()
            raise
        result = machine.result
        if isinstance(machine, DownloadTransfer) and result.ok and result.total > 0:
            self._last_download = (result.mission_type, self._clock())
        else:
            self._last_download = None
        return result

    def _restartable(self, result: TransferResult) -> bool:
        """A PX4 transfer the vehicle aborted with MAV_MISSION_ERROR after it had begun.

        PX4 aborts a transfer with MAV_MISSION_ERROR when a stale packet arrives late: a
        download request that is neither the expected seq nor the one before it, or a
        MISSION_COUNT repeated after the items began (a reordering link). It is then idle and
        an upload left its old mission in place (atomic swap), so starting again is safe. A
        download that stalls after it began (that MAV_MISSION_ERROR lost: PX4 ignores requests
        when idle) is started again too; a read changes nothing on the vehicle.
        """
        if not self.dialect.restarts_after_abort:
            return False
        read = result.operation == "download"
        aborted = (
            result.outcome is Outcome.REJECTED and result.ack_result == mavlink.MAV_MISSION_ERROR
        )
        # A read refused with MAV_MISSION_ERROR before the count: PX4 busy, or a late copy of
        # the previous attempt's abort ACK (a duplicating link). Reading again is harmless;
        # a vehicle that means it refuses the same way _SAME_ABORT_LIMIT times.
        if read and aborted:
            return True
        if result.done == 0 and not (read and result.total > 0):
            return False  # nothing had begun (COUNT refused, no answer): a refusal to report
        stalled_read = result.outcome is Outcome.TIMEOUT and read
        return aborted or stalled_read

    def _drain(self, quiet_s: float, limit_s: float = 1.0) -> None:
        """Read and drop messages until none came for ``quiet_s`` (at most ``limit_s``)."""
        end = self._clock() + limit_s
        while self._clock() < end and self.connection.recv(quiet_s) is not None:
            pass

    def _run_restarting(self, make_machine) -> TransferResult:
        """Run a transfer, starting it again after a PX4 abort (see :meth:`_restartable`).

        On a link that duplicates and reorders, PX4 aborts about half of the 300-item reads
        (a late copy of an old request), each attempt independently: ``_RESTARTS`` restarts
        leave a chance of about 0.5 ** 21 that a read never completes. An abort at the same
        item ``_SAME_ABORT_LIMIT`` times is no link accident: the vehicle's answer, reported
        at once. A transfer that still fails says so: its message ends with the number of
        restarts and the reasons.
        """
        result = self._run(make_machine())
        reasons: list[str] = []
        while self._restartable(result):
            what = result.ack_name or result.outcome.value
            reason = f"{what} after {result.done} of {result.total} items"
            reasons.append(reason)
            if len(reasons) > _RESTARTS or reasons.count(reason) >= _SAME_ABORT_LIMIT:
                shown = "; ".join(f"{r} (x{reasons.count(r)})" for r in dict.fromkeys(reasons))
                return replace(
                    result,
                    message=f"{result.message} (gave up after {len(reasons) - 1} restarts from "
                    f"the beginning; the vehicle aborted each: {shown})",
                )
            log.info(
                "%s aborted by the vehicle (%s); starting again", result.operation, result.message
            )
            self._drain(_DRAIN_QUIET_S)
            result = self._run(make_machine())
        return result

    def _raise_for(self, result: TransferResult) -> None:
        if result.outcome is Outcome.SUCCESS:
            return
        if result.outcome is Outcome.REJECTED and (
            result.ack_result != mavlink.MAV_MISSION_OPERATION_CANCELLED
        ):
            raise MissionRejectedError(result.message)
        hint = ""
        if result.outcome is Outcome.TIMEOUT:
            if self.connection.peer_signs and not self.connection.signing:
                hint = (
                    "; the vehicle signs its messages (MAVLink 2 signing) and ignores our "
                    "unsigned ones: pass --signing-key"
                )
            elif self.connection.signing:
                hint = "; signing is on: check that the vehicle has the same key"
        raise LinkError(f"{self.connection.url}: {result.message}{hint}")

    # -- checks before an upload -----------------------------------------------------------
    def check_mission_fits(
        self, mission: Mission, *, force: bool = False, flight_items: bool = True
    ) -> None:
        """Refuse a mission made for another frame/autopilot, or replacing one being flown.

        Args:
            flight_items: its flight items are to be sent (else only its fence or rally
                points: an empty flight mission is no reason to refuse).

        Raises:
            InputError: a flight mission without items (it would clear the vehicle's
                mission), unless ``force``.
            MissionRejectedError: unless ``force``.
        """
        if force:
            return
        if flight_items and not mission.items and mission.mission_type == MissionType.MISSION:
            raise InputError(
                "mission",
                "",
                "the mission has no items: uploading it would clear the vehicle's mission "
                "(use --force to clear it)",
            )
        info = self.info
        # A .waypoints file read without --frame/--autopilot says neither (GENERIC): nothing to check.
        frame_differs = mission.vehicle_type not in (mavlink.MAV_TYPE_GENERIC, info.mav_type)
        autopilot_differs = mission.autopilot not in (mavlink.MAV_AUTOPILOT_GENERIC, info.autopilot)
        if frame_differs or autopilot_differs:
            raise MissionRejectedError(
                f"the mission is for a {_describe(mission.vehicle_type, mission.autopilot)} "
                f"but vehicle {info.system_id} reports a {_describe(info.mav_type, info.autopilot)}; "
                f"refusing to upload (use --force to upload anyway)"
            )
        if info.armed and info.in_mission:
            raise MissionRejectedError(
                f"vehicle {info.system_id} is armed and flying its mission; refusing to replace "
                f"it in flight (use --force to replace it anyway)"
            )

    # -- operations ------------------------------------------------------------------------
    def upload(
        self,
        mission: Mission,
        *,
        only: str | None = None,
        mission_type: int | None = None,
        verify: bool = True,
        force: bool = False,
        progress: Progress | None = None,
        timeouts: Timeouts | None = None,
        check_home: bool = True,
        check_fence: bool = True,
        enable_fence: bool = False,
    ) -> UploadReport:
        """Upload a mission's parts: the flight items, then its fence, then its rally points.

        Each part is uploaded, read back and compared before the next one starts. A part the
        mission has nothing for (an empty ``airspace``) is not sent: the vehicle keeps what
        it holds there (``report.left_alone``). The fence and rally items are made for the
        vehicle's autopilot (:func:`~mavplan.mission.airspace.airspace_items`).

        Args:
            mission: the mission (ArduPilot: home goes as seq 0); items travel as
                MISSION_ITEM_INT. A ``Mission`` whose ``mission_type`` is FENCE or RALLY
                is sent alone as that part.
            only: ``"mission"``, ``"fence"`` or ``"rally"``: send that part alone.
            mission_type: send ``mission.items`` alone as this ``MissionType`` (the older
                single-part call; prefer ``only``).
            verify: download each part afterwards and compare item by item
                (:func:`compare_items`).
            force: skip the checks that refuse an upload: an empty mission, another
                frame/autopilot, a vehicle flying its mission, a vehicle home more than
                :data:`HOME_REFUSE_DISTANCE_M` from the planned home.
            progress: called with (items sent, total) for each part.
            timeouts: override the link's time-outs.
            check_home: first ask for the vehicle's home and warn (``warnings``) when it is
                not the mission's planned home (up to 0.5 s when the vehicle does not answer).
            check_fence: after a fence upload, read the parameters that decide whether the
                vehicle acts on it (ArduPilot ``FENCE_ENABLE``/``FENCE_TYPE``, PX4
                ``GF_ACTION``) and warn when it will not (``report.fence``).
            enable_fence: after a fence upload, set those parameters so that it acts on the
                fence (ArduPilot ``FENCE_ENABLE`` 1 and ``FENCE_TYPE`` bit 4, PX4
                ``GF_ACTION`` 2 when it is 0), each checked against the vehicle's
                PARAM_VALUE.

        Returns:
            An :class:`UploadReport` (one :class:`PartReport` per part sent).

        Raises:
            InputError: the items are not valid for the link or the vehicle's autopilot, the
                mission is empty, ``only`` names a part the mission has not (before anything
                is sent).
            MissionRejectedError: refused before sending, NACKed by the vehicle (the
                MAV_MISSION_RESULT is named), read back different (the items listed), or a
                fence parameter that does not take its new value.
            LinkError: no answer after the retries.
            A failure in one part names it and says what the vehicle now holds in each
            part (sent and verified / its previous items kept / unknown).
        """
        parts, left_alone = self._parts_to_send(mission, only, mission_type)
        names = [name for name, _ in parts]
        if enable_fence and "fence" not in names:
            raise InputError(
                "mission", "geoFence", "--enable-fence needs a fence in the upload; there is none"
            )
        self.check_mission_fits(mission, force=force, flight_items="mission" in names)
        for name, part in parts:  # every part's values before anything is sent
            try:
                link_items = replace(part, autopilot=self.info.autopilot).link_items()
                validate_items(link_items, int(part.mission_type))
            except InputError as exc:
                where = exc.key_path if name == "mission" else f"{name} {exc.key_path}".strip()
                raise InputError(exc.source, where, exc.problem) from None
        notes: list[str] = []
        sends_airspace = "fence" in names or "rally" in names
        if sends_airspace and mission.mission_type == MissionType.MISSION:
            from mavplan.mission.airspace import capacity_warnings

            notes.extend(capacity_warnings(mission.airspace, _airspace_dialect(self.dialect)))
        reports: list[PartReport] = []
        for name, part in parts:
            try:
                reports.append(
                    self._upload_part(
                        name,
                        part,
                        verify=verify,
                        force=force,
                        progress=progress,
                        timeouts=timeouts,
                        check_home=check_home and name == "mission",
                    )
                )
            except _PartFailed as failed:
                raise type(failed.error)(
                    self._failure_message(name, failed, reports, names, left_alone)
                ) from failed.error
        fence = None
        if "fence" in names and enable_fence and not self.dialect.fence_parameters:
            notes.append(
                f"--enable-fence: mavplan knows no fence parameters of a {self.dialect.name} "
                "vehicle; nothing was set"
            )
        elif "fence" in names and (check_fence or enable_fence) and self.dialect.fence_parameters:
            try:
                fence = self.fence_check(enable=enable_fence, timeouts=timeouts)
            except (LinkError, MissionRejectedError) as exc:
                sent = "; ".join(
                    f"{r.part}: sent{' and verified' if r.verified else ''} ({r.items} items)"
                    for r in reports
                )
                raise type(exc)(
                    f"--enable-fence failed: {exc}; the vehicle holds {sent}, and may not act "
                    "on the fence"
                ) from exc
            notes.extend(fence.problems)
            notes.extend(
                f"could not read {name}: whether the vehicle acts on the fence is unknown"
                for name in fence.unread
            )
        return UploadReport(
            parts=tuple(reports), left_alone=tuple(left_alone), fence=fence, notes=tuple(notes)
        )

    def _parts_to_send(
        self, mission: Mission, only: str | None, mission_type: int | None
    ) -> tuple[list[tuple[str, Mission]], list[str]]:
        """The (part name, Mission of that type) to upload, in order, and the parts left alone."""
        if only is not None and only not in PARTS:
            raise InputError("--only", "", f"{only!r} is not one of {', '.join(PARTS)}")
        if mission_type is not None or mission.mission_type != MissionType.MISSION:
            kind = int(mission.mission_type if mission_type is None else mission_type)
            name = PART_OF_TYPE.get(kind, f"mission type {kind}")
            return [(name, replace(mission, mission_type=kind))], []
        from mavplan.mission.airspace import airspace_items

        try:
            fence, rally = airspace_items(mission.airspace, _airspace_dialect(self.dialect))
        except ValueError as exc:
            raise InputError(
                "mission", "geoFence/rallyPoints", f"cannot be sent to {self.dialect.name}: {exc}"
            ) from None
        candidates = [
            ("mission", mission),
            ("fence", replace(mission, items=fence, mission_type=MissionType.FENCE)),
            ("rally", replace(mission, items=rally, mission_type=MissionType.RALLY)),
        ]
        if only is not None:
            chosen = [(n, m) for n, m in candidates if n == only]
            if only != "mission" and not chosen[0][1].items:
                raise InputError(
                    "mission",
                    "geoFence" if only == "fence" else "rallyPoints",
                    f"there is no {_WHAT_PART_HOLDS[only]} to upload (--only {only}); "
                    f"nothing was sent",
                )
            return chosen, [n for n in PARTS if n != only]
        parts = [(n, m) for n, m in candidates if n == "mission" or m.items]
        return parts, [n for n, m in candidates if n != "mission" and not m.items]

    def _failure_message(
        self,
        name: str,
        failed: _PartFailed,
        done: list[PartReport],
        names: list[str],
        left_alone: list[str],
    ) -> str:
        """ "the fence upload failed: ...; the vehicle now holds: mission: ..., fence: ..."."""
        held = []
        for part in PARTS:
            what = _WHAT_PART_HOLDS[part]
            report = next((r for r in done if r.part == part), None)
            if report is not None:
                state = (
                    f"sent and verified ({report.items} items)"
                    if report.verified
                    else f"sent ({report.items} items, not read back)"
                )
            elif part == name:
                state = failed.holds
            elif part in names:
                state = f"not sent, its previous {what} kept"
            elif part in left_alone:
                state = f"not part of this upload, its previous {what} kept"
            else:
                continue
            held.append(f"{part}: {state}")
        return f"the {name} upload failed: {failed}; the vehicle now holds {'; '.join(held)}"

    def _upload_part(
        self,
        name: str,
        mission: Mission,
        *,
        verify: bool,
        force: bool,
        progress: Progress | None,
        timeouts: Timeouts | None,
        check_home: bool,
    ) -> PartReport:
        """Upload one part and read it back; a failure is a :class:`_PartFailed`."""
        mission_type = int(mission.mission_type)
        what = _WHAT_PART_HOLDS.get(name, "items")
        # The items go in the vehicle's dialect whatever the file was made for (a forced or
        # GENERIC upload): ArduPilot needs home at seq 0, PX4 has none. Sending a PX4 list to
        # ArduPilot would make the takeoff item its home. Checked before anything is sent.
        items = replace(mission, autopilot=self.info.autopilot).link_items()
        validate_items(items, mission_type)
        warnings: list[str] = []
        if (
            name == "mission"
            and not force
            and (
                mission.vehicle_type == mavlink.MAV_TYPE_GENERIC
                or mission.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
            )
        ):
            warnings.append(
                "the mission does not say which frame and autopilot it is for (a .waypoints "
                "file): the vehicle check was skipped (give --frame and --autopilot to check)"
            )
        if check_home and mission_type == MissionType.MISSION:
            warnings.extend(
                self._home_warnings(mission.home, timeouts or self.timeouts, refuse=not force)
            )
        holds = "unknown (check with mavplan download)"
        try:
            beats = getattr(self.connection, "heartbeats_heard", None)
            result = self._upload_transfer(items, mission_type, progress, timeouts, warnings)
            holds = _holds_words(result.vehicle_holds, what)
            received: TransferResult | None = None
            verify_s = 0.0
            if (
                result.outcome is Outcome.TIMEOUT
                and result.total > 0
                and result.done == result.total
            ):
                # Every item went out, the final MISSION_ACK never came (lost, or ArduPilot
                # that does not answer a repeated last item). Only a read-back can tell what
                # the vehicle stored; if it is exactly what we sent, that is a success.
                start = self._clock()
                received = self._read_back_after(result, items, mission_type, timeouts)
                verify_s = self._clock() - start
                diffs = compare_items(
                    items, received.items, self.dialect, mission_type=mission_type
                )
                if diffs:
                    holds = _holds_description(received.items, items, self.dialect)
                    raise LinkError(
                        f"{self.connection.url}: {result.message}; a read-back shows "
                        f"{holds}: {_differences_message(diffs, len(items))}"
                    )
                warnings.append(
                    f"the vehicle never acknowledged the last {name} item (the final "
                    f"MISSION_ACK was lost); a read-back shows it holds exactly the "
                    f"{len(items)} items sent"
                )
            elif result.outcome is Outcome.PROTOCOL_ERROR and result.ack_result == (
                mavlink.MAV_MISSION_ACCEPTED
            ):
                # Accepted too early: say what it flies now.
                try:
                    back = self._download_items(mission_type, timeouts, None).items
                    holds = _holds_description(back, items, self.dialect)
                except (LinkError, MissionRejectedError) as exc:
                    holds = f"unknown (the read-back failed: {exc})"
                raise MissionRejectedError(f"{result.message}; read back, it holds {holds}")
            elif name != "mission" and self._ignored_count(result, beats):
                raise LinkError(
                    f"{self.connection.url}: {result.message}; its heartbeat went on "
                    f"meanwhile: it may keep the mission only (an older vehicle ignores the "
                    f"{name} mission type altogether; upload with --only mission)"
                )
            else:
                self._raise_for(result)
            holds = f"the new {what} as far as its ACK tells (the read-back to check it failed)"
            if verify and received is None:
                start = self._clock()
                received = self._download_items(mission_type, timeouts, None)
                verify_s = self._clock() - start
                diffs = compare_items(
                    items, received.items, self.dialect, mission_type=mission_type
                )
                if diffs:
                    holds = f"{len(received.items)} items that differ from those sent"
                    raise MissionRejectedError(_differences_message(diffs, len(items)))
        except (LinkError, MissionRejectedError) as exc:
            raise _PartFailed(exc, holds) from exc
        return PartReport(
            part=name,
            items=len(items),
            mission_type=mission_type,
            elapsed_s=result.elapsed_s,
            resends=result.resends,
            verified=received is not None,
            verify_s=verify_s,
            transfer=result,
            read_back=tuple(received.items) if received is not None else None,
            warnings=tuple(warnings),
        )

    def _upload_transfer(
        self,
        items: list[MissionItem],
        mission_type: int,
        progress: Progress | None,
        timeouts: Timeouts | None,
        warnings: list[str],
    ) -> TransferResult:
        """Run the upload machine; once more after the vehicle's transfer time-out when PX4
        refused the COUNT as busy with our own read-back (its final ACK lost)."""
        stale = self._stale_download_type()
        last = self._last_download

        def machine(stale_type):
            return UploadTransfer(
                items,
                progress=progress,
                stale_download_type=stale_type,
                **self._machine_kwargs(mission_type, timeouts),
            )

        result = self._run_restarting(lambda: machine(stale))
        busy = (
            stale is not None
            and result.outcome is Outcome.REJECTED
            and result.ack_result == mavlink.MAV_MISSION_ERROR
            and result.done == 0
        )
        if busy:
            # PX4 keeps a download open until our final ACK or its transfer time-out (5 s)
            # and answers MISSION_COUNT meanwhile with MAV_MISSION_ERROR ("IGN
            # MISSION_COUNT: Busy"); it still holds its previous items. Wait it out, retry.
            assert last is not None  # stale is only set after a download
            wait_s = max(0.0, last[1] + self.busy_wait_s - self._clock())
            log.info("the vehicle is busy with our last read-back; waiting %.1f s", wait_s)
            self._wait(wait_s)
            result = self._run_restarting(lambda: machine(None))
            if result.ok or result.outcome is Outcome.TIMEOUT:
                warnings.append(
                    f"the vehicle was still busy with the previous read-back (its final "
                    f"MISSION_ACK was lost) and refused MISSION_COUNT with MAV_MISSION_ERROR: "
                    f"sent again after its transfer time-out ({wait_s:.1f} s)"
                )
        return result

    @property
    def busy_wait_s(self) -> float:
        """How long after our last download PX4 may still be busy with it: its transfer
        time-out (5 s) plus a margin. Settable (a simulator with a shorter time-out)."""
        if self._busy_wait_s is not None:
            return self._busy_wait_s
        return self.dialect.timers.transfer_timeout_s + 0.5

    @busy_wait_s.setter
    def busy_wait_s(self, value: float | None) -> None:
        self._busy_wait_s = value

    def _stale_download_type(self) -> int | None:
        """The type of our download that just ended, if the vehicle may still be serving it."""
        if self._last_download is None or not self.dialect.error_ack_may_be_busy:
            return None
        kind, ended_s = self._last_download
        return kind if self._clock() - ended_s < self.busy_wait_s else None

    def _wait(self, seconds: float) -> None:
        """Keep receiving (and dropping) for ``seconds``."""
        end = self._clock() + seconds
        while (left := end - self._clock()) > 0:
            self.connection.recv(min(_POLL_S, left))

    def _read_back_after(
        self,
        upload: TransferResult,
        items: Sequence[MissionItem],
        mission_type: int,
        timeouts: Timeouts | None,
    ) -> TransferResult:
        """Download after an upload whose final ACK never came; LinkError if that fails too.

        ArduPilot refuses a download (MAV_MISSION_DENIED) while it still receives an upload
        (its request for the last item and all our re-sends were lost): the last item is
        sent again, which completes that upload, and the read is tried again.
        """
        for _ in range(_READ_BACK_TRIES):
            result = self._run_restarting(
                lambda: DownloadTransfer(**self._machine_kwargs(mission_type, timeouts))
            )
            if result.ok or result.ack_result != mavlink.MAV_MISSION_DENIED:
                break
            seq = len(items) - 1
            self.connection.send(
                item_to_message(
                    items[seq],
                    seq,
                    target_system=self.info.system_id,
                    target_component=self.info.component_id,
                    mission_type=int(mission_type),
                    current=seq == 0,
                    frame=self.dialect.link_frame(items[seq], int(mission_type)),
                )
            )
            self._drain(_DRAIN_QUIET_S)
        if result.ok:
            return result
        raise LinkError(
            f"{self.connection.url}: {upload.message}; the read-back to check what it stored "
            f"failed too: {result.message}"
        )

    def _download_items(
        self, mission_type: int, timeouts: Timeouts | None, progress: Progress | None
    ) -> TransferResult:
        result = self._run_restarting(
            lambda: DownloadTransfer(
                progress=progress, **self._machine_kwargs(mission_type, timeouts)
            )
        )
        self._raise_for(result)
        return result

    def download(
        self,
        mission_type: int = MissionType.MISSION,
        *,
        with_airspace: bool = True,
        progress: Progress | None = None,
        timeouts: Timeouts | None = None,
    ) -> Mission:
        """Read the vehicle's mission with its fence and rally points (or one of them).

        The flight mission comes first, then the fence and the rally points, which become
        its ``airspace`` (:func:`~mavplan.mission.airspace.airspace_from_items`). A vehicle
        that refuses the fence or rally download with ``MAV_MISSION_UNSUPPORTED`` gives an
        empty part and a warning in ``mission.extras["warnings"]``; so does one that never
        answers the fence or rally ``MISSION_REQUEST_LIST`` while its HEARTBEATs keep coming
        (an old mission-only vehicle), after the retries. After an unanswered fence request
        the rally points are not asked for (same warning): such firmware knows neither type,
        and a second round of retries would only double the wait. A silent vehicle that has
        stopped beating too is a link failure.

        The home position: ArduPilot's seq 0 (removed from ``items``); on PX4 the vehicle's
        HOME_POSITION when it sends one (requested with MAV_CMD_REQUEST_MESSAGE), otherwise
        lat/lon 0 and a NaN altitude. ``mission.extras["home_source"]`` says which:
        ``"mission seq 0"``, ``"HOME_POSITION"`` or ``"unknown"``.

        Args:
            mission_type: ``MissionType.FENCE`` or ``RALLY`` reads only those items (a
                ``Mission`` of that type, no airspace).
            with_airspace: with the flight mission, read the fence and rally points too.
            progress: called with (items received, total) for each part.
            timeouts: override the link's time-outs.

        Raises:
            MissionRejectedError: the vehicle refused (MAV_MISSION_RESULT named).
            LinkError: no answer after the retries, or a fence that does not make sense (a
                polygon cut short: the seq named).
        """
        mission = self._download_part(mission_type, progress, timeouts)
        if int(mission_type) != MissionType.MISSION or not with_airspace:
            return mission
        from mavplan.mission.airspace import airspace_from_items

        warnings: list[str] = []
        parts: dict[str, tuple[MissionItem, ...]] = {}
        fence_unanswered = False
        for name in ("fence", "rally"):
            if name == "rally" and fence_unanswered:
                # The fence list request went unanswered: firmware that predates the fence
                # mission type predates the rally type too (both came with the same MAVLink
                # mission protocol change), so asking again would only add its retries.
                warnings.append(
                    "the rally points were not asked for after the unanswered fence request "
                    "(a vehicle that keeps the mission only): the file has no rally points"
                )
                parts[name] = ()
                continue
            beats = getattr(self.connection, "heartbeats_heard", None)
            result = self._run_restarting(
                lambda kind=PART_TYPES[name]: DownloadTransfer(
                    progress=progress, **self._machine_kwargs(kind, timeouts)
                )
            )
            if result.ack_result == mavlink.MAV_MISSION_UNSUPPORTED:
                warnings.append(
                    f"the vehicle does not give out its {_WHAT_PART_HOLDS[name]} "
                    f"(MAV_MISSION_UNSUPPORTED): the file has none"
                )
                parts[name] = ()
                continue
            if self._ignored_list_request(result, beats):
                warnings.append(
                    f"the vehicle did not answer the {name} list request (MISSION_REQUEST_LIST "
                    f"of MAV_MISSION_TYPE_{name.upper()}, no answer in {result.elapsed_s:.1f} s) "
                    f"though its heartbeat went on (a vehicle that keeps the mission only?): "
                    f"the file has no {_WHAT_PART_HOLDS[name]}"
                )
                parts[name] = ()
                fence_unanswered = name == "fence"
                continue
            self._raise_for(result)
            parts[name] = tuple(result.items)
        try:
            airspace = airspace_from_items(
                parts["fence"], parts["rally"], source=self.connection.url
            )
        except InputError as exc:
            # As an impossible mission item: what the vehicle sent cannot be a fence (exit 4).
            raise LinkError(
                f"{self.connection.url}: the vehicle sent a fence or rally list that is not "
                f"one ({exc.key_path}: {exc.problem}); nothing was written"
            ) from None
        extras = {**mission.extras, "warnings": warnings}
        return replace(mission, airspace=airspace, extras=extras)

    def _ignored_list_request(self, result: TransferResult, beats_before: int | None) -> bool:
        """A download that got no MISSION_COUNT at all from a vehicle still beating."""
        if not (result.outcome is Outcome.TIMEOUT and result.total == 0 and result.done == 0):
            return False
        return self._beating_since(beats_before)

    def _ignored_count(self, result: TransferResult, beats_before: int | None) -> bool:
        """An upload whose MISSION_COUNT got no answer at all from a vehicle still beating."""
        if not (result.outcome is Outcome.TIMEOUT and result.done == 0):
            return False
        return self._beating_since(beats_before)

    def _beating_since(self, beats_before: int | None) -> bool:
        """Whether the vehicle's HEARTBEAT came since ``beats_before`` was counted (False
        when the connection does not count them: silence stays a link failure)."""
        beats_now = getattr(self.connection, "heartbeats_heard", None)
        return beats_before is not None and beats_now is not None and beats_now > beats_before

    def _download_part(
        self, mission_type: int, progress: Progress | None, timeouts: Timeouts | None
    ) -> Mission:
        result = self._download_items(mission_type, timeouts, progress)
        items = list(result.items)
        info = self.info
        is_mission = int(mission_type) == MissionType.MISSION
        dialect = self.dialect
        if dialect.home_in_mission and is_mission and items:
            seq0 = items.pop(0)
            home = HomePosition(seq0.lat_e7, seq0.lon_e7, seq0.alt_m)
            source = "mission seq 0"
        else:
            hp = self._home_position(timeouts or self.timeouts)
            if hp is not None:
                home = HomePosition(hp.latitude, hp.longitude, hp.altitude / 1000.0)
                source = "HOME_POSITION"
            else:
                home = HomePosition(0, 0, math.nan)
                source = "unknown"
        # As QGroundControl does: the speed the vehicle will fly is the mission's first
        # DO_CHANGE_SPEED, else the autopilot's default mission speed.
        speed_m_s = mission_speed_m_s(items, dialect)
        return Mission(
            items=tuple(items),
            home=home,
            autopilot=info.autopilot,
            vehicle_type=info.mav_type,
            cruise_speed_m_s=speed_m_s,
            hover_speed_m_s=speed_m_s,
            mission_type=int(mission_type),
            extras={"home_source": source},
        )

    def _home_warnings(
        self, planned: HomePosition, timeouts: Timeouts, *, refuse: bool = False
    ) -> list[str]:
        """Warn when the vehicle's home is not the home the mission was planned from.

        Waypoints are absolute latitudes/longitudes, but the vehicle takes off where it
        stands and home-relative altitudes count from its own home: a vehicle 30 m from the
        planned launch point flies an unplanned first leg, one on higher ground flies every
        relative altitude higher.

        Raises:
            MissionRejectedError: with ``refuse``, the vehicle's home is more than
                :data:`HOME_REFUSE_DISTANCE_M` from the planned home.
        """
        if not planned.known:
            return []
        hp = self._home_position(replace(timeouts, handshake_s=min(timeouts.handshake_s, 0.5)))
        if hp is None:
            return [
                "the vehicle did not report its home position: check that it stands at the "
                f"planned home {planned.lat_deg:.7f}, {planned.lon_deg:.7f}"
            ]
        actual = HomePosition(hp.latitude, hp.longitude, hp.altitude / 1000.0)
        horizontal_m, vertical_m = planned.offset_m(actual)
        if refuse and horizontal_m > HOME_REFUSE_DISTANCE_M:
            raise MissionRejectedError(
                f"the vehicle's home {actual.lat_deg:.7f}, {actual.lon_deg:.7f} is "
                f"{horizontal_m / 1000:.1f} km from the planned home {planned.lat_deg:.7f}, "
                f"{planned.lon_deg:.7f} (more than {HOME_REFUSE_DISTANCE_M:.0f} m): it would "
                "take off there and fly an unplanned leg to the first waypoint; refusing to "
                "upload (use --force to upload anyway)"
            )
        warnings = []
        if horizontal_m > HOME_HORIZONTAL_TOLERANCE_M:
            warnings.append(
                f"the vehicle's home {actual.lat_deg:.7f}, {actual.lon_deg:.7f} is "
                f"{horizontal_m:.0f} m from the planned home {planned.lat_deg:.7f}, "
                f"{planned.lon_deg:.7f}: it will take off there and fly an unplanned leg to "
                "the first waypoint"
            )
        if abs(vertical_m) > HOME_VERTICAL_TOLERANCE_M:
            warnings.append(
                f"the vehicle's home is {vertical_m:+.1f} m AMSL from the planned home: "
                "home-relative altitudes will be flown that much higher or lower"
            )
        return warnings

    def _home_position(self, timeouts: Timeouts):
        """The vehicle's HOME_POSITION, asked for (again every 0.1 s: a request or its answer
        may be lost) until ``timeouts.handshake_s``; None when it never comes."""
        if self.connection.home_position is not None:
            return self.connection.home_position
        request = mavlink.MAVLink_command_long_message(
            self.info.system_id,
            self.info.component_id,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            0,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION,
            0,
            0,
            0,
            0,
            0,
            0,
        )
        deadline = self._clock() + timeouts.handshake_s
        next_request = self._clock()
        while self._clock() < deadline and self.connection.home_position is None:
            if self._clock() >= next_request:
                self.connection.send(request)
                next_request = self._clock() + _HOME_REQUEST_INTERVAL_S
            wait = min(_POLL_S, next_request - self._clock(), deadline - self._clock())
            self.connection.recv(max(0.0, wait))
        return self.connection.home_position

    # -- parameters ------------------------------------------------------------------------
    def read_parameter(self, name: str, *, timeouts: Timeouts | None = None) -> tuple[float, int]:
        """A parameter's value and ``MAV_PARAM_TYPE`` (PARAM_REQUEST_READ, re-sent after the
        RTO until ``(retries + 1)`` handshake time-outs passed), decoded in the autopilot's
        encoding (PX4 bytewise, ArduPilot C cast).

        Raises:
            LinkError: no PARAM_VALUE for it (the parameter named).
        """
        request = mavlink.MAVLink_param_request_read_message(
            self.info.system_id, self.info.component_id, name.encode("ascii"), -1
        )
        answer = self._param_exchange(request, name, lambda value: True, timeouts)
        if answer is None:
            raise LinkError(
                f"{self.connection.url}: no PARAM_VALUE for {name} after "
                f"{(timeouts or self.timeouts).retries + 1} requests"
            )
        return answer

    def set_parameter(
        self,
        name: str,
        value: float,
        *,
        param_type: int | None = None,
        timeouts: Timeouts | None = None,
    ) -> float:
        """Set a parameter (PARAM_SET) and check the value the vehicle echoes (PARAM_VALUE).

        The PARAM_SET is re-sent until the echo shows ``value`` (a lost message, or a late
        answer to an earlier request carrying the old value) or the patience runs out.

        Args:
            param_type: its ``MAV_PARAM_TYPE`` (read from the vehicle when None).

        Returns:
            The value the vehicle now holds.

        Raises:
            LinkError: no PARAM_VALUE came back (the parameter named).
            MissionRejectedError: the vehicle echoes another value (both named).
        """
        if param_type is None:
            _, param_type = self.read_parameter(name, timeouts=timeouts)
        message = mavlink.MAVLink_param_set_message(
            self.info.system_id,
            self.info.component_id,
            name.encode("ascii"),
            self.dialect.encode_param(value, param_type),
            param_type,
        )
        answer = self._param_exchange(message, name, lambda got: got == value, timeouts)
        if answer is None:
            raise LinkError(
                f"{self.connection.url}: set {name} to {value:g}, but no PARAM_VALUE came back"
            )
        if answer[0] != value:
            raise MissionRejectedError(
                f"set {name} to {value:g}, but the vehicle answers {name} = {answer[0]:g}"
            )
        return answer[0]

    def _param_exchange(self, message, name: str, good, timeouts: Timeouts | None):
        """Send ``message`` until a PARAM_VALUE for ``name`` passes ``good(value)``.

        Returns:
            (value, type) of the good answer, else of the last answer, else None.
        """
        timeouts = timeouts or self.timeouts
        deadline = self._clock() + (timeouts.retries + 1) * timeouts.handshake_s
        last = None
        next_send = self._clock()
        sent_at = None
        while self._clock() < deadline:
            now = self._clock()
            if now >= next_send:
                self.connection.send(message)
                sent_at = now if sent_at is None else math.inf  # Karn: a re-send gives no sample
                next_send = now + self.rtt.rto_s(timeouts.handshake_s)
            msg = self.connection.recv(min(_POLL_S, max(0.0, next_send - self._clock())))
            if (
                msg is None
                or msg.get_type() != "PARAM_VALUE"
                or msg.get_srcSystem() != self.info.system_id
                or str(msg.param_id).split("\0", 1)[0] != name
            ):
                continue
            value = self.dialect.decode_param(msg.param_value, msg.param_type)
            last = (value, int(msg.param_type))
            if good(value):
                if sent_at is not None and math.isfinite(sent_at):
                    self.rtt.observe(self._clock() - sent_at)
                return last
        return last

    def fence_check(self, *, enable: bool = False, timeouts: Timeouts | None = None) -> FenceCheck:
        """Whether the vehicle will act on an uploaded fence, from its parameters
        (the dialect's ``fence_parameters``); with ``enable``, set them so that it does.

        Raises:
            LinkError: with ``enable``, a parameter that does not answer (named).
            MissionRejectedError: with ``enable``, a parameter that does not take its value.
        """
        values: dict[str, float] = {}
        types: dict[str, int] = {}
        unread: list[str] = []
        for spec in self.dialect.fence_parameters:
            try:
                values[spec.name], types[spec.name] = self.read_parameter(
                    spec.name, timeouts=timeouts
                )
            except LinkError:
                if enable:
                    raise
                unread.append(spec.name)
        changed: dict[str, tuple[float, float]] = {}
        if enable:
            for name, value in self.dialect.fence_enable_values(values).items():
                old = values[name]
                values[name] = self.set_parameter(
                    name, value, param_type=types[name], timeouts=timeouts
                )
                changed[name] = (old, values[name])
        return FenceCheck(
            parameters=values,
            problems=tuple(self.dialect.fence_problems(values)),
            changed=changed,
            unread=tuple(unread),
        )

    def clear(
        self, mission_type: int = MissionType.MISSION, *, timeouts: Timeouts | None = None
    ) -> None:
        """Delete the vehicle's items of ``mission_type`` (MISSION_CLEAR_ALL).

        Raises:
            MissionRejectedError: refused (e.g. ArduPilot flying AUTO), result named.
            LinkError: no answer after the retries.
        """
        self._raise_for(self._run(ClearTransfer(**self._machine_kwargs(mission_type, timeouts))))

    def set_current(self, seq: int, *, timeouts: Timeouts | None = None) -> None:
        """Make link item ``seq`` current (ArduPilot: seq 1 is the first item after home).

        Raises:
            LinkError: the vehicle never reported ``seq`` as current.
        """
        machine = SetCurrentTransfer(seq, **self._machine_kwargs(MissionType.MISSION, timeouts))
        self._raise_for(self._run(machine))


def _holds_words(holds: VehicleHolds, what: str) -> str:
    """What a part holds after its transfer ended, in words."""
    if holds is VehicleHolds.NEW:
        return f"the new {what}"
    if holds is VehicleHolds.OLD:
        return f"its previous {what}, unchanged"
    if holds is VehicleHolds.PARTIAL:
        return f"a mix of its previous {what} and part of the new ones"
    if holds is VehicleHolds.EMPTY:
        return f"no {what}"
    return "unknown (check with mavplan download)"


def airspace_counts(airspace) -> tuple[int, int]:
    """(fence items, rally points) an airspace makes on the link (a polygon is one item per
    vertex, a circle and the return point one each)."""
    fence = sum(len(p.vertices_lat_lon_deg) for p in airspace.polygons) + len(airspace.circles)
    fence += airspace.breach_return is not None
    return fence, len(airspace.rally_points)


def _airspace_dialect(dialect: Dialect) -> str:
    """The airspace rules to make fence and rally items with: ArduPilot's, else PX4's (a
    generic vehicle gets the items as QGroundControl and MAVSDK send them)."""
    return "ardupilot" if dialect.name == "ardupilot" else "px4"


def _holds_description(
    held: Sequence[MissionItem], sent: Sequence[MissionItem], autopilot: int | Dialect
) -> str:
    """What ``held`` is, against ``sent``: "3 items (the first 3 of the 13 sent)"."""
    n = len(held)
    words = f"{n} item{'s' if n != 1 else ''}"
    if n <= len(sent) and not compare_items(list(sent[:n]), list(held), autopilot):
        return (
            f"{words} (all sent)"
            if n == len(sent)
            else (f"{words} (the first {n} of the {len(sent)} sent)")
        )
    return f"{words} (not the {len(sent)} sent)"


def _differences_message(diffs: list[ItemDifference], count: int) -> str:
    shown = "; ".join(str(d) for d in diffs[:_MAX_LISTED_DIFFERENCES])
    more = len(diffs) - _MAX_LISTED_DIFFERENCES
    tail = f"; and {more} more" if more > 0 else ""
    seqs = sorted({d.seq for d in diffs if d.seq >= 0})
    return (
        f"the vehicle accepted the upload but reads back {len(seqs)} of {count} items "
        f"differently (seq {', '.join(map(str, seqs[:20]))}): {shown}{tail}"
    )


def connect(
    url: str,
    *,
    baud: int = 57600,
    source_system: int = 255,
    source_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
    signing_key: SigningKey | None = None,
    heartbeat_timeout_s: float = 10.0,
) -> VehicleLink:
    """Connect to the vehicle at ``url`` and wait for its autopilot's HEARTBEAT.

    Args:
        url: pymavlink connection string or serial device path.
        baud: serial speed (ignored for UDP/TCP).
        source_system, source_component: our MAVLink address (255 / MAV_COMP_ID_MISSIONPLANNER).
        signing_key: MAVLink 2 signing key (see :mod:`mavplan.link.signing`), or None.
        heartbeat_timeout_s: how long to wait for the vehicle, seconds.

    Returns:
        A :class:`VehicleLink` (use it as a context manager).

    Raises:
        ConnectionUrlError: a malformed URL (an :class:`~mavplan.errors.InputError`).
        ValueError: a heartbeat time-out that is not a positive finite number of seconds.
        LinkError: the port cannot be opened, or no autopilot HEARTBEAT in time.
    """
    if not (math.isfinite(heartbeat_timeout_s) and heartbeat_timeout_s > 0):
        raise ValueError(
            f"the heartbeat time-out must be a positive number of seconds, not {heartbeat_timeout_s}"
        )
    conn = open_connection(
        url,
        baud=baud,
        source_system=source_system,
        source_component=source_component,
        signing_key=signing_key,
    )
    try:
        conn.wait_for_vehicle(heartbeat_timeout_s)
    except BaseException:
        conn.close()
        raise
    return VehicleLink(conn)


def substitute_missing_home(mission: Mission) -> tuple[Mission, str | None]:
    """The downloaded mission with a home a file can hold, and a warning when one was made up.

    A vehicle that neither keeps home in its mission (ArduPilot's seq 0) nor answers with
    HOME_POSITION (e.g. MAVSDK's mission server, some companion autopilots) leaves the home
    unknown (NaN altitude), which neither file format can carry. The file then gets the first
    positioned item's latitude/longitude at 0 m AMSL: relative altitudes do not depend on it,
    and ArduPilot replaces seq 0 with its own home on upload.
    """
    if math.isfinite(mission.home.alt_amsl_m):
        return mission, None
    first = next((item for item in mission.items if item.is_global), None)
    lat_e7, lon_e7 = (first.lat_e7, first.lon_e7) if first is not None else (0, 0)
    where = "the first waypoint's position" if first is not None else "latitude 0, longitude 0"
    warning = (
        f"the vehicle did not report its home position: the file's home is {where} at 0 m AMSL"
    )
    extras = {**mission.extras, "home_source": "substituted (vehicle sent none)"}
    return replace(mission, home=HomePosition(lat_e7, lon_e7, 0.0), extras=extras), warning


def cancelled_upload_message(autopilot: int | str | Dialect) -> str:
    """What the vehicle holds after an upload cancelled before it ended, in words."""
    dialect = dialect_for(autopilot)
    if dialect.name == "generic":
        return "PX4 keeps its previous mission and ArduPilot may hold part of the new one"
    return dialect.after_cancelled_upload()


def upload_mission(
    url: str, mission: Mission, *, connect_kwargs: dict | None = None, **kwargs
) -> UploadReport:
    """Connect to ``url``, upload ``mission`` (see :meth:`VehicleLink.upload`), disconnect."""
    with connect(url, **(connect_kwargs or {})) as link:
        return link.upload(mission, **kwargs)


def download_mission(url: str, *, connect_kwargs: dict | None = None, **kwargs) -> Mission:
    """Connect to ``url``, download its mission (see :meth:`VehicleLink.download`), disconnect."""
    with connect(url, **(connect_kwargs or {})) as link:
        return link.download(**kwargs)


__all__ = [
    "HOME_REFUSE_DISTANCE_M",
    "PARTS",
    "FenceCheck",
    "PartReport",
    "UploadReport",
    "VehicleLink",
    "cancelled_upload_message",
    "connect",
    "download_mission",
    "mission_speed_m_s",
    "substitute_missing_home",
    "upload_mission",
]
