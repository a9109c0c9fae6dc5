"""The paper's main results (Table 3, "Overall Performance on DeepPHY"), as reported: one place for every figure the
reports and the viewer show beside measured runs.

The metric is the success rate S.R. in %, as the paper reports it over three runs: PHYRE and I-PHYRE at attempts 1 and
10 on their held-out test splits (the training domains), Pooltool at attempts 1 and 15; Kinetix, Angry Birds and Cut
the Rope have a single attempt, so their one column is the S.R. of that attempt (zero-shot, the target domains).
`tests/test_paper.py` checks every row against the paper's LaTeX source where it is on the machine.
"""

from __future__ import annotations

from dataclasses import dataclass

# Table 3's columns, in its order: (env, attempt k of S.R.@k)
COLUMNS: tuple[tuple[str, int], ...] = (
    ("phyre", 1), ("phyre", 10), ("iphyre", 1), ("iphyre", 10), ("kinetix", 1),
    ("pooltool", 1), ("pooltool", 15), ("angrybirds", 1), ("cutrope", 1),
)
METRIC = "S.R. (%), mean of 3 runs, at the attempt named; one-attempt envs: the S.R. of their single attempt"


@dataclass(frozen=True)
class PaperRow:
    """One row of Table 3: its number (#01 ...), the group it sits in, its policy and world model (None: policy only,
    no search), and S.R. in % in `COLUMNS` order."""

    row: int
    group: str
    policy: str
    world_model: str | None
    values: tuple[float, ...]

    def rates(self, env: str) -> dict[int, float]:
        """S.R. in % at each attempt the paper reports for `env` ({} for an env not in the table)."""
        return {k: v for (e, k), v in zip(COLUMNS, self.values) if e == env}

    @property
    def label(self) -> str:
        return self.policy + (f" + {self.world_model}" if self.world_model else "")


_OPEN, _CLOSED = "open-source", "closed-source"
_FT3, _FT7 = "fine-tuned Qwen2.5-VL-3B", "fine-tuned Qwen2.5-VL-7B"


def _ours(base: str, env: str, method: str, group: str, n: int, policy_only: tuple, full: tuple) -> list[PaperRow]:
    """A policy-only row and its full row (the same policy with the world model trained on the same envs)."""
    policy = f"{base} ({env} {method})"
    return [PaperRow(n, group, policy, None, policy_only), PaperRow(n + 1, group, policy, f"{base} ({env})", full)]


