"""The compiled solver (numba, `kernels.py`) against the numpy path it replaces: the same floats bit for bit, and the
package working where numba is missing."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from icprl_envs_pool import kernels, physics
from icprl_envs_pool.codec import PoolCodec
from icprl_envs_pool.physics import BallSystem, default_physics
from icprl_envs_pool.tasks import default_tasks

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason=f"compiled path unavailable: {kernels.REASON}")


def _play(compiled: bool, games=("game-0", "game-3", "game-17", "game-150"), options=(0, 13, 26)) -> list:
    """A break and the next shot of a few games under a few options: every event (with its time) and final state."""
    previous = physics.use_compiled(compiled)
    try:
        phys, tasks, codec = default_physics(), default_tasks(), PoolCodec()
        out = []
        for g in games:
            for o in options:
                system = BallSystem(phys, dict(tasks.tasks[g].balls))
                for shot in (codec.actions()[o], codec.actions()[(o + 5) % 27]):
                    system.strike(shot.V0, 90.0 + 7 * o, shot.a, shot.b)
                    result = system.simulate(record=True)
                    out.append(([(e.t, e.kind, e.ball, e.other) for e in result.events], result.times,
                                [tuple(x.tolist() for x in st) for st in result.states]))
                    if system.s[system.index("cue")] == physics.POCKETED:
                        break
        return out
    finally:
        physics.use_compiled(previous)


@needs_numba
def test_compiled_path_gives_the_numpy_path_floats_bit_for_bit():
    fast, slow = _play(True), _play(False)
    assert len(fast) == len(slow) and sum(len(events) for events, _, _ in fast) > 100
    for a, b in zip(fast, slow):
        assert a == b


@needs_numba
def test_cpython_hypot_reproduced():
    rng = np.random.default_rng(7)
    xs = rng.normal(size=20000) * 10.0 ** rng.uniform(-12, 3, 20000)
    ys = rng.normal(size=20000) * 10.0 ** rng.uniform(-12, 3, 20000)
    special = [0.0, -0.0, 5e-324, 1e-310, 3e-308, 1e308, math.inf, -math.inf]
    pairs = list(zip(xs.tolist(), ys.tolist())) + [(a, b) for a in special for b in special + [1.0, 0.3]]
    for x, y in pairs:
        assert kernels._py_hypot(x, y) == math.hypot(x, y), (x, y)
    assert math.isnan(kernels._py_hypot(math.nan, 1.0))


def test_use_compiled_refuses_where_unavailable(monkeypatch):
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    monkeypatch.setattr(kernels, "REASON", "numba is not installed")
    with pytest.raises(ValueError, match="numba is not installed"):
        physics.use_compiled(True)
    assert physics.use_compiled(False) in (True, False)


def test_without_numba_the_numpy_path_runs():
    """numba blocked at import: the package imports, says why, and plays the same shot as this process does."""
    code = (
        "import sys, json; sys.modules['numba'] = None\n"
        "from icprl_envs_pool import kernels, physics\n"
        "from icprl_envs_pool.physics import BallSystem, default_physics\n"
        "s = BallSystem(default_physics(), {'cue': (0.3, 0.4), '1': (0.5, 1.4), '9': (0.52, 1.5)})\n"
        "s.strike(6.0, 78.0, 0.2, -0.3); r = s.simulate()\n"
        "print(json.dumps([kernels.AVAILABLE, kernels.REASON, physics.compiled(), s.r.tolist(), len(r.events)]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    available, reason, compiled, r, n_events = json.loads(out.stdout)
    assert (available, reason, compiled) == (False, "numba is not installed", False)
    here = BallSystem(default_physics(), {"cue": (0.3, 0.4), "1": (0.5, 1.4), "9": (0.52, 1.5)})
    here.strike(6.0, 78.0, 0.2, -0.3)
    assert len(here.simulate().events) == n_events and here.r.tolist() == r


@pytest.mark.skipif(not kernels.AVAILABLE, reason=kernels.REASON)
def test_the_compiled_kernels_are_cached_outside_the_package(tmp_path):
    """In the user's cache folder (here XDG_CACHE_HOME), never in the package's `__pycache__`: pip does not uninstall
    those files, and a folder of them left in site-packages hides a later editable install of the plugin."""
    package = Path(kernels.__file__).parent / "__pycache__"
    before = set(package.glob("kernels.*.nb*"))
    code = "from icprl_envs_pool import kernels; print(kernels.AVAILABLE, kernels.cache_dir())"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | {"XDG_CACHE_HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.split() == ["True", str(tmp_path / "icprl" / "numba")]
    assert list((tmp_path / "icprl" / "numba").glob("*/kernels.*.nbi"))  # the import compiles the gemv probe
    assert set(package.glob("kernels.*.nb*")) == before
    user = tmp_path / "mine"
    env |= {"NUMBA_CACHE_DIR": str(user), "ICPRL_POOL_NUMBA": "0"}  # numba's own setting wins (0: compile nothing)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.split() == ["False", str(user)]
