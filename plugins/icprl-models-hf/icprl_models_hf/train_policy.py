"""`icprl train-policy`: Turn-Aware GRPO of a local VLM policy on rollouts played by the core's episode runner.

Per step: one task, G rollouts of it in lockstep (`icprl_core.runner.drive`), each a multi-turn trajectory (one turn
per decision: attempts, and steps inside multi-step attempts); per-turn rewards (1 on the decision that solves);
`turn_advantages`; then `updates` gradient steps of `grpo_loss` on the policy tokens only (the prompt, observation and
history tokens are context, mask 0), against the frozen reference model. Checkpoints are safetensors and resumable.

`init` (`--init SFT_CHECKPOINT`, the paper's pipeline): the policy starts from that checkpoint (an SFT output folder,
whose `model/` is used, or any model folder), and the same weights, frozen, are the reference π_ref of the KL term.
Without it both are `model`.
"""

from __future__ import annotations

import copy
import json
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from pydantic import BaseModel, Field
from safetensors.torch import load_file, save_file

from icprl_core.agent import Agent
from icprl_core.models import AgentConfig, DecisionRequest, EpisodeJob, EpisodeRecord, SearchConfig
from icprl_core.plugins import registry
from icprl_core.prompting import vla_prompt
from icprl_core.protocols import EnumerableCodec
from icprl_core.runner import decision_id, drive, play_episode
from icprl_core.seeds import derive_seed
from icprl_models_hf.chat import ChatModel, Encoded
from icprl_models_hf.grpo import BETA, CLIP_EPSILON, GAMMA_TURN, grpo_loss, turn_advantages


class GRPOConfig(BaseModel):
    """The paper's defaults: lr 1e-6, β 0.001, γ_turn 0.95, temperature 0.7, top-p 0.95, G 8, ε 0.2."""

    envs: list[str]
    model: str
    init: str | None = Field(default=None, description="start from this checkpoint, also the frozen reference")
    split: str = "train"
    tasks: int | None = Field(default=None, ge=1)
    steps: int = Field(default=100, ge=1)
    group: int = Field(default=8, ge=2)
    lr: float = Field(default=1e-6, gt=0)
    beta: float = Field(default=BETA, ge=0)
    epsilon: float = Field(default=CLIP_EPSILON, gt=0)
    gamma_turn: float = Field(default=GAMMA_TURN, ge=0, le=1)
    temperature: float = Field(default=0.7, gt=0)
    top_p: float = Field(default=0.95, gt=0, le=1)
    max_new_tokens: int = Field(default=64, ge=1)
    attempts: int | None = Field(default=None, ge=1)
    updates: int = Field(default=1, ge=1, description="gradient steps per group of rollouts (μ)")
    constrain_to_actions: bool = Field(default=False, description="sample only the codec's enumerated actions")
    history_images: int = Field(default=3, ge=0)
    save_every: int = Field(default=10, ge=1)
    seed: int = 0
    device: str = "cpu"
    dtype: str = "float32"
    env_options: dict[str, dict[str, Any]] = Field(default_factory=dict)


@dataclass
class Turn:
    encoded: Encoded
    ids: list[int]  # the policy's tokens of this turn (with end-of-turn when it finished)


class RolloutPolicy:
    """The policy seen by the runner during GRPO: samples like `hf` and keeps each turn's prompt and tokens."""

    uses_images = True

    def __init__(self, chat: ChatModel, config: GRPOConfig) -> None:
        self.chat, self.config = chat, config
        self.turns: dict[str, Turn] = {}  # by the decision's id
        self._choices: dict[str, list[list[int]]] = {}

    def choices(self, request: DecisionRequest) -> list[list[int]] | None:
        if not self.config.constrain_to_actions:
            return None
        if request.env not in self._choices:
            if not isinstance(request.codec, EnumerableCodec):
                raise ValueError(f"{request.env}'s codec does not enumerate its actions; drop constrain_to_actions")
            texts = [request.codec.format(a) for a in request.codec.actions()]
            self._choices[request.env] = [self.chat.reply_ids(t, finished=True) for t in texts]
        return self._choices[request.env]

    def propose(self, requests: Sequence[DecisionRequest], n: int) -> list[list[str]]:
        prompts = [vla_prompt(r) for r in requests]
        encoded = [self.chat.encode(p, reserve=self.config.max_new_tokens) for p in prompts]
        rows = self.chat.generate_ids(
            prompts, n=n, temperature=self.config.temperature, top_p=self.config.top_p,
            max_new_tokens=self.config.max_new_tokens, seeds=[r.seed for r in requests],
            encoded=encoded, choices=self.choices(requests[0]),
        )
        eos = self.chat.tokenizer.eos_token_id
        for request, enc, samples in zip(requests, encoded, rows):
            ids = samples[0]
            finished = len(ids) < self.config.max_new_tokens
            self.turns[request.decision_id] = Turn(encoded=enc, ids=ids + [eos] if finished else ids)
        return [[self.chat.tokenizer.decode(s, skip_special_tokens=True) for s in samples] for samples in rows]


