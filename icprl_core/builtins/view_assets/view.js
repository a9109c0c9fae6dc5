// icprl view: the page. Data come from data/site.js (window.ICPRL_SITE) and data/ep/<env>/<n>.js (ICPRL_EPISODE), loaded
// with <script> tags because a page opened from file:// may not fetch. Every node is built with textContent: nothing
// from a run (a model's answer above all) is ever parsed as HTML.
"use strict";

var SITE = window.ICPRL_SITE || null;  // set by data/site.js, loaded before this file
var EPISODES = {};      // "e/n" -> episode data, once loaded
var WAITING = {};       // "e/n" -> callbacks waiting for it
var TIMERS = [];        // replay animations of the page on screen
var FRAME_MS = 400;
var TASK_STATE = {};    // env index -> {filter, sort, dir, text}
window.ICPRL_TIMING = {};

function ICPRL_EPISODE(data) {
  var key = data.env + "/" + data.n;
  EPISODES[key] = data;
  (WAITING[key] || []).forEach(function (done) { done(data); });
  delete WAITING[key];
}

function el(tag, props) {
  var node = document.createElement(tag);
  props = props || {};
  Object.keys(props).forEach(function (key) {
    var value = props[key];
    if (value === null || value === undefined) return;
    if (key === "className") node.className = value;
    else if (key === "onclick" || key === "onchange" || key === "oninput") node[key] = value;
    else node.setAttribute(key, value);
  });
  for (var i = 2; i < arguments.length; i++) add(node, arguments[i]);
  return node;
}

function add(node) {  // add(node, child, child, ...): nodes, arrays of them, or text (never parsed as HTML)
  for (var i = 1; i < arguments.length; i++) {
    var child = arguments[i];
    if (child === null || child === undefined || child === false) continue;
    if (Array.isArray(child)) child.forEach(function (c) { add(node, c); });
    else node.appendChild(typeof child === "object" ? child : document.createTextNode(String(child)));
  }
}

function pct(x) { return x === null || x === undefined ? "–" : (100 * x).toFixed(2) + "%"; }
function pctStd(mean, std) { return pct(mean) + (std === null || std === undefined ? "" : " ± " + (100 * std).toFixed(2)); }
function num(x, digits) { return x === null || x === undefined ? "–" : Number(x).toFixed(digits); }

function columnLabel(env, j) {
  var c = env.columns[j], run = SITE.runs[c[0]];
  return run.label + " · " + run.name + " · run " + c[1];
}

function nav() {
  var box = document.getElementById("nav");
  box.textContent = "";
  add(box, el("a", { href: "#/" }, "overview"));
  SITE.envs.forEach(function (env, e) {
    add(box, el("a", { href: "#/env/" + e }, env.name + " tasks"));
    if (SITE.runs.length > 1) add(box, el("a", { href: "#/compare/" + e }, env.name + " compare"));
  });
}

