"""Throughput of the `openai` backend: what many requests in flight and server-side batching buy.

1. Client concurrency. Policy-only episodes of the projectile test env (`tests/plugins/icprl-testenv`), 3 attempts
   each, 16 in lockstep, against a loopback chat server that answers every request after a fixed latency (standing
   in for a remote API). Baseline: `concurrency=1`; figure: `concurrency=8`. Prints episodes per second and the ratio.
2. Server batching. The same VLA requests (n = 4 samples, 16 new tokens) sent 8 at a time to `ChatServer` serving
   the tiny random Qwen2.5-VL of `icprl_models_hf.tiny` on CPU (one torch thread). Baseline: `max_batch=1`; figure:
   `max_batch=8`. Prints requests per second and the ratio. Skipped when icprl-models-hf is not installed.

No response cache (every request is sent). Run: `python benchmarks/openai_throughput.py [--latency 0.1]`.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "plugins" / "icprl-testenv"))

from icprl_testenv.env import TossEnv  # noqa: E402

from icprl_core.agent import Agent  # noqa: E402
from icprl_core.models import AgentConfig, DecisionRequest, EpisodeJob  # noqa: E402
from icprl_core.runner import drive, play_episode  # noqa: E402
from icprl_models_openai.policy import OpenAIPolicy  # noqa: E402

EPISODES = 16
ATTEMPTS = 3
AGENT = AgentConfig(policy="openai", history_images=2)


class SlowAPI(ThreadingHTTPServer):
    """Answers every chat request with one wrong action after `latency` seconds."""

    daemon_threads = True

    def __init__(self, latency: float) -> None:
        super().__init__(("127.0.0.1", 0), _SlowHandler)
        self.latency = latency
        threading.Thread(target=self.serve_forever, args=(0.05,), daemon=True).start()


class _SlowHandler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def do_POST(self) -> None:
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        time.sleep(self.server.latency)
        choices = [{"index": i, "message": {"role": "assistant", "content": "Angle: 15, Power: 1"}}
                   for i in range(body.get("n", 1))]
        data = json.dumps({"object": "chat.completion", "choices": choices}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, *args) -> None:
        pass


def episodes_per_second(url: str, concurrency: int) -> float:
    policy = OpenAIPolicy(base_url=url, model="bench", cache=False, concurrency=concurrency)
    jobs = [EpisodeJob(env="toss", task_id=f"toss-{i % 10 + 1:02d}", run=0, seed=i, attempts=ATTEMPTS)
            for i in range(EPISODES)]
    start = time.perf_counter()
    records = drive([play_episode(TossEnv(), job, Agent(), AGENT) for job in jobs], policy, None)
    elapsed = time.perf_counter() - start
    assert all(r.attempts_used == ATTEMPTS for r in records)
    return EPISODES / elapsed


def client_concurrency(latency: float) -> None:
    server = SlowAPI(latency)
    url = f"http://127.0.0.1:{server.server_address[1]}/v1"
    serial = episodes_per_second(url, 1)
    parallel = episodes_per_second(url, 8)
    server.shutdown()
    print(f"client, {latency * 1000:.0f} ms per request, {EPISODES} episodes x {ATTEMPTS} attempts in lockstep:")
    print(f"  concurrency 1: {serial:7.2f} episodes/s (baseline)")
    print(f"  concurrency 8: {parallel:7.2f} episodes/s   ratio {parallel / serial:.2f}x")


def server_batching() -> None:
    try:
        import torch
        from icprl_models_hf.chat import ChatModel
        from icprl_models_hf.tiny import save_tiny_qwen
    except ImportError as exc:
        print(f"server batching skipped: {exc}")
        return
    from icprl_core.prompting import vla_prompt
    from icprl_models_openai.client import ChatClient
    from icprl_models_openai.messages import to_messages
    from icprl_models_openai.server import ChatServer

    torch.set_num_threads(1)
    env = TossEnv()
    bodies = []
    writer = OpenAIPolicy(base_url="http://127.0.0.1:1/v1", model="tiny", cache=False)  # only builds bodies
    for i in range(16):
        env.reset(seed=i, options={"task_id": f"toss-{i % 10 + 1:02d}"})
        request = DecisionRequest(env="toss", task_id=env.task_id, protocol=env.protocol, observation=env.observation,
                                  attempt=1, seed=i, codec=env.codec)
        bodies.append(writer.body(to_messages(vla_prompt(request)), 4, i) | {"max_tokens": 16})
    with tempfile.TemporaryDirectory() as folder:
        model = ChatModel(save_tiny_qwen(Path(folder) / "tiny"))
        rates = {}
        for max_batch in (1, 8):
            server = ChatServer(model, "tiny", 0, max_batch=max_batch, batch_wait_s=0.02)
            threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
            client = ChatClient(server.url, concurrency=8, timeout=600)
            client.complete_many(bodies[:2])  # warm-up
            warm_calls = len(server.batcher.batches)
            start = time.perf_counter()
            client.complete_many(bodies)
            rates[max_batch] = len(bodies) / (time.perf_counter() - start)
            batches = server.batcher.batches[warm_calls:]
            server.shutdown()
            server.server_close()
            print(f"  max_batch {max_batch}: {rates[max_batch]:7.2f} requests/s"
                  f"{' (baseline)' if max_batch == 1 else f'   ratio {rates[8] / rates[1]:.2f}x'}"
                  f"   generate calls: {len(batches)}, largest batch {max(batches)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--latency", type=float, default=0.1, help="seconds the stand-in API takes per request")
    args = parser.parse_args()
    client_concurrency(args.latency)
    print("server, tiny Qwen2.5-VL on CPU, 16 VLA requests (n=4, 16 new tokens), 8 in flight:")
    server_batching()


if __name__ == "__main__":
    main()
