"""Every shipped scene plans through the CLI, and its files pass the independent checks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mavplan.cli import main
from tests.independent_check import check_files

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
SCENES = sorted(MISSIONS.glob("*.yaml"))


def plan_json(capsys, scenario: Path, outdir: Path, *extra: str) -> tuple[int, dict]:
    status = main(["plan", str(scenario), "-o", str(outdir), "--json", *extra])
    out = capsys.readouterr().out
    return status, json.loads(out)


def test_missions_folder_ships_the_paper_scenes_and_realistic_ones():
    names = {p.stem for p in SCENES}
    assert {"paper-case-1", "paper-case-2", "paper-case-3"} <= names
    assert len(names - {"paper-case-1", "paper-case-2", "paper-case-3"}) >= 3


@pytest.mark.parametrize("scenario", SCENES, ids=[p.stem for p in SCENES])
def test_shipped_scene_plans_and_its_files_pass_the_independent_checks(scenario, tmp_path, capsys):
    status, summary = plan_json(capsys, scenario, tmp_path)
    assert status == 0, summary
    assert summary["status"] == "ok"
    plan_file = tmp_path / f"{scenario.stem}.plan"
    waypoints_file = tmp_path / f"{scenario.stem}.waypoints"
    assert sorted(summary["files"]) == sorted([str(plan_file), str(waypoints_file)])
    report = check_files(scenario, plan_file, waypoints_file)
    assert report.problems == []
    # The clearance the CLI reports is what an independent measurement finds (to the sampling bound).
    if "terrain:" not in scenario.read_text():
        assert summary["min_clearance_m"] >= report.min_clearance_lower_bound_m - 1e-3
    else:  # it counts the ground too, which the independent check measures vertically
        assert summary["min_clearance_m"] <= report.min_clearance_lower_bound_m + 1e-3
        assert summary["height_above_ground_m"]["lowest"] >= summary["min_clearance_m"] - 1e-3
    for stage in ("rrt", "astar", "bezier"):
        assert {"waypoints", "length_m", "time_s"} <= set(summary["stages"][stage])


@pytest.mark.parametrize("scenario", SCENES[:1], ids=[p.stem for p in SCENES[:1]])
def test_same_seed_gives_the_same_files_byte_for_byte(scenario, tmp_path, capsys):
    plan_json(capsys, scenario, tmp_path / "a", "--seed", "7")
    plan_json(capsys, scenario, tmp_path / "b", "--seed", "7")
    for suffix in (".plan", ".waypoints"):
        a = (tmp_path / "a" / f"{scenario.stem}{suffix}").read_bytes()
        b = (tmp_path / "b" / f"{scenario.stem}{suffix}").read_bytes()
        assert a == b


def _rewrite_json(path: Path, edit) -> None:
    document = json.loads(path.read_text())
    edit(document)
    path.write_text(json.dumps(document, indent=4))


def test_the_independent_check_catches_a_home_at_the_origin_and_a_sloping_landing(tmp_path, capsys):
    """The checks above can fail: files edited as the first version wrote them are refused."""
    gap = MISSIONS / "narrow-gap.yaml"  # its start is 60 m south of the origin
    assert plan_json(capsys, gap, tmp_path)[0] == 0
    plan_file, waypoints_file = tmp_path / "narrow-gap.plan", tmp_path / "narrow-gap.waypoints"
    assert check_files(gap, plan_file, waypoints_file).problems == []

    def home_at_origin(doc):
        doc["mission"]["plannedHomePosition"] = [52.0116, 4.3571, 2.0]

    _rewrite_json(plan_file, home_at_origin)
    problems = check_files(gap, plan_file, waypoints_file).problems
    assert any(
        p.startswith(".plan plannedHomePosition") and "is not the start" in p for p in problems
    )

    block = MISSIONS / "urban-block.yaml"
    assert plan_json(capsys, block, tmp_path)[0] == 0
    plan_file, waypoints_file = tmp_path / "urban-block.plan", tmp_path / "urban-block.waypoints"

    def land_a_metre_off(doc):
        doc["mission"]["items"][-1]["params"][4] += 1e-5  # NAV_LAND 1.1 m north

    _rewrite_json(plan_file, land_a_metre_off)
    problems = check_files(block, plan_file, waypoints_file).problems
    assert any("is not straight below the last waypoint" in p for p in problems)
