"""`icprl serve` under load with hostile requests mixed in: does one bad or heavy request stall the others?

Starts `icprl serve` (a subprocess, loopback) on the tiny random Qwen2.5-VL of `icprl_models_hf.tiny` (CPU, one
torch thread), then runs 32 clients of well-formed requests (a short prompt with one 64×64 image, n = 2, 8 new
tokens) for `--duration` seconds. Windows of `--window` seconds alternate between the two modes of the same run:
clean (only the well-formed clients) and hostile (`--hostile-clients` more clients cycle through the hostile requests
of issue 23, each pausing `--hostile-pause` between requests: a body that is not JSON, JSON nested 100,000 deep, a
50 MB prompt, max_tokens 10⁹, a 16,000 × 16,000 PNG decompression bomb, file:// and http:// image URLs, bad base64,
n = 100,000, 1,000 image URLs, a Content-Length that promises more than is sent, a garbage request line).

Prints, per mode, the well-formed requests/s and their p50 / p99 latency (baseline: the clean windows of the same
run), the hostile answers by status and their slowest, the server's RSS when idle (after a warm-up), its peak in
each mode and overall (VmHWM), and how many tracebacks reached the server's log. Goal: the hostile mix changes p99
by less than 2× and the peak RSS stays under 2× idle. Stops by itself.

Run: `python benchmarks/serve_load.py [--duration 60] [--window 5] [--clients 32]`.
"""

from __future__ import annotations

import argparse
import base64
import io
import itertools
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from collections import Counter
from pathlib import Path

import httpx
import numpy as np
from PIL import Image

MODES = ("clean", "hostile")


def png_url(side: int) -> str:
    buffer = io.BytesIO()
    pixels = np.random.default_rng(0).integers(0, 256, (side, side, 3), dtype=np.uint8)
    Image.fromarray(pixels).save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode()