// ---- overview -----------------------------------------------------------------------------------------------------
function overview(app) {
  add(app, el("h1", {}, "Overview"));
  add(app, el("p", { className: "note" }, SITE.runs.length + " run folder(s): ",
    SITE.runs.map(function (r, i) { return [i ? ", " : "", el("code", {}, r.dir), " (" + r.label + ")"]; }),
    ". Built " + SITE.generated + "."));
  SITE.envs.forEach(function (env, e) {
    var k = env.max_attempts;
    add(app, el("h2", {}, env.name, " ", el("a", { href: "#/env/" + e, className: "badge" }, env.tasks.length + " tasks")));
    var head = el("tr", {}, ["Agent", "Run folder", "Episodes", "Runs", "S.R.@1"].concat(k > 1 ? ["S.R.@" + k] : [])
      .concat(["Avg. Att.", "AUCCESS", "Errors"]).map(function (h) { return el("th", {}, h); }));
    var body = el("tbody");
    var mock = (env.paper || []).filter(function (r) { return r.row === 1; })[0];
    if (mock) {
      var mk = Object.keys(mock.rates);
      add(body, el("tr", { className: "paper" }, el("td", {}, "MOCK (paper, Table 3)"), el("td", {}, "–"),
        el("td", {}, "–"), el("td", {}, "–"), el("td", { className: "num" }, num(mock.rates["1"], 2) + "%"),
        k > 1 ? el("td", { className: "num" }, k in mock.rates ? num(mock.rates[k], 2) + "%" : "– (paper: @" + mk.join(", @") + ")") : null,
        el("td", {}, "–"), el("td", {}, "–"), el("td", {}, "–")));
    }
    SITE.runs.forEach(function (run) {
      var s = run.summary[env.name];
      if (!s) return;
      var sr = s.success_rate_at, sd = s.success_rate_at_std || {};
      add(body, el("tr", {}, el("td", {}, run.label), el("td", {}, run.name), el("td", { className: "num" }, s.episodes),
        el("td", { className: "num" }, s.runs), el("td", { className: "num" }, pctStd(sr["1"], sd["1"])),
        k > 1 ? el("td", { className: "num" }, pctStd(sr[String(k)], sd[String(k)])) : null,
        el("td", { className: "num" }, num(s.avg_attempts, 2)), el("td", { className: "num" }, pct(s.auccess)),
        el("td", { className: "num" }, s.errors || 0)));
    });
    add(app, el("table", { className: "summary", "data-env": env.name }, el("thead", {}, head), body));
    add(app, usageTable(env), paperRows(env));
  });
  add(app, el("h2", {}, "Success rate vs attempts"));
  add(app, el("img", { className: "plot", src: SITE.plot, alt: "success rate vs attempts" }));
  ICPRL_TIMING.overview_ms = performance.now();
}

function tokens(x) { return x === null || x === undefined ? "–" : Number(x).toLocaleString("en-US"); }
function cost(x) { return x === null || x === undefined ? "–" : "$" + Number(x).toFixed(4); }
function spent(u) { return !!u && !!(u.tokens_in || u.tokens_out || u.replayed); }

function usageTable(env) {
  // tokens and cost per run folder, from summary.json (absent for MOCK and the oracle, which report none)
  var runs = SITE.runs.filter(function (run) { return run.summary[env.name] && spent(run.summary[env.name].usage); });
  if (!runs.length) return null;
  return el("table", { className: "usage", "data-env": env.name },
    el("caption", {}, "Tokens and cost (", env.name, "): summed over the env's attempts"),
    el("thead", {}, el("tr", {}, ["Agent", "Run folder", "Tokens in", "Cached in", "Tokens out", "Replayed responses",
      "Cost (USD, estimate)"].map(function (h) { return el("th", {}, h); }))),
    el("tbody", {}, runs.map(function (run) {
      var u = run.summary[env.name].usage;
      return el("tr", {}, el("td", {}, run.label), el("td", {}, run.name), el("td", { className: "num" }, tokens(u.tokens_in)),
        el("td", { className: "num" }, tokens(u.cached)), el("td", { className: "num" }, tokens(u.tokens_out)),
        el("td", { className: "num" }, tokens(u.replayed)), el("td", { className: "num" }, cost(u.cost)));
    })));
}

function usageLine(u) {
  if (!spent(u)) return null;
  return el("div", { className: "usage-line note" }, "Usage: " + tokens(u.tokens_in) + " tokens in (" + tokens(u.cached) +
    " cached), " + tokens(u.tokens_out) + " out, " + tokens(u.replayed) + " replayed responses" +
    (u.cost === null || u.cost === undefined ? "" : ", cost " + cost(u.cost)));
}

function paperRows(env) {
  // the paper's reported rows (Table 3) for this env, in the paper's own columns
  if (!env.paper || !env.paper.length) return null;
  var ks = Object.keys(env.paper[0].rates);
  var group = null, body = el("tbody");
  env.paper.forEach(function (r) {
    if (r.group && r.group !== group) { group = r.group; add(body, el("tr", { className: "group" }, el("td", { colspan: 3 + ks.length }, r.group))); }
    add(body, el("tr", { "data-row": r.row }, el("td", { className: "num" }, "#" + (r.row < 10 ? "0" : "") + r.row),
      el("td", {}, r.policy), el("td", {}, r.world_model || "–"),
      ks.map(function (k) { return el("td", { className: "num" }, num(r.rates[k], 2) + "%"); })));
  });
  return el("details", { className: "paper-rows", "data-env": env.name },
    el("summary", {}, "The paper's " + env.paper.length + " reported rows for " + env.name + " (Table 3)"),
    el("p", { className: "note" }, "Metric: " + SITE.paper_metric + ". Columns: " +
      ks.map(function (k) { return ks.length === 1 ? "S.R." : "S.R. at attempt " + k; }).join(", ") + "."),
    el("table", { className: "paper" }, el("thead", {}, el("tr", {}, ["#", "Policy", "World model"].concat(
      ks.map(function (k) { return ks.length === 1 ? "S.R." : "Att. " + k; })).map(function (h) { return el("th", {}, h); }))), body));
}

