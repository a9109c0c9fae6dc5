"""Shared fixtures. Plugins under test are real packages pip-installed into a throwaway virtual environment."""

from __future__ import annotations

import pytest
from venvs import PluginVenv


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
