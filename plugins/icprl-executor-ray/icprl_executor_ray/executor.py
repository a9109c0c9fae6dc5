"""The `ray` executor: one stateless Ray task per batch, a bounded window of batches in flight, records back to the
driver as batches finish (the driver alone writes them, so `--resume` and determinism are those of `local`).

Factory options (`--executor-option KEY=VALUE`):

- `address`: `auto` (the cluster this machine belongs to), `HOST:PORT` (a head node's GCS) or `ray://HOST:PORT`
  (Ray Client); none starts a Ray instance on this machine, with its cores.
- `num_cpus` (default 1): CPUs each batch task reserves; it is also the thread count of the task's math libraries.
- `num_gpus` (default 0): GPUs each batch task reserves.
- `max_in_flight`: batches submitted at once (default: twice the batch slots of the cluster, at least 2 × `workers`);
  a short window keeps Ctrl-C and a lost node from costing much.
- `max_retries` (default 3): how often Ray reruns a batch whose worker process or node died. A batch is stateless
  (seeded episodes, no files written), so a rerun gives the same records, and only one run of it comes back.

A batch that fails for good does not stop the others: they finish and are yielded, then the run ends with one line
naming the failed batches' first task and their node (`BatchesFailed`, an ExecutorError, which the CLI prints as its error line).
"""

from __future__ import annotations

import importlib.metadata
import logging
import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any

from icprl_core.protocols import ExecutorError
from icprl_core.validation import integer

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
WAIT_S = 0.5  # ray.wait in short slices, so that Ctrl-C is seen at once
PROBE_TIMEOUT_S = 120.0
DEFAULT_RETRIES = 3


class BatchesFailed(ExecutorError):
    """Batches that failed for good after Ray's retries; the others were yielded. One line, for the user: `icprl
    bench` and `icprl curate` print it (after the records of the batches that finished are written) and exit
    non-zero; `--resume` plays the failed batches again."""


class Placements:
    """Where each batch last started (a Ray actor of the driver's job): Ray's error for a worker or node that died
    does not say which node it was, and the one line for a batch that failed for good must."""

    def __init__(self) -> None:
        self.nodes: dict[int, tuple[str, str]] = {}

    def started(self, index: int, ip: str, node_id: str) -> None:
        self.nodes[index] = (ip, node_id)

    def where(self, index: int) -> tuple[str, str] | None:
        return self.nodes.get(index)


def play_batch(work: Any, batch: list[Any], threads: int, index: int, placements: Any) -> Any:
    """The Ray task: `work(batch)` in a reused worker process, its math libraries held to the task's CPUs.

    The variables reach libraries the worker loads later (the first batch's torch); a torch already loaded by an
    earlier batch of another size is told directly. The runner caches components per process, so a world model
    loads once per worker, not once per batch."""
    import ray

    context = ray.get_runtime_context()
    try:  # waited for (a millisecond or so): a worker that dies at once must still have said where it was
        ray.get(placements.started.remote(index, ray.util.get_node_ip_address(), context.get_node_id()), timeout=10)
    except ray.exceptions.RayError:  # only the error line would miss it: never a reason to lose the batch
        pass
    for name in THREAD_VARIABLES:
        os.environ[name] = str(threads)
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
    return work(batch)


def installed() -> dict[str, Any]:
    """What a node can run: its `icprl` components (with distribution and version), broken plugins and icprl's version."""
    from icprl_core.plugins import registry

    listing = registry().describe()
    listing["icprl"] = importlib.metadata.version("icprl")
    return listing


def _int_option(name: str, value: Any, least: int) -> int:
    number = integer(f"ray: --executor-option {name}", value)
    if number < least:
        raise ValueError(f"ray: --executor-option {name} must be an integer of at least {least}, got {value!r}")
    return number


