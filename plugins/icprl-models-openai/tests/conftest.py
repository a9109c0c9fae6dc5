"""Fixtures: scripted chat servers on 127.0.0.1 and decision requests of the throwaway `toss` env."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.append(str(Path(__file__).parent))  # the helper module beside this file, under --import-mode=importlib
try:
    import icprl_testenv  # noqa: F401  (on the path when the whole repository's suite runs)
except ImportError:
    sys.path.append(str(Path(__file__).resolve().parents[3] / "tests" / "plugins" / "icprl-testenv"))

from openai_scripted_server import ScriptedServer, Step  # noqa: E402


@pytest.fixture()
def scripted():
    """Start scripted servers: `scripted(script, reply=..., delay=...)`; all are stopped after the test."""
    servers: list[ScriptedServer] = []

    def start(script: list[Step] | None = None, **kwargs: Any) -> ScriptedServer:
        servers.append(ScriptedServer(script, **kwargs))
        return servers[-1]

    yield start
    for server in servers:
        if not server.stopped:
            server.stop()


@pytest.fixture()
def chat_servers():
    """Start `icprl serve`'s ChatServer on 127.0.0.1 around a model: `chat_servers(model, **options)` (options of
    `Limits` go to its limits); all are stopped after the test."""
    import threading

    from icprl_models_openai.limits import Limits
    from icprl_models_openai.server import ChatServer

    servers = []

    def start(model: Any, **options: Any) -> Any:
        limits = Limits(**{k: options.pop(k) for k in list(options) if k in Limits.__dataclass_fields__})
        server = ChatServer(model, "tiny", 0, limits=limits, **options)
        threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


@pytest.fixture()
def toss_request():
    """A real decision request of the `toss` env (its second attempt, so it has history and keyframes)."""
    from icprl_testenv.env import TossEnv

    from icprl_core.models import DecisionRequest, HistoryEntry

    env = TossEnv()
    env.reset(seed=3, options={"task_id": "toss-01"})
    _, _, _, _, info = env.step("Angle: 15, Power: 1")
    env.reset(seed=3, options={"task_id": "toss-01"})
    history = [HistoryEntry(attempt=1, action_text="Angle: 15, Power: 1", valid=True, outcome="missed",
                            keyframes=info["keyframes"][:2])]
    return DecisionRequest(env="toss", task_id="toss-01", protocol=env.protocol, observation=env.observation,
                           attempt=2, history=history, seed=1234, codec=env.codec)
