"""`icprl view`: the static site of a run, read in a real headless Chromium, and `--serve`.

The runs are of the test env `toss` (a mock run of two runs with one hostile answer written into it, and an oracle-
search run with one hostile world-model prediction and token usage written into its records), bench'd in a throwaway
venv that has the plugin installed, and a small PHYRE run for the paper's rows. Browser tests need Debian's `chromium` and
`chromium-driver` and the `selenium` package (`.ci/run` installs the browser); without them they skip, saying which
is missing. With `ICPRL_VIEW_SCREENSHOTS=DIR` set, a test also builds the site of a small I-PHYRE + PHYRE run and
saves screenshots of its overview and of one episode page into DIR (the README's images come from there).
"""

from __future__ import annotations

import http.client
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from venvs import PluginVenv

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1300,1000"]
HOSTILE_ANSWER = '<script>window.__pwned = 1</script><img src="x" onerror="window.__pwned = 2">Angle: 45'
HOSTILE_ERROR = "expected 'Angle: A, Power: P', got '<b>bold</b><script>window.__pwned = 3</script>'"
HOSTILE_PREDICTION = '<script>window.__pwned = 4</script><b>the ball</b> <img src="x" onerror="window.__pwned = 5">'
USAGE = {"tokens_in": 1200, "tokens_out": 34, "cached": 200, "replayed": 1, "cost": 0.0031}


def _missing_browser() -> str | None:
    if not Path(CHROMIUM).exists():
        return f"no {CHROMIUM} (apt-get install chromium chromium-driver)"
    if not Path(DRIVER).exists():
        return f"no {DRIVER} (apt-get install chromium-driver)"
    if importlib.util.find_spec("selenium") is None:
        return "the selenium package is not installed (pip install selenium)"
    return None


needs_browser = pytest.mark.skipif(_missing_browser() is not None, reason=f"browser tests: {_missing_browser()}")


# ---- the runs and the site ------------------------------------------------------------------------------------------
def _make_hostile(run: Path) -> str:
    """Rewrite one failed first attempt of the run so that its answer and error hold HTML; returns its task id."""
    path = run / "episodes.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    target = next(r for r in records if r["attempts_used"] >= 2 and r["run"] == 0)
    target["attempts"][0].update(action_text=HOSTILE_ANSWER, valid=False, error=HOSTILE_ERROR, solved=False,
                                 progress=0.0, outcome=f"Invalid action: {HOSTILE_ERROR}")
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return target["task_id"]


def _make_hostile_prediction_with_usage(run: Path) -> str:
    """Give every attempt of the run a model's usage (the summary re-made from the records), and one candidate of
    the first attempt of the first task a prediction holding HTML; returns that task's id."""
    from icprl_core.metrics import summarize
    from icprl_core.models import EpisodeRecord
    from icprl_core.report import write_summary

    path = run / "episodes.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    for record in records:
        for attempt in record["attempts"]:
            attempt["usage"] = USAGE
    records[0]["attempts"][0]["search"][0]["per_candidate"][-1]["prediction"] = HOSTILE_PREDICTION
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    write_summary(run, summarize([EpisodeRecord.model_validate(r) for r in records]), plot=False)
    return records[0]["task_id"]


