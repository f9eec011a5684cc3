"""The asyncio API (``mavplan.aio``) over a real UDP socket to the built-in vehicle: the event
loop keeps running other tasks while an upload waits on the link, several uploads run
concurrently, and what lands on each vehicle is what the blocking API would have put there."""

from __future__ import annotations

import asyncio
from pathlib import Path

from mavplan import aio
from mavplan.mission.files import read_mission_file
from mavplan.sim.embedded import start_sim_for

FIXTURE = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "missions"


def test_the_event_loop_keeps_ticking_during_an_upload():
    mission = read_mission_file(FIXTURE / "px4_quad_land.plan")
    vehicle, url = start_sim_for(mission)
    ticks = 0

    async def ticker(stop: asyncio.Event) -> None:
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            await asyncio.sleep(0)  # yield to the loop; counts how often it got control

    async def main():
        stop = asyncio.Event()
        task = asyncio.create_task(ticker(stop))
        async with await aio.connect(url) as link:
            report = await link.upload(mission)
            back = await link.download()
        stop.set()
        await task
        return report, back

    try:
        report, back = asyncio.run(main())
    finally:
        vehicle.stop()
    assert report.main.verified
    assert [i.command for i in back.items] == [i.command for i in mission.items]
    assert report.main.items == len(mission.link_items())
    # A blocking connect + upload would have held the loop: the ticker would have run once
    # before and once after. It ran throughout.
    assert ticks > 10


def test_uploads_to_several_vehicles_run_concurrently_and_each_lands_whole():
    mission = read_mission_file(FIXTURE / "ardupilot_hexa_rtl.plan")
    started = [start_sim_for(mission) for _ in range(3)]

    async def main():
        return await asyncio.gather(*(aio.upload_mission(url, mission) for _, url in started))

    try:
        reports = asyncio.run(main())
    finally:
        for vehicle, _ in started:
            vehicle.stop()
    assert all(r.main.verified for r in reports)
    assert all(r.main.items == len(mission.link_items()) for r in reports)
