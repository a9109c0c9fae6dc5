"""The `ray` executor on a real two-node Ray cluster of this machine (loopback addresses, real processes).

The tests share one cluster and run in file order: the one that kills the second node comes after those that use
it, and the last adds a node that lacks a plugin. Every record is compared
with the `local` executor's for the same seed."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ray

import ray_probes
from ray_helpers import bench_command, icprl, records
from icprl_core.models import AgentConfig
from icprl_executor_ray.executor import BatchesFailed, RayExecutor
from icprl_executor_ray.testing import LocalCluster

ray.cloudpickle.register_pickle_by_value(ray_probes)


def wait_for_records(out: Path, least: int, process: subprocess.Popen, timeout_s: float = 90) -> None:
    deadline = time.monotonic() + timeout_s
    path = out / "episodes.jsonl"
    while time.monotonic() < deadline:
        if path.exists() and len(path.read_text().splitlines()) >= least:
            return
        assert process.poll() is None, f"the run ended early:\n{process.communicate()[1]}"
        time.sleep(0.05)
    raise AssertionError(f"fewer than {least} records in {timeout_s} s")


def running_batches(cluster: LocalCluster) -> list[int]:
    """Processes of the cluster running a batch task now."""
    found = []
    for pid in cluster.pids():
        try:
            if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(b"ray::play_batch"):
                found.append(pid)
        except OSError:
            pass
    return found


def parent_of(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def test_records_equal_local_on_two_nodes(cluster, local_records, tmp_path):
    result = icprl(*bench_command(tmp_path / "ray", "--executor", "ray",
                                  "--executor-option", f"address={cluster.address}")[3:])
    assert result.returncode == 0, result.stderr
    assert records(tmp_path / "ray") == local_records


def test_components_load_once_per_worker_process_on_both_nodes(cluster):
    executor = RayExecutor(address=cluster.address, max_in_flight=4)
    executor.prepare({"environments": ["iphyre"], "policies": ["mock"], "world_models": []})
    work = functools.partial(ray_probes.where, AgentConfig(policy="mock"))
    try:
        seen = [row for rows in executor.run(work, [[i] for i in range(24)]) for row in rows]
    finally:
        executor.close()
    assert sorted(row["item"] for row in seen) == list(range(24))
    assert len({row["node"] for row in seen}) == 2
    per_process: dict[int, set[int]] = {}
    for row in seen:
        per_process.setdefault(row["pid"], set()).add(row["components"])
        assert row["threads"] == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    assert all(len(ids) == 1 for ids in per_process.values())  # built once per process ...
    assert len(per_process) < 24 // 3  # ... and processes are reused across batches


def test_a_batch_that_fails_for_good_is_reported_and_the_others_kept(cluster):
    executor = RayExecutor(address=cluster.address, max_retries=1)
    kept = []
    with pytest.raises(BatchesFailed) as failure:
        try:
            for batch in executor.run(functools.partial(ray_probes.crash_on, "b0"), [["a0", "a1"], ["b0", "b1"],
                                                                                     ["c0"], ["d0"]]):
                kept.append(batch)
        finally:
            executor.close()
    assert sorted(kept) == [["a0", "a1"], ["c0"], ["d0"]]
    line = str(failure.value)
    assert "\n" not in line
    assert "starting with 'b0'" in line
    assert "on node 127.0.0." in line and "the 3 other batches finished" in line


def test_ctrl_c_cancels_the_batches_in_flight_and_resume_loses_nothing(cluster, local_records, tmp_path):
    out = tmp_path / "ray"
    command = bench_command(out, "--executor", "ray", "--executor-option", f"address={cluster.address}",
                            "--executor-option", "max_in_flight=2")
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env={**os.environ, "RAY_AUTH_MODE": "disabled"})
    wait_for_records(out, 4, driver)
    driver.send_signal(signal.SIGINT)
    driver.communicate(timeout=60)
    assert driver.returncode != 0
    done = len(records(out))
    assert 4 <= done < 32
    deadline = time.monotonic() + 15
    while running_batches(cluster) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not running_batches(cluster)
    result = icprl(*command[3:], "--resume")
    assert result.returncode == 0, result.stderr
    assert records(out) == local_records


def test_a_killed_node_loses_no_episode(cluster, local_records, tmp_path):
    out = tmp_path / "ray"
    command = bench_command(out, "--executor", "ray", "--executor-option", f"address={cluster.address}")
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env={**os.environ, "RAY_AUTH_MODE": "disabled"})
    wait_for_records(out, 4, driver)
    raylet = cluster.raylet_pid(cluster.nodes[1])
    deadline = time.monotonic() + 30
    while not any(parent_of(pid) == raylet for pid in running_batches(cluster)):  # a batch of its own in hand
        assert time.monotonic() < deadline and driver.poll() is None, "no batch ran on the second node"
        time.sleep(0.01)
    os.kill(raylet, signal.SIGKILL)
    _, stderr = driver.communicate(timeout=120)
    assert driver.returncode == 0, stderr
    assert records(out) == local_records


def test_a_node_that_lacks_an_env_plugin_is_refused_in_one_line(cluster, tmp_path):
    ip = cluster.add_node(cpus=1, env={"ICPRL_DISABLE_PLUGINS": "kinetix"})
    out = tmp_path / "run"
    result = icprl("bench", "--env", "iphyre", "--env", "kinetix", "--tasks", "2", "--out", str(out),
                   "--executor", "ray", "--executor-option", f"address={cluster.address}")
    assert result.returncode != 0
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith(f"Error: ray: node {ip} (") and line.endswith("lacks environment 'kinetix'"), result.stderr
    assert not (out / "episodes.jsonl").exists()