@pytest.fixture(scope="module")
def runs(plugin_venv: PluginVenv, tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("view-runs")
    mock, oracle = root / "mock", root / "oracle"
    plugin_venv.icprl("bench", "--env", "toss", "--runs", "2", "--out", str(mock), check=True)
    plugin_venv.icprl("bench", "--env", "toss", "--world-model", "oracle", "--samples", "4", "--budget", "4",
                      "--out", str(oracle), check=True)
    return {"mock": mock, "oracle": oracle, "hostile_task": _make_hostile(mock),
            "hostile_prediction_task": _make_hostile_prediction_with_usage(oracle)}


@pytest.fixture(scope="module")
def paper_site(plugin_venv: PluginVenv, tmp_path_factory) -> Path:
    """The site of a small PHYRE run: an env of the paper's Table 3."""
    root = tmp_path_factory.mktemp("view-phyre")
    plugin_venv.icprl("bench", "--env", "phyre", "--tasks", "2", "--attempts", "2", "--out", str(root / "run"),
                      check=True)
    plugin_venv.icprl("view", str(root / "run"), "--out", str(root / "site"), "--replays", "none", check=True)
    return root / "site"


@pytest.fixture(scope="module")
def site(plugin_venv: PluginVenv, runs: dict, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("view-site") / "site"
    plugin_venv.icprl("view", str(runs["mock"]), str(runs["oracle"]), "--out", str(out), "--replays", "all",
                      check=True)
    return out


def _site_data(site: Path) -> dict:
    text = (site / "data" / "site.js").read_text()
    return json.loads(text[text.index("=") + 1:].strip().rstrip(";"))


def _episode_data(site: Path, env: int, n: int) -> dict:
    text = (site / "data" / "ep" / str(env) / f"{n}.js").read_text()
    return json.loads(text[text.index("(") + 1:text.rindex(")")])


# ---- the site as files ----------------------------------------------------------------------------------------------
def test_the_site_is_self_contained(site: Path, runs: dict):
    assert (site / "index.html").is_file()
    for page in [site / "index.html", *(site / "assets").glob("*.js"), *(site / "assets").glob("*.css")]:
        text = page.read_text()
        assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I), f"{page.name} reaches the network"
        assert "innerHTML" not in text and "insertAdjacentHTML" not in text and "document.write" not in text
    data = _site_data(site)
    assert [r["label"] for r in data["runs"]] == ["mock", "mock + oracle (perturbation)"]
    (env,) = data["envs"]
    assert env["name"] == "toss" and env["columns"] == [[0, 0], [0, 1], [1, 0]]
    assert len(env["tasks"]) == 6 and all(len(cells) == 3 for _, cells in env["tasks"])
    n = [t for t, _ in env["tasks"]].index(runs["hostile_task"])
    episode = _episode_data(site, 0, n)
    hostile = next(ep for ep in episode["episodes"] if ep["column"] == 0)
    assert hostile["record"]["attempts"][0]["action_text"] == HOSTILE_ANSWER
    first = hostile["replay"]["attempts"][0]
    assert first["steps"][0]["parsed"] is None and "angle" in first["steps"][0]["parse_error"].lower()
    assert all(a["matches"] for ep in episode["episodes"] for a in ep["replay"]["attempts"])
    oracle = next(ep for ep in episode["episodes"] if ep["column"] == 2)
    search = oracle["record"]["attempts"][0]["search"][0]
    assert len(search["per_candidate"]) == search["candidates"] and env["paper"] == []
    assert data["runs"][1]["summary"]["toss"]["usage"]["tokens_in"] == USAGE["tokens_in"] * sum(
        r["attempts_used"] for r in map(json.loads, (runs["oracle"] / "episodes.jsonl").read_text().splitlines()))


def test_the_site_carries_the_papers_rows_for_a_paper_env(paper_site: Path):
    from icprl_core.paper import METRIC, TABLE3

    data = _site_data(paper_site)
    (env,) = data["envs"]
    assert data["paper_metric"] == METRIC
    assert [r["row"] for r in env["paper"]] == [r.row for r in TABLE3]
    gpt = next(r for r in env["paper"] if r["label"] == "GPT-o3")
    assert gpt["rates"] == {"1": 3.03, "10": 30.77}


def test_replays_are_cached_and_chosen_by_replays(plugin_venv: PluginVenv, site: Path, runs: dict, tmp_path):
    cached = {p: p.stat().st_mtime_ns for p in (site / "replays").glob("*.json")}
    assert len(cached) == 6 * 2 + 6  # every episode of both runs
    plugin_venv.icprl("view", str(runs["mock"]), str(runs["oracle"]), "--out", str(site), "--replays", "all",
                      check=True)
    assert {p: p.stat().st_mtime_ns for p in (site / "replays").glob("*.json")} == cached  # none made again
    other = tmp_path / "one"
    plugin_venv.icprl("view", str(runs["mock"]), "--out", str(other), "--replays", "1", check=True)
    assert len(list((other / "replays").glob("*.json"))) == 2  # the first task, in each of the two runs
    assert _episode_data(other, 0, 1)["episodes"][0]["replay"] is None
    assert "icprl show --env toss" in _episode_data(other, 0, 1)["episodes"][0]["show"]
    bad = plugin_venv.icprl("view", str(runs["mock"]), "--out", str(other), "--replays", "many")
    assert bad.returncode != 0 and "expected a number of tasks per env, 'all' or 'none'" in bad.stderr


# ---- serving --------------------------------------------------------------------------------------------------------
def _get(port: int, path: str) -> tuple[int, bytes]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    connection.putrequest("GET", path, skip_accept_encoding=True)  # the path goes out exactly as written
    connection.endheaders()
    response = connection.getresponse()
    return response.status, response.read()


def test_serve_answers_on_loopback_and_refuses_paths_outside(site: Path, tmp_path):
    from icprl_core.builtins.view import make_server

    secret = tmp_path / "secret.txt"
    secret.write_text("not for the web")
    link = site / "assets" / "link-out.txt"
    link.unlink(missing_ok=True)
    link.symlink_to(secret)
    server = make_server(site, 0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        host, port = server.server_address[:2]
        assert host == "127.0.0.1"
        status, body = _get(port, "/")
        assert status == 200 and b"assets/view.js" in body
        assert _get(port, "/data/site.js")[0] == 200
        relative = os.path.relpath(secret, site)
        for path in [f"/{relative}", f"/assets/../{relative}", "/%2e%2e/" + relative.replace("../", "%2e%2e/"),
                     "/assets/..%2f..%2fsecret.txt", "/assets/link-out.txt", "/..\\secret.txt", "/assets/",
                     "/etc/passwd"]:
            status, body = _get(port, path)
            assert status in (403, 404), (path, status)
            assert b"not for the web" not in body and b"root:" not in body, path
    finally:
        server.shutdown()
        server.server_close()
        link.unlink()


def test_view_serve_command_serves_the_site(plugin_venv: PluginVenv, runs: dict, tmp_path):
    environ = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    process = subprocess.Popen(
        [plugin_venv.python, "-m", "icprl_core", "view", str(runs["oracle"]), "--out", str(tmp_path / "s"),
         "--replays", "none", "--serve", "--port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environ)
    try:
        deadline, address = time.monotonic() + 60, None
        while address is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            address = re.search(r"serving http://127\.0\.0\.1:(\d+)/", line)
        assert address, process.stderr.read() if process.poll() is not None else "no address printed"
        port = int(address.group(1))
        status, body = _get(port, "/index.html")
        assert status == 200 and b"icprl view" in body
        assert _get(port, "/../../../../etc/passwd")[0] == 403
    finally:
        process.terminate()
        process.wait(timeout=10)


# ---- the plot -------------------------------------------------------------------------------------------------------
def test_plot_puts_one_attempt_envs_as_bars_on_a_sane_percent_axis():
    from icprl_core.report import _y_top, plot_png

    assert _y_top([]) == 10.0 and _y_top([0.0]) == 10.0  # nothing solved: 0-10 %, not 0-0.05
    assert _y_top([37.0]) == 50.0 and _y_top([95.0, 120.0]) == 100.0
    def summary(k, rates, stds):
        return {"policy": "mock", "world_model": None, "strategy": None, "episodes": 10, "runs": 2,
                "success_rate_at": {str(i + 1): r for i, r in enumerate(rates)},
                "success_rate_at_std": {str(i + 1): s for i, s in enumerate(stds)}, "avg_attempts": None,
                "auccess": 0.0, "errors": 0}
    png = plot_png([{"phyre": summary(3, [0.1, 0.2, 0.3], [0.01, 0.02, 0.03]), "cutrope": summary(1, [0.0], [0.0]),
                     "kinetix": summary(1, [0.2], [0.05])}])
    assert png.startswith(b"\x89PNG")


# ---- in the browser -------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="icprl-chromium-")
    for flag in CHROMIUM_FLAGS + [f"--user-data-dir={profile}"]:
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _open(driver, site: Path, route: str = "#/"):
    driver.get("about:blank")
    driver.get_log("browser")  # drop what came before
    driver.get((site / "index.html").resolve().as_uri() + route)


def _wait(driver, condition, timeout: float = 10):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(condition)


def _errors(driver) -> list:
    return [entry for entry in driver.get_log("browser") if entry["level"] in ("SEVERE", "ERROR")]


@needs_browser
def test_overview_opens_from_file_with_its_table_and_no_console_errors(browser, site: Path):
    from selenium.webdriver.common.by import By

    _open(browser, site)
    table = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "table.summary[data-env='toss']"))
    rows = [r.text for r in table.find_elements(By.CSS_SELECTOR, "tbody tr")]
    assert len(rows) == 2 and rows[0].startswith("mock mock") and rows[1].startswith("mock + oracle (perturbation) oracle")
    assert browser.execute_script("return document.querySelector('img.plot').naturalWidth") > 0
    assert _errors(browser) == []


@needs_browser
def test_task_list_filters_sorts_and_clicking_a_task_opens_its_episode(browser, site: Path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    data = _site_data(site)["envs"][0]
    _open(browser, site, "#/env/0")
    _wait(browser, lambda d: len(d.find_elements(By.CSS_SELECTOR, "#tasks tr")) == 6)
    one_only = [t for t, cells in data["tasks"]
                if len({data["columns"][j][0] for j, c in enumerate(cells) if c and c[0]}) == 1]
    Select(browser.find_element(By.ID, "filter")).select_by_value("one")
    shown = [r.get_attribute("data-task") for r in browser.find_elements(By.CSS_SELECTOR, "#tasks tr")]
    assert sorted(shown) == sorted(one_only)
    Select(browser.find_element(By.ID, "filter")).select_by_value("all")
    browser.find_elements(By.CSS_SELECTOR, "th.sortable")[0].click()  # task id: the list's order, reversed
    ids = [r.get_attribute("data-task") for r in browser.find_elements(By.CSS_SELECTOR, "#tasks tr")]
    assert ids == [t for t, _ in data["tasks"]][::-1]
    browser.find_element(By.CSS_SELECTOR, "#tasks tr a").click()
    heading = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "h1 .task-id"))
    assert heading.text == ids[0]
    _wait(browser, lambda d: len(d.find_elements(By.CSS_SELECTOR, "section.episode")) == 3)
    assert _errors(browser) == []


@needs_browser
def test_replay_animates_and_search_statistics_show(browser, site: Path):
    from selenium.webdriver.common.by import By

    _open(browser, site, "#/task/0/0")
    frame = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "img.replay-frame"))
    first = frame.get_attribute("src")
    _wait(browser, lambda d: frame.get_attribute("src") != first, timeout=5)
    assert browser.execute_script("return arguments[0].naturalWidth", frame) > 0
    oracle = browser.find_element(By.CSS_SELECTOR, "section.episode[data-column='2']")
    assert "candidates" in oracle.text and "Parsed action: Angle:" in oracle.text
    assert _errors(browser) == []


