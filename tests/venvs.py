"""Throwaway virtual environments that see this Python's packages (icprl among them) and install test plugins."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

PLUGINS = Path(__file__).parent / "plugins"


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
