"""planner.quality: fast is the single search it always was; balanced and best run more
independent searches and keep the shortest refined path, deterministically, within the
timeout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli import build_parser, main
from mavplan.errors import ScenarioError
from mavplan.geometry import Bounds, Box, World
from mavplan.pipeline import bearing_deg, default_step_m, plan_path, planning_world, route_legs
from mavplan.planning import PLANNERS, Deadline, PlanningTimeout
from mavplan.planning.anytime import (
    DEFAULT_QUALITY,
    EXTRA_ITERATION_FACTOR,
    MIN_EXTRA_ITERATIONS,
    NEAR_STRAIGHT_FRACTION,
    QUALITIES,
    SEARCHES,
    best_of_searches,
    extra_step_factor,
)
from mavplan.scenario import load_scenario, parse_scenario

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
CUBE = Bounds((0.0, 0.0, 0.0), (1000.0, 1000.0, 1000.0))
WALL = Box((400.0, 0.0, 0.0), (600.0, 900.0, 1000.0))  # a gap at y > 900
START, GOAL = np.array([100.0, 100.0, 500.0]), np.array([900.0, 100.0, 500.0])


def _with_quality(name: str, quality) -> str:
    """The text of ``missions/<name>.yaml`` with ``planner.quality: <quality>``."""
    text = (MISSIONS / f"{name}.yaml").read_text()
    assert "planner: {" in text
    return text.replace("planner: {", f"planner: {{quality: {quality}, ", 1)


def _extra(k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(7, spawn_key=(0, k)))


def _search(**overrides):
    limits = dict(
        step_m=100.0,
        max_iterations=5000,
        start_heading_deg=90.0,
        goal_heading_deg=None,
        deadline=Deadline(None),
    )
    return limits | overrides


@pytest.mark.parametrize("name", ["paper-case-1", "urban-block", "narrow-gap"])
@pytest.mark.parametrize("seed", [1, 2])
def test_fast_plans_exactly_the_single_search_of_the_paper(name, seed):
    scenario = load_scenario(MISSIONS / f"{name}.yaml")
    plan = plan_path(scenario, seed=seed, quality="fast")
    leg = route_legs(scenario)[0]
    start_heading = scenario.start.heading_deg
    single = PLANNERS[scenario.planner.algorithm].run(
        planning_world(scenario),
        leg.start_m,
        leg.end_m,
        np.random.default_rng(seed),
        step_m=default_step_m(scenario),
        max_iterations=scenario.planner.max_iterations,
        start_heading_deg=bearing_deg(leg.start_m, leg.end_m)
        if start_heading is None
        else start_heading,
        goal_heading_deg=leg.end_heading_deg,
        deadline=Deadline(None),
    )
    assert np.array_equal(plan.rrt_path_m, single.search_path)
    assert np.array_equal(plan.astar_path_m, single.stage_paths["astar"])
    assert plan.stages["rrt"].details["searches"] == 1
    assert plan.stages["shortcut"].length_m == pytest.approx(
        float(np.linalg.norm(np.diff(single.path, axis=0), axis=1).sum()), abs=0
    )


def test_a_scenario_without_quality_plans_at_the_default_level():
    scenario = load_scenario(MISSIONS / "paper-case-3.yaml")
    assert scenario.planner.quality == DEFAULT_QUALITY
    default = plan_path(scenario, seed=3)
    given = plan_path(scenario, seed=3, quality=DEFAULT_QUALITY)
    assert np.array_equal(default.legs_m, given.legs_m)


@pytest.mark.parametrize("quality", ["balanced", "best"])
@pytest.mark.parametrize("name", ["paper-case-3", "urban-block", "rooftop-relay"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_more_searches_are_never_longer_than_fast_and_the_first_is_fast(quality, name, seed):
    scenario = load_scenario(MISSIONS / f"{name}.yaml")
    fast = plan_path(scenario, seed=seed, quality="fast")
    best = plan_path(scenario, seed=seed, quality=quality)
    assert best.stages["shortcut"].length_m <= fast.stages["shortcut"].length_m + 1e-9
    # Leg by leg (a route with stops: every leg's first search is still the fast one).
    fast_legs = fast.leg_plans or (fast,)
    best_legs = best.leg_plans or (best,)
    for f, b in zip(fast_legs, best_legs, strict=True):
        details = b.stages["rrt"].details
        lengths = details["search_lengths_m"]
        assert lengths[0] == round(f.stages["shortcut"].length_m, 3)
        assert 1 <= details["searches"] == len(lengths) <= SEARCHES[quality]
        assert details["searches"] + details["searches_skipped"] == SEARCHES[quality]
        kept = details["chosen_search"][0]
        assert lengths[kept - 1] == min(x for x in lengths if x is not None)
        assert lengths[kept - 1] == round(b.stages["shortcut"].length_m, 3)


@pytest.mark.parametrize("quality", QUALITIES)
def test_same_seed_same_path_bit_for_bit_at_every_level(quality):
    scenario = load_scenario(MISSIONS / "rooftop-relay.yaml")
    first = plan_path(scenario, seed=4, quality=quality)
    again = plan_path(scenario, seed=4, quality=quality)
    assert np.array_equal(first.legs_m, again.legs_m)
    assert np.array_equal(first.rrt_path_m, again.rrt_path_m)
    assert first.stages["rrt"].details == again.stages["rrt"].details


def test_more_searches_find_a_shorter_way_round_the_blocks():
    # paper-case-3, seed 1: the first search goes round the far side (measured: 7717 m
    # refined, one of the six searches 7355 m).
    scenario = load_scenario(MISSIONS / "paper-case-3.yaml")
    fast = plan_path(scenario, seed=1, quality="fast")
    best = plan_path(scenario, seed=1, quality="best")
    assert best.stages["legs"].length_m < 0.97 * fast.stages["legs"].length_m


def test_searches_stop_once_a_path_is_near_the_straight_line():
    world = World(CUBE, [Box((400.0, 600.0, 0.0), (600.0, 700.0, 1000.0))], 10.0)
    choice = best_of_searches(
        PLANNERS["multi-rrt"].run,
        world,
        START,
        GOAL,
        np.random.default_rng(1),
        _extra,
        searches=SEARCHES["best"],
        **_search(),
    )
    assert len(choice.lengths_m) == 1 and choice.skipped == SEARCHES["best"] - 1
    assert choice.lengths_m[0] <= (1 + NEAR_STRAIGHT_FRACTION) * np.linalg.norm(GOAL - START)


def test_stage_times_add_up_over_every_search():
    world = World(CUBE, [WALL], 10.0)
    choice = best_of_searches(
        PLANNERS["multi-rrt"].run,
        world,
        START,
        GOAL,
        np.random.default_rng(1),
        _extra,
        searches=3,
        **_search(),
    )
    assert len(choice.lengths_m) == 3 and choice.skipped == 0
    first = PLANNERS["multi-rrt"].run(world, START, GOAL, np.random.default_rng(1), **_search())
    cap = min(5000, max(MIN_EXTRA_ITERATIONS, EXTRA_ITERATION_FACTOR * first.iterations))
    alone = [first] + [
        PLANNERS["multi-rrt"].run(
            world,
            START,
            GOAL,
            _extra(k),
            **_search(step_m=100.0 * extra_step_factor(k), max_iterations=cap),
        )
        for k in (1, 2)
    ]
    # The same searches as run one by one (their own streams and steps), the shortest kept.
    lengths = [float(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum()) for r in alone]
    assert choice.lengths_m == tuple(lengths)
    assert np.array_equal(choice.result.path, alone[int(np.argmin(lengths))].path)
    assert set(choice.result.stage_times_s) == {"rrt", "astar", "shortcut"}


def test_later_searches_take_longer_steps_and_a_bounded_number_of_iterations():
    # A longer step costs less per search (a smaller tree, fewer turning points for the A*);
    # the cap keeps a step too long for a narrow way through from sampling until
    # max_iterations. The first search is the fast one: its own step and limit.
    world = World(CUBE, [WALL], 10.0)
    calls = []

    def recording(*args, **kwargs):
        result = PLANNERS["multi-rrt"].run(*args, **kwargs)
        calls.append((kwargs["step_m"], kwargs["max_iterations"], result.iterations))
        return result

    choice = best_of_searches(
        recording,
        world,
        START,
        GOAL,
        np.random.default_rng(1),
        _extra,
        searches=SEARCHES["best"],
        **_search(max_iterations=20000),
    )
    assert len(calls) == len(choice.lengths_m) == SEARCHES["best"]
    assert calls[0][:2] == (100.0, 20000)
    cap = min(20000, max(MIN_EXTRA_ITERATIONS, EXTRA_ITERATION_FACTOR * calls[0][2]))
    assert [c[0] for c in calls[1:]] == [100.0 * extra_step_factor(k) for k in range(1, 6)]
    assert {c[1] for c in calls[1:]} == {cap}
    assert len({c[0] for c in calls}) > 1  # not all the same step


class _Clock:
    """A fake clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_a_deadline_passed_after_the_first_search_is_a_timeout_not_a_shorter_plan():
    world = World(CUBE, [WALL], 10.0)
    clock = _Clock()
    calls = []

    def first_takes_all_the_time(*args, **kwargs):
        calls.append(1)
        result = PLANNERS["multi-rrt"].run(*args, **kwargs)
        clock.now = 100.0  # the timeout passes once the first search is done
        return result

    with pytest.raises(PlanningTimeout, match="search 2 of 3"):
        best_of_searches(
            first_takes_all_the_time,
            world,
            START,
            GOAL,
            np.random.default_rng(1),
            _extra,
            searches=3,
            **_search(deadline=Deadline(10.0, clock)),
        )
    assert len(calls) == 1
    # One search (fast) returns its path as it always did; the stages after it decide.
    clock.now = 0.0
    choice = best_of_searches(
        first_takes_all_the_time,
        world,
        START,
        GOAL,
        np.random.default_rng(1),
        _extra,
        searches=1,
        **_search(deadline=Deadline(10.0, clock)),
    )
    assert choice.result.success and choice.lengths_m[0] > 0