@needs_browser
def test_an_answer_holding_script_shows_as_text_and_runs_nothing(browser, site: Path, runs: dict):
    from selenium.webdriver.common.by import By

    n = [t for t, _ in _site_data(site)["envs"][0]["tasks"]].index(runs["hostile_task"])
    _open(browser, site, f"#/task/0/{n}")
    section = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "section.episode[data-column='0']"))
    attempt = section.find_element(By.CSS_SELECTOR, "details.attempt[data-attempt='1']")
    if not attempt.get_attribute("open"):
        attempt.find_element(By.TAG_NAME, "summary").click()
    answer = attempt.find_element(By.CSS_SELECTOR, "pre.answer")
    assert answer.text == HOSTILE_ANSWER
    assert "<b>bold</b><script>" in attempt.find_element(By.CSS_SELECTOR, ".outcome").text
    time.sleep(0.3)
    assert browser.execute_script("return window.__pwned") is None
    assert browser.execute_script("return document.querySelectorAll('img[src=\"x\"], b').length") == 0
    scripts = browser.execute_script("return [...document.scripts].map(s => s.getAttribute('src'))")
    assert all(src and (src.startswith("data/") or src.startswith("assets/")) for src in scripts)
    assert _errors(browser) == []


def _open_attempts(section):
    from selenium.webdriver.common.by import By

    for attempt in section.find_elements(By.CSS_SELECTOR, "details.attempt"):
        if not attempt.get_attribute("open"):
            attempt.find_element(By.TAG_NAME, "summary").click()


