"""How an action acts on a Kinetix world, shared by the env and the solver: the controls it sets, and one decision
window held until its end or the first contact event."""

from __future__ import annotations

from collections.abc import Callable

from icprl_envs_kinetix.codec import KinetixAction
from icprl_envs_kinetix.physics import EVENT_NONE, MOTOR_VALUES, KinetixWorld

MAX_DECISIONS = 16  # DeepPHY: (max_timesteps + 1) // repeat_actions
REPEAT = 16  # DeepPHY's repeat_actions: the env steps one decision is held for


def controls(action: KinetixAction) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Kinetix's inputs by binding slot: motor entries 0, 1, 2 as 0, +1, −1; a thruster entry other than 0 is on."""
    return tuple(MOTOR_VALUES[v] for v in action.motors), tuple(float(v != 0) for v in action.thrusters)


def run_window(
    world: KinetixWorld, action: KinetixAction | None, on_step: Callable[[int, int], None] | None = None
) -> tuple[int, int]:
    """Hold an action (None: every control off) for one decision window, stopping at the first contact event;
    `on_step(k, event)` after each env step k. Returns (event, env steps run)."""
    motors, thrusters = controls(KinetixAction() if action is None else action)
    for k in range(REPEAT):
        event = world.step(motors, thrusters)
        if on_step is not None:
            on_step(k, event)
        if event != EVENT_NONE:
            return event, k + 1
    return EVENT_NONE, REPEAT
