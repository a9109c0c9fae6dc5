"""Policy SFT moves the tiny random Qwen2.5-VL, and GRPO from that SFT checkpoint keeps it: parse rate and answer loss
on held-out tasks before SFT, after SFT and after GRPO, in one invocation.

An expert stand-in (MOCK policy + oracle world model, `icprl bench`) plays the first `--tasks` train tasks and the first
`--heldout` test tasks of the env; the solved episodes become multi-attempt conversations
(`icprl_models_hf.sft_data.from_runs`). The tiny random model's tokenizer learns its merges from the train
conversations' texts (`icprl_models_hf.tiny`: a byte-level BPE with Qwen2's pre-tokenizer, as a real model has, so
prompts are about 4x shorter than in bytes); the model is fine-tuned on the train conversations
(`icprl_models_hf.sft.train_sft`), then trained by Turn-Aware GRPO from that checkpoint (`--init`: the SFT model is
also the frozen reference, so the first update's KL is 0). Before SFT, after SFT and after GRPO, on the held-out tasks:
- parse rate: the `hf` policy plays them (`icprl bench --policy hf`, policy only, `--attempts` attempts, sampled at the
  policy's defaults, temperature 0.7 and top-p 0.95); the share of its answers that the task's codec parses as an
  action (a few that do not are printed with the codec's reason);
- accepted: the share the simulator also accepted (`valid` in the records: PHYRE rejects a well-formed ball that does
  not fit the scene or overlaps an object), beside the expert's own share on the same tasks (every MOCK answer, where
  the model imitates the answers of solved episodes only, so it may accept more);
- answer loss: the mean answer-token loss (L_SFT) over the turns of the held-out conversations.

    python benchmarks/hf_sft.py [--env phyre] [--tasks 40] [--heldout 16] [--epochs 12] [--lr 1e-3] [--schedule linear]
                                [--grpo-steps 8] [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

import torch

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.env import start
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.plugins import registry
from icprl_core.protocols import InvalidAction
from icprl_core.results import EPISODES, ResultsFile
from icprl_models_hf.chat import ChatModel
from icprl_models_hf.sft import SFTConfig, encode_turns, mean_answer_loss, train_sft, training_turns
from icprl_models_hf.sft_data import from_runs, load_conversations
from icprl_models_hf.tiny import save_tiny_qwen
from icprl_models_hf.train_policy import GRPOConfig, train_policy

SHOWN_FAILURES = 3


def expert_run(env: str, split: str, tasks: int, samples: int, out: pathlib.Path) -> pathlib.Path:
    agent = AgentConfig(policy="mock", world_model="oracle", search=SearchConfig(samples=samples, budget=4))
    run_bench(BenchConfig(envs=[env], split=split, tasks=tasks, agent=agent), out)
    return out


def answer_shares(run: pathlib.Path) -> tuple[float, float, list[str]]:
    """(parsed, accepted, a few failures) over every answer of a run: the share its task's codec parses, the share
    the simulator accepted, and `repr(answer) -> reason` of the first answers that do not parse."""
    records = ResultsFile(run / EPISODES).load()
    errors = [r.error for r in records if r.error]
    if errors:
        raise RuntimeError(errors[0])
    envs, parsed, accepted, answers, failures = {}, 0, 0, 0, []
    for record in records:
        env = envs.setdefault(record.env, registry().make_environment(record.env))
        start(env, record.task_id, record.seed)  # the codec is the task's (I-PHYRE's block count, say)
        for step in (s for a in record.attempts for s in (a.steps or [a])):
            answers += 1
            accepted += step.valid
            try:
                env.codec.parse(step.action_text)
                parsed += 1
            except InvalidAction as exc:
                failures.append(f"{step.action_text!r} -> {exc}")
    return parsed / answers, accepted / answers, failures[:SHOWN_FAILURES]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="phyre")
    parser.add_argument("--tasks", type=int, default=40, help="train tasks the expert plays (SFT data, GRPO tasks)")
    parser.add_argument("--heldout", type=int, default=16, help="test tasks (parse rate and loss)")
    parser.add_argument("--samples", type=int, default=16, help="the expert's MOCK samples per decision")
    parser.add_argument("--attempts", type=int, default=3, help="attempts of the hf policy per task")
    parser.add_argument("--epochs", type=int, default=12)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--batch-size", type=int, default=1)
    parser.add_argument("--schedule", choices=["constant", "linear"], default="linear", help="SFT's learning rate")
    parser.add_argument("--grpo-steps", type=int, default=8)
    parser.add_argument("--grpo-group", type=int, default=4)
    parser.add_argument("--grpo-lr", type=float, default=1e-4)
    parser.add_argument("--max-new-tokens", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    started = time.perf_counter()

    def elapsed() -> str:
        return f"({time.perf_counter() - started:.0f} s)"

    with tempfile.TemporaryDirectory() as scratch:
        root = pathlib.Path(scratch)
        train_run = expert_run(args.env, "train", args.tasks, args.samples, root / "expert-train")
        held_run = expert_run(args.env, "test", args.heldout, args.samples, root / "expert-heldout")
        train_set = from_runs([train_run], root / "sft-train")
        held_set = from_runs([held_run], root / "sft-heldout")
        _, expert_accepted, _ = answer_shares(held_run)
        print(f"{args.env}: {train_set['conversations']} train conversations ({train_set['turns']} turns) from "
              f"{args.tasks} tasks; {held_set['conversations']} held-out ({held_set['turns']} turns) from "
              f"{args.heldout} test tasks; the expert's answers there: {expert_accepted:.1%} accepted  {elapsed()}",
              flush=True)
        corpus = [text for c in load_conversations(root / "sft-train") for t in c.turns
                  for text in (t.system, t.text, t.answer)]
        tiny = save_tiny_qwen(root / "tiny", seed=0, corpus=corpus)
        held_turns = training_turns(root / "sft-heldout")
        figures = {}

        def measure(model: pathlib.Path, stage: str) -> float:
            chat = ChatModel(model)
            loss = mean_answer_loss(chat, encode_turns(chat, held_turns))
            del chat
            agent = AgentConfig(policy="hf", policy_options={"model": str(model), "max_new_tokens": args.max_new_tokens})
            run = root / f"hf-{stage}"
            run_bench(BenchConfig(envs=[args.env], split="test", tasks=args.heldout, attempts=args.attempts,
                                  agent=agent), run)
            parsed, accepted, failures = answer_shares(run)
            figures[stage] = {"parse_rate": parsed, "accepted": accepted, "answer_loss": loss}
            print(f"{stage}: parse rate {parsed:.1%} (accepted {accepted:.1%}), held-out answer loss {loss:.3f}  "
                  f"{elapsed()}", flush=True)
            for failure in failures:
                print(f"  not parsed: {failure}")
            return parsed

        measure(tiny, "before")
        sft = SFTConfig(data=str(root / "sft-train"), model=str(tiny), epochs=args.epochs, lr=args.lr,
                        schedule=args.schedule, batch_size=args.batch_size, save_every=10**6)
        trained = train_sft(sft, root / "sft")
        losses = trained["losses"]
        print(f"SFT: {trained['steps']} steps over {trained['turns']} turns, train loss {losses[0]:.3f} -> "
              f"{losses[-1]:.3f}  {elapsed()}", flush=True)
        after_sft = measure(root / "sft" / "model", "sft")
        grpo = GRPOConfig(envs=[args.env], model=str(tiny), init=str(root / "sft"), tasks=args.tasks,
                          steps=args.grpo_steps, group=args.grpo_group, attempts=args.attempts, lr=args.grpo_lr,
                          max_new_tokens=args.max_new_tokens, save_every=10**6)
        rows = []
        train_policy(grpo, root / "grpo", on_step=rows.append)
        updated = [r for r in rows if r["updated"]]
        kl = ", ".join(f"{r['kl']:.4f}" for r in updated) or "none"
        print(f"GRPO from SFT: {len(rows)} steps of {args.grpo_group} rollouts, {len(updated)} with an update "
              f"(KL to the SFT reference at each: {kl}), mean reward {sum(r['reward'] for r in rows) / len(rows):.3f}  "
              f"{elapsed()}", flush=True)
        after_grpo = measure(root / "grpo" / "model", "grpo")
        print(json.dumps({"env": args.env, **{f"{k}_{stage}": v for stage, f in figures.items() for k, v in f.items()},
                          "expert_accepted": expert_accepted, "train_conversations": train_set["conversations"],
                          "train_turns": train_set["turns"], "sft_steps": trained["steps"],
                          "grpo_updates": len(updated), "seconds": round(time.perf_counter() - started)}))
    sys.exit(0 if min(after_sft, after_grpo) >= 0.9 else 1)


if __name__ == "__main__":
    main()