@needs_browser
def test_episode_page_shows_the_search_candidates_and_the_attempts_usage(browser, site: Path, runs: dict):
    from selenium.webdriver.common.by import By

    n = [t for t, _ in _site_data(site)["envs"][0]["tasks"]].index(runs["hostile_prediction_task"])
    record = next(ep for ep in _episode_data(site, 0, n)["episodes"] if ep["column"] == 2)["record"]
    _open(browser, site, f"#/task/0/{n}")
    section = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "section.episode[data-column='2']"))
    _open_attempts(section)
    tables = section.find_elements(By.CSS_SELECTOR, "table.candidates")
    assert len(tables) == len(record["attempts"])  # one decision per attempt in `toss`
    for table, attempt in zip(tables, record["attempts"]):
        (search,) = attempt["search"]
        rows = table.find_elements(By.CSS_SELECTOR, "tbody tr")
        assert len(rows) == search["candidates"]
        (chosen,) = table.find_elements(By.CSS_SELECTOR, "tbody tr.chosen")
        assert chosen.find_element(By.TAG_NAME, "code").text == attempt["action_text"]
        assert "★ chosen" in chosen.text
        for row, candidate in zip(rows, search["per_candidate"]):
            cells = [td.text for td in row.find_elements(By.TAG_NAME, "td")]
            assert cells[1] == candidate["action"] and cells[3] == str(candidate["visits"])
            assert cells[2] == f"{candidate['prior']:.3f}" and cells[6] == candidate["prediction"]
    first = tables[0].find_elements(By.CSS_SELECTOR, "tbody tr")
    assert first[-1].find_element(By.CSS_SELECTOR, "td.prediction").text == HOSTILE_PREDICTION
    assert all("The ball landed at" in r.find_element(By.CSS_SELECTOR, "td.prediction").text for r in first[:-1])
    lines = section.find_elements(By.CSS_SELECTOR, ".usage-line")
    assert len(lines) == len(record["attempts"])
    assert lines[0].text == "Usage: 1,200 tokens in (200 cached), 34 out, 1 replayed responses, cost $0.0031"
    time.sleep(0.3)
    assert browser.execute_script("return window.__pwned") is None
    assert browser.execute_script("return document.querySelectorAll('img[src=\"x\"], b').length") == 0
    assert _errors(browser) == []


