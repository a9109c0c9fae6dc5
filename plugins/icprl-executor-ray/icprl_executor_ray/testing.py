"""A real Ray cluster of several nodes on this machine, for tests and benchmarks: `ray start --head` and
`ray start --address=...` with a temp dir of its own, a small object store, and free ports.

Each node gets its own loopback address (127.0.0.2, 127.0.0.3, ...: Ray turns 127.0.0.1 into the machine's outward
address, but not the rest of 127/8), so a node is named by its address in errors, as on a real cluster.
`stop()` ends only this cluster's processes, by pid (the processes that name its temp dir, and their children):
`ray stop` would end every Ray process of the machine, other users' included.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

OBJECT_STORE_BYTES = 80 * 1024 * 1024  # Ray's least is 75 MiB
START_TIMEOUT_S = 60


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes() -> dict[int, tuple[int, str]]:
    """pid -> (parent pid, command line) of every process."""
    found = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                command = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                parent = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            found[int(entry)] = (parent, command)
    return found


class LocalCluster:
    """Nodes started with `ray start`; `address` is the head's GCS address, `nodes` the ip of each node."""

    def __init__(self, temp_dir: Path) -> None:
        self.temp_dir = Path(temp_dir)
        self.temp_dir.mkdir(parents=True, exist_ok=True)
        self.address: str | None = None
        self.nodes: list[str] = []

    def _start(self, ip: str, cpus: int, extra: list[str], env: dict[str, str] | None) -> None:
        command = [sys.executable, "-m", "ray.scripts.scripts", "start", f"--node-ip-address={ip}",
                   f"--num-cpus={cpus}", f"--object-store-memory={OBJECT_STORE_BYTES}", "--disable-usage-stats",
                   f"--dashboard-agent-listen-port={free_port()}", f"--temp-dir={self.temp_dir}", *extra]
        environ = {**os.environ, "RAY_AUTH_MODE": "disabled", **(env or {})}
        environ.pop("RAY_ADDRESS", None)
        result = subprocess.run(command, env=environ, capture_output=True, text=True, timeout=START_TIMEOUT_S)
        if result.returncode != 0:
            raise RuntimeError(f"ray start failed:\n{result.stdout}\n{result.stderr}")
        self.nodes.append(ip)

    def start_head(self, cpus: int = 1, env: dict[str, str] | None = None) -> str:
        port = free_port()
        self._start("127.0.0.2", cpus, ["--head", f"--port={port}", "--include-dashboard=false"], env)
        self.address = f"127.0.0.2:{port}"
        return self.address

    def add_node(self, cpus: int = 1, env: dict[str, str] | None = None) -> str:
        """Another node joining the head; returns its ip."""
        ip = f"127.0.0.{2 + len(self.nodes)}"
        self._start(ip, cpus, [f"--address={self.address}"], env)
        return ip

    def raylet_pid(self, ip: str) -> int:
        """The pid of the raylet of the node at `ip` (a raylet runs one node: kill it and the node is gone)."""
        for pid, (_, command) in _processes().items():
            if "/raylet/raylet " in command and f"--node_ip_address={ip} " in command and str(self.temp_dir) in command:
                return pid
        raise LookupError(f"no raylet of node {ip} under {self.temp_dir}")

    def pids(self) -> set[int]:
        """This cluster's processes: those naming its temp dir, and their descendants (workers, agents)."""
        table = _processes()
        ours = {pid for pid, (_, command) in table.items() if str(self.temp_dir) in command and pid != os.getpid()}
        grown = True
        while grown:
            children = {pid for pid, (parent, _) in table.items() if parent in ours} - ours
            ours |= children
            grown = bool(children)
        return ours

    def stop(self, grace_s: float = 3.0) -> None:
        """SIGTERM this cluster's processes, then SIGKILL what is left after `grace_s`."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            pids = self.pids()
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace_s
            while self.pids() and time.monotonic() < deadline:
                time.sleep(0.2)
            if not self.pids():
                return

    def __enter__(self) -> "LocalCluster":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
