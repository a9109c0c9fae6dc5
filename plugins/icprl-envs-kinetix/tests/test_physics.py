"""The world's laws: contact events (red wins a tie), motors, thrusters, fixed joints, level validation."""

import math

import pytest
from pydantic import ValidationError

from icprl_envs_kinetix.build_tasks import GREEN, LevelBuilder
from icprl_envs_kinetix.level import Level
from icprl_envs_kinetix.physics import EVENT_GOAL, EVENT_NAN, EVENT_NONE, EVENT_RED, KinetixWorld

IDLE = ((0.0,) * 4, (0.0,) * 2)


def run_until_event(world, motors=IDLE[0], thrusters=IDLE[1], steps=256):
    for step in range(1, steps + 1):
        event = world.step(motors, thrusters)
        if event != EVENT_NONE:
            return event, step
    return EVENT_NONE, steps


def test_green_landing_on_blue_succeeds(blue_drop):
    event, step = run_until_event(KinetixWorld(blue_drop))
    # free fall of 2.0 - 0.2 - 1.1 = 0.7 units takes about 0.38 s, 11 env steps of 2/60 s
    assert event == EVENT_GOAL and 9 <= step <= 13


def test_green_landing_on_red_fails(red_drop):
    assert run_until_event(KinetixWorld(red_drop))[0] == EVENT_RED


def test_red_wins_a_tie(tie_drop):
    assert run_until_event(KinetixWorld(tie_drop))[0] == EVENT_RED


def test_progress_grows_as_green_nears_blue(blue_drop):
    world = KinetixWorld(blue_drop)
    assert world.progress() == 0.0
    for _ in range(8):
        world.step(*IDLE)
    assert 0.2 < world.progress() < 1.0


def test_motor_drives_toward_its_speed_softly(motor_wheel):
    world = KinetixWorld(motor_wheel)
    wheel = world.bodies[-1]
    world.step((1.0, 0, 0, 0), (0, 0))
    first = wheel.angular_velocity
    for _ in range(60):
        world.step((1.0, 0, 0, 0), (0, 0))
    # Kinetix's sign convention: action +1 drives b's angular velocity toward +speed·6 rad/s
    assert 0 < first < wheel.angular_velocity <= 6.0 + 1e-6
    assert wheel.angular_velocity == pytest.approx(6.0, abs=0.3)
    for _ in range(60):
        world.step((-1.0, 0, 0, 0), (0, 0))
    assert wheel.angular_velocity == pytest.approx(-6.0, abs=0.3)


def test_motor_follows_its_binding_slot_only(motor_wheel):
    world = KinetixWorld(motor_wheel)
    for _ in range(10):
        world.step((0.0, 1.0, 1.0, 1.0), (1.0, 1.0))
    assert world.bodies[-1].angular_velocity == pytest.approx(0.0, abs=1e-9)


def test_thruster_pushes_along_its_direction():
    b = LevelBuilder()
    box = b.box(2.5, 2.5, 0.4, 0.4, role=GREEN)
    b.thruster(box, 0.0, 1.0)  # along +x, 10 units of force per unit power
    world = KinetixWorld(b.level())
    world.step((0, 0, 0, 0), (1.0, 0.0))
    body = world.bodies[box]
    # two substeps of impulse 10 · dt / mass each
    assert body.velocity.x == pytest.approx(2 * 10 / 60 / 0.16, rel=1e-6)
    assert body.velocity.y == pytest.approx(-2 * 9.81 / 60, rel=1e-6)


def test_fixed_joint_holds_relative_rotation():
    b = LevelBuilder()
    a = b.box(2.0, 2.5, 0.6, 0.1, role=GREEN)
    c = b.box(2.6, 2.5, 0.6, 0.1, rotation=0.5)
    b.joint(a, c, (2.3, 2.5), fixed=True)
    world = KinetixWorld(b.level())
    for _ in range(20):
        world.step(*IDLE)
    assert world.bodies[c].angle - world.bodies[a].angle == pytest.approx(0.5, abs=0.02)


def test_level_validation_rejects_bad_references(blue_drop):
    data = blue_drop.model_dump(mode="json")
    data["env_state"]["joint"] = [
        {"a_index": 0, "b_index": 99, "a_relative_pos": [0, 0], "b_relative_pos": [0, 0], "active": True}
    ]
    with pytest.raises(ValidationError, match="joint refers to shape 99"):
        Level.model_validate(data)
    data["env_state"]["joint"] = []
    data["env_state"]["polygon"][4]["collision_mode"] = 7
    with pytest.raises(ValidationError):
        Level.model_validate(data)


def test_kinetix_vector_objects_are_read():
    shape = {"position": {"0": 1.0, "1": 2.0}, "inverse_mass": 1.0, "inverse_inertia": 1.0, "n_vertices": 3,
             "vertices": {"0": {"0": 0, "1": 0}, "1": {"0": 1, "1": 0}, "2": {"0": 0, "1": 1}}}
    level = Level.model_validate({"env_state": {"polygon": [shape], "gravity": {"0": 0.0, "1": -9.81}}})
    assert level.env_state.polygon[0].position == (1.0, 2.0)
    assert level.env_state.polygon[0].vertices[2] == (0.0, 1.0)
    assert math.isclose(level.env_state.gravity[1], -9.81)


def test_nan_state_ends_the_episode(blue_drop):
    world = KinetixWorld(blue_drop)
    world.bodies[-1].velocity = (math.nan, 0.0)
    assert world.step(*IDLE) == EVENT_NAN


def test_a_discarded_world_empties_its_space_before_pymunk_frees_it(blue_drop):
    world = KinetixWorld(blue_drop)
    world.step(*IDLE)
    space = world.space
    world.__del__()  # what the interpreter runs first when it collects the world, cycles included
    assert not space.bodies and not space.shapes and not space.constraints