TABLE3: tuple[PaperRow, ...] = (
    PaperRow(1, "", "MOCK", None, (1.50, 10.80, 23.33, 53.33, 21.40, 2.33, 48.00, 17.65, 11.36)),
    PaperRow(2, _OPEN, "Qwen-3B", None, (0.17, 5.85, 13.33, 16.67, 16.22, 0.00, 50.00, 17.65, 7.95)),
    PaperRow(3, _OPEN, "Qwen-7B", None, (0.67, 10.10, 32.42, 32.42, 13.51, 23.50, 26.50, 20.59, 9.09)),
    PaperRow(4, _OPEN, "Qwen-32B", None, (0.03, 8.70, 0.17, 5.60, 15.20, 0.00, 14.29, 26.47, 6.82)),
    PaperRow(5, _OPEN, "Qwen-72B", None, (2.43, 14.92, 13.33, 43.33, 14.86, 0.00, 18.00, 29.41, 13.64)),
    PaperRow(6, _OPEN, "Qwen-72B", "Qwen-72B", (1.78, 10.39, 10.00, 36.67, 12.16, 0.00, 14.00, 26.47, 11.50)),
    PaperRow(7, _CLOSED, "Claude 4.0 Opus", None, (1.73, 10.63, 36.67, 56.67, 23.20, 0.00, 49.00, 32.35, 26.14)),
    PaperRow(8, _CLOSED, "Claude 4.0 Opus", "Claude 4.0 Opus",
             (1.11, 7.44, 30.00, 50.00, 20.50, 0.00, 42.00, 29.41, 23.86)),
    PaperRow(9, _CLOSED, "Gemini-2.5-Pro", None, (2.17, 22.07, 20.00, 63.33, 24.10, 36.50, 68.00, 35.29, 22.73)),
    PaperRow(10, _CLOSED, "Gemini-2.5-Pro", "Gemini-2.5-Pro",
             (2.17, 12.33, 16.67, 53.33, 21.80, 25.00, 60.00, 29.41, 20.45)),
    PaperRow(11, _CLOSED, "GPT-o3", None, (3.03, 30.77, 30.00, 86.67, 26.89, 0.00, 25.67, 35.29, 18.18)),
    PaperRow(12, _CLOSED, "GPT-o3", "GPT-o3", (0.17, 25.60, 25.00, 76.67, 24.50, 0.00, 22.00, 29.41, 16.50)),
    *_ours("Qwen-3B", "P", "SFT", _FT3, 13, (1.33, 25.58, 20.00, 30.00, 13.70, 0.00, 51.00, 23.53, 10.23),
           (1.52, 28.69, 19.87, 32.45, 13.55, 0.00, 53.67, 26.47, 11.85)),
    *_ours("Qwen-3B", "I", "SFT", _FT3, 15, (0.33, 9.83, 23.33, 45.56, 9.60, 0.00, 43.00, 20.59, 7.80),
           (0.74, 11.88, 23.21, 47.34, 9.82, 0.00, 45.33, 23.53, 9.13)),
    *_ours("Qwen-3B", "P&I", "SFT", _FT3, 17, (10.42, 29.00, 20.00, 50.00, 15.07, 0.00, 57.00, 26.47, 11.60),
           (10.70, 33.56, 21.29, 52.91, 15.11, 0.00, 59.67, 32.35, 14.05)),
    *_ours("Qwen-3B", "P", "GRPO", _FT3, 19, (9.50, 29.03, 13.33, 26.67, 12.33, 0.00, 58.00, 26.47, 11.05),
           (9.85, 32.00, 12.78, 28.00, 12.33, 0.00, 61.00, 29.41, 12.98)),
    *_ours("Qwen-3B", "I", "GRPO", _FT3, 21, (0.17, 9.67, 36.67, 48.89, 8.20, 0.00, 50.00, 20.59, 7.75),
           (0.66, 13.48, 37.60, 51.00, 8.07, 0.00, 52.33, 23.53, 9.88)),
    *_ours("Qwen-3B", "P&I", "GRPO", _FT3, 23, (14.00, 34.50, 36.67, 60.00, 19.18, 0.00, 55.00, 29.41, 12.10),
           (14.11, 39.49, 35.66, 61.99, 19.45, 0.00, 57.33, 35.29, 15.80)),
    *_ours("Qwen-7B", "P", "SFT", _FT7, 25, (3.67, 36.13, 13.33, 19.33, 15.07, 2.00, 66.00, 38.24, 15.35),
           (3.40, 38.67, 13.57, 22.15, 15.31, 2.00, 67.33, 41.18, 17.50)),
    *_ours("Qwen-7B", "I", "SFT", _FT7, 27, (0.67, 9.33, 12.22, 50.00, 13.70, 1.00, 64.00, 23.53, 8.21),
           (0.82, 13.45, 11.34, 51.50, 13.49, 1.00, 66.67, 26.47, 10.36)),
    *_ours("Qwen-7B", "P&I", "SFT", _FT7, 29, (7.50, 42.67, 20.00, 63.33, 15.07, 2.00, 67.00, 41.18, 16.55),
           (7.95, 44.85, 21.41, 65.38, 14.88, 2.00, 69.00, 44.12, 19.33)),
    *_ours("Qwen-7B", "P", "GRPO", _FT7, 31, (13.00, 40.00, 16.67, 28.89, 13.70, 0.00, 66.00, 41.18, 16.10),
           (13.18, 43.66, 15.68, 30.00, 13.91, 0.00, 69.00, 44.12, 18.88)),
    *_ours("Qwen-7B", "I", "GRPO", _FT7, 33, (0.67, 8.33, 26.67, 86.67, 16.44, 0.00, 60.00, 23.53, 7.95),
           (0.67, 13.04, 27.82, 89.31, 16.44, 0.00, 63.00, 26.47, 10.15)),
    *_ours("Qwen-7B", "P&I", "GRPO", _FT7, 35, (14.63, 43.17, 13.33, 90.00, 19.18, 0.00, 69.00, 45.61, 17.05),
           (14.92, 45.56, 13.12, 93.33, 18.96, 0.00, 71.00, 47.06, 21.20)),
)

ENVS: tuple[str, ...] = tuple(dict.fromkeys(env for env, _ in COLUMNS))

# The MOCK row (#01), S.R. in % at the attempts the paper reports: shown beside measured rows (summary.md, report).
PAPER_MOCK: dict[str, dict[int, float]] = {env: TABLE3[0].rates(env) for env in ENVS}


def rows_for(env: str) -> list[dict]:
    """Table 3's rows for one env as plain data (the viewer's): row, group, policy, world model, label and S.R. in %
    per attempt the paper reports (keys are attempt numbers as strings, as in summary.json); [] for an env not in
    the table."""
    if env not in ENVS:
        return []
    return [{"row": r.row, "group": r.group, "policy": r.policy, "world_model": r.world_model, "label": r.label,
             "rates": {str(k): v for k, v in r.rates(env).items()}} for r in TABLE3]
