"""How an action acts on a world, shared by the env and the solver: what may be named now, and one step's window."""

from __future__ import annotations

from collections.abc import Callable

from icprl_envs_cutrope.codec import CutRopeAction, SceneView
from icprl_envs_cutrope.physics import CutRopeWorld

MAX_STEPS = 10  # actions in the one attempt (DeepPHY)
WINDOW = 1.0  # seconds the world runs on after an action other than sleep (DeepPHY's fixed observation window)


def scene_view(world: CutRopeWorld) -> SceneView:
    """The ids (1-based) each action may name in this world now, and why the others may not."""
    level, state = world.level, world.state
    reasons = [("cut_pin", i + 1, "was already cut") for i in sorted(state.pins_cut)]
    reasons += [("cut_active_pin", i + 1, "was already cut") for i in sorted(state.active_cut)]
    reasons += [
        ("cut_active_pin", i + 1, "has no rope yet (the candy has not come inside its circle)")
        for i in range(len(level.active_pins))
        if i not in state.active_attached
    ]
    reasons += [("pop_bubble", i + 1, "was already popped") for i in sorted(state.bubbles_popped)]
    return SceneView(
        pins=tuple(i + 1 for i in sorted(world.pin_ropes)),
        active_pins=tuple(i + 1 for i in sorted(world.active_ropes)),
        bubbles=tuple(i + 1 for i in world.present_bubbles()),
        air_cushions=tuple(range(1, len(level.air_cushions) + 1)),
        counts=(len(level.pins), len(level.active_pins), len(level.bubbles), len(level.air_cushions)),
        unused_active_pins=tuple(i + 1 for i in range(len(level.active_pins)) if i not in state.active_cut),
        reasons=tuple(reasons),
    )


def step_world(
    world: CutRopeWorld, action: CutRopeAction | None, on_frame: Callable[[int], None] | None = None
) -> int:
    """Carry out a valid action (None: nothing) and run its window; returns the frames run."""
    world.events.clear()
    if action is None:
        return world.run(WINDOW, on_frame)
    index = (action.id or 0) - 1
    if action.name == "cut_pin":
        world.cut_pin(index)
    elif action.name == "cut_active_pin":
        world.cut_active_pin(index)
    elif action.name == "pop_bubble":
        world.pop_bubble(index)
    elif action.name == "tap_air_cushion":
        world.tap_air_cushion(index, action.times)
    return world.run(window_of(action), on_frame)


def window_of(action: CutRopeAction | None) -> float:
    """Seconds the world runs after the action."""
    return action.seconds if action is not None and action.name == "sleep" else WINDOW
