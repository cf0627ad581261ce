// gaitctl serve: polls the JSON API once a second and redraws what changed.
"use strict";

const POLL_MS = 1000;
const COLOURS = { score: "#5b8def", best: "#e8590c", confirm: "#c92a2a", band: "rgba(47,111,222,0.18)" };
const token = new URLSearchParams(location.search).get("token");
let held = null;  // the run drawn: its whole answer, patched by every change since

function api(path) {
  const url = token ? `${path}${path.includes("?") ? "&" : "?"}token=${encodeURIComponent(token)}` : path;
  return fetch(url, { cache: "no-store" }).then((r) => {
    if (!r.ok) throw new Error(`${r.status} ${r.statusText}`);
    return r.json();
  });
}

function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === "class") node.className = v;
    else if (k === "dataset") Object.assign(node.dataset, v);
    else node.setAttribute(k, v);
  }
  for (const c of children) node.append(c instanceof Node ? c : document.createTextNode(c ?? ""));
  return node;
}

// Numbers as the CLI writes them: Python's `{x:.4g}` (gaitctl/core/paramtext.py, report/render.py).
// toPrecision rounds a tie away from zero where Python rounds it to even (12345 -> 1.234e+04),
// so the digits are rounded here from 101 of them, enough to tell a tie from a number near one.
function fmt(x, digits = 4) {
  if (x === null || x === undefined) return "";
  const [mantissa, power] = Math.abs(x).toExponential(100).split("e");
  const all = mantissa.replace(".", ""), rest = all.slice(digits), tie = /^50*$/.test(rest);
  let head = all.slice(0, digits), exp = Number(power);
  if ((rest > "5" && !tie) || (tie && Number(head.at(-1)) % 2)) {
    head = String(Number(head) + 1);
    if (head.length > digits) { head = head.slice(0, digits); exp += 1; }
  }
  const sign = x < 0 || Object.is(x, -0) ? "-" : "";
  const trim = (whole, frac) => { const kept = frac.replace(/0+$/, ""); return kept ? `${whole}.${kept}` : whole; };
  if (exp < -4 || exp >= digits) {  // Python's `g`: exponent form, at least two exponent digits
    return `${sign}${trim(head[0], head.slice(1))}e${exp < 0 ? "-" : "+"}${String(Math.abs(exp)).padStart(2, "0")}`;
  }
  const fixed = exp < 0 ? `${"0".repeat(-exp)}${head}` : head;
  return sign + trim(fixed.slice(0, Math.max(exp, 0) + 1), fixed.slice(Math.max(exp, 0) + 1));
}
// A parameter as format_value writes it: an integer whole. JSON does not tell 12000 from
// 12000.0, so a whole number is taken for an integer, as an integer grid's values are.
const paramText = (v) => (Number.isSafeInteger(v) && !Object.is(v, -0) ? String(v) : fmt(v));
const unitOf = (run) => (run.score_unit ? ` ${run.score_unit}` : "");

function duration(seconds) {
  if (seconds === null || seconds === undefined) return "";
  if (seconds < 1) return `${Math.round(seconds * 1000)} ms`;
  const s = Math.round(seconds), h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60);
  return h ? `${h} h ${m} min` : m ? `${m} min ${s % 60} s` : `${s} s`;
}

function ago(t) {
  const s = Date.now() / 1000 - t;
  return s < 60 ? `${Math.max(0, Math.round(s))} s ago` : s < 3600 ? `${Math.round(s / 60)} min ago`
    : s < 86400 ? `${Math.round(s / 3600)} h ago` : new Date(t * 1000).toLocaleString();
}

// An online learner's run (gaitctl/runs/online.py) stands by its recent mean, not its best step.
// [value, what it is] for the overview's "best so far" column and the run's facts.
function standing(run, overview) {
  if (run.online) {
    const what = `${overview ? "online: " : ""}mean of the last ${run.recent ? run.recent.trials : run.recent_window} trials`;
    return [run.recent ? `${fmt(run.recent.mean)}${unitOf(run)}` : "", what];
  }
  if (!run.best) return ["", overview ? "" : "best"];
  return [`${fmt(run.best.score)}${unitOf(run)}`, `${overview ? "" : "best, "}trial ${run.best.trial}`];
}