def bomb_png(side: int = 16_000) -> bytes:
    """A 1-bit PNG of side × side black pixels: about 40 KB on the wire, side² pixels decoded."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    packer = zlib.compressobj(9)
    row = b"\x00" * (1 + side // 8)
    data = b"".join(packer.compress(row * 1000) for _ in range(side // 1000)) + packer.flush()
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", side, side, 1, 0, 0, 0, 0))
            + chunk(b"IDAT", data) + chunk(b"IEND", b""))


def body(content, **extra) -> dict:
    return {"model": "tiny", "messages": [{"role": "user", "content": content}], **extra}


def image(url: str) -> dict:
    return {"type": "image_url", "image_url": {"url": url}}


def hostile_requests() -> list[tuple[str, bytes | None, bytes | None]]:
    """(name, JSON body bytes, or raw bytes for the socket) of each hostile request."""
    bomb = "data:image/png;base64," + base64.b64encode(bomb_png()).decode()
    small = png_url(4)
    as_json = [
        ("not JSON", b"not json{"),
        ("nested 100,000 deep", b"[" * 100_000 + b"]" * 100_000),
        ("50 MB prompt", json.dumps(body("x" * 50 * 2**20)).encode()),
        ("max_tokens 10^9", json.dumps(body("Angle?", max_tokens=10**9)).encode()),
        ("decompression bomb", json.dumps(body([image(bomb)])).encode()),
        ("file:// URL", json.dumps(body([image("file:///etc/passwd")])).encode()),
        ("http:// URL", json.dumps(body([image("http://127.0.0.1:1/a.png")])).encode()),
        ("bad base64", json.dumps(body([image("data:image/png;base64,not*base64!")])).encode()),
        ("n = 100,000", json.dumps(body("Angle?", n=100_000)).encode()),
        ("1,000 image URLs", json.dumps(body([image(small)] * 1000)).encode()),
    ]
    raw = [
        ("lying Content-Length", b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n{}"),
        ("garbage request line", b"GARBAGE\r\n\r\n"),
    ]
    return [(name, data, None) for name, data in as_json] + [(name, None, data) for name, data in raw]


def raw_status(address: tuple[str, int], data: bytes) -> int:
    with socket.create_connection(address, timeout=30) as sock:
        sock.sendall(data)
        sock.shutdown(socket.SHUT_WR)
        received = b""
        while b"\r\n" not in received and (piece := sock.recv(4096)):
            received += piece
    return int(received.split()[1])


def rss_kib(pid: int, field: str = "VmRSS") -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"no {field} for process {pid}")


class Load:
    def __init__(self, url: str, pid: int, duration: float, window: float) -> None:
        self.url, self.pid = url, pid
        self.start = time.monotonic() + 1.0
        self.end = self.start + duration
        self.window = window
        self.latencies: dict[str, list[float]] = {mode: [] for mode in MODES}
        self.failures: Counter = Counter()
        self.hostile: Counter = Counter()
        self.hostile_slowest: Counter = Counter()  # per request name, seconds
        self.peak_rss = {mode: 0 for mode in MODES}
        self.lock = threading.Lock()

    def mode(self, now: float) -> str:
        return MODES[int((now - self.start) // self.window) % 2]

    def well_formed(self, request: bytes) -> None:
        with httpx.Client(timeout=120) as client:
            while (now := time.monotonic()) < self.end:
                if now < self.start:
                    time.sleep(self.start - now)
                    continue
                mode = self.mode(now)
                try:
                    status = client.post(self.url + "/chat/completions", content=request,
                                         headers={"Content-Type": "application/json"}).status_code
                except httpx.HTTPError as exc:  # counted, not fatal: the figure says how many
                    status = type(exc).__name__
                elapsed = time.monotonic() - now
                with self.lock:
                    if status == 200:
                        self.latencies[mode].append(elapsed)
                    else:
                        self.failures[(mode, status)] += 1

    def attacker(self, requests: list, pause: float, offset: int) -> None:
        address = httpx.URL(self.url)
        cycle = itertools.islice(itertools.cycle(requests), offset, None)
        with httpx.Client(timeout=120) as client:
            while (now := time.monotonic()) < self.end:
                if now < self.start or self.mode(now) != "hostile":
                    time.sleep(0.05)
                    continue
                name, data, raw = next(cycle)
                try:
                    if raw is not None:
                        status = raw_status((address.host, address.port), raw)
                    else:
                        status = client.post(self.url + "/chat/completions", content=data,
                                             headers={"Content-Type": "application/json"}).status_code
                except (httpx.HTTPError, OSError) as exc:
                    status = type(exc).__name__
                elapsed = time.monotonic() - now
                with self.lock:
                    self.hostile[(name, status)] += 1
                    self.hostile_slowest[name] = max(self.hostile_slowest[name], elapsed)
                time.sleep(pause)

    def watch_memory(self) -> None:
        while (now := time.monotonic()) < self.end:
            if now >= self.start:
                mode = self.mode(now)
                self.peak_rss[mode] = max(self.peak_rss[mode], rss_kib(self.pid))
            time.sleep(0.05)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of load, both modes together")
    parser.add_argument("--window", type=float, default=5.0, help="seconds of each alternating window")
    parser.add_argument("--clients", type=int, default=32, help="well-formed clients")
    parser.add_argument("--hostile-clients", type=int, default=4)
    parser.add_argument("--hostile-pause", type=float, default=0.1, help="seconds each hostile client waits")
    args = parser.parse_args()

    import torch  # noqa: F401  (the tiny model needs icprl-models-hf and torch)
    from icprl_models_hf.tiny import save_tiny_qwen

    with tempfile.TemporaryDirectory() as folder:
        model = save_tiny_qwen(Path(folder) / "tiny", seed=0)
        log_path = Path(folder) / "serve.log"
        command = [sys.executable, "-m", "icprl_core", "serve", "--model", str(model), "--port", "0", "--name",
                   "tiny", "--max-new-tokens", "8", "--threads", "1"]
        with open(log_path, "w") as log:
            server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, text=True,
                                      env=dict(os.environ, PYTHONUNBUFFERED="1"))
        try:
            url = server.stdout.readline().split()[3]
            request = json.dumps(body([{"type": "text", "text": "Image 1: the scene."}, image(png_url(64)),
                                       {"type": "text", "text": "Which angle and power? Answer `Angle: A, Power: P`."}],
                                      n=2, max_tokens=8, temperature=0.7)).encode()
            with httpx.Client(timeout=120) as client:  # warm-up, then the idle figure
                for _ in range(5):
                    client.post(url + "/chat/completions", content=request).raise_for_status()
            time.sleep(1.0)
            idle = rss_kib(server.pid)
            hostile = hostile_requests()
            load = Load(url, server.pid, args.duration, args.window)
            threads = [threading.Thread(target=load.well_formed, args=(request,)) for _ in range(args.clients)]
            threads += [threading.Thread(target=load.attacker, args=(hostile, args.hostile_pause, i * 3))
                        for i in range(args.hostile_clients)]
            threads.append(threading.Thread(target=load.watch_memory))
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join()
            healthy = httpx.get(url.removesuffix("/v1") + "/health", timeout=30).status_code == 200
            peak = rss_kib(server.pid, "VmHWM")
        finally:
            server.terminate()
            server.wait(timeout=30)
        tracebacks = log_path.read_text().count("Traceback")

    print(f"icprl serve, tiny Qwen2.5-VL on CPU (1 torch thread), {args.clients} well-formed clients (n = 2, 8 new "
          f"tokens, one 64x64 image), {args.duration:g} s in alternating {args.window:g} s windows, "
          f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    p99 = {}
    for mode in MODES:
        times = np.array(load.latencies[mode])
        seconds = args.duration / 2
        p50, p99[mode] = (np.percentile(times, q) * 1000 for q in (50, 99)) if len(times) else (float("nan"),) * 2
        failed = {status: count for (m, status), count in load.failures.items() if m == mode}
        print(f"  {mode:7s}: {len(times) / seconds:6.2f} well-formed requests/s, p50 {p50:7.1f} ms, p99 "
              f"{p99[mode]:7.1f} ms, not answered 200: {failed or 0}{' (baseline)' if mode == 'clean' else ''}")
    print(f"  p99 hostile / clean: {p99['hostile'] / p99['clean']:.2f}x (goal < 2x)")
    sent = sum(load.hostile.values())
    print(f"  hostile requests: {sent} ({sent / (args.duration / 2):.1f}/s in the hostile windows)")
    for (name, status), count in sorted(load.hostile.items(), key=lambda item: item[0][0]):
        print(f"    {name:22s} -> {status} x{count}, slowest {load.hostile_slowest[name] * 1000:6.1f} ms")
    print(f"  server RSS: idle {idle / 1024:.0f} MiB; peak clean {load.peak_rss['clean'] / 1024:.0f} MiB, hostile "
          f"{load.peak_rss['hostile'] / 1024:.0f} MiB; VmHWM {peak / 1024:.0f} MiB = {peak / idle:.2f}x idle "
          "(goal < 2x)")
    print(f"  tracebacks in the server's log: {tracebacks}; /health afterwards: {'200' if healthy else 'FAILED'}")


if __name__ == "__main__":
    main()
