"""`icprl train-policy --method sft`: supervised fine-tuning of a local VLM policy on `icprl-sft-v1` conversations.

The paper's first training stage (SPEC §7). Each turn of a conversation is one training row: its prompt (rebuilt from
the dataset as `vla_prompt` built it for the runner, encoded as the `hf` policy encodes it) followed by its answer
tokens and end-of-turn; the loss is the mean negative log-likelihood of the answer tokens alone (prompt, observation
and history tokens are context, mask 0), averaged over the turns of a batch:

    L_SFT = 1/|B| Σ_{turns j ∈ B} 1/|o_j| Σ_{t ∈ o_j} −log π_θ(o_{j,t} | prompt_j, o_{j,<t})

`loss_on="solving"` keeps only each conversation's solving turn (the failed attempts stay in its prompt as history).
Turns are shuffled per epoch from (seed, epoch), so a resumed run sees the same order. Checkpoints (every
`save_every` steps and at the end): `model/` (a full model folder in safetensors, which `--policy hf --model` and
`--init` load; with LoRA the adapter merged in), `adapter/` (LoRA only, what resume loads), `optimizer.safetensors`,
`state.json` (step, config) and `progress.jsonl`. LoRA goes through `peft` (`lora=True`: rank 16, α 32 on the
attention projections by default); the default is the full model.
"""

from __future__ import annotations

import copy
import json
import pathlib
import random
from collections.abc import Callable, Sequence
from typing import Any, Literal

import torch
from pydantic import BaseModel, Field

from icprl_models_hf.chat import BadOption, ChatModel
from icprl_models_hf.sft_data import load_conversations, turn_prompt
from icprl_models_hf.train_policy import Turn, _load_optimizer, _save_optimizer, token_logprobs

LORA_TARGETS = ["q_proj", "k_proj", "v_proj", "o_proj"]


class SFTConfig(BaseModel):
    data: str
    model: str
    epochs: int = Field(default=3, ge=1)
    steps: int | None = Field(default=None, ge=1, description="stop after this many steps (default: all epochs)")
    lr: float = Field(default=1e-5, gt=0)
    schedule: Literal["constant", "linear"] = Field(
        default="constant", description="linear: the rate falls from lr to 0 over the run's steps")
    batch_size: int = Field(default=4, ge=1, description="turns per gradient step")
    loss_on: Literal["all", "solving"] = "all"
    lora: bool = False
    lora_rank: int = Field(default=16, ge=1)
    lora_alpha: float = Field(default=32.0, gt=0)
    lora_dropout: float = Field(default=0.05, ge=0, lt=1)
    lora_targets: list[str] = Field(default_factory=lambda: list(LORA_TARGETS))
    save_every: int = Field(default=50, ge=1)
    seed: int = 0
    device: str = "cpu"
    dtype: str = "float32"
    max_context: int | None = Field(default=None, ge=1)


def training_turns(data: pathlib.Path, loss_on: str = "all") -> list[tuple[Any, str]]:
    """(prompt, answer) of every turn the loss covers, in dataset order."""
    rows = []
    for conversation in load_conversations(data):
        turns = conversation.turns if loss_on == "all" else [t for t in conversation.turns if t.solved]
        rows += [(turn_prompt(data, t), t.answer) for t in turns]
    if not rows:
        raise ValueError(f"{data}: the dataset has no turns to train on")
    return rows


def encode_turns(chat: ChatModel, rows: Sequence[tuple[Any, str]]) -> list[Turn]:
    """Each (prompt, answer) as the policy sees it: the encoded prompt and the answer's tokens with end-of-turn."""
    turns = []
    for prompt, answer in rows:
        ids = chat.reply_ids(answer, finished=True)
        turns.append(Turn(encoded=chat.encode(prompt, reserve=len(ids)), ids=ids))
    return turns


def answer_loss(model, chat: ChatModel, turns: Sequence[Turn]) -> torch.Tensor:
    """L_SFT of a batch of turns (module docstring)."""
    logp, mask = token_logprobs(model, chat, turns, temperature=1.0)
    return -(logp.sum(-1) / mask.sum(-1).clamp(min=1)).mean()


@torch.no_grad()
def mean_answer_loss(chat: ChatModel, turns: Sequence[Turn], batch_size: int = 4) -> float:
    """The mean per-turn answer-token loss over `turns` (evaluation mode, no gradient)."""
    was_training = chat.model.training
    chat.model.eval()
    total = 0.0
    for at in range(0, len(turns), batch_size):
        chunk = turns[at:at + batch_size]
        total += answer_loss(chat.model, chat, chunk).item() * len(chunk)
    chat.model.train(was_training)
    return total / len(turns)


