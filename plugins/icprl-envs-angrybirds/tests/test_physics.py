"""The world follows Science Birds' laws: launch, flight, damage, material strength, explosions, abilities, settling."""

import math

import pytest

from icprl_envs_angrybirds.levels import Level, LevelObject
from icprl_envs_angrybirds.objects import catalog
from icprl_envs_angrybirds.physics import SHOT_TIME_CAP, World

GROUND = -3.5


def level(*objects, birds=("BirdRed",)):
    return Level(id="t", birds=birds, slingshot=(-6.0, -2.5), objects=tuple(objects))


def pig(x, y=GROUND + 0.225 - 0.002, kind="BasicSmall"):
    return LevelObject(kind="Pig", type=kind, x=x, y=y)


def test_launch_law_and_box2d_flight():
    world = World(level(pig(8.0)))
    (x0, y0), (vx, vy) = world.launch_velocity("BirdRed", 30, 0.7)
    assert math.hypot(vx, vy) == pytest.approx(7.0)  # 10 units/s per unit of pull
    assert (x0, y0) == pytest.approx((-6.15 - 0.7 * math.cos(math.radians(30)), -1.7 - 0.7 * 0.5))
    world.birds_left.pop(0)
    bird = world._spawn_bird("BirdRed", (x0, y0), (vx, vy))
    g = catalog().gravity * 0.48
    x, y, v = x0, y0, vy
    for _ in range(40):
        world.step()
        v -= g * 0.02
        x, y = x + vx * 0.02, y + v * 0.02
    assert (bird.body.position.x, bird.body.position.y) == pytest.approx((x, y), abs=1e-9)


def test_untouched_level_stays_and_noop_does_not_clear():
    world = World(level(pig(2.0), pig(4.0, kind="BasicBig", y=GROUND + 0.485 - 0.002)))
    world.idle()
    assert world.pigs_left == 2 and not world.solved and not world.birds_left
    assert all(t.life == catalog().pigs[t.type].life for t in world.alive("pig"))


def test_a_direct_hit_destroys_a_pig_and_the_shot_settles():
    perch = LevelObject(kind="Platform", x=-3.5, y=-2.11, scale_x=1.0, scale_y=0.5)  # top at y = -1.95
    world = World(level(perch, pig(-3.5, y=-1.95 + 0.223)))
    report = world.shoot(0, 1.0)
    assert world.solved and "Pig P1 destroyed." in report.events
    assert report.steps * catalog().dt <= SHOT_TIME_CAP + 1e-9
    assert not world.alive("bird")  # launched birds leave once the world is at rest


def test_material_strength_follows_the_game_intent_or_its_quirk():
    objs = [LevelObject(kind="Block", type="RectFat", material=m, x=float(i), y=GROUND + 0.213) for i, m in
            enumerate(("wood", "stone", "ice"))]
    assert [t.life for t in World(level(*objs)).alive("block")] == [5.0, 10.0, 2.5]
    assert [t.life for t in World(level(*objs), life_quirk=True).alive("block")] == [5.0, 5.0, 5.0]


def test_blue_bird_multipliers_spare_stone_and_break_ice():
    world = World(level(LevelObject(kind="Block", type="RectFat", material="stone", x=0, y=0),
                        LevelObject(kind="Block", type="RectFat", material="ice", x=3, y=0)))
    stone, ice = world.alive("block")
    blue = world._spawn_bird("BirdBlue", (0, 1), (0, 0))
    world._collide(stone, blue, 4.0)
    world._collide(ice, blue, 1.0)
    assert stone.life == 10.0 and ice.life == pytest.approx(2.5 - 2.0)
    red = world._spawn_bird("BirdRed", (0, 1), (0, 0))
    world._collide(stone, red, 4.0)
    assert stone.life == pytest.approx(6.0)


def test_explosion_law_and_tnt_chain():
    tnt_y = GROUND + 0.33 - 0.002
    world = World(level(LevelObject(kind="TNT", x=0, y=tnt_y), LevelObject(kind="TNT", x=1.4, y=tnt_y),
                        pig(2.4)))
    first, second, target = world.things[0], world.things[1], world.things[2]
    world._damage(first, 5.0)
    world._settle_deaths()
    assert not first.alive and not second.alive  # 3/1.4 ≥ 2: the second TNT goes off too
    assert not target.alive  # 3/1.0 from the second one


def test_explosion_impulse_and_damage():
    world = World(level(LevelObject(kind="TNT", x=0, y=0), pig(1.5, y=0, kind="BasicBig")))
    tnt, target = world.things[0], world.things[1]
    world._explode(tnt, catalog().tnt_explosion)
    assert abs(target.body.velocity) == pytest.approx(3 / (2 * 1.5 * 1.0))
    assert target.life == pytest.approx(6 - 3 / 1.5)


def _flying(kind):
    world = World(level(pig(8.0), birds=(kind,)))
    world.birds_left.pop(0)
    (x0, y0), v = world.launch_velocity(kind, 45, 1.0)
    bird = world._spawn_bird(kind, (x0, y0), v)
    return world, bird


def test_blue_splits_into_three_after_0_3_s_once_past_the_slingshot():
    world, bird = _flying("BirdBlue")
    for _ in range(14):
        world.step()
    assert bird.alive
    while bird.alive:
        world.step()
    assert world.time <= 0.5
    birds = world.alive("bird")
    assert not bird.alive and len(birds) == 3
    v = [b.body.velocity for b in birds]
    speed = abs(v[0])
    assert all(abs(abs(u) - speed) < 1e-9 for u in v)
    angles = [math.degrees(u.angle) for u in v]
    assert angles[0] - angles[1] == pytest.approx(10) and angles[1] - angles[2] == pytest.approx(10)


def test_yellow_speeds_up_by_8_once():
    world, bird = _flying("BirdYellow")
    jumps = []
    for _ in range(50):
        before = abs(bird.body.velocity)
        world.step()
        jumps.append((world.time, abs(bird.body.velocity) - before))
    boosts = [(t, dv) for t, dv in jumps if dv > 1]
    assert len(boosts) == 1 and 0.3 - 1e-9 <= boosts[0][0] <= 0.5
    assert boosts[0][1] == pytest.approx(8.0, abs=0.1)


def test_black_explodes_at_2_s_and_white_drops_an_egg_at_1_s():
    world, bird = _flying("BirdBlack")
    for _ in range(99):
        world.step()
    assert bird.alive
    world.step()
    assert not bird.alive
    world, bird = _flying("BirdWhite")
    for _ in range(50):
        world.step()
    assert len(world.alive("egg")) == 1 and world.alive("egg")[0].body.velocity.y < -5


def test_objects_beyond_the_level_edge_are_removed():
    world = World(level(pig(8.0), LevelObject(kind="Pig", type="BasicSmall", x=9.5, y=5.0)))
    world.step()
    assert world.pigs_left == 1


def test_a_discarded_world_empties_its_space_before_pymunk_frees_it():
    world = World(level(pig(2.0), pig(4.0)))
    world.shoot(30, 0.7)
    space = world.space
    world.__del__()  # what the interpreter runs first when it collects the world, cycles included
    assert not space.bodies and not space.shapes and not space.constraints
