"""MAVSDK's importer reads the shipped no-fly scene's .plan into our fence and rally items.

``MissionRaw.import_qgroundcontrol_mission`` returns the mission, the geofence and the rally
items a ground station would upload; for the .plan ``mavplan plan`` writes for
``missions/hospital-nofly.yaml`` they must be :func:`airspace_items` item for item.
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.cli import main
from mavplan.mission.airspace import airspace_items
from mavplan.mission.files import read_mission_file
from tests.test_airspace import mavsdk_importer  # noqa: F401 - the fixture (both dialects)
from tests.test_nofly import HOSPITAL


def test_mavsdk_reads_the_shipped_scenes_fence_and_rally_points_item_for_item(
    mavsdk_importer,  # noqa: F811
    tmp_path,
    capsys,
):
    dialect, mission_raw = mavsdk_importer
    assert main(["plan", str(HOSPITAL), "-o", str(tmp_path), "--formats", "plan"]) == 0
    capsys.readouterr()
    plan = tmp_path / "hospital-nofly.plan"
    airspace = read_mission_file(plan).airspace
    assert (len(airspace.polygons), len(airspace.circles), len(airspace.rally_points)) == (2, 1, 2)
    imported = mission_raw.import_qgroundcontrol_mission(str(plan))
    fence, rally = airspace_items(airspace, dialect)
    for got_list, want_list, mission_type in (
        (imported.geofence_items, fence, mavlink.MAV_MISSION_TYPE_FENCE),
        (imported.rally_items, rally, mavlink.MAV_MISSION_TYPE_RALLY),
    ):
        assert len(got_list) == len(want_list) > 0
        for seq, (got, want) in enumerate(zip(got_list, want_list, strict=True)):
            where = f"{mission_type}/{seq}"
            assert (got.seq, got.mission_type, got.command, got.frame) == (
                seq,
                mission_type,
                want.command,
                want.frame,
            ), where
            assert (got.x, got.y) == (want.lat_e7, want.lon_e7), where
            params = (got.param1, got.param2, got.param3, got.param4)
            assert params == tuple(float(np.float32(p)) for p in want.params), where
            assert got.z == pytest.approx(float(np.float32(want.alt_m))), where
