"""MAVSDK's importer reads the shipped no-fly scene's .plan into our fence and rally items.

``MissionRaw.import_qgroundcontrol_mission`` returns the mission, the geofence and the rally
items a ground station would upload; for the .plan ``mavplan plan`` writes for
``missions/hospital-nofly.yaml`` they must be :func:`airspace_items` item for item.
"""

from __future__ import annotations

from mavplan.cli import main
from mavplan.mission.airspace import airspace_items
from mavplan.mission.files import read_mission_file
from tests.test_airspace import (  # the fixture (both dialects) and the comparison
    assert_imported_items_are,
    mavsdk_importer,  # noqa: F401
)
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
    assert fence and rally
    assert_imported_items_are(imported, fence, rally)
