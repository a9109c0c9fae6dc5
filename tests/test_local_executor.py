"""The `local` executor's workers: they share the cores instead of each taking all of them."""

import os

from icprl_core.builtins.local_executor import LocalExecutor


def test_workers_share_the_cores_unless_the_user_set_the_thread_count(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    expected = str(max(1, (os.cpu_count() or 1) // 2))
    assert list(LocalExecutor(2).run(os.getenv, ["OMP_NUM_THREADS"] * 2)) == [expected] * 2
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert list(LocalExecutor(2).run(os.getenv, ["OMP_NUM_THREADS"] * 2)) == ["3", "3"]


def test_one_worker_runs_in_this_process_untouched(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert list(LocalExecutor(1).run(os.getenv, ["OMP_NUM_THREADS"])) == [None]