def test_a_deadline_passed_inside_a_later_search_is_a_timeout():
    world = World(CUBE, [WALL], 10.0)
    clock = _Clock()
    runs = []

    def second_overruns(*args, **kwargs):
        runs.append(1)
        result = PLANNERS["multi-rrt"].run(*args, **kwargs)
        if len(runs) == 2:
            clock.now = 100.0
        return result

    with pytest.raises(PlanningTimeout, match="search 2 of 3"):
        best_of_searches(
            second_overruns,
            world,
            START,
            GOAL,
            np.random.default_rng(1),
            _extra,
            searches=3,
            **_search(deadline=Deadline(10.0, clock)),
        )
    assert len(runs) == 2


def test_an_unknown_quality_is_refused_naming_file_key_and_choices():
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(_with_quality("paper-case-1", "great"), "q.yaml")
    err = caught.value
    assert err.exit_status == 2 and err.source == "q.yaml"
    assert err.key_path == "planner.quality"
    assert "unknown quality 'great'; expected one of fast, balanced, best" in err.problem


def test_plan_refuses_an_unknown_quality_in_the_file_with_exit_2(tmp_path, capsys):
    path = tmp_path / "q.yaml"
    path.write_text(_with_quality("paper-case-1", 3))
    status = main(["plan", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and "planner.quality" in err and "fast, balanced, best" in err
    assert not (tmp_path / "out").exists()


def test_quality_flag_takes_the_levels_and_refuses_others(capsys):
    scenario = str(MISSIONS / "urban-block.yaml")
    for level in QUALITIES:
        args = build_parser().parse_args(["plan", scenario, "-o", "x", "--quality", level])
        assert args.quality == level
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["plan", scenario, "-o", "x", "--quality", "max"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "'max'" in err and all(level in err for level in QUALITIES)


def test_plan_json_says_how_many_searches_ran(tmp_path, capsys):
    status = main(
        [
            "plan",
            str(MISSIONS / "paper-case-3.yaml"),
            "-o",
            str(tmp_path),
            "--quality",
            "balanced",
            "--json",
        ]
    )
    assert status == 0
    rrt = json.loads(capsys.readouterr().out)["stages"]["rrt"]
    assert rrt["searches"] + rrt["searches_skipped"] == SEARCHES["balanced"]
    assert len(rrt["search_lengths_m"]) == rrt["searches"]


def test_the_flag_overrides_the_file(tmp_path, capsys):
    path = tmp_path / "q.yaml"
    path.write_text(_with_quality("paper-case-3", "best"))
    main(["plan", str(path), "-o", str(tmp_path / "a"), "--quality", "fast", "--json"])
    fast = json.loads(capsys.readouterr().out)
    main(["plan", str(path), "-o", str(tmp_path / "b"), "--json"])
    best = json.loads(capsys.readouterr().out)
    assert fast["stages"]["rrt"]["searches"] == 1
    assert best["stages"]["rrt"]["searches"] > 1
    assert best["length_m"] < fast["length_m"]


def test_a_batch_override_sets_the_quality_and_a_bad_one_names_its_manifest_line():
    from mavplan.batch.task import MissionTask, scenario_of
    from mavplan.errors import InputError

    path = MISSIONS / "urban-block.yaml"

    def task(quality):
        overrides = {"planner": {"quality": quality}}
        return MissionTask("a", 3, "m.jsonl line 3", str(path), path.read_text(), overrides)

    assert scenario_of(task("best")).planner.quality == "best"
    with pytest.raises(InputError) as caught:
        scenario_of(task("ultra"))
    assert "m.jsonl line 3" in str(caught.value)
    assert "overrides.planner.quality" in str(caught.value)
    assert "fast, balanced, best" in str(caught.value)