def turn_rewards(record: EpisodeRecord, job: EpisodeJob) -> tuple[list[str], list[float]]:
    """The decision ids (as the runner named the requests) and per-turn rewards r_{i,k} of one played episode."""
    keys, rewards = [], []
    for attempt in record.attempts:
        steps = attempt.steps or [attempt]
        for s, step in enumerate(steps):
            keys.append(decision_id(job, attempt.index, s))
            rewards.append(1.0 if step.solved else 0.0)
    return keys, rewards


def token_logprobs(model, chat: ChatModel, turns: Sequence[Turn], temperature: float) -> tuple[torch.Tensor, torch.Tensor]:
    """log π(o_t) of each turn's policy tokens (rows right-aligned, mask 1 on policy tokens only)."""
    inputs = chat.collate([t.encoded for t in turns], [t.ids for t in turns])
    logits = model(**inputs).logits.float() / temperature
    width, longest = inputs["input_ids"].shape[1], max(len(t.ids) for t in turns)
    predicting = logits[:, width - longest - 1:width - 1]
    targets = inputs["input_ids"][:, width - longest:]
    logp = torch.log_softmax(predicting, -1).gather(-1, targets[..., None])[..., 0]
    mask = torch.zeros_like(logp)
    for j, turn in enumerate(turns):
        mask[j, longest - len(turn.ids):] = 1.0
    return logp * mask, mask


