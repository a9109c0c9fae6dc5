"""Shared fixtures: one tiny random Qwen2.5-VL saved to a folder per session, and its loaded ChatModel."""

from __future__ import annotations

import numpy as np
import pytest

from icprl_core.models import DecisionRequest
from icprl_core.prompting import Prompt, PromptImage
from icprl_models_hf.chat import ChatModel
from icprl_models_hf.tiny import save_tiny_qwen


@pytest.fixture(scope="session")
def tiny_model_path(tmp_path_factory):
    return save_tiny_qwen(tmp_path_factory.mktemp("tiny-qwen"), seed=0)


@pytest.fixture(scope="session")
def chat_model(tiny_model_path):
    return ChatModel(tiny_model_path)


@pytest.fixture()
def prompt_with_history():
    rng = np.random.default_rng(0)
    frame = lambda: rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)  # noqa: E731
    return Prompt(
        system="You play a physics game.",
        text="Answer in this format: Cell: N, Radius: R",
        images=[
            PromptImage(label="the current scene", pixels=frame(), keep=True),
            PromptImage(label="attempt 1, frame 1", pixels=frame()),
            PromptImage(label="attempt 2, frame 1", pixels=frame()),
        ],
    )


@pytest.fixture(scope="session")
def toss():
    """The core's throwaway `toss` env (short prompts, enumerable actions), registered in-process if not installed."""
    import pathlib
    import sys

    from icprl_core.plugins import registry

    reg = registry()
    if "toss" not in reg.names("environments"):
        sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / "tests" / "plugins" / "icprl-testenv"))
        import icprl_testenv.plugin as toss_plugin

        reg.register_plugin(toss_plugin, "testenv", "icprl-testenv")
    return "toss"


@pytest.fixture()
def first_train_request():
    """A decision request on the env's first train task, with the given seed."""

    def make(env, seed: int) -> DecisionRequest:
        task = env.task_ids("train")[0]
        env.reset(options={"task_id": task})
        return DecisionRequest(env=env.protocol.name, task_id=task, protocol=env.protocol,
                               observation=env.observation, attempt=1, seed=seed, codec=env.codec)

    return make
