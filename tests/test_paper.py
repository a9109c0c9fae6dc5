"""The paper's Table 3 as icprl_core.paper holds it: spot checks copied from the paper, and every row against the
paper's LaTeX source where the machine has it (`shared/paper/` beside a folder above the checkout)."""

import re
from pathlib import Path

import pytest

from icprl_core.paper import COLUMNS, ENVS, PAPER_MOCK, TABLE3, rows_for
from icprl_core.report import PAPER_MOCK as REPORT_PAPER_MOCK

TABLE_LABEL = r"\label{tab:overall_performance_deepphy}"


def paper_source() -> str | None:
    for origin in (Path(__file__).resolve(), Path.cwd().resolve()):
        for folder in origin.parents:
            for path in sorted((folder / "shared" / "paper").glob("*.txt")):
                text = path.read_text(errors="replace")
                if TABLE_LABEL in text:
                    return text
    return None


def by_row(n: int):
    (row,) = [r for r in TABLE3 if r.row == n]
    return row


def test_spot_checks_copied_from_the_paper():
    assert [r.row for r in TABLE3] == list(range(1, 37))
    assert PAPER_MOCK == {"phyre": {1: 1.50, 10: 10.80}, "iphyre": {1: 23.33, 10: 53.33}, "kinetix": {1: 21.40},
                          "pooltool": {1: 2.33, 15: 48.00}, "angrybirds": {1: 17.65}, "cutrope": {1: 11.36}}
    assert REPORT_PAPER_MOCK is PAPER_MOCK  # one place
    assert by_row(11).label == "GPT-o3" and by_row(11).rates("iphyre") == {1: 30.00, 10: 86.67}
    assert by_row(7).rates("cutrope") == {1: 26.14} and by_row(9).rates("pooltool") == {1: 36.50, 15: 68.00}
    assert by_row(36).label == "Qwen-7B (P&I GRPO) + Qwen-7B (P&I)"
    assert by_row(36).rates("pooltool")[15] == 71.00 and by_row(36).rates("iphyre")[10] == 93.33
    assert by_row(3).rates("kinetix") == {1: 13.51}


def test_rows_for_an_env_are_plain_data_with_the_papers_attempts():
    rows = rows_for("phyre")
    assert len(rows) == 36 and rows[0]["label"] == "MOCK" and rows[0]["rates"] == {"1": 1.5, "10": 10.8}
    assert rows[5]["world_model"] == "Qwen-72B" and rows[4]["world_model"] is None
    assert set(rows_for("kinetix")[0]["rates"]) == {"1"}
    assert rows_for("toss") == []
    assert ENVS == ("phyre", "iphyre", "kinetix", "pooltool", "angrybirds", "cutrope")


def _plain(latex: str) -> str:
    """A cell's text without LaTeX markup, spaces or parentheses: `\\textbf{Qwen-3B$^{\\text{P\\&I}\\ SFT}$}` and
    `Qwen-3B (P&I SFT)` both give `Qwen-3BP&ISFT`."""
    text = re.sub(r"\\(textcolor\{[^}]*\}|textbf|texttt|textit|text|firstlogo|secondlogo)", "", latex)
    return re.sub(r"[\s{}$^()\\]", "", text.replace(r"\&", "&"))


def test_every_row_matches_the_papers_latex():
    source = paper_source()
    if source is None:
        pytest.skip("the paper's source is not on this machine (shared/paper/*.txt beside a folder above the checkout)")
    table = source[source.index(TABLE_LABEL):source.index(r"\end{tabular}", source.index(TABLE_LABEL))]
    lines = [line for line in table.splitlines() if re.match(r"\s*\\textbf\{\\#\\ \d+\.\}", line)]
    assert len(lines) == len(TABLE3)
    for line, row in zip(lines, TABLE3):
        cells = re.split(r"(?<!\\)&", line.rstrip().removesuffix(r"\\"))  # `\&` is text
        assert int(re.search(r"\d+", cells[0]).group()) == row.row
        assert _plain(cells[1]) == _plain(row.policy), row
        assert (_plain(cells[2]) == "-") == (row.world_model is None), row
        if row.world_model:
            assert _plain(cells[2]) == _plain(row.world_model), row
        values = tuple(float(re.search(r"([\d.]+)\\%", cell).group(1)) for cell in cells[3:])
        assert len(values) == len(COLUMNS) and values == row.values, row


def test_the_report_lists_the_papers_rows_for_its_envs_only():
    from icprl_core.report import paper_table

    lines = paper_table(["kinetix", "pooltool", "toss"])
    assert "| # | Policy | World model | kinetix Att. 1 | pooltool Att. 1 | pooltool Att. 15 |" in lines
    assert "| 12 | GPT-o3 | GPT-o3 | 24.50% | 0.00% | 22.00% |" in lines
    assert "| 36 | Qwen-7B (P&I GRPO) | Qwen-7B (P&I) | 18.96% | 0.00% | 71.00% |" in lines
    assert any("S.R. (%)" in line for line in lines)
    assert paper_table(["toss"]) == []


def test_icprl_report_puts_the_papers_rows_below_its_table(tmp_path):
    import json

    from icprl_core.report import merge_report

    summary = {"policy": "mock", "world_model": None, "strategy": None, "episodes": 2, "runs": 1,
               "success_rate_at": {"1": 0.5, "2": 0.5}, "success_rate_at_std": {"1": None, "2": None},
               "avg_attempts": 1.0, "auccess": 0.5}
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "summary.json").write_text(json.dumps({"phyre": summary}))
    table, _ = merge_report([tmp_path / "run"], tmp_path / "rep")
    measured, paper = table.read_text().split("The paper's Table 3, as reported:")
    assert "| MOCK (paper) | – | 1.50% | – |" in measured and "| mock | – | 50.00% | 50.00% |" in measured
    assert "| # | Policy | World model | phyre Att. 1 | phyre Att. 10 |" in paper
    assert "| 11 | GPT-o3 | – | 3.03% | 30.77% |" in paper and "kinetix" not in paper
