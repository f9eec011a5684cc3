"""QGroundControl plans with ComplexItems: a survey or a corridor scan is read as the simple
items QGroundControl generated and stored inside it (what it would upload), in order with the
plan's other items; a complex item that stores only its parameters is refused by name. MAVSDK's
importer, an independent reader, finds the same items."""

from __future__ import annotations

import json

import pytest

from mavplan.cli import main
from mavplan.errors import MissionFileError
from mavplan.mission.plan_file import format_plan, parse_plan
from tests.test_mission_interop import (  # noqa: F401  (fixtures)
    assert_mavsdk_item_is,
    importer,
    mavsdk_log,
    mission_for,
)


def survey_plan(kind: str = "survey") -> tuple[str, list]:
    """A plan whose items after the takeoff are wrapped in a ComplexItem as QGroundControl
    saves a survey (and the items it stands for, for the comparison)."""
    mission = mission_for("px4", "land")
    document = json.loads(format_plan(mission))
    items = document["mission"]["items"]
    inner = items[1:-1]
    complex_item = {
        "type": "ComplexItem",
        "complexItemType": kind,
        "version": 5,
        "angle": 0,
        "polygon": [[47.39, 8.54], [47.39, 8.55], [47.40, 8.55]],
        "TransectStyleComplexItem": {"version": 2, "CameraShots": 0, "Items": inner},
    }
    document["mission"]["items"] = [items[0], complex_item, items[-1]]
    return json.dumps(document, indent=4), list(mission.items)


@pytest.mark.parametrize("kind", ["survey", "CorridorScan"])
def test_a_survey_is_read_as_the_items_stored_inside_it(kind):
    text, expected = survey_plan(kind)
    assert list(parse_plan(text, "survey.plan").items) == expected


def test_mavsdk_imports_the_same_items_from_a_survey(importer, tmp_path):  # noqa: F811
    text, _ = survey_plan()
    path = tmp_path / "survey.plan"
    path.write_text(text)
    _, mission_raw = importer
    imported = list(mission_raw.import_qgroundcontrol_mission(str(path)).mission_items)
    ours = list(parse_plan(text, str(path)).items)
    # For an ArduPilot vehicle MAVSDK puts a home item first; the flight items follow.
    assert len(imported) in (len(ours), len(ours) + 1)
    for k, (item, want) in enumerate(zip(imported[-len(ours):], ours, strict=True)):
        assert_mavsdk_item_is(item, want, f"item {k}")


def test_a_structure_scan_is_refused_saying_what_it_holds():
    text, _ = survey_plan("StructureScan")
    with pytest.raises(MissionFileError) as refused:
        parse_plan(text, "scan.plan")
    assert refused.value.key_path == "mission.items[1].complexItemType"
    assert 'a "StructureScan" ComplexItem stores only its parameters' in refused.value.problem


def test_show_draws_a_plan_with_a_survey(tmp_path, capsys):
    text, _ = survey_plan()
    path = tmp_path / "survey.plan"
    path.write_text(text)
    assert main(["show", str(path), "-o", str(tmp_path / "survey.geojson")]) == 0
    drawn = json.loads((tmp_path / "survey.geojson").read_text())
    assert drawn["type"] == "FeatureCollection"