@needs_browser
def test_overview_shows_tokens_and_cost_per_run_and_env(browser, site: Path, runs: dict):
    from selenium.webdriver.common.by import By

    usage = _site_data(site)["runs"][1]["summary"]["toss"]["usage"]
    _open(browser, site)
    table = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "table.usage[data-env='toss']"))
    (row,) = table.find_elements(By.CSS_SELECTOR, "tbody tr")  # the mock run reports none
    cells = [td.text for td in row.find_elements(By.TAG_NAME, "td")]
    assert cells == ["mock + oracle (perturbation)", "oracle", f"{usage['tokens_in']:,}", f"{usage['cached']:,}",
                     f"{usage['tokens_out']:,}", f"{usage['replayed']:,}", f"${usage['cost']:.4f}"]
    assert _errors(browser) == []


@needs_browser
def test_overview_shows_the_papers_rows_with_their_metric(browser, paper_site: Path):
    from selenium.webdriver.common.by import By

    _open(browser, paper_site)
    summary = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, "table.summary[data-env='phyre']"))
    mock = summary.find_element(By.CSS_SELECTOR, "tr.paper").text
    assert mock.startswith("MOCK (paper, Table 3)") and "1.50%" in mock and "(paper: @1, @10)" in mock
    details = browser.find_element(By.CSS_SELECTOR, "details.paper-rows[data-env='phyre']")
    details.find_element(By.TAG_NAME, "summary").click()
    assert "S.R. at attempt 1, S.R. at attempt 10" in details.text and "mean of 3 runs" in details.text
    headers = [th.text for th in details.find_elements(By.CSS_SELECTOR, "thead th")]
    assert headers == ["#", "Policy", "World model", "Att. 1", "Att. 10"]
    row = details.find_element(By.CSS_SELECTOR, "tr[data-row='36']")
    assert [td.text for td in row.find_elements(By.TAG_NAME, "td")] == [
        "#36", "Qwen-7B (P&I GRPO)", "Qwen-7B (P&I)", "14.92%", "45.56%"]
    assert len(details.find_elements(By.CSS_SELECTOR, "tr[data-row]")) == 36
    assert _errors(browser) == []


