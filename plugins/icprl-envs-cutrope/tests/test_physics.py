"""The world's physics and rules, on the real pymunk simulator."""

import math

import pytest

from icprl_envs_cutrope.levels import Level
from icprl_envs_cutrope.physics import BUBBLE_RISE, FPS, CutRopeWorld


def level(**parts) -> Level:
    base = {"id": "t", "candy": {"x": 160, "y": 200}, "om_nom": {"x": 20, "y": 470}}
    return Level.model_validate({**base, **parts})


def test_rope_stays_inextensible_in_a_hard_swing():
    """A taut rope held horizontal, the candy thrown down at 800 px/s: the swing is fast, the rope stays < 5 % long."""
    world = CutRopeWorld(level(candy={"x": 300, "y": 240}, pins=[{"x": 160, "y": 240}]))
    world.candy.velocity = (0.0, 800.0)
    stretch, speed = [], []
    world.run(3.0, lambda _f: (stretch.append(world.max_stretch()), speed.append(world.candy.velocity.length)))
    assert world.state.status == "running"
    assert max(speed) > 900  # it did swing hard
    assert max(stretch) < 0.05
    rope = world.pin_ropes[0]
    assert math.dist(world.candy_position(), rope.anchor) <= rope.length * 1.01


def test_hanging_candy_stays_and_a_cut_rope_lets_it_fall():
    world = CutRopeWorld(level(pins=[{"x": 160, "y": 100}]))
    world.run(1.0)
    assert world.candy_position()[1] == pytest.approx(200, abs=2)
    world.cut_pin(0)
    assert 0 in world.state.pins_cut and not world.pin_ropes
    world.run(0.5)
    assert world.candy_position()[1] > 280  # free fall: ½ g t² = 112 px (less air drag)


def test_om_nom_eats_a_candy_that_falls_into_its_mouth():
    world = CutRopeWorld(level(om_nom={"x": 160, "y": 400}, pins=[{"x": 160, "y": 100}]))
    world.cut_pin(0)
    frames = world.run(3.0)
    assert world.state.status == "eaten"
    assert frames < 3 * FPS  # the window stops early
    assert world.progress() == 1.0


def test_spikes_break_the_candy():
    world = CutRopeWorld(level(pins=[{"x": 160, "y": 100}], spikes=[{"x1": 100, "y1": 320, "x2": 220, "y2": 320}]))
    world.cut_pin(0)
    world.run(2.0)
    assert world.state.status == "lost" and "spikes" in world.state.cause


def test_a_candy_that_falls_off_screen_is_lost():
    world = CutRopeWorld(level(pins=[{"x": 160, "y": 100}]))
    world.cut_pin(0)
    world.run(3.0)
    assert world.state.status == "lost" and "screen" in world.state.cause


def test_bubble_lifts_the_candy_until_popped():
    world = CutRopeWorld(level(bubbles=[{"x": 160, "y": 200}]))
    assert world.state.bubble_holding == 0
    world.run(1.0)
    y_lifted = world.candy_position()[1]
    assert y_lifted < 200 - 0.5 * BUBBLE_RISE
    assert world.candy.velocity.y == pytest.approx(-BUBBLE_RISE, rel=0.1)
    world.pop_bubble(0)
    world.run(0.5)
    assert world.candy_position()[1] > y_lifted and world.state.bubble_holding is None


def test_active_pin_grows_a_rope_when_the_candy_comes_in_reach():
    world = CutRopeWorld(level(pins=[{"x": 160, "y": 100}], active_pins=[{"x": 160, "y": 330, "radius": 60}]))
    world.cut_pin(0)
    world.run(1.5)
    assert 0 in world.state.active_attached and 0 in world.active_ropes
    rope = world.active_ropes[0]
    assert math.dist(world.candy_position(), rope.anchor) <= rope.length * 1.01  # it caught the candy
    world.cut_active_pin(0)
    assert not world.active_ropes


def test_air_cushion_blows_only_a_candy_in_front_of_it():
    blown = CutRopeWorld(level(bubbles=[{"x": 160, "y": 200}], air_cushions=[{"x": 60, "y": 200, "angle": 0}]))
    blown.tap_air_cushion(0, 2)
    blown.run(0.5)
    assert blown.candy_position()[0] > 170
    away = CutRopeWorld(level(bubbles=[{"x": 160, "y": 200}], air_cushions=[{"x": 60, "y": 200, "angle": 180}]))
    away.tap_air_cushion(0, 2)
    away.run(0.5)
    assert away.candy_position()[0] == pytest.approx(160, abs=1)


def test_the_world_is_deterministic():
    parts = {"pins": [{"x": 60, "y": 60}, {"x": 260, "y": 80, "length": 200}], "bubbles": [{"x": 200, "y": 330}]}
    a, b = CutRopeWorld(level(**parts)), CutRopeWorld(level(**parts))
    for world in (a, b):
        world.run(0.7)
        world.cut_pin(0)
        world.run(2.0)
    assert a.candy_position() == b.candy_position()


def test_a_discarded_world_empties_its_space_before_pymunk_frees_it():
    world = CutRopeWorld(level(pins=[{"x": 160, "y": 100}]))
    world.run(0.2)
    space = world.space
    world.__del__()  # what the interpreter runs first when it collects the world, cycles included
    assert not space.bodies and not space.shapes and not space.constraints
