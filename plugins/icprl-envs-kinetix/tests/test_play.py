"""The one step the env and the solver share: an action's controls, and a decision window that stops at the first
contact event."""

from icprl_envs_kinetix.codec import KinetixAction
from icprl_envs_kinetix.physics import EVENT_GOAL, EVENT_NONE, KinetixWorld
from icprl_envs_kinetix.play import REPEAT, controls, run_window


def test_controls_map_motor_entries_to_signs_and_thrusters_to_on_off():
    action = KinetixAction(motors=(0, 1, 2, 0), thrusters=(1, 0))
    assert controls(action) == ((0.0, 1.0, -1.0, 0.0), (1.0, 0.0))
    assert controls(KinetixAction()) == ((0.0,) * 4, (0.0,) * 2)


def test_window_stops_at_the_first_event_and_reports_every_step(blue_drop):
    seen = []
    event, steps = run_window(KinetixWorld(blue_drop), None, lambda k, e: seen.append((k, e)))
    assert event == EVENT_GOAL and 9 <= steps <= 13 < REPEAT
    assert [k for k, _ in seen] == list(range(steps))
    assert [e for _, e in seen] == [EVENT_NONE] * (steps - 1) + [EVENT_GOAL]


def test_window_without_an_event_runs_the_whole_window_and_none_means_all_off(motor_wheel):
    idle, off = KinetixWorld(motor_wheel), KinetixWorld(motor_wheel)
    assert run_window(idle, None) == (EVENT_NONE, REPEAT)
    assert run_window(off, KinetixAction()) == (EVENT_NONE, REPEAT)
    assert idle.poses() == off.poses()
    driven = KinetixWorld(motor_wheel)
    run_window(driven, KinetixAction(motors=(1, 0, 0, 0)))
    assert driven.bodies[-1].angular_velocity > 1.0
