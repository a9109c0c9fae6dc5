"""The simulator against the original's recorded outcomes, and the game schema's refusals."""

import json
from pathlib import Path

import pytest
from pydantic import ValidationError

from icprl_core.testing import reference_path
from icprl_envs_phyre.iphyre.game import Click, GameParams
from icprl_envs_phyre.iphyre.physics import DYNAMIC_BLOCK_MOMENT, World, click_frames, run_plan

FIXTURE = Path(__file__).parent / "data" / "iphyre" / "reference_games.json"  # 7 official games, see its README
REFERENCE = reference_path("iphyre", "games_and_solutions_dev.json")  # all 40, where this machine has them
SUPPORT = {
    "block": [[[200.0, 400.0], [300.0, 400.0]], [[200.0, 500.0], [300.0, 500.0]]],
    "ball": [[250.0, 340.0, 20.0]],
    "eli": [1, 1, 0],
    "dynamic": [0, 0, 1],
}


@pytest.fixture(scope="module", params=["fixture", "whole file"])
def reference(request):
    if request.param == "whole file" and REFERENCE is None:
        pytest.skip("the whole reference file is not on this machine")
    return json.loads((FIXTURE if request.param == "fixture" else REFERENCE).read_text())


@pytest.mark.parametrize("fps", ["10", "60"])
def test_first_plans_of_every_game_match_the_original(reference, fps):
    for game in reference["games"]:
        params = GameParams.model_validate(game["params"])
        run = game["runs"][fps]
        for seq in run["solving"][:1] + run["failing"][:1]:
            ours = run_plan(params, [Click.model_validate(a) for a in seq["actions"]], int(fps))
            assert ours.solved == seq["solved"], (game["name"], fps, seq["id"])
            assert ours.click_steps == seq["click_steps"]
            if seq["solved"]:
                assert ours.steps == seq["solved_step"]
        empty = run_plan(params, [], int(fps))
        assert empty.solved == run["no_action"]["solved"]
        assert empty.steps == run["no_action"]["steps_simulated"]


def test_float_clock_gives_151_frames_at_10_fps_and_900_at_60():
    params = GameParams.model_validate(SUPPORT)
    assert run_plan(params, [], 10).steps == 151
    assert run_plan(params, [], 60).steps == 900


def test_click_frames_follow_deepphys_clock_one_click_per_frame():
    clicks = [Click(time=0.05, index=0), Click(time=0.05, index=1), Click(time=1.45, index=2)]
    assert click_frames(clicks, 10) == [1, 2, 15]
    assert click_frames([Click(time=0.0, index=0)], 10) == [0]
    assert click_frames([Click(time=15.0, index=0)], 10) == []  # never due before the clock runs out


def test_support_is_solved_by_removing_both_supports_and_not_by_waiting():
    params = GameParams.model_validate(SUPPORT)
    solved = run_plan(params, [Click(time=0.55, index=0), Click(time=0.65, index=1)], 10)
    assert solved.solved and solved.balls_out == 1 and solved.solved_time == solved.steps / 10
    assert solved.eliminated == [True, True]
    idle = run_plan(params, [], 10)
    assert not idle.solved and idle.balls_out == 0 and idle.solved_time is None


def test_elimination_removes_the_block_and_its_constraints():
    params = GameParams.model_validate({**SUPPORT, "joint": [[0, 2]]})
    world = World(params)
    assert len(world.space.constraints) == 1
    assert world.eliminate(0) == 0
    assert not world.present[0] and len(world.space.constraints) == 0
    assert world.eliminate(0) is None  # already gone: the click hits nothing
    assert world.click(10.0, 10.0) is None


def test_a_discarded_world_empties_its_space_before_pymunk_frees_it():
    world = World(GameParams.model_validate({**SUPPORT, "joint": [[0, 2]]}))
    space = world.space
    world.__del__()  # what the interpreter runs first when it collects the world, cycles included
    assert not space.bodies and not space.shapes and not space.constraints


def test_dynamic_blocks_copy_the_zero_length_moment_quirk():
    params = GameParams.model_validate({**SUPPORT, "dynamic": [0, 0, 1], "eli": [1, 0, 0]})
    assert DYNAMIC_BLOCK_MOMENT == pytest.approx(66.6667, abs=1e-3)
    bar = GameParams.model_validate({**SUPPORT, "eli": [1, 0, 0], "dynamic": [0, 1, 1]})
    world = World(bar)
    assert world.bodies[1].moment == pytest.approx(DYNAMIC_BLOCK_MOMENT)
    world = World(params)
    assert world.bodies[2].moment == pytest.approx(20.0**2 / 2)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"eli": [1, 1]}, "one flag per block"),
        ({"eli": [1, 1, 1]}, "never eliminable"),
        ({"dynamic": [1, 0, 1]}, "must be static"),
        ({"ball": [[250.0, 340.0, -1.0]]}, "radius must be positive"),
        ({"ball": [[float("nan"), 340.0, 20.0]]}, "finite"),
        ({"joint": [[0, 9]]}, "must join two different objects"),
        ({"eli": [2, 1, 0]}, "0 or 1"),
        ({"block": [[[1.0, 1.0], [1.0, 1.0]], [[200.0, 500.0], [300.0, 500.0]]]}, "two distinct end points"),
    ],
)
def test_invalid_game_params_are_refused_with_a_reason(change, message):
    with pytest.raises(ValidationError, match=message):
        GameParams.model_validate({**SUPPORT, **change})