class RayExecutor:
    """Batches as Ray tasks on a cluster (or on a Ray instance of this machine)."""

    def __init__(self, workers: int = 1, address: str | None = None, num_cpus: float = 1, num_gpus: float = 0,
                 max_in_flight: int | None = None, max_retries: int = DEFAULT_RETRIES) -> None:
        self.workers = _int_option("workers", workers, 1)
        if address is not None:
            address = str(address).strip()
            if not address or (address != "auto" and not address.startswith("ray://") and ":" not in address):
                raise ValueError(f"ray: address must be auto, HOST:PORT or ray://HOST:PORT, got {address!r}")
        self.address = address
        try:
            self.num_cpus, self.num_gpus = float(num_cpus), float(num_gpus)
        except (TypeError, ValueError):
            raise ValueError(f"ray: num_cpus and num_gpus must be numbers, got {num_cpus!r} and {num_gpus!r}") from None
        if self.num_cpus <= 0 or self.num_gpus < 0:
            raise ValueError(f"ray: num_cpus must be above 0 and num_gpus at least 0, got {num_cpus} and {num_gpus}")
        self.max_in_flight = None if max_in_flight is None else _int_option("max_in_flight", max_in_flight, 1)
        self.max_retries = _int_option("max_retries", max_retries, 0)
        self._connected_here = False  # whether close() should disconnect (not when the caller had connected)

    # ---- connection -------------------------------------------------------------------------------------------
    def _connect(self) -> None:
        import ray

        if ray.is_initialized():
            return
        options: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        if self.address is None:
            options["include_dashboard"] = False
        else:
            options["address"] = self.address
        try:
            ray.init(**options)
        except Exception as exc:  # no cluster there, a version mismatch: one line, not Ray's traceback
            where = self.address or "a local Ray instance"
            raise ValueError(f"ray: cannot connect to {where}: {_first_line(exc)}") from None
        self._connected_here = True

    def _window(self) -> int:
        import ray

        if self.max_in_flight is not None:
            return self.max_in_flight
        slots = int(ray.cluster_resources().get("CPU", 0) // self.num_cpus)
        return max(2 * slots, 2 * self.workers)

    # ---- the executor protocol -------------------------------------------------------------------------------
    def prepare(self, needs: dict[str, list[str]]) -> None:
        """Ask every alive node that can take a batch (one small task each) what it has installed; refuse, in one
        ValueError line naming the node, a node that lacks a needed component or has another version of it."""
        import ray
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        self._connect()
        mine = installed()
        probe = ray.remote(installed)
        nodes = [n for n in ray.nodes() if n["Alive"] and n["Resources"].get("CPU", 0) >= self.num_cpus]
        if not nodes:
            raise ValueError(f"ray: no alive node has the {self.num_cpus:g} CPUs a batch asks for (num_cpus)")
        refs = [
            probe.options(num_cpus=0, max_retries=1,
                          scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)).remote()
            for n in nodes
        ]
        for node, ref in zip(nodes, refs):
            name = _node_name(node["NodeManagerAddress"], node["NodeID"])
            try:
                theirs = ray.get(ref, timeout=PROBE_TIMEOUT_S)
            except ray.exceptions.GetTimeoutError:
                raise ValueError(f"ray: node {name} did not say what it has installed within {PROBE_TIMEOUT_S:g} s") from None
            except Exception as exc:  # icprl or this plugin missing there: the task cannot even be loaded
                raise ValueError(f"ray: node {name} cannot run icprl tasks: {_first_line(exc)}") from None
            problems = _differences(needs, mine, theirs)
            if problems:
                raise ValueError(f"ray: node {name} cannot run this work: {'; '.join(problems)}")

    def run(self, work: Any, batches: Iterable[list[Any]]) -> Iterator[Any]:
        import ray
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        self._connect()
        # max_calls=0: workers are reused for GPU tasks too (Ray's default there is a new process per task), so a
        # model stays loaded
        task = ray.remote(max_calls=0)(play_batch).options(num_cpus=self.num_cpus, num_gpus=self.num_gpus,
                                                           max_retries=self.max_retries, retry_exceptions=False)
        threads = max(1, int(self.num_cpus))
        work_ref = ray.put(work)  # shipped once, not with every batch
        # on the driver's own node: it lives as long as the driver does
        here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=False)
        placements = ray.remote(Placements).options(num_cpus=0, scheduling_strategy=here).remote()
        window = self._window()
        queue = enumerate(batches)
        in_flight: dict[Any, tuple[int, list[Any]]] = {}
        failed: list[tuple[list[Any], BaseException, tuple[str, str] | None]] = []
        finished = 0
        try:
            while True:
                while len(in_flight) < window:
                    index, batch = next(queue, (None, None))
                    if batch is None:
                        break
                    in_flight[task.remote(work_ref, batch, threads, index, placements)] = (index, batch)
                if not in_flight:
                    break
                done, _ = ray.wait(list(in_flight), num_returns=1, timeout=WAIT_S)
                for ref in done:
                    index, batch = in_flight.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # failed for good: keep going, report at the end
                        failed.append((batch, exc, _where(placements, index)))
                        continue
                    finished += 1
                    yield result
        except BaseException:  # Ctrl-C, or the consumer gone: nothing of ours may run on after the driver
            for ref in in_flight:
                ray.cancel(ref, force=True)
            raise
        finally:
            ray.kill(placements)
        if failed:
            raise BatchesFailed(_failure_line(failed, finished))

    def close(self) -> None:
        if self._connected_here:
            import ray

            ray.shutdown()
            self._connected_here = False


