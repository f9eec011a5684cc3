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
    assert summary["min_clearance_m"] >= report.min_clearance_lower_bound_m - 1e-3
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
