"""Fixtures: a real two-node Ray cluster on this machine (shared by the module's tests), and the `local` reference."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# The test clusters are started without token authentication (loopback only): the drivers in this process must match.
os.environ.setdefault("RAY_AUTH_MODE", "disabled")

pytest.importorskip("icprl_executor_ray", reason="pip install ./plugins/icprl-executor-ray")
sys.path.append(str(Path(__file__).parent))  # the helper modules beside this file, under --import-mode=importlib

from icprl_executor_ray.testing import LocalCluster  # noqa: E402
from ray_helpers import BENCH_ARGS, FAST_HEALTH_CHECK, icprl, records  # noqa: E402


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A head and a second node, 1 CPU each, stopped (by pid) after the module, also when a test fails."""
    nodes = LocalCluster(tmp_path_factory.mktemp("ray"))
    try:
        nodes.start_head(cpus=1, env=FAST_HEALTH_CHECK)
        nodes.add_node(cpus=1, env=FAST_HEALTH_CHECK)
        yield nodes
    finally:
        nodes.stop()


@pytest.fixture(scope="module")
def local_records(tmp_path_factory):
    """The reference: the same bench on the `local` executor."""
    out = tmp_path_factory.mktemp("local") / "run"
    result = icprl("bench", *BENCH_ARGS, "--out", str(out), "--workers", "2")
    assert result.returncode == 0, result.stderr
    found = records(out)
    assert len(found) == 32
    return found
