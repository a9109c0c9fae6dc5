"""The six env distributions, and a mark that skips a test where they are not installed (`tox -e core` has none)."""

import pytest

from icprl_core.plugins import registry

ENVS = ["phyre", "iphyre", "pooltool", "kinetix", "angrybirds", "cutrope"]


def installed(*names: str):
    missing = sorted(set(names) - set(registry().names("environments")))
    return pytest.mark.skipif(bool(missing), reason=f"env distributions not installed here: {', '.join(missing)}")


def each_env():
    """ENVS as parameters, each skipped where its distribution is not installed."""
    return [pytest.param(name, marks=installed(name)) for name in ENVS]