function params(p) {
  return Object.entries(p || {}).map(([k, v]) => `${k}=${typeof v === "number" ? paramText(v) : JSON.stringify(v)}`).join(", ");
}

// -- overview ------------------------------------------------------------------------------
// Runs in their campaign or session (groups, from the server), the running first; a filter
// kept in the URL (#filter=...), so a reload or a link shows the same runs.
const TITLED = ["running", "failed", "aborted", "paused", "interrupted", "unfinished"];  // worth a glance from another tab
const collapsed = new Set();
let overview = null, shownOverview = null;

function filterText() {
  const m = location.hash.match(/^#filter=(.*)$/);
  return m ? decodeURIComponent(m[1]) : "";
}

function setFilter(text) {  // replaceState: no hashchange, no history entry per keystroke
  history.replaceState(null, "", text ? `#filter=${encodeURIComponent(text)}` : location.pathname + location.search);
  renderOverview();
}

// Every word must be found in the run's path, recipe name, optimiser or status.
function matches(run, words) {
  const hay = [run.id, run.path, run.name, run.optimiser, run.status].join(" ").toLowerCase();
  return words.every((w) => hay.includes(w));
}

function statusTitle(runs, suffix = "gaitctl") {
  const counts = TITLED.map((s) => [s, runs.filter((r) => r.status === s).length]).filter(([, n]) => n);
  const head = counts.length ? counts.map(([s, n]) => `${n} ${s}`).join(" · ") : runs.length ? `${runs.length} runs` : "";
  return head ? `${head} — ${suffix}` : suffix;
}

// Groups with a running run first, then campaigns, sessions and loose runs; in each, the running first.
function grouped(data) {
  const byId = new Map(data.runs.map((r) => [r.id, r]));
  const groups = data.groups.map((g) => ({ ...g, runs: g.runs.map((id) => byId.get(id)).filter(Boolean) }));
  const claimed = new Set(groups.flatMap((g) => g.runs.map((r) => r.id)));
  const loose = data.runs.filter((r) => !claimed.has(r.id));
  if (loose.length) groups.push({ id: "loose", kind: "loose", label: groups.length ? "other runs" : "runs", folder: "", runs: loose });
  const running = (r) => (r.status === "running" ? 0 : 1);
  for (const g of groups) g.runs = [...g.runs].sort((a, b) => running(a) - running(b));  // stable: by path after
  const rank = (g) => [g.runs.some((r) => r.status === "running") ? 0 : 1, ["campaign", "session", "loose"].indexOf(g.kind)];
  return groups.map((g, i) => [rank(g), i, g]).sort(([a, i], [b, j]) => a[0] - b[0] || a[1] - b[1] || i - j).map(([, , g]) => g);
}

function runRow(run) {
  const done = run.budget ? Math.min(100, (100 * run.trials) / run.budget) : 0;
  const bar = el("span", { class: "bar" }, el("span", { style: `width:${done}%` }));
  const row = el("tr", { class: "run", dataset: { id: run.id } },
    el("td", { class: "wrap" }, el("div", { class: "runname" }, run.label), el("div", { class: "sub" }, run.name)),
    el("td", { class: "wrap" }, run.optimiser, el("div", { class: "sub" }, run.robot)),
    el("td", {}, el("span", { class: `badge ${run.status}` }, run.status)),
    el("td", { class: "num" }, bar, `${run.trials}/${run.budget}`),
    el("td", { class: "num", title: run.params_text }, standing(run, true)[0], el("div", { class: "sub" }, standing(run, true)[1])),
    el("td", { class: "num minor" }, run.confirm && run.confirm.n ? `${fmt(run.confirm.mean)} ± ${fmt(run.confirm.std, 2)}` : ""),
    el("td", { class: "num" }, run.status === "running" ? duration(run.eta_s) || "…" : ""),
    el("td", { class: "num sub minor", dataset: { t: run.updated } }, ago(run.updated)));
  row.addEventListener("click", () => { location.hash = `run=${encodeURIComponent(run.id)}`; });
  return row;
}

function groupBody(group, words) {
  const shown = group.runs.filter((r) => matches(r, words));
  const running = group.runs.filter((r) => r.status === "running").length;
  const open = !collapsed.has(group.id);
  const count = `${shown.length === group.runs.length ? "" : `${shown.length} of `}${group.runs.length} run${group.runs.length === 1 ? "" : "s"}`;
  const toggle = el("button", { class: "toggle", "aria-expanded": String(open), title: open ? "collapse" : "expand" }, open ? "▾" : "▸");
  const head = el("tr", { class: "group-head" }, el("td", { colspan: "8" }, toggle,
    el("b", {}, group.label), " ", el("span", { class: "sub" }, [group.kind === "loose" ? "" : group.kind, group.folder, count,
      running ? `${running} running` : ""].filter(Boolean).join(" · "))));
  head.addEventListener("click", () => { collapsed[open ? "add" : "delete"](group.id); renderOverview(); });
  const body = el("tbody", { class: "group", dataset: { group: group.id, kind: group.kind } }, head, ...(open ? shown.map(runRow) : []));
  body.hidden = !shown.length;
  return body;
}

function renderOverview() {
  if (!overview) return;
  const text = filterText(), words = text.toLowerCase().split(/\s+/).filter(Boolean);
  const input = document.getElementById("filter");
  if (document.activeElement !== input) input.value = text;
  const table = document.getElementById("runs");
  table.querySelectorAll("tbody").forEach((b) => b.remove());
  table.append(...grouped(overview).map((g) => groupBody(g, words)));
  const shown = overview.runs.filter((r) => matches(r, words)).length;
  document.getElementById("shown").textContent = words.length ? `${shown} of ${overview.runs.length} runs` : "";
  document.getElementById("no-runs").hidden = overview.runs.length > 0;
  document.getElementById("no-match").hidden = !overview.runs.length || shown > 0;
  document.querySelector("nav a").href = text ? `#filter=${encodeURIComponent(text)}` : "#";  // back to the same runs
}

function drawOverview(data) {
  document.querySelectorAll("[data-t]").forEach((n) => { n.textContent = ago(Number(n.dataset.t)); });
  document.title = statusTitle(data.runs);
  const seen = JSON.stringify(data);
  if (seen === shownOverview) return;  // rebuilt only when something changed, so clicks land
  shownOverview = seen; overview = data;
  document.getElementById("root").textContent = data.root;
  renderOverview();
  drawSessions(data);
}

function drawSessions(data) {
  // a session names its runs as paths from the folder it ran in, which may not be the view's
  const runOf = (dir) => data.runs.find((r) => r.path === dir || (dir || "").endsWith(`/${r.id}`));
  document.getElementById("sessions").replaceChildren(...data.sessions.map((s) => el("div", { class: "session" },
    el("h3", {}, `${s.name} `, el("span", { class: `badge ${s.needs_attention ? "attention" : "completed"}` },
      s.needs_attention ? "needs attention" : "nothing needs attention")),
    el("div", { class: "sub" }, `rig ${s.rig} · ${s.started} → ${s.ended} · window ${s.window}`),
    el("table", { class: "grid" },
      el("tr", {}, ...["run", "outcome", "why", "trials", "best score"].map((h) => el("th", {}, h))),
      ...s.runs.map((o) => el("tr", {},
        el("td", {}, runOf(o.run_dir) ? el("a", { href: `#run=${encodeURIComponent(runOf(o.run_dir).id)}` }, o.job) : o.job),
        el("td", {}, el("span", { class: `badge ${o.outcome}` }, o.outcome)), el("td", { class: "wrap" }, o.reason || ""),
        el("td", { class: "num" }, `${o.trials ?? 0}/${o.budget ?? "?"}`),
        el("td", { class: "num" }, o.best ? fmt(o.best.score) : "")))))));
  document.getElementById("no-sessions").hidden = data.sessions.length > 0;
}

// -- one run -------------------------------------------------------------------------------
const layoutBase = (extra = {}) => ({
  margin: { l: 60, r: 20, t: 10, b: 50 }, font: { family: "system-ui, sans-serif", size: 12 },
  legend: { orientation: "h", x: 0, y: -0.22, yanchor: "top" }, paper_bgcolor: "#fff", plot_bgcolor: "#fff",
  xaxis: { gridcolor: "#eef0f3", zeroline: false }, yaxis: { gridcolor: "#eef0f3", zeroline: false }, ...extra,
});
const config = { displaylogo: false, responsive: true };

function drawCurve(run) {
  const c = run.curve, score = `score${run.score_unit ? ` (${run.score_unit})` : ""}`;
  const traces = [
    { x: c.trial, y: c.score, mode: "markers", name: "score per trial", marker: { color: COLOURS.score, size: 7, opacity: 0.75 } },
    run.online
      ? { x: c.trial, y: c.moving_mean, mode: "lines", line: { width: 2.5, color: COLOURS.best },
          name: `mean of the last ${run.recent_window} trials` }
      : { x: c.best_trial, y: c.best_so_far, mode: "lines", line: { shape: "hv", width: 2.5, color: COLOURS.best }, name: "best so far" },
  ];
  if (run.confirm && run.confirm.n) {
    traces.push({ x: [Math.max(-1, ...c.trial) + 1], y: [run.confirm.mean], mode: "markers", name:
      `confirmation of trial ${run.confirm.source_trial}: mean ± std, n=${run.confirm.n}`,
      marker: { symbol: "square", size: 10, color: COLOURS.confirm },
      error_y: { type: "data", array: [run.confirm.std], color: COLOURS.confirm, thickness: 2, width: 6 } });
  }
  Plotly.react("curve", traces, layoutBase({
    xaxis: { title: { text: "trial" }, dtick: c.trial.length > 30 ? undefined : 1, tickformat: "d", gridcolor: "#eef0f3", zeroline: false },
    yaxis: { title: { text: score }, gridcolor: "#eef0f3", zeroline: false }, height: 360 }), config);
}

function varied(run) {
  return run.dimensions.filter((d) => d.kind === "numeric" || d.kind === "categorical");
}

// A run of many parameters (the soft arm's 48) shows a page of them at a time, the ones the
// score varies most along first: the API has no parameter importance (a random search has no
// model to ask), so each is ranked by the share of the score's variance its bins explain
// (eta squared; a bin per choice or value, else per fifth of the trials in value order).
const PER_PAGE = 8;
let dimPage = 0, ranked = { version: null, dims: [] };

function scored(run) {
  return run.trials_table.filter((r) => r.status === "completed" && typeof r.score === "number");
}

function spread(rows, name) {
  const sorted = [...rows].sort((a, b) => (a[name] < b[name] ? -1 : a[name] > b[name] ? 1 : 0));
  const values = new Set(rows.map((r) => String(r[name])));
  const bins = new Map();
  sorted.forEach((r, i) => {
    const key = values.size <= 5 || typeof r[name] !== "number" ? String(r[name]) : Math.floor((5 * i) / sorted.length);
    bins.set(key, [...(bins.get(key) || []), r.score]);
  });
  const mean = (xs) => xs.reduce((a, b) => a + b, 0) / xs.length, all = mean(rows.map((r) => r.score));
  const total = rows.reduce((a, r) => a + (r.score - all) ** 2, 0);
  const between = [...bins.values()].reduce((a, ys) => a + ys.length * (mean(ys) - all) ** 2, 0);
  return total > 0 ? between / total : 0;
}

function rankedDims(run) {
  if (ranked.version !== run.version || ranked.id !== run.id) {
    const dims = varied(run), rows = scored(run);
    const order = dims.length <= PER_PAGE || !rows.length ? dims
      : dims.map((d, i) => [spread(rows, d.name), i, d]).sort(([a, i], [b, j]) => b - a || i - j).map(([, , d]) => d);
    ranked = { id: run.id, version: run.version, dims: order };
  }
  return ranked.dims;
}

// The page of dimensions drawn in the slice, parallel-coordinate and posterior panels.
function pageDims(run) {
  const dims = rankedDims(run), pages = Math.max(1, Math.ceil(dims.length / PER_PAGE));
  dimPage = Math.min(Math.max(dimPage, 0), pages - 1);
  const start = dimPage * PER_PAGE, shown = dims.slice(start, start + PER_PAGE);
  const pager = document.getElementById("dim-pager");
  pager.hidden = dims.length <= PER_PAGE;
  document.getElementById("dim-range").textContent = `${start + 1}–${start + shown.length} of ${dims.length} parameters`;
  document.getElementById("dim-prev").disabled = dimPage === 0;
  document.getElementById("dim-next").disabled = dimPage === pages - 1;
  return shown;
}

function turnPage(step) {
  dimPage += step;
  if (held) { drawSlices(held); drawParallel(held); if (shownPosterior) drawPosterior(held, shownPosterior); }
}

function gridLayout(n, extra) {
  const columns = Math.min(n, 4), rows = Math.ceil(n / columns);
  return layoutBase({ grid: { rows, columns, pattern: "independent", ygap: 0.45 }, showlegend: false,
    height: Math.max(300, 280 * rows), ...extra });
}

// A run whose parameters are all structured (a policy's weights) has nothing to plot a score
// against: its slice and parallel-coordinate panels are hidden rather than left empty.
function showPanel(id, dims) {
  document.getElementById(`${id}-panel`).hidden = !dims.length;
  if (!dims.length) Plotly.purge(id);
  return dims.length > 0;
}

const yTitle = (i, n, text) => (i % Math.min(n, 4) ? "" : text);

function drawSlices(run) {
  const dims = pageDims(run), rows = scored(run);
  if (!showPanel("slices", dims)) return;
  const traces = dims.map((d, i) => ({
    x: rows.map((r) => r[d.name]), y: rows.map((r) => r.score), mode: "markers", type: "scatter",
    xaxis: `x${i ? i + 1 : ""}`, yaxis: `y${i ? i + 1 : ""}`, name: d.name,
    text: rows.map((r) => `trial ${r.trial}`), hovertemplate: `%{text}<br>${d.name}=%{x}<br>score %{y}<extra></extra>`,
    marker: { color: rows.map((r) => r.trial), colorscale: "Viridis", size: 7, opacity: 0.85,
      showscale: i === dims.length - 1, colorbar: { title: { text: "trial" }, thickness: 10 } },
  }));
  const axes = {};
  dims.forEach((d, i) => {
    axes[`xaxis${i ? i + 1 : ""}`] = { title: { text: d.unit ? `${d.name} (${d.unit})` : d.name }, gridcolor: "#eef0f3", zeroline: false,
      type: d.kind === "categorical" ? "category" : "linear" };
    axes[`yaxis${i ? i + 1 : ""}`] = { title: { text: yTitle(i, dims.length, `score${unitOf(run) ? ` (${run.score_unit})` : ""}`) },
      gridcolor: "#eef0f3", zeroline: false };
  });
  Plotly.react("slices", traces, gridLayout(dims.length, axes), config);
}

function drawParallel(run) {
  const rows = scored(run), page = pageDims(run);
  if (!showPanel("parallel", page)) return;
  const dims = page.map((d) => {
    if (d.kind === "categorical") {
      const values = d.choices.map(String);
      return { label: d.name, values: rows.map((r) => values.indexOf(String(r[d.name]))),
        tickvals: values.map((_, i) => i), ticktext: values };
    }
    return { label: d.unit ? `${d.name} (${d.unit})` : d.name, values: rows.map((r) => r[d.name]) };
  });
  dims.push({ label: `score${unitOf(run) ? ` (${run.score_unit})` : ""}`, values: rows.map((r) => r.score) });
  Plotly.react("parallel", [{ type: "parcoords", dimensions: dims,
    line: { color: rows.map((r) => r.score), colorscale: "Viridis", showscale: true, colorbar: { title: { text: "score" }, thickness: 10 } } }],
  layoutBase({ height: 360, margin: { l: 60, r: 60, t: 40, b: 20 } }), config);
}

// The posterior comes on its own (rebuilding a model can take a while): asked for once per
// new version of the run, never twice at a time, while the rest of the page keeps updating.
let posteriorAsked = null, posteriorBusy = false, shownPosterior = null;
async function askPosterior(run) {
  const panel = document.getElementById("posterior-panel");
  panel.hidden = !run.bayesian;
  if (!run.bayesian || posteriorBusy || posteriorAsked === run.version) return;
  posteriorBusy = true; posteriorAsked = run.version;
  document.getElementById("posterior-note").textContent = "computing the posterior…";
  try {
    const answer = await api(`/api/posterior?id=${encodeURIComponent(run.id)}`);
    if (currentRun() === run.id) { shownPosterior = answer.posterior; drawPosterior(run, answer.posterior); }
  } finally {
    posteriorBusy = false;
  }
}

function drawPosterior(run, post) {
  const panel = document.getElementById("posterior-panel"), note = document.getElementById("posterior-note");
  panel.hidden = !post;
  if (!post) return;
  if (post.unavailable) { note.textContent = post.unavailable; Plotly.purge("posterior"); return; }
  note.textContent = `through ${params(post.through)}`;
  const page = new Set(pageDims(run).map((d) => d.name)), traces = [], axes = {};
  const names = Object.keys(post.dimensions).filter((name) => page.has(name));
  names.forEach((name, i) => {
    const s = post.dimensions[name], ax = i ? i + 1 : "";
    const upper = s.mean.map((m, k) => m + 2 * s.std[k]), lower = s.mean.map((m, k) => m - 2 * s.std[k]);
    traces.push({ x: s.x, y: upper, mode: "lines", line: { width: 0 }, hoverinfo: "skip", xaxis: `x${ax}`, yaxis: `y${ax}` });
    traces.push({ x: s.x, y: lower, mode: "lines", line: { width: 0 }, fill: "tonexty", fillcolor: COLOURS.band,
      hoverinfo: "skip", xaxis: `x${ax}`, yaxis: `y${ax}` });
    traces.push({ x: s.x, y: s.mean, mode: "lines", line: { color: COLOURS.score, width: 2 }, name: `${name} mean`,
      xaxis: `x${ax}`, yaxis: `y${ax}` });
    traces.push({ x: [post.through[name]], y: [s.mean[s.x.indexOf(post.through[name])]], mode: "markers",
      marker: { color: COLOURS.best, size: 9 }, name: "best point", xaxis: `x${ax}`, yaxis: `y${ax}` });
    const d = run.dimensions.find((x) => x.name === name);
    axes[`xaxis${ax}`] = { title: { text: d && d.unit ? `${name} (${d.unit})` : name }, gridcolor: "#eef0f3", zeroline: false };
    axes[`yaxis${ax}`] = { title: { text: yTitle(i, names.length, `posterior${unitOf(run) ? ` (${run.score_unit})` : ""}`) },
      gridcolor: "#eef0f3", zeroline: false };
  });
  if (!names.length) { Plotly.purge("posterior"); return; }
  Plotly.react("posterior", traces, gridLayout(names.length, axes), config);
}

function drawTrials(run) {
  const names = run.dimensions.map((d) => d.name);
  const head = el("tr", {}, ...["trial", ...names, "status", "score", "attempts", "run time"].map((h, i) =>
    el("th", { class: i === names.length + 1 ? "" : "num" }, h)));  // all but the status, as their cells
  const rows = [...run.trials_table].reverse().map((r) => el("tr", { dataset: { trial: r.trial } },
    el("td", { class: "num" }, String(r.trial)),
    ...names.map((n) => el("td", { class: "num" }, typeof r[n] === "number" ? paramText(r[n]) : typeof r[n] === "string" ? r[n] : JSON.stringify(r[n]))),
    el("td", {}, el("span", { class: `badge ${r.status}` }, r.status)),
    el("td", { class: "num" }, r.score === null ? r.reason : fmt(r.score)),
    el("td", { class: "num" }, String(r.attempts)), el("td", { class: "num" }, duration(r.duration_s))));
  document.getElementById("trials").replaceChildren(el("thead", {}, head), el("tbody", {}, ...rows));
  // a long run's page holds its last trials only (gaitctl/apps/serve/runs.py): say so
  document.getElementById("trials-note").textContent = run.trials_from
    ? `the last ${run.trials_table.length} of ${run.trials} trials, here and in the slice plots and parallel coordinates` : "";
}

function drawRun(run) {
  document.getElementById("run-title").textContent = run.id;
  document.title = `${run.status} · ${run.id} — gaitctl`;
  const fact = (value, label) => el("div", { class: "fact" }, el("b", {}, value), el("span", {}, label));
  document.getElementById("run-facts").replaceChildren(
    fact(el("span", { class: `badge ${run.status}` }, run.status), run.name),
    fact(`${run.trials}/${run.budget}`, `trials${run.abandoned ? `, ${run.abandoned} abandoned` : ""}`),
    fact(standing(run, false)[0] || "–", standing(run, false)[1]),
    fact(run.confirm && run.confirm.n ? `${fmt(run.confirm.mean)} ± ${fmt(run.confirm.std, 2)}` : "–", "confirmed"),
    fact(run.status === "running" ? duration(run.eta_s) || "…" : "–", "ETA"),
    fact(`${run.optimiser}`, `on ${run.robot}`));
  document.getElementById("run-facts").dataset.trials = String(run.trials);
  drawCurve(run); drawSlices(run); drawParallel(run); drawTrials(run); askPosterior(run);
}

// -- routing and polling -------------------------------------------------------------------
// What changed since the version held (gaitctl/apps/serve/delta.py): values set, keys dropped,
// lists cut at a start and extended, dicts changed inside.
function patch(target, changes) {
  for (const key of changes.drop || []) delete target[key];
  Object.assign(target, changes.set || {});
  for (const [key, [start, items]] of Object.entries(changes.splice || {})) target[key] = target[key].slice(0, start).concat(items);
  for (const [key, inner] of Object.entries(changes.within || {})) patch(target[key], inner);
}

function currentRun() {
  const m = location.hash.match(/^#run=(.+)$/);
  return m ? decodeURIComponent(m[1]) : null;
}

let busy = false;
async function tick() {
  if (busy) return;  // a slow answer is not asked for again before it arrives
  busy = true;
  const live = document.getElementById("live");
  try {
    const id = currentRun();
    document.getElementById("overview").hidden = !!id;
    document.getElementById("run").hidden = !id;
    if (id) {
      const version = held && held.id === id ? held.version : "";
      const answer = await api(`/api/run?id=${encodeURIComponent(id)}&version=${encodeURIComponent(version)}`);
      if (answer.changes) {
        // changes apply to the version they were taken from; else the next tick asks for the whole run
        if (held && held.id === answer.id && held.version === answer.base) { patch(held, answer.changes); drawRun(held); }
        else held = null;
      } else if (!answer.unchanged) { held = answer; drawRun(held); }
    } else {
      drawOverview(await api("/api/runs"));
    }
    live.classList.remove("stale"); live.textContent = "● live";
  } catch (error) {
    live.classList.add("stale"); live.textContent = `● ${error.message}`;
  } finally {
    busy = false;
  }
}

window.addEventListener("hashchange", () => {
  held = null; shownOverview = null; posteriorAsked = null; shownPosterior = null; dimPage = 0;
  window.scrollTo(0, 0); tick();
});
window.addEventListener("DOMContentLoaded", () => {
  document.getElementById("filter").addEventListener("input", (e) => setFilter(e.target.value));
  document.getElementById("dim-prev").addEventListener("click", () => turnPage(-1));
  document.getElementById("dim-next").addEventListener("click", () => turnPage(1));
  tick(); setInterval(tick, POLL_MS);
});