// ---- task list ----------------------------------------------------------------------------------------------------
function solvedBy(env, cells) {
  // the run folders (agents) that solved the task in at least one of their runs
  var agents = {};
  cells.forEach(function (cell, j) { if (cell && cell[0]) agents[env.columns[j][0]] = true; });
  return Object.keys(agents).length;
}

function taskList(app, e) {
  var env = SITE.envs[e];
  var state = TASK_STATE[e] = TASK_STATE[e] || { filter: "all", sort: -1, dir: 1, text: "" };
  add(app, el("h1", {}, env.name + ": tasks"));
  add(app, el("p", { className: "note" }, "Cells: ✓ solved / ✗ not, and the attempts used (of " + env.max_attempts +
    "). Click a header to sort, a task to open its episodes. Replays were made for the first " + env.replayed + " tasks."));
  var count = el("span", { className: "note" });
  var filter = el("select", { id: "filter" },
    [["all", "all tasks"], ["solved", "solved (by any run)"], ["unsolved", "unsolved (by every run)"],
      ["one", "solved by one agent only"]].map(function (o) {
      var opt = el("option", { value: o[0] }, o[1]);
      if (o[0] === state.filter) opt.selected = true;
      return opt;
    }));
  var text = el("input", { id: "task-search", type: "search", placeholder: "task id contains…", value: state.text });
  add(app, el("div", { className: "controls" }, el("label", {}, "Show ", filter), text, count));
  var headers = ["Task"].concat(env.columns.map(function (c, j) { return columnLabel(env, j); })).concat(["Solved by"]);
  var headRow = el("tr", {}, headers.map(function (h, i) {
    var th = el("th", { className: "sortable", title: "sort" }, h);
    th.onclick = function () {
      var key = i - 1;  // -1: task id; 0..: a column; columns.length: solved-by count
      if (state.sort === key) state.dir = -state.dir; else { state.sort = key; state.dir = 1; }
      render();
    };
    return th;
  }));
  var body = el("tbody", { id: "tasks" });
  add(app, el("table", { className: "tasks" }, el("thead", {}, headRow), body));
  var rows = env.tasks.map(function (t, n) { return { n: n, id: t[0], cells: t[1], by: solvedBy(env, t[1]) }; });

  function sortKey(row) {
    if (state.sort < 0) return row.n;
    if (state.sort >= env.columns.length) return -row.by;
    var cell = row.cells[state.sort];
    if (!cell) return 1e9;
    return cell[0] ? cell[1] : env.max_attempts + 1;  // solved sooner first, unsolved last
  }

  function render() {
    state.filter = filter.value;
    state.text = text.value;
    var shown = rows.filter(function (row) {
      if (state.text && row.id.indexOf(state.text) < 0) return false;
      if (state.filter === "solved") return row.by > 0;
      if (state.filter === "unsolved") return row.by === 0;
      if (state.filter === "one") return row.by === 1;
      return true;
    });
    shown.sort(function (a, b) { return state.dir * (sortKey(a) - sortKey(b)) || a.n - b.n; });
    var fragment = document.createDocumentFragment();
    shown.forEach(function (row) {
      var tr = el("tr", { "data-task": row.id },
        el("td", {}, el("a", { href: "#/task/" + e + "/" + row.n }, row.id)),
        row.cells.map(function (cell) {
          if (!cell) return el("td", { className: "missing" }, "–");
          return el("td", { className: cell[0] ? "ok" : "fail" }, (cell[0] ? "✓ " : "✗ ") + cell[1]);
        }),
        el("td", { className: "num" }, row.by + " / " + SITE.runs.length));
      fragment.appendChild(tr);
    });
    body.textContent = "";
    body.appendChild(fragment);
    count.textContent = shown.length + " of " + rows.length + " tasks";
  }
  filter.onchange = render;
  text.oninput = render;
  render();
  ICPRL_TIMING.tasks_ms = performance.now();
}

