"""The shot-sequence solver finds real solutions and admits failure."""

from icprl_envs_angrybirds.codec import Shot
from icprl_envs_angrybirds.levels import Level, LevelObject
from icprl_envs_angrybirds.solver import solve, solves

PIG_Y = -3.5 + 0.225 - 0.002


def test_solver_finds_a_shot_sequence_that_replays():
    level = Level(id="open", birds=("BirdRed", "BirdRed"), slingshot=(-6.0, -2.5),
                  objects=(LevelObject(kind="Pig", type="BasicSmall", x=2.0, y=PIG_Y),))
    grid = [Shot(angle=a, power=p) for a in (20, 30, 40) for p in (0.7, 0.8, 0.9, 1.0)]
    solution = solve(level, grid=grid)
    assert solution is not None and solves(level, solution)
    assert not solves(level, [])


def test_solver_reports_an_unreachable_pig():
    cage = [LevelObject(kind="Platform", x=x, y=y, scale_x=sx, scale_y=sy)
            for x, y, sx, sy in ((4.0, -1.5, 4.0, 0.5), (3.0, -2.5, 0.5, 2.8), (5.0, -2.5, 0.5, 2.8))]
    level = Level(id="caged", birds=("BirdRed",), slingshot=(-6.0, -2.5),
                  objects=(*cage, LevelObject(kind="Pig", type="BasicSmall", x=4.0, y=PIG_Y)))
    assert solve(level, grid=[Shot(angle=a, power=1.0) for a in (10, 30, 50, 70)]) is None
