"""How fast `icprl view`'s site opens in a real browser: time to the overview and to an env's task list rendered.

    python benchmarks/view_open.py RUN [RUN ...] [--site DIR] [--replays N] [--repeat 3]

Builds the site (unless --site names one already built), opens index.html from file:// in headless Chromium
(Debian's chromium + chromium-driver, through selenium) and prints, per try, the page's own marks (ms from the start
of navigation: overview table rendered; task list rendered, from its hash change) and the wall time selenium saw.
The issue's target: 2,700 episodes (PHYRE's test split x 3 runs) open in under 2 s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

from icprl_core.builtins.view import build_site

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1300,1000"]


def browser() -> webdriver.Chrome:
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS + [f"--user-data-dir={tempfile.mkdtemp(prefix='icprl-chromium-')}"]:
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(DRIVER), options=options)


def one_try(site: Path) -> dict[str, float]:
    driver = browser()
    try:
        began = time.perf_counter()
        driver.get((site / "index.html").resolve().as_uri())
        WebDriverWait(driver, 30, poll_frequency=0.005).until(lambda d: d.execute_script("return window.ICPRL_TIMING.overview_ms"))
        overview_wall = time.perf_counter() - began
        overview_ms = driver.execute_script("return window.ICPRL_TIMING.overview_ms")
        tasks = driver.execute_script("return window.ICPRL_SITE.envs[0].tasks.length")
        began = time.perf_counter()
        marked = driver.execute_script("var t = performance.now(); location.hash = '#/env/0'; return t")
        WebDriverWait(driver, 30, poll_frequency=0.005).until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#tasks tr")) == tasks)
        tasks_wall = time.perf_counter() - began
        tasks_ms = driver.execute_script("return window.ICPRL_TIMING.tasks_ms") - marked
        marked = driver.execute_script("var t = performance.now(); location.hash = '#/task/0/0'; return t")
        WebDriverWait(driver, 30, poll_frequency=0.005).until(
            lambda d: d.execute_script("return window.ICPRL_TIMING.episode_ms"))
        episode_ms = driver.execute_script("return window.ICPRL_TIMING.episode_ms") - marked
        return {"overview_ms": overview_ms, "overview_wall_s": overview_wall, "tasks_ms": tasks_ms,
                "tasks_wall_s": tasks_wall, "tasks": tasks, "episode_ms": episode_ms}
    finally:
        driver.quit()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path)
    parser.add_argument("--site", type=Path, default=None, help="A site already built (skips building).")
    parser.add_argument("--replays", default="10")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    site = args.site
    if site is None or not (site / "index.html").exists():
        if not args.runs:
            parser.error("give RUN folders, or --site of a built site")
        site = site or Path(tempfile.mkdtemp(prefix="icprl-view-"))
        began = time.perf_counter()
        build_site(args.runs, site, args.replays, echo=print)
        print(f"built {site} in {time.perf_counter() - began:.1f} s")
    episodes = sum(1 for f in (site / "data" / "ep").rglob("*.js"))
    results = [one_try(site) for _ in range(args.repeat)]
    for r in results:
        print(f"overview rendered {r['overview_ms']:.0f} ms after navigation ({r['overview_wall_s']:.2f} s wall); "
              f"task list of {r['tasks']} tasks rendered in {r['tasks_ms']:.0f} ms ({r['tasks_wall_s']:.2f} s wall); "
              f"first episode page in {r['episode_ms']:.0f} ms")
    print(f"median over {len(results)}: overview {statistics.median(r['overview_ms'] for r in results):.0f} ms, "
          f"task list {statistics.median(r['tasks_ms'] for r in results):.0f} ms, "
          f"episode page {statistics.median(r['episode_ms'] for r in results):.0f} ms ({episodes} task pages; "
          f"target: under 2000 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