// ---- comparison ---------------------------------------------------------------------------------------------------
function compare(app, e) {
  var env = SITE.envs[e];
  add(app, el("h1", {}, env.name + ": which agent solves what"));
  var sets = SITE.runs.map(function () { return []; }), all = [], none = [];
  env.tasks.forEach(function (t, n) {
    var solvers = {};
    t[1].forEach(function (cell, j) { if (cell && cell[0]) solvers[env.columns[j][0]] = true; });
    var keys = Object.keys(solvers).map(Number);
    if (keys.length === 0) none.push(n);
    else if (keys.length === SITE.runs.length) all.push(n);
    if (keys.length === 1) sets[keys[0]].push(n);
  });
  function links(list) {
    return el("td", {}, list.length ? list.map(function (n, i) {
      return [i ? ", " : "", el("a", { href: "#/task/" + e + "/" + n }, env.tasks[n][0])];
    }) : "–");
  }
  var body = el("tbody");
  SITE.runs.forEach(function (run, i) {
    add(body, el("tr", {}, el("td", {}, "only " + run.label + " (" + run.name + ")"), el("td", { className: "num" }, sets[i].length), links(sets[i])));
  });
  add(body, el("tr", {}, el("td", {}, "every agent"), el("td", { className: "num" }, all.length), links(all)));
  add(body, el("tr", {}, el("td", {}, "no agent"), el("td", { className: "num" }, none.length), el("td", { className: "note" }, "see the task list, filter 'unsolved'")));
  add(app, el("table", { className: "compare" }, el("thead", {}, el("tr", {}, el("th", {}, "Solved by"), el("th", {}, "Tasks"), el("th", {}, "Which"))), body));
}

// ---- episode page -------------------------------------------------------------------------------------------------
function loadEpisode(e, n, done) {
  var key = e + "/" + n;
  if (EPISODES[key]) { done(EPISODES[key]); return; }
  if (WAITING[key]) { WAITING[key].push(done); return; }
  WAITING[key] = [done];
  var script = document.createElement("script");
  script.src = "data/ep/" + e + "/" + n + ".js";
  script.onerror = function () { delete WAITING[key]; done(null); };
  document.body.appendChild(script);
}

function kvTable(obj, skip) {
  var keys = Object.keys(obj || {}).filter(function (k) { return !skip || skip.indexOf(k) < 0; });
  if (!keys.length) return null;
  return el("table", { className: "kv" }, el("tbody", {}, keys.map(function (k) {
    var v = obj[k];
    return el("tr", {}, el("td", {}, k), el("td", {}, typeof v === "object" && v !== null ? JSON.stringify(v) : String(v)));
  })));
}

function animation(frames) {
  var img = el("img", { className: "replay-frame", src: frames[0], alt: "replay", "data-frame": "0" });
  var label = el("span", { className: "note" }, "frame 1 / " + frames.length);
  var i = 0, timer = null;
  function tick() {
    i = (i + 1) % frames.length;
    img.src = frames[i];
    img.setAttribute("data-frame", String(i));
    label.textContent = "frame " + (i + 1) + " / " + frames.length;
  }
  var button = el("button", {}, "pause");
  function play() { timer = setInterval(tick, FRAME_MS); TIMERS.push(timer); button.textContent = "pause"; }
  button.onclick = function () {
    if (timer) { clearInterval(timer); timer = null; button.textContent = "play"; } else play();
  };
  if (frames.length > 1) play();
  return el("div", { className: "replay" }, img, el("div", {}, button, el("br"), label));
}

