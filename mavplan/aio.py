"""asyncio twins of the blocking API, for services that run an event loop (as MAVSDK-Python).

The blocking functions (:func:`mavplan.link.client.connect`, ``upload``, ``download``,
:func:`mavplan.pipeline.plan_mission`) wait on sockets and compute for up to seconds; called
from a coroutine they would freeze its event loop for as long. The twins here run the very
same code (the same pure transfer state machines of :mod:`mavplan.link.machine`, the same
planner) in a worker thread with :func:`asyncio.to_thread`, so the loop keeps serving other
tasks meanwhile, and several vehicles can be uploaded to concurrently::

    import asyncio
    from mavplan import aio, read_mission_file

    async def main():
        mission = read_mission_file("out/paper-case-1.plan")
        async with await aio.connect("udpin:0.0.0.0:14550") as link:
            report = await link.upload(mission)
            back = await link.download()

    asyncio.run(main())

One :class:`AsyncVehicleLink` runs one operation at a time (a second waits for the first:
the mission protocol has one transfer per link at a time). Cancelling a coroutine stops the
wait, not the transfer under way in its thread, which runs to its end (a MAVLink transfer cut
in the middle would leave the vehicle holding a partial mission); the link is closed after it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from mavplan.link.client import VehicleLink
    from mavplan.link.reports import UploadReport
    from mavplan.mission.items import Mission
    from mavplan.pipeline import PlannedMission
    from mavplan.scenario import Scenario

__all__ = ["AsyncVehicleLink", "connect", "download_mission", "plan_mission", "upload_mission"]

T = TypeVar("T")


class AsyncVehicleLink:
    """A connected vehicle (:class:`~mavplan.link.client.VehicleLink`) for coroutines.

    Use it as ``async with``; each method takes the blocking method's arguments.
    """

    def __init__(self, link: VehicleLink):
        self.link = link
        self._lock = asyncio.Lock()

    async def _call(self, function: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        async with self._lock:
            return await asyncio.to_thread(function, *args, **kwargs)

    async def upload(self, mission: Mission, **kwargs: Any) -> UploadReport:
        """:meth:`VehicleLink.upload <mavplan.link.client.VehicleLink.upload>`, awaited."""
        return await self._call(self.link.upload, mission, **kwargs)

    async def download(self, **kwargs: Any) -> Mission:
        """:meth:`VehicleLink.download <mavplan.link.client.VehicleLink.download>`, awaited."""
        return await self._call(self.link.download, **kwargs)

    async def close(self) -> None:
        """Close the link (after the operation under way, if any)."""
        await self._call(self.link.close)

    async def __aenter__(self) -> AsyncVehicleLink:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


async def connect(url: str, **kwargs: Any) -> AsyncVehicleLink:
    """:func:`mavplan.link.client.connect`, awaited: waits for the vehicle's HEARTBEAT in a
    worker thread. Takes the same keyword arguments and raises the same errors."""
    from mavplan.link.client import connect as blocking_connect

    return AsyncVehicleLink(await asyncio.to_thread(blocking_connect, url, **kwargs))


async def upload_mission(url: str, mission: Mission, **kwargs: Any) -> UploadReport:
    """:func:`mavplan.link.client.upload_mission`, awaited (arguments checked before it
    connects, as there)."""
    from mavplan.link.client import upload_mission as blocking

    return await asyncio.to_thread(blocking, url, mission, **kwargs)


async def download_mission(url: str, **kwargs: Any) -> Mission:
    """:func:`mavplan.link.client.download_mission`, awaited."""
    from mavplan.link.client import download_mission as blocking

    return await asyncio.to_thread(blocking, url, **kwargs)


async def plan_mission(scenario: Scenario, **kwargs: Any) -> PlannedMission:
    """:func:`mavplan.pipeline.plan_mission`, awaited (the planner runs in a worker thread;
    it is thread-safe and, for the same scenario and seed, gives the same mission)."""
    from mavplan.pipeline import plan_mission as blocking

    return await asyncio.to_thread(blocking, scenario, **kwargs)
