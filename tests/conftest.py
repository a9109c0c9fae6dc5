"""Shared fixtures. Plugins under test are real packages pip-installed into a throwaway virtual environment."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = Path(__file__).parent / "plugins"
sys.path.insert(0, str(PLUGINS / "icprl-testenv"))  # in-process tests build TossEnv directly (no registry involved)


class PluginVenv:
    """A virtual environment that sees this Python's packages (icprl among them) plus the plugins it installs."""

    def __init__(self, path: Path) -> None:
        self.path = path
        venv.EnvBuilder(system_site_packages=True, with_pip=False).create(path)
        self.python = str(path / "bin" / "python")

    def pip(self, *args: str) -> None:
        subprocess.run(
            [sys.executable, "-m", "pip", "--python", self.python, *args, "-q", "--no-deps", "--no-build-isolation",
             "--disable-pip-version-check"] if args[0] == "install" else
            [sys.executable, "-m", "pip", "--python", self.python, *args, "-q", "-y", "--disable-pip-version-check"],
            check=True, capture_output=True, text=True,
        )

    def install(self, name: str) -> None:
        self.pip("install", str(PLUGINS / name))

    def uninstall(self, distribution: str) -> None:
        self.pip("uninstall", distribution)

    def icprl(self, *args: str, env: dict | None = None, check: bool = False, **kwargs) -> subprocess.CompletedProcess:
        environ = {**os.environ, **(env or {})}
        environ.pop("PYTHONPATH", None)
        result = subprocess.run(
            [self.python, "-m", "icprl_core", *args], capture_output=True, text=True, env=environ, **kwargs
        )
        if check and result.returncode != 0:
            raise AssertionError(f"icprl {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}")
        return result

    def listing(self, env: dict | None = None) -> dict:
        return json.loads(self.icprl("list", "--json", env=env, check=True).stdout)


@pytest.fixture(scope="session")
def plugin_venv(tmp_path_factory) -> PluginVenv:
    """A venv with the throwaway `icprl-testenv` plugin installed (session-wide; tests must not uninstall it)."""
    env = PluginVenv(tmp_path_factory.mktemp("venv") / "env")
    env.install("icprl-testenv")
    return env


@pytest.fixture()
def fresh_venv(tmp_path) -> PluginVenv:
    """A venv of the test's own, for installing and uninstalling plugins."""
    return PluginVenv(tmp_path / "env")