function candidateTable(candidates) {
  // one row per candidate, in search order (descending prior); every cell is text
  return el("table", { className: "candidates" },
    el("thead", {}, el("tr", {}, ["", "Action (canonical)", "Prior P(a)", "Visits N(a)", "Q(a)", "p_succ",
      "World model's prediction"].map(function (h) { return el("th", {}, h); }))),
    el("tbody", {}, candidates.map(function (c) {
      return el("tr", { className: c.chosen ? "chosen" : null, "data-chosen": c.chosen ? "1" : "0" },
        el("td", {}, c.chosen ? "★ chosen" : ""), el("td", {}, el("code", {}, c.action)),
        el("td", { className: "num" }, num(c.prior, 3)), el("td", { className: "num" }, c.visits),
        el("td", { className: "num" }, c.visits ? num(c.q, 3) : "–"),
        el("td", { className: "num" }, c.p_succ === null ? "–" : num(c.p_succ, 3) + (c.failed ? " (failed reply)" : "")),
        el("td", { className: "prediction" }, c.prediction === null ? el("span", { className: "note" }, "not asked") : c.prediction));
    })));
}

function searchSummary(search) {
  // the decision's summary on one line (its candidates go in their own table)
  return el("div", { className: "search" }, "Search: ", el("span", { className: "search-summary" },
    Object.keys(search).filter(function (k) { return k !== "per_candidate"; }).map(function (k) {
      var v = search[k];
      return k + " " + (typeof v === "number" && !Number.isInteger(v) ? num(v, 3) : String(v));
    }).join(" · ")));
}

function searchView(search) {
  return [searchSummary(search), search.per_candidate ? candidateTable(search.per_candidate) : null];
}

function stepView(step, replayStep, search, multi, index) {
  var facts = el("div", { className: "facts" });
  if (multi) add(facts, el("h3", {}, "Step " + (index + 1)));
  add(facts, el("div", {}, "Answer (raw, as the model wrote it):"), el("pre", { className: "answer" }, step.action_text));
  if (replayStep) {
    add(facts, replayStep.parsed !== null
      ? el("div", {}, "Parsed action: ", el("code", { className: "parsed" }, replayStep.parsed))
      : el("div", { className: "fail" }, "Parse error: ", el("span", { className: "parse-error" }, replayStep.parse_error)));
  } else {
    add(facts, step.valid ? el("div", {}, "Valid action.")
      : el("div", { className: "fail" }, "Invalid: ", el("span", { className: "parse-error" }, step.error)));
  }
  if (step.valid === false && replayStep && step.error) add(facts, el("div", { className: "fail" }, "Error: " + step.error));
  add(facts, el("div", {}, (step.solved ? el("span", { className: "ok" }, "solved") : el("span", { className: "fail" }, "not solved")),
    " · progress " + num(step.progress, 3)));
  if (replayStep && replayStep.events.length) add(facts, el("div", {}, "Events (replayed): "), el("ul", {}, replayStep.events.map(function (ev) { return el("li", {}, ev); })));
  if (search) add(facts, searchSummary(search));
  add(facts, usageLine(step.usage));
  var info = kvTable(step.info);
  if (info) add(facts, el("div", {}, "Step info:"), info);
  var box = el("div", { className: "step" });
  if (replayStep) {
    add(box, el("div", {},
      el("div", { className: "images" },
        el("figure", {}, el("img", { src: replayStep.raw, alt: "observation" }), el("figcaption", {}, "observation (raw)")),
        el("figure", {}, el("img", { src: replayStep.annotated, alt: "annotated observation" }), el("figcaption", {}, "annotated, as the model saw it")),
        replayStep.initial ? el("figure", {}, el("img", { src: replayStep.initial, alt: "attempt start" }), el("figcaption", {}, "as the attempt began")) : null),
      replayStep.text ? el("pre", { className: "state-text" }, replayStep.text) : null));
  }
  add(box, facts);
  if (!search || !search.per_candidate) return box;
  return [box, el("div", { className: "note" }, "Candidates (search order; Q and p_succ from the world model's answers):"),
    candidateTable(search.per_candidate)];
}

