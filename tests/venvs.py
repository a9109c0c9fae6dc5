"""Throwaway virtual environments that see this Python's packages (icprl among them) and install test plugins.

They see what the running interpreter sees, whether it is the base Python or a virtual environment itself: a `.pth`
file adds this interpreter's site directories after the throwaway venv's own (`system_site_packages=True` would add
the *base* interpreter's instead, which inside a venv or a tox env lacks icprl)."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

PLUGINS = Path(__file__).parent / "plugins"


class PluginVenv:
    """A virtual environment that sees this Python's packages (icprl among them) plus the plugins it installs."""

    def __init__(self, path: Path) -> None:
        self.path = path
        venv.EnvBuilder(system_site_packages=False, with_pip=False).create(path)
        self.python = str(path / "bin" / "python")
        own = subprocess.run([self.python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True).stdout.strip()
        Path(own, "_icprl_parent_site.pth").write_text(
            "import site; " + "; ".join(f"site.addsitedir({d!r})" for d in parent_site_dirs()) + "\n")

    def pip(self, *args: str) -> None:
        subprocess.run(
            [sys.executable, "-m", "pip", "--python", self.python, *args, "-q", "--no-deps", "--no-build-isolation",
             "--disable-pip-version-check"] if args[0] == "install" else
            [sys.executable, "-m", "pip", "--python", self.python, *args, "-q", "-y", "--disable-pip-version-check"],
            check=True, capture_output=True, text=True,
        )

    def install(self, name: str) -> None:
        self.pip("install", str(PLUGINS / name))

    def install_copy(self, name: str, where: Path) -> Path:
        """Install a copy of a test plugin from `where`, so that a test can change and reinstall it."""
        shutil.copytree(PLUGINS / name, where)
        self.pip("install", str(where))
        return where

    def upgrade_testenv(self, copy: Path) -> None:
        """Reinstall a copy of icprl-testenv as version 0.4.0, whose toss env defaults to 14 tasks (0.3.0: 12)."""
        project = copy / "pyproject.toml"
        project.write_text(project.read_text().replace('version = "0.3.0"', 'version = "0.4.0"'))
        source = copy / "icprl_testenv" / "env.py"
        source.write_text(source.read_text().replace("tasks: int = 12", "tasks: int = 14"))
        self.pip("install", str(copy))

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


def parent_site_dirs() -> list[str]:
    """The site directories this interpreter reads (its own, and the base's where it is a venv that includes them)."""
    dirs = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *site.getsitepackages()]
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    return [d for d in dict.fromkeys(dirs) if d in sys.path and Path(d).is_dir()]
