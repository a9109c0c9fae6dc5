"""What a short `phyre` run pays before it simulates: building the env in a fresh process, and a whole short bench.

Rows, each in fresh processes (median of `--repeats`, wall and the child's CPU seconds; the machine is shared, so the
CPU seconds are the steadier figure): `PhyreEnv()` and its first reset in a new interpreter (imports included),
`icprl bench --env phyre --tasks 100` (MOCK, one run), and the annotated grid drawn on one 256 px frame (CPU ms, for
the models that look at images). With `--baseline-src DIR` (a folder holding another version of
`plugins/icprl-envs-phyre`, put first on PYTHONPATH) every row is also measured there, in the same invocation, and the
bench records of both are compared (everything but the timings).

    git archive HEAD~1 plugins/icprl-envs-phyre | tar -x -C /tmp/phyre-base
    python benchmarks/phyre_load.py [--baseline-src /tmp/phyre-base] [--repeats 3] [--tasks 100]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BUILD_ENV = "from icprl_envs_phyre.phyre.env import PhyreEnv; env = PhyreEnv(); env.begin(env.task_ids('test')[0])"
ANNOTATE = BUILD_ENV + """
import time
raw = env._render_raw()
env._render_annotated(raw)
started = time.process_time()
for _ in range(200):
    env._render_annotated(raw)
print((time.process_time() - started) / 200 * 1000)
"""


def timed(args: list[str], pythonpath: str | None) -> tuple[float, float, str]:
    """(wall s, CPU s, stdout) of one child process."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, env.get("PYTHONPATH")) if p)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run(args, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args[1:4])} failed: {done.stderr.strip().splitlines()[-1:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), done.stdout


def records(out: Path) -> list[str]:
    """The episodes as comparable text: everything but how long they took."""
    lines = []
    for line in (out / "episodes.jsonl").read_text().splitlines():
        record = json.loads(line)
        record.pop("duration_s", None)
        record.pop("timing", None)
        lines.append(json.dumps(record, sort_keys=True))
    return sorted(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-src", type=Path, help="a folder holding the baseline plugins/icprl-envs-phyre")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tasks", type=int, default=100)
    args = parser.parse_args()
    versions = {"this checkout": None}
    if args.baseline_src:
        package = args.baseline_src / "plugins" / "icprl-envs-phyre"
        if not (package / "icprl_envs_phyre").is_dir():
            parser.error(f"{package} holds no icprl_envs_phyre package")
        versions["baseline"] = str(package.resolve())
    root = Path(tempfile.mkdtemp(prefix="phyre-load-"))
    rows: dict[str, dict[str, list[tuple[float, float]]]] = {"env": {}, "bench": {}}
    annotate: dict[str, list[float]] = {}
    for repeat in range(args.repeats):  # versions alternate, so that the neighbours' load falls on both alike
        for label, path in versions.items():
            rows["env"].setdefault(label, []).append(timed([sys.executable, "-c", BUILD_ENV], path)[:2])
            annotate.setdefault(label, []).append(float(timed([sys.executable, "-c", ANNOTATE], path)[2]))
            out = root / f"{label.replace(' ', '-')}-{repeat}"
            bench = [sys.executable, "-m", "icprl_core", "bench", "--env", "phyre", "--tasks", str(args.tasks),
                     "--out", str(out)]  # fmt: skip
            rows["bench"].setdefault(label, []).append(timed(bench, path)[:2])
    titles = {
        "env": "PhyreEnv() + first reset, fresh process",
        "bench": f"icprl bench --env phyre --tasks {args.tasks}",
    }
    load = os.getloadavg()[0]
    print(f"median of {args.repeats}, wall s / CPU s of the child (shared machine: load average {load:.1f})")
    for row, by_label in rows.items():
        cells = []
        for label, runs in by_label.items():
            wall, cpu = statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)
            cells.append(f"{label} {wall:5.2f} / {cpu:5.2f}")
        print(f"{titles[row]:<42} " + "   ".join(cells))
    cells = [f"{label} {statistics.median(ms):5.2f} ms CPU" for label, ms in annotate.items()]
    print(f"{'annotated grid, per 256 px frame':<42} " + "   ".join(cells))
    if args.baseline_src:
        same = records(root / "this-checkout-0") == records(root / "baseline-0")
        print(f"bench records the same in both: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
