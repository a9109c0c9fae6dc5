"""The optional first frame of an attempt: prompts show it first, kept, only when the observation carries it."""

import numpy as np

from icprl_core.models import (
    BenchmarkProtocol, DecisionRequest, HistoryEntry, Observation, PromptPieces, WorldModelQuery,
)
from icprl_core.prompting import vla_prompt, wm_prompt

PIECES = PromptPieces(system="s", task="t", action_format="f", vla_template="$state", wm_template="$state $action")
PROTOCOL = BenchmarkProtocol(name="demo", max_attempts=2, max_steps_per_attempt=3, prompts=PIECES)


def _request(initial):
    frame = np.zeros((4, 4, 3), np.uint8)
    obs = Observation(image=frame + 1, annotated=frame + 2, text="state", initial=initial)
    history = [HistoryEntry(attempt=1, action_text="a", valid=True, keyframes=[frame + 9] * 5)]
    return DecisionRequest(env="demo", task_id="t1", protocol=PROTOCOL, observation=obs, attempt=2, seed=0,
                           history=history)


def test_without_initial_the_prompt_opens_with_the_current_scene():
    prompt = vla_prompt(_request(None))
    assert [im.label for im in prompt.images[:2]] == ["the current scene", "the current scene, annotated"]
    assert len(prompt.images) == 2 + 5
    assert Observation(image=np.zeros((1, 1, 3)), annotated=np.zeros((1, 1, 3)), text="").initial is None


def test_with_initial_it_comes_first_and_is_never_dropped():
    initial = np.full((4, 4, 3), 7, np.uint8)
    request = _request(initial)
    for prompt in (vla_prompt(request), wm_prompt(WorldModelQuery(request=request, action_text="a"))):
        first = prompt.images[0]
        assert first.label == "the scene at the start of this attempt" and first.keep
        assert np.array_equal(first.pixels, initial)
        assert [im.label for im in prompt.images[1:3]] == ["the current scene", "the current scene, annotated"]
    trimmed = vla_prompt(request).within(3)
    assert [im.label for im in trimmed.images] == [
        "the scene at the start of this attempt", "the current scene", "the current scene, annotated"]
    assert trimmed.image_legend().startswith("Image 1: the scene at the start of this attempt.")