@needs_browser
def test_compare_page_lists_the_tasks_only_one_agent_solves(browser, site: Path):
    from selenium.webdriver.common.by import By

    data = _site_data(site)["envs"][0]
    only_oracle = [t for t, cells in data["tasks"] if cells[2][0] and not (cells[0][0] or cells[1][0])]
    _open(browser, site, "#/compare/0")
    rows = _wait(browser, lambda d: d.find_elements(By.CSS_SELECTOR, "table.compare tbody tr"))
    oracle_row = next(r for r in rows if r.text.startswith("only mock + oracle"))
    assert oracle_row.find_elements(By.TAG_NAME, "td")[1].text == str(len(only_oracle))
    assert sorted(a.text for a in oracle_row.find_elements(By.TAG_NAME, "a")) == sorted(only_oracle)
    assert _errors(browser) == []


@needs_browser
@pytest.mark.skipif(not os.environ.get("ICPRL_VIEW_SCREENSHOTS"), reason="set ICPRL_VIEW_SCREENSHOTS=DIR to write "
                    "the README's screenshots")
def test_screenshots_of_a_real_run(browser, tmp_path):
    from selenium.webdriver.common.by import By

    out = Path(os.environ["ICPRL_VIEW_SCREENSHOTS"])
    out.mkdir(parents=True, exist_ok=True)
    mock, oracle, site = tmp_path / "mock", tmp_path / "oracle", tmp_path / "site"
    icprl = [sys.executable, "-m", "icprl_core"]
    envs = ["--env", "iphyre", "--env", "phyre", "--tasks", "3", "--runs", "2"]
    subprocess.run(icprl + ["bench", *envs, "--out", str(mock)], check=True, capture_output=True)
    subprocess.run(icprl + ["bench", *envs, "--world-model", "oracle", "--samples", "8", "--budget", "8",
                            "--out", str(oracle)], check=True, capture_output=True)
    subprocess.run(icprl + ["view", str(mock), str(oracle), "--out", str(site)], check=True, capture_output=True)
    _open(browser, site)
    _wait(browser, lambda d: d.execute_script("var i = document.querySelector('img.plot'); return i && i.complete"))
    browser.save_screenshot(str(out / "view-overview.png"))
    _open(browser, site, "#/task/1/0")  # PHYRE's first task, scrolled to the oracle-search run's first episode
    oracle = "section.episode[data-column='2'] details[open]"
    attempt = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, oracle))
    assert attempt.find_elements(By.CSS_SELECTOR, "table.candidates tr.chosen")
    size = browser.get_window_size()
    browser.set_window_size(1300, 1500)  # the attempt from its replay to its candidates
    try:
        browser.execute_script("document.querySelector(\"section.episode[data-column='2']\").scrollIntoView()")
        time.sleep(1.0)
        browser.save_screenshot(str(out / "view-episode.png"))
    finally:
        browser.set_window_size(size["width"], size["height"])
    assert _errors(browser) == []