function attemptView(ep, attempt, replay, open) {
  var details = el("details", { className: "attempt", "data-attempt": attempt.index });
  if (open) details.open = true;
  var r = replay && replay.attempts ? replay.attempts[attempt.index - 1] : null;
  add(details, el("summary", {}, "Attempt " + attempt.index + ": ",
    attempt.solved ? el("span", { className: "ok" }, "solved") : el("span", { className: "fail" }, attempt.valid ? "failed" : "invalid"),
    " · progress " + num(attempt.progress, 3) + " · ", el("span", { className: "outcome" }, attempt.outcome),
    r && !r.matches ? el("span", { className: "badge warn" }, "replay differs from the record") : null));
  add(details, usageLine(attempt.usage));
  if (r && r.frames.length) add(details, el("h3", {}, "Replay (regenerated in the simulator)"), animation(r.frames));
  var steps = attempt.steps || [{ action_text: attempt.action_text, valid: attempt.valid, error: attempt.error,
    solved: attempt.solved, progress: attempt.progress, info: {} }];
  var searches = attempt.search || [];
  steps.forEach(function (step, i) {
    var search = searches.length === steps.length ? searches[i] : (i === 0 && searches.length === 1 ? searches[0] : null);
    add(details, stepView(step, r ? r.steps[i] : null, search, !!attempt.steps, i));
  });
  if (searches.length && searches.length !== steps.length && steps.length > 1) add(details, el("div", {}, "Search per decision:"), searches.map(searchView));
  return details;
}

function episodePage(app, e, n) {
  var env = SITE.envs[e];
  var task = env.tasks[n];
  if (!task) { add(app, el("p", {}, "No such task.")); return; }
  add(app, el("h1", {}, env.name + " · task ", el("span", { className: "task-id" }, task[0])));
  add(app, el("div", { className: "controls" },
    n > 0 ? el("a", { href: "#/task/" + e + "/" + (n - 1) }, "← previous task") : null,
    el("a", { href: "#/env/" + e }, "task list"),
    n + 1 < env.tasks.length ? el("a", { href: "#/task/" + e + "/" + (n + 1) }, "next task →") : null));
  var holder = el("div", {}, el("p", { className: "note" }, "Loading episodes…"));
  add(app, holder);
  loadEpisode(e, n, function (data) {
    holder.textContent = "";
    if (!data) { add(holder, el("p", { className: "fail" }, "The episode file of this task is missing.")); return; }
    data.episodes.forEach(function (ep) {
      var rec = ep.record;
      var box = el("section", { className: "episode", "data-column": ep.column });
      add(box, el("h2", {}, columnLabel(env, ep.column) + ": ",
        rec.solved ? el("span", { className: "ok" }, "solved in " + rec.attempts_used)
          : el("span", { className: "fail" }, "not solved in " + rec.attempts_used), " of " + rec.max_attempts + " attempts"));
      add(box, el("div", { className: "note" }, "seed " + rec.seed + " · policy " + rec.policy +
        (rec.world_model ? " · world model " + rec.world_model + " (" + (rec.strategy || "auto") + ")" : "") +
        " · " + num(rec.timing.episode_s, 2) + " s"));
      if (rec.error) add(box, el("pre", { className: "fail" }, rec.error));
      if (!ep.replay) add(box, el("div", { className: "note" }, "No replay made for this episode (icprl view --replays). " +
        "Its last attempt as a GIF: ", el("code", {}, ep.show)));
      else if (ep.replay.error) add(box, el("div", { className: "fail" }, "Replay failed: " + ep.replay.error));
      rec.attempts.forEach(function (attempt, i) {
        add(box, attemptView(ep, attempt, ep.replay && !ep.replay.error ? ep.replay : null, rec.attempts.length <= 3 || i === rec.attempts.length - 1));
      });
      add(holder, box);
    });
    ICPRL_TIMING.episode_ms = performance.now();
  });
}

// ---- routing ------------------------------------------------------------------------------------------------------
function route() {
  TIMERS.forEach(clearInterval);
  TIMERS = [];
  var app = document.getElementById("app");
  app.textContent = "";
  if (!SITE) { add(app, el("p", { className: "fail" }, "data/site.js is missing: build the site with icprl view.")); return; }
  var parts = (location.hash || "#/").slice(2).split("/");
  var e = Number(parts[1]), n = Number(parts[2]);
  if (parts[0] === "env" && SITE.envs[e]) taskList(app, e);
  else if (parts[0] === "compare" && SITE.envs[e]) compare(app, e);
  else if (parts[0] === "task" && SITE.envs[e]) episodePage(app, e, n);
  else overview(app);
  window.scrollTo(0, 0);
}

window.addEventListener("hashchange", route);
if (SITE) nav();
route();
