"""benchmarks/agent_comparison.py as a user runs it: each agent's line states its ratio to MOCK policy-only and its
share of the MOCK to MOCK + oracle gap only where the invocation ran those baselines, computed from their runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("icprl_models_torch")

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "agent_comparison.py"


def compare(out: Path, agents: str) -> list[str]:
    done = subprocess.run([sys.executable, str(SCRIPT), "--env", "phyre", "--tasks", "3", "--runs", "1", "--workers",
                           "1", "--samples", "4", "--budget", "4", "--agents", agents, "--out", str(out)],
                          capture_output=True, text=True, cwd=out.parent)
    assert done.returncode == 0, done.stderr
    return [line for line in done.stdout.splitlines() if line.startswith("  ") and not line.startswith("  paper")]


def last(out: Path, label: str) -> tuple[float, float]:
    rates = json.loads((out / label / "summary.json").read_text())["phyre"]["success_rate_at"]
    return rates["1"], rates["10"]


def test_ratios_read_mock_s_row_wherever_it_is_and_only_when_it_ran(tmp_path):
    out = tmp_path / "with"
    found = compare(out, "torch,mock+oracle,mock")
    assert len(found) == 3
    lines = dict(zip(["torch", "mock+oracle", "mock"], found))
    (m1, m10), (t1, t10), (o1, o10) = last(out, "mock"), last(out, "torch"), last(out, "mock+oracle")
    assert m10 > 0  # MOCK solves some of the three tasks in ten attempts, so the ratios are numbers
    assert f"S.R.@10 {100 * t10:6.2f}% ({t10 / m10:.2f}x MOCK)" in lines["torch"]
    assert f"({o10 / m10:.2f}x MOCK)" in lines["mock+oracle"] and "(1.00x MOCK)" in lines["mock"]
    if o10 > m10:
        assert f"closes {100 * (t10 - m10) / (o10 - m10):.0f}% of the MOCK to MOCK+oracle gap" in lines["torch"]
    assert "gap" not in lines["mock"] and "gap" not in lines["mock+oracle"]
    alone = compare(tmp_path / "without", "torch")
    assert len(alone) == 1 and "MOCK" not in alone[0] and f"S.R.@10 {100 * t10:6.2f}%" in alone[0]


def test_a_label_gives_its_world_model_s_options_too():
    import argparse
    import importlib.util

    spec = importlib.util.spec_from_file_location("agent_comparison", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        spec.loader.exec_module(script)
    finally:
        sys.path.remove(str(SCRIPT.parent))
    args = argparse.Namespace(invalid_share=0.1, torch_all="all", strategy=None, samples=32, budget=32)
    config = script.agent("mock+torch-all:model=all-ensemble", args)
    assert (config.policy, config.policy_options) == ("mock", {"invalid_share": 0.1})
    assert (config.world_model, config.world_model_options) == ("torch", {"model": "all-ensemble"})
    assert script.agent("torch:repel=0+torch-all", args).world_model_options == {"model": "all"}
    for bad in ("mock+", "mock+torch-all:model", "+oracle"):
        with pytest.raises(ValueError, match="--agents"):
            script.agent(bad, args)