class SFTTrainer:
    def __init__(self, config: SFTConfig, out: pathlib.Path) -> None:
        self.config, self.out = config, pathlib.Path(out)
        self.step = 0
        state_path = self.out / "state.json"
        resumed = state_path.exists()
        if resumed:
            state = json.loads(state_path.read_text())
            saved = state["config"]
            for key in ("model", "data", "lora"):
                if saved.get(key) != getattr(config, key):
                    raise ValueError(f"{self.out} was trained with {key}={saved.get(key)}, not {getattr(config, key)}")
            self.step = int(state["step"])
        source = self.out / "model" if resumed and not config.lora else config.model
        self.chat = ChatModel(source, device=config.device, dtype=config.dtype, max_context=config.max_context)
        if config.lora:
            self.chat.model = _with_lora(self.chat.model, config, self.out / "adapter" if resumed else None)
        self.chat.model.train()
        trainable = [p for p in self.chat.model.parameters() if p.requires_grad]
        self.optimizer = torch.optim.AdamW(trainable, lr=config.lr)
        if resumed:
            _load_optimizer(self.optimizer, self.out / "optimizer.safetensors")
        self.turns = encode_turns(self.chat, training_turns(pathlib.Path(config.data), config.loss_on))
        self.per_epoch = -(-len(self.turns) // config.batch_size)
        self.total = min(config.steps or self.per_epoch * config.epochs, self.per_epoch * config.epochs)

    def batch(self, step: int) -> list[Turn]:
        """The turns of a step: epoch e's order is a shuffle seeded by (seed, e), the same on resume."""
        epoch, at = divmod(step, self.per_epoch)
        order = list(range(len(self.turns)))
        random.Random(f"{self.config.seed}/{epoch}").shuffle(order)
        size = self.config.batch_size
        return [self.turns[i] for i in order[at * size:(at + 1) * size]]

    def rate(self, step: int) -> float:
        """The learning rate of a step (0-based): `lr`, or with the linear schedule lr·(1 − step/total)."""
        if self.config.schedule == "constant":
            return self.config.lr
        return self.config.lr * (1 - step / self.total)

    def train_step(self) -> dict[str, Any]:
        loss = answer_loss(self.chat.model, self.chat, self.batch(self.step))
        lr = self.rate(self.step)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.step += 1
        row = {"step": self.step, "epoch": (self.step - 1) // self.per_epoch + 1, "loss": loss.item(), "lr": lr}
        with open(self.out / "progress.jsonl", "a", encoding="utf-8") as handle:
            handle.write(json.dumps(row) + "\n")
        if self.step % self.config.save_every == 0 or self.step == self.total:
            self.save()
        return row

    def save(self) -> None:
        """The model folder (LoRA merged in), the adapter, the optimizer, then `state.json` naming the step."""
        if self.config.lora:
            self.chat.model.save_pretrained(self.out / "adapter")
            peft_model = self.chat.model
            self.chat.model = copy.deepcopy(peft_model).merge_and_unload()
            try:
                self.chat.save(self.out / "model")
            finally:
                self.chat.model = peft_model
        else:
            self.chat.save(self.out / "model")
        _save_optimizer(self.optimizer, self.out / "optimizer.safetensors")
        tmp = self.out / "state.json.tmp"
        tmp.write_text(json.dumps({"method": "sft", "step": self.step, "config": self.config.model_dump()}, indent=1))
        tmp.replace(self.out / "state.json")


def _with_lora(model, config: SFTConfig, adapter: pathlib.Path | None):
    try:
        from peft import LoraConfig, PeftModel, get_peft_model
    except ImportError as exc:
        raise BadOption(f"lora needs peft (pip install peft): {exc}") from None
    if adapter is not None:
        return PeftModel.from_pretrained(model, adapter, is_trainable=True)
    lora = LoraConfig(r=config.lora_rank, lora_alpha=config.lora_alpha, lora_dropout=config.lora_dropout,
                      target_modules=config.lora_targets)
    return get_peft_model(model, lora)


def train_sft(config: SFTConfig, out: pathlib.Path, on_step: Callable[[dict], None] | None = None) -> dict:
    """Run SFT to the end of its epochs (or `steps`), continuing a checkpoint in `out`; returns the figures."""
    pathlib.Path(out).mkdir(parents=True, exist_ok=True)
    trainer = SFTTrainer(config, out)
    rows = []
    while trainer.step < trainer.total:
        rows.append(trainer.train_step())
        if on_step:
            on_step(rows[-1])
    return {"method": "sft", "steps": trainer.step, "turns": len(trainer.turns),
            "losses": [r["loss"] for r in rows], "out": str(out), "model": str(pathlib.Path(out) / "model")}
