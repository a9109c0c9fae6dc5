"""Policy SFT moves the tiny random Qwen2.5-VL: parse rate and answer-token loss on held-out tasks, before and after.

One invocation: an expert stand-in (MOCK policy + oracle world model, `icprl bench`) plays the first `--tasks` train
tasks and the first `--heldout` test tasks of the env; the solved episodes become multi-attempt conversations
(`icprl_models_hf.sft_data.from_runs`); the tiny random model is fine-tuned on the train conversations
(`icprl_models_hf.sft.train_sft`). Before and after, on the held-out tasks:
- parse rate: the `hf` policy plays them (`icprl bench --policy hf`, policy only, `--attempts` attempts, sampled at
  the policy's defaults, temperature 0.7 and top-p 0.95); the share of attempts whose answer parses as a valid action;
- answer loss: the mean answer-token loss (L_SFT) over the turns of the held-out conversations.

    python benchmarks/hf_sft.py [--env phyre] [--tasks 40] [--heldout 8] [--epochs 6] [--lr 2e-3]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.results import EPISODES, ResultsFile
from icprl_models_hf.chat import ChatModel
from icprl_models_hf.sft import SFTConfig, encode_turns, mean_answer_loss, train_sft, training_turns
from icprl_models_hf.sft_data import from_runs
from icprl_models_hf.tiny import save_tiny_qwen


def expert_run(env: str, split: str, tasks: int, samples: int, out: pathlib.Path) -> pathlib.Path:
    agent = AgentConfig(policy="mock", world_model="oracle", search=SearchConfig(samples=samples, budget=4))
    run_bench(BenchConfig(envs=[env], split=split, tasks=tasks, agent=agent), out)
    return out


def parse_rate(env: str, model: pathlib.Path, tasks: int, attempts: int, max_new_tokens: int,
               out: pathlib.Path) -> float:
    """Share of the hf policy's attempts on the held-out tasks whose answer is a valid action."""
    agent = AgentConfig(policy="hf", policy_options={"model": str(model), "max_new_tokens": max_new_tokens})
    run_bench(BenchConfig(envs=[env], split="test", tasks=tasks, attempts=attempts, agent=agent), out)
    records = ResultsFile(out / EPISODES).load()
    errors = [r.error for r in records if r.error]
    if errors:
        raise RuntimeError(errors[0])
    answers = [a for r in records for a in r.attempts]
    return sum(a.valid for a in answers) / len(answers)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="phyre")
    parser.add_argument("--tasks", type=int, default=40, help="train tasks the expert plays")
    parser.add_argument("--heldout", type=int, default=8, help="test tasks (parse rate and loss)")
    parser.add_argument("--samples", type=int, default=16, help="the expert's MOCK samples per decision")
    parser.add_argument("--attempts", type=int, default=3, help="attempts of the hf policy per held-out task")
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--max-new-tokens", type=int, default=32)
    args = parser.parse_args()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        root = pathlib.Path(scratch)
        tiny = save_tiny_qwen(root / "tiny", seed=0)
        train_run = expert_run(args.env, "train", args.tasks, args.samples, root / "expert-train")
        held_run = expert_run(args.env, "test", args.heldout, args.samples, root / "expert-heldout")
        train_set = from_runs([train_run], root / "sft-train")
        held_set = from_runs([held_run], root / "sft-heldout")
        print(f"{args.env}: {train_set['conversations']} train conversations ({train_set['turns']} turns) from "
              f"{args.tasks} tasks; {held_set['conversations']} held-out ({held_set['turns']} turns) from "
              f"{args.heldout} test tasks  ({time.perf_counter() - started:.0f} s)", flush=True)

        def figures(model: pathlib.Path, tag: str) -> tuple[float, float]:
            chat = ChatModel(model)
            loss = mean_answer_loss(chat, encode_turns(chat, training_turns(root / "sft-heldout")))
            del chat
            rate = parse_rate(args.env, model, args.heldout, args.attempts, args.max_new_tokens, root / f"hf-{tag}")
            return rate, loss

        rate_before, loss_before = figures(tiny, "before")
        print(f"before: parse rate {rate_before:.1%}, held-out answer loss {loss_before:.3f}  "
              f"({time.perf_counter() - started:.0f} s)", flush=True)
        config = SFTConfig(data=str(root / "sft-train"), model=str(tiny), epochs=args.epochs, lr=args.lr,
                           batch_size=args.batch_size, save_every=10**6)
        trained = train_sft(config, root / "sft-ckpt")
        losses = trained["losses"]
        print(f"SFT: {trained['steps']} steps over {trained['turns']} turns, train loss {losses[0]:.3f} -> "
              f"{losses[-1]:.3f}  ({time.perf_counter() - started:.0f} s)", flush=True)
        rate_after, loss_after = figures(root / "sft-ckpt" / "model", "after")
        print(f"after:  parse rate {rate_after:.1%}, held-out answer loss {loss_after:.3f}  "
              f"({time.perf_counter() - started:.0f} s)")
        print(json.dumps({"env": args.env, "parse_rate_before": rate_before, "parse_rate_after": rate_after,
                          "answer_loss_before": loss_before, "answer_loss_after": loss_after,
                          "train_conversations": train_set["conversations"], "train_turns": train_set["turns"],
                          "steps": trained["steps"], "seconds": round(time.perf_counter() - started)}))
    sys.exit(0 if rate_after >= 0.9 else 1)


if __name__ == "__main__":
    main()
