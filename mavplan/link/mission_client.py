"""The mission-transfer part of :class:`~mavplan.link.client.VehicleLink`: upload (with its
checks and read-back), download, clear and set-current, for the mission, fence and rally."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect
from mavplan.errors import InputError, LinkError, MissionRejectedError
from mavplan.link.commands import ClearTransfer, SetCurrentTransfer
from mavplan.link.download import DownloadTransfer
from mavplan.link.machine import Outcome, TransferResult, VehicleHolds
from mavplan.link.preflight import PreflightChecks
from mavplan.link.reports import (
    _WHAT_PART_HOLDS,
    PART_OF_TYPE,
    PART_TYPES,
    PARTS,
    FenceCheck,
    PartReport,
    UploadReport,
)
from mavplan.link.session import _DRAIN_QUIET_S, log
from mavplan.link.timing import Progress, Timeouts
from mavplan.link.upload import UploadTransfer
from mavplan.link.wire import MissionType, item_to_message, validate_items
from mavplan.mission.compare import ItemDifference, compare_items
from mavplan.mission.items import HomePosition, Mission, MissionItem, mission_speed_m_s

_MAX_LISTED_DIFFERENCES = 10
#: Read-backs after a lost final ACK that ArduPilot may refuse (still receiving) before we stop.
_READ_BACK_TRIES = 3


class _PartFailed(Exception):
    """Internal: a part's upload failed; carries what the vehicle holds in that part."""

    def __init__(self, error: LinkError | MissionRejectedError, holds: str):
        super().__init__(str(error))
        self.error = error
        self.holds = holds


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


class MissionClient(PreflightChecks):
    """Mission, fence and rally transfers: upload, download, clear, set-current."""

    if TYPE_CHECKING:  # the parameter part (ParamClient), which VehicleLink also is

        def fence_check(
            self, *, enable: bool = False, timeouts: Timeouts | None = None
        ) -> FenceCheck: ...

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

            notes.extend(capacity_warnings(mission.airspace, self.dialect))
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
                raise failed.error.reworded(
                    self._failure_message(name, failed, reports, names, left_alone),
                    part=name,
                    holds=failed.holds,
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
            fence, rally = airspace_items(mission.airspace, self.dialect)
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
                    raise MissionRejectedError(
                        _differences_message(diffs, len(items)), check="readback_differs"
                    )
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