class Trainer:
    def __init__(self, config: GRPOConfig, out: pathlib.Path) -> None:
        self.config, self.out = config, pathlib.Path(out)
        state_path = self.out / "state.json"
        self.step = 0
        start = init_model(config.init) if config.init else config.model
        source = start
        if state_path.exists():
            state = json.loads(state_path.read_text())
            for key in ("model", "init"):
                if state["config"].get(key) != getattr(config, key):
                    raise ValueError(f"{self.out} was trained from {key}={state['config'].get(key)}, "
                                     f"not {getattr(config, key)}")
            self.step, source = int(state["step"]), str(self.out / "model")
        self.chat = ChatModel(source, device=config.device, dtype=config.dtype)
        reference = self.chat if source == start else ChatModel(start, config.device, config.dtype)
        self.reference = copy.deepcopy(reference.model).eval().requires_grad_(False)
        self.chat.model.train()
        self.optimizer = torch.optim.AdamW(self.chat.model.parameters(), lr=config.lr)
        if self.step:
            _load_optimizer(self.optimizer, self.out / "optimizer.safetensors")
        self.policy = RolloutPolicy(self.chat, config)
        self.tasks = [(env, task) for env in config.envs for task in self._task_ids(env)]
        self.envs = {env: [self._make(env) for _ in range(config.group)] for env in config.envs}

    def _make(self, env: str):
        made = registry().make_environment(env, **self.config.env_options.get(env, {}))
        made.record_keyframes = True
        return made

    def _task_ids(self, env: str) -> list[str]:
        ids = self._make(env).task_ids(self.config.split)
        return ids[: self.config.tasks] if self.config.tasks else ids

    def rollouts(self, env: str, task_id: str) -> list[tuple[list[Turn], list[float], bool]]:
        """G episodes of one task, played in lockstep by the core's runner."""
        self.policy.turns.clear()
        jobs = [EpisodeJob(env=env, task_id=task_id, run=g, seed=derive_seed(self.config.seed, "grpo", self.step, g),
                           attempts=self.config.attempts) for g in range(self.config.group)]
        agent = AgentConfig(policy="hf", history_images=self.config.history_images)
        games = [play_episode(e, job, Agent(config=SearchConfig()), agent)
                 for e, job in zip(self.envs[env], jobs)]
        self.chat.model.eval()
        with torch.no_grad():
            records = drive(games, self.policy, None)
        self.chat.model.train()
        group = []
        for job, record in zip(jobs, records):
            if isinstance(record, BaseException):
                raise record
            keys, rewards = turn_rewards(record, job)
            group.append(([self.policy.turns[k] for k in keys], rewards, record.solved))
        return group

    def train_step(self) -> dict[str, Any]:
        env, task_id = self.tasks[self.step % len(self.tasks)]
        group = self.rollouts(env, task_id)
        advantages = turn_advantages([rewards for _, rewards, _ in group], self.config.gamma_turn)
        turns = [turn for trajectory, _, _ in group for turn in trajectory]
        adv = torch.tensor([a for per_turn in advantages for a in per_turn], device=self.chat.device)
        stats = {"loss": 0.0, "kl": None, "clip_fraction": None, "updated": bool(adv.abs().sum() > 0)}
        if stats["updated"]:  # a group without spread contributes no gradient (SPEC §7), nor a KL-only step
            with torch.no_grad():
                logp_old, mask = token_logprobs(self.chat.model, self.chat, turns, self.config.temperature)
                logp_ref, _ = token_logprobs(self.reference, self.chat, turns, self.config.temperature)
            for _ in range(self.config.updates):
                logp, _ = token_logprobs(self.chat.model, self.chat, turns, self.config.temperature)
                parts = grpo_loss(logp, logp_old, logp_ref, adv, mask, group_size=len(group),
                                  epsilon=self.config.epsilon, beta=self.config.beta)
                self.optimizer.zero_grad()
                parts.loss.backward()
                self.optimizer.step()
            stats.update(loss=parts.loss.item(), kl=parts.kl, clip_fraction=parts.clip_fraction)
        self.step += 1
        row = {
            "step": self.step, "env": env, "task_id": task_id,
            "reward": sum(sum(r) for _, r, _ in group) / len(group),
            "solved": sum(s for _, _, s in group) / len(group),
            "turns": len(turns), **stats,
        }
        with open(self.out / "progress.jsonl", "a", encoding="utf-8") as handle:
            handle.write(json.dumps(row) + "\n")
        if self.step % self.config.save_every == 0 or self.step == self.config.steps:
            self.save()
        return row

    def save(self) -> None:
        """Model (safetensors), optimizer state (safetensors) and the step, written before `state.json` names them."""
        self.chat.save(self.out / "model")
        _save_optimizer(self.optimizer, self.out / "optimizer.safetensors")
        tmp = self.out / "state.json.tmp"
        tmp.write_text(json.dumps({"method": "grpo", "step": self.step, "config": self.config.model_dump()}, indent=1))
        tmp.replace(self.out / "state.json")


def init_model(init: str | pathlib.Path) -> str:
    """The model folder of an `--init` checkpoint: its `model/` (an SFT or GRPO output folder), or the folder itself."""
    path = pathlib.Path(init)
    return str(path / "model") if (path / "model" / "config.json").exists() else str(path)


def train_policy(config: GRPOConfig, out: pathlib.Path, on_step: Callable[[dict], None] | None = None) -> dict:
    """Run GRPO up to `config.steps` (continuing a checkpoint in `out`); returns the reward figures."""
    pathlib.Path(out).mkdir(parents=True, exist_ok=True)
    trainer = Trainer(config, out)
    rows = []
    while trainer.step < config.steps:
        rows.append(trainer.train_step())
        if on_step:
            on_step(rows[-1])
    return {"steps": trainer.step, "rewards": [r["reward"] for r in rows], "out": str(out)}


def _save_optimizer(optimizer: torch.optim.Optimizer, path: pathlib.Path) -> None:
    state = optimizer.state_dict()
    tensors = {f"{pid}/{key}": value.contiguous() for pid, entry in state["state"].items()
               for key, value in entry.items() if isinstance(value, torch.Tensor)}
    save_file(tensors, str(path), metadata={"param_groups": json.dumps(state["param_groups"])})


def _load_optimizer(optimizer: torch.optim.Optimizer, path: pathlib.Path) -> None:
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as handle:
        groups = json.loads(handle.metadata()["param_groups"])
    state: dict[int, dict[str, torch.Tensor]] = {}
    for name, value in load_file(str(path)).items():
        pid, key = name.split("/")
        state.setdefault(int(pid), {})[key] = value
    optimizer.load_state_dict({"state": state, "param_groups": groups})
