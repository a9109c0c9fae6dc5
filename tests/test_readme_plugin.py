"""The README's "Writing a plugin" example is a working plugin: built from the README text, installed, benchmarked."""

import json
import re
import subprocess
from pathlib import Path

from venvs import PluginVenv

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_plugin_installs_and_runs(fresh_venv: PluginVenv, tmp_path):
    section = README.read_text().split("## Writing a plugin", 1)[1].split("\n## ", 1)[0]
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    package = tmp_path / "icprl-toss"
    package.mkdir()
    (package / "pyproject.toml").write_text('[build-system]\nrequires = ["setuptools>=68"]\n'
                                            'build-backend = "setuptools.build_meta"\n\n' + toml
                                            + '\n[tool.setuptools]\npy-modules = ["icprl_toss"]\n')
    (package / "icprl_toss.py").write_text(code)
    fresh_venv.pip("install", str(package))
    listing = fresh_venv.listing()
    assert "toss" in {e["name"] for e in listing["environments"]}
    assert "optimist" in {e["name"] for e in listing["scoring_strategies"]}
    check = subprocess.run([fresh_venv.python, "-c", "from icprl_core.testing import check_env_plugin as c; "
                            "print(len(c('toss').checks))"], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr  # the example meets the env contract it documents
    out = tmp_path / "run"
    fresh_venv.icprl("bench", "--env", "toss", "--world-model", "oracle", "--strategy", "optimist", "--samples", "8",
                     "--out", str(out), check=True)
    summary = json.loads((out / "summary.json").read_text())["toss"]
    assert summary["episodes"] == 3 and summary["strategy"] == "optimist"