# ---- helpers ----------------------------------------------------------------------------------------------------
def _node_name(ip: str | None, node_id: str | None) -> str:
    return f"{ip or '?'} ({node_id[:8]})" if node_id else (ip or "(unknown node)")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0] if text else ''}".rstrip(": ")


def _differences(needs: dict[str, list[str]], mine: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
    """What a node lacks, or has in another version than the driver, among the components `needs` names."""
    from icprl_core.plugins import SINGULAR

    problems = []
    if theirs.get("icprl") != mine.get("icprl"):
        problems.append(f"icprl {theirs.get('icprl')} there, {mine.get('icprl')} here")
    for kind, names in needs.items():
        have = {c["name"]: c for c in theirs.get(kind, [])}
        here = {c["name"]: c for c in mine.get(kind, [])}
        for name in names:
            what = f"{SINGULAR.get(kind, kind)} {name!r}"
            if name not in have:
                problems.append(f"lacks {what}")
            elif name in here and (have[name]["distribution"], have[name]["version"]) != (
                    here[name]["distribution"], here[name]["version"]):
                problems.append(f"has {what} from {have[name]['distribution']} {have[name]['version']}, "
                                f"this machine from {here[name]['distribution']} {here[name]['version']}")
    if problems and theirs.get("broken"):
        problems.append("broken there: " + ", ".join(f"{b['name']} ({b['error']})" for b in theirs["broken"]))
    return problems


def _where(placements: Any, index: int) -> tuple[str, str] | None:
    import ray

    try:
        return ray.get(placements.where.remote(index), timeout=10)
    except ray.exceptions.RayError:
        return None


def _failure_where(exc: BaseException, started: tuple[str, str] | None) -> str:
    """The node a failed batch last started on (or, for an exception of the work itself, the one Ray names)."""
    if started is not None:
        return _node_name(*started)
    return _node_name(getattr(exc, "ip", None), None)


def _describe_batch(batch: list[Any]) -> str:
    first = batch[0] if batch else None
    env, task_id = getattr(first, "env", None), getattr(first, "task_id", None)
    if env is not None and task_id is not None:
        run = getattr(first, "run", None)
        return f"{env} {task_id}" + (f" (run {run})" if run is not None else "")
    if isinstance(first, (tuple, list)):
        return " ".join(str(part) for part in first)
    return repr(first)


def _failure_line(failed: list[tuple[list[Any], BaseException, tuple[str, str] | None]], finished: int) -> str:
    batch, exc, started = failed[0]
    cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
    more = f" (and {len(failed) - 1} other batches)" if len(failed) > 1 else ""
    return (f"ray: the batch starting with {_describe_batch(batch)}{more} failed for good on node "
            f"{_failure_where(exc, started)}: {_first_line(cause)}; the {finished} other batches finished and "
            f"are kept (--resume plays the failed ones again)")
