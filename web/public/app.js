// batrig's web page: the dashboard (devices, the running sweep, operator prompts, e-stop), run
// history with filters, a run's plots and tables, and run comparison (lab.js: jobs, calibrations, health). Plain browser JavaScript
// over rigd's REST API (/api/v1) and its event stream; charts by uPlot. No build step.
"use strict";

const batrig = (window.batrig = { plots: {}, status: null, events: [], views: {}, onEvent: {} });
const VIEWS = ["dashboard", "runs", "compare", "jobs", "calibrations", "health"];
const $ = (id) => document.getElementById(id);
const METHODS = ["paper", "batrig", "flow", "onboard"];
const COLORS = { truth: "#000000", paper: "#d1495b", batrig: "#00798c", batrig_raw: "#8fc1c8", flow: "#edae49", onboard: "#66a182",
                 "A": "#3b5ba5", "B": "#e87a5d", "A − B": "#000000", "|IQ|": "#3b5ba5" };

// ---------------------------------------------------------------------------------------------
// API

function token() { return localStorage.getItem("batrig.token") || ""; }

async function api(method, path, body) {
  const headers = {};
  if (token()) headers["Authorization"] = "Bearer " + token();
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const r = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const text = await r.text();
  let j = null;
  try { j = JSON.parse(text); } catch (e) { j = text; }
  if (!r.ok) {
    const e = (j && j.error) || { message: text };
    throw new Error(`${e.message}${e.field ? ` (field '${e.field}')` : ""} [HTTP ${r.status}]`);
  }
  return j;
}

const fmt = (v, d = 4) => (typeof v === "number" && isFinite(v) ? v.toFixed(d) : "—");
function fmtS(s) {
  if (typeof s !== "number" || !isFinite(s)) return "?";
  s = Math.round(s);
  return s >= 3600 ? `${Math.floor(s / 3600)}h${String(Math.floor(s / 60) % 60).padStart(2, "0")}m`
                   : `${Math.floor(s / 60)}m${String(s % 60).padStart(2, "0")}s`;
}
function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v; else if (k.startsWith("on")) e.addEventListener(k.slice(2), v); else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k instanceof Node ? k : document.createTextNode(String(k)));
  return e;
}
// Errors of the page's own requests: a banner at the top (role "alert"), not a modal dialog.
function showError(message) {
  $("page-error-text").textContent = message;
  $("page-error").hidden = false;
}
function fill(table, head, rows) {
  table.replaceChildren(el("thead", {}, el("tr", {}, ...head.map((h) => el("th", {}, h)))), el("tbody", {}, ...rows));
}

// ---------------------------------------------------------------------------------------------
// Dashboard

function renderStatus(st) {
  batrig.status = st;
  $("rig-state").textContent = st.state;
  $("bench").textContent = `bench ${st.bench}${st.simulated ? " (simulated)" : ""}`;
  const rows = Object.entries(st.devices || {}).map(([name, d]) =>
    el("tr", { "data-device": name }, el("td", {}, name), el("td", {}, d.lifecycle),
       el("td", { class: d.health }, d.health), el("td", {}, d.reason || (name === "stand" ? `${d.state} x=${fmt(d.x_mm, 1)} mm` : ""))));
  $("devices").tBodies[0].replaceChildren(...rows);
  $("lease").textContent = st.lease ? `Manual control leased by ${st.lease.who}` : "";
  const run = st.run;
  const live = run && run.running;
  $("run-live").hidden = !live;
  $("run-none").hidden = !!live;
  if (live) {
    $("run-name").textContent = run.sweep;
    $("run-id").textContent = run.id;
    const p = run.point || {};
    $("run-point").textContent = `point ${run.current + 1}/${run.points}: ${p.surface}, ${fmt(p.height_m, 2)} m, ${fmt(p.speed_mps, 2)} m/s, thrust ${fmt(p.thrust, 2)}`;
    $("run-progress").max = run.points;
    $("run-progress").value = run.done + run.failed + (run.invalid || 0);
    $("run-count").textContent = `${run.done} done, ${run.failed} failed, ${run.invalid || 0} invalid, state ${st.state}`;
    $("run-eta").textContent = fmtS(run.eta_s);
    if (run.prompt && run.prompt.length && !$("prompt").open) showPrompt(run.prompt);
  }
  if ((!run || !run.prompt || !run.prompt.length) && $("prompt").open) $("prompt").close();
}

async function refreshStatus() {
  try { renderStatus(await api("GET", "/api/v1/status")); } catch (e) { $("rig-state").textContent = "rigd unreachable"; }
}

function showPrompt(actions) {
  $("prompt-actions").replaceChildren(...actions.map((a) => el("li", {}, a)));
  $("prompt-msg").textContent = "";
  $("prompt-who").value = localStorage.getItem("batrig.who") || "";
  if (!$("prompt").open) $("prompt").showModal();
}

function logEvent(kind, e) {
  batrig.events.push({ kind, e });
  const d = e.data || {};
  let text = `${e.at || ""} ${kind}`;
  if (kind === "point") text += ` #${d.point} ${d.status} ${d.verdict || d.reason || ""}`;
  else if (kind === "progress") text += ` point #${d.point}${d.leg ? ` leg ${d.leg}/${d.legs}` : ""}`;
  else text += " " + JSON.stringify(d);
  const li = el("li", { class: kind }, text);
  $("events").prepend(li);
  while ($("events").children.length > 60) $("events").lastChild.remove();
}

// The live stream. With a token the page first asks for a ticket (EventSource cannot send the
// Authorization header that protected reads need) and asks again for each reconnect, resuming
// after the last event it saw.
// Each call supersedes the ones before it: one still waiting for its ticket opens nothing.
let eventSource = null, lastEventId = 0, reconnect = null, connects = 0;
async function connectEvents() {
  const mine = ++connects;
  if (eventSource) eventSource.close();
  eventSource = null;
  clearTimeout(reconnect);
  let query = `after=${lastEventId}`;
  if (token()) {
    try {
      const t = (await api("POST", "/api/v1/events/ticket", {})).ticket;
      if (mine !== connects) return;
      query += "&ticket=" + encodeURIComponent(t);
    } catch (e) {
      if (mine !== connects) return;
      $("rig-state").textContent = "events: " + e.message;
      reconnect = setTimeout(connectEvents, 5000);
      return;
    }
  }
  const es = (eventSource = new EventSource("/api/v1/events?" + query));
  es.addEventListener("status", (m) => renderStatus(JSON.parse(m.data)));
  for (const kind of ["job", "calibration", "health", "analysis"]) {  // lab.js's views follow these
    es.addEventListener(kind, (m) => {
      if (m.lastEventId) lastEventId = Number(m.lastEventId);
      const e = JSON.parse(m.data);
      logEvent(kind, e);
      if (batrig.onEvent[kind]) batrig.onEvent[kind](e);
    });
  }
  for (const kind of ["state", "progress", "point", "prompt", "operator", "fault", "command"]) {
    es.addEventListener(kind, (m) => {
      if (m.lastEventId) lastEventId = Number(m.lastEventId);
      const e = JSON.parse(m.data);
      logEvent(kind, e);
      if (kind === "prompt") showPrompt(e.data.actions || []);
      if (kind === "state" && ["finished", "aborted"].includes(e.data.event)) loadRuns(true);
    });
  }
  batrig.eventsOpen = false;
  es.onopen = () => { batrig.eventsOpen = true; };
  // EventSource retries on its own with the same URL, whose ticket expires: reconnect here with a
  // fresh one instead.
  es.onerror = () => {
    es.close();
    if (es !== eventSource) return;  // a superseded stream: its successor reconnects
    batrig.eventsOpen = false;
    $("rig-state").textContent = "reconnecting…";
    clearTimeout(reconnect);
    reconnect = setTimeout(connectEvents, 2000);
  };
}

async function loadSweeps() {
  const r = await api("GET", "/api/v1/sweeps");
  $("sweep-file").replaceChildren(...r.sweeps.filter((s) => !s.error).map((s) =>
    el("option", { value: s.file }, `${s.name} (${s.points} points, ~${fmtS(s.duration_s)})`)));
}

async function command(path, body = {}) {
  $("start-msg").textContent = "";
  try { await api("POST", path, body); } catch (e) { $("start-msg").textContent = e.message; }
  refreshStatus();
}

// ---------------------------------------------------------------------------------------------
// Runs

let runsCursor = null;
async function loadRuns(reset) {
  if (reset) { runsCursor = null; $("runs").tBodies[0].replaceChildren(); }
  const q = new URLSearchParams();
  for (const [k, v] of new FormData($("run-filters"))) if (v) q.set(k, v);
  if (runsCursor) q.set("cursor", runsCursor);
  q.set("limit", "25");
  let r;
  try { r = await api("GET", "/api/v1/runs?" + q); } catch (e) { showError(e.message); return; }
  for (const x of r.runs) {
    $("runs").tBodies[0].append(el("tr", { class: "clickable", "data-run": x.id, onclick: () => { location.hash = `#runs/${x.id}`; } },
      el("td", {}, x.id), el("td", {}, x.created_at), el("td", {}, x.sweep_name), el("td", {}, x.bench_id),
      el("td", {}, x.status), el("td", { class: x.outcome || "" }, x.outcome || "—"),
      el("td", {}, `${x.points_done} done / ${x.points_failed} failed` + (x.points_invalid ? ` / ${x.points_invalid} invalid` : "")), el("td", {}, (x.surfaces || []).join(", "))));
  }
  runsCursor = r.next_cursor;
  $("runs-more").hidden = !runsCursor;
}

function summaryTable(table, summary) {
  const surfaces = [...new Set(Object.values(summary).flatMap((by) => Object.keys(by)))].sort();
  fill(table, ["method", ...surfaces], METHODS.map((m) =>
    el("tr", {}, el("td", {}, m), ...surfaces.map((s) => el("td", { class: "num" }, fmt(summary[m] && summary[m][s] && summary[m][s].mse))))));
}

async function showRun(id) {
  const run = await api("GET", `/api/v1/runs/${id}`);
  $("run-view").hidden = false;
  $("rv-id").textContent = run.id;
  $("rv-name").textContent = run.sweep_name;
  $("rv-meta").textContent = `${run.created_at} → ${run.finished_at || "…"} · bench ${run.bench_id} · ${run.status} · outcome ${run.outcome || "—"}${run.resumed ? ` · resumed ${run.resumed}×` : ""} · batrig ${run.provenance && run.provenance.batrig}`;
  for (const f of ["csv", "json", "rslog"]) $("rv-" + f).href = `/api/v1/runs/${id}/export?format=${f}`;
  summaryTable($("rv-summary"), run.summary);
  // batrig MSE over height × speed (mean over surfaces and repeats).
  const cells = {};
  for (const p of run.points) {
    const m = p.metrics.batrig;
    if (p.status !== "done" || !m || typeof m.mse !== "number") continue;  // invalid points are not graded
    const key = `${p.params.height_m}|${p.params.speed_mps}`;
    (cells[key] = cells[key] || []).push(m.mse);
  }
  const hs = [...new Set(run.points.map((p) => p.params.height_m))].sort((a, b) => a - b);
  const vs = [...new Set(run.points.map((p) => p.params.speed_mps))].sort((a, b) => a - b);
  fill($("rv-grid"), ["height \\ speed", ...vs.map((v) => `${v} m/s`)], hs.map((h) =>
    el("tr", {}, el("td", {}, `${h} m`), ...vs.map((v) => {
      const c = cells[`${h}|${v}`];
      return el("td", { class: "num" }, c ? fmt(c.reduce((a, b) => a + b, 0) / c.length) : "—");
    }))));
  fill($("rv-points"), ["#", "surface", "height", "speed", "thrust", "status", ...METHODS.map((m) => `${m} MSE`), "verdict"],
    run.points.map((p) => el("tr", { class: "clickable", "data-point": p.id, onclick: (ev) => showPoint(p, ev.currentTarget) },
      el("td", {}, p.idx), el("td", {}, p.params.surface), el("td", {}, p.params.height_m), el("td", {}, p.params.speed_mps),
      el("td", {}, p.params.thrust), el("td", { class: p.status }, p.status + (p.reason ? `: ${p.reason}` : "")),
      ...METHODS.map((m) => el("td", { class: "num" }, fmt(p.metrics[m] && p.metrics[m].mse))),
      el("td", { class: p.outcome || "" }, p.outcome || "—"))));
  const first = run.points.find((p) => p.status === "done");
  if (first) showPoint(first, document.querySelector(`#rv-points tr[data-point="${first.id}"]`));
}

function plot(name, target, title, labels, columns, yLabel, xLabel = "time [s]") {
  if (batrig.plots[name]) batrig.plots[name].destroy();
  const series = [{ label: xLabel }, ...labels.map((l) => ({ label: l, stroke: COLORS[l] || "#555555", spanGaps: true, width: l === "truth" ? 2 : 1 }))];
  const opts = { title, width: Math.max(400, target.clientWidth || 900), height: 260, series,
                 axes: [{ label: xLabel }, { label: yLabel }], scales: { x: { time: false } } };
  batrig.plots[name] = new uPlot(opts, columns, target);
}

async function showPoint(p, row) {
  document.querySelectorAll("#rv-points tr.selected").forEach((r) => r.classList.remove("selected"));
  if (row) row.classList.add("selected");
  $("pt-label").textContent = `#${p.idx}: ${p.params.surface}, ${p.params.height_m} m, ${p.params.speed_mps} m/s`;
  const s = await api("GET", `/api/v1/points/${p.id}/series?max_points=2000`);
  const names = ["truth", "paper", "batrig", "flow", "onboard"].filter((n) => s.series[n].t.length);
  const joined = uPlot.join(names.map((n) => [s.series[n].t, s.series[n].v]));
  plot("velocity", $("plot-velocity"), "Velocity along the baseline: ground truth vs ultrasonic (paper, batrig), optical flow, onboard", names, joined, "v [m/s]");
  const ph = s.phases;
  plot("phases", $("plot-phases"), "Received phase at the echo peak: A→B, B→A and their difference", ["A", "B", "A − B"], [ph.t, ph.a, ph.b, ph.diff], "phase [rad]");
  try {
    const r = await api("GET", `/api/v1/points/${p.id}/pulses/0`);
    // Sample k (counted from first_sample) is k / f_s after transmit, f_s = f_op / ODR.
    const ms = r.magnitude.map((_, i) => ((r.first_sample + i) / r.sample_rate_hz) * 1e3);
    plot("pulse", $("plot-pulse"), `Raw record 0 (sensor ${r.tx} → ${r.rx}): IQ magnitude, ${fmt(r.sample_rate_hz / 1e3, 2)} kS/s`,
         ["|IQ|"], [ms, r.magnitude], "LSB", "time after transmit [ms]");
  } catch (e) { /* a failed point has no records */ }
}

// ---------------------------------------------------------------------------------------------
// Compare

async function compare(a, b) {
  const [ra, rb] = await Promise.all([api("GET", `/api/v1/runs/${a}`), api("GET", `/api/v1/runs/${b}`)]);
  const surfaces = [...new Set([ra, rb].flatMap((r) => Object.values(r.summary).flatMap((by) => Object.keys(by))))].sort();
  const get = (r, m, s) => r.summary[m] && r.summary[m][s] && r.summary[m][s].mse;
  fill($("compare-table"), ["method", "surface", `run ${a} MSE`, `run ${b} MSE`, "B / A"],
    METHODS.flatMap((m) => surfaces.map((s) => {
      const x = get(ra, m, s), y = get(rb, m, s);
      return el("tr", {}, el("td", {}, m), el("td", {}, s), el("td", { class: "num" }, fmt(x)), el("td", { class: "num" }, fmt(y)),
                el("td", { class: "num" }, x && y ? fmt(y / x, 2) : "—"));
    })));
}

// ---------------------------------------------------------------------------------------------
// Wiring

function route() {
  const [view, id] = (location.hash.slice(1) || "dashboard").split("/");
  for (const v of VIEWS) $("view-" + v).hidden = v !== view;
  document.querySelectorAll("nav a").forEach((a) => a.classList.toggle("active", a.dataset.view === view));
  if (view === "runs") {
    if (!$("runs").tBodies[0].children.length) loadRuns(true);
    if (id) showRun(id).catch((e) => showError(e.message)); else $("run-view").hidden = true;
  }
  if (batrig.views[view]) batrig.views[view](id);  // lab.js: jobs, calibrations, health
}

$("token").value = token();
$("token").addEventListener("change", () => {
  localStorage.setItem("batrig.token", $("token").value.trim());
  // Protected reads: what failed without the token loads now.
  loadSweeps().catch(() => {});
  connectEvents();
  refreshStatus();
});
$("estop").addEventListener("click", () => command("/api/v1/estop", { who: localStorage.getItem("batrig.who") || "web" }));
$("start").addEventListener("click", async () => {
  $("start-msg").textContent = "";
  try {
    const r = await api("POST", "/api/v1/runs", { file: $("sweep-file").value, operator: $("operator").value, who: localStorage.getItem("batrig.who") || "web" });
    $("start-msg").textContent = "";
    logEvent("command", { data: { started: r.run, points: r.points } });
  } catch (e) { $("start-msg").textContent = e.message; }
  refreshStatus();
});
$("pause").addEventListener("click", () => command("/api/v1/sweep/pause"));
$("resume").addEventListener("click", () => command("/api/v1/sweep/resume"));
$("abort").addEventListener("click", () => { if (confirm("Abort the sweep? (It stays resumable.)")) command("/api/v1/sweep/abort"); });
$("prompt-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const who = $("prompt-who").value.trim();
  if (!who) { $("prompt-msg").textContent = "Enter your name: the confirmation is recorded."; return; }
  localStorage.setItem("batrig.who", who);
  try { await api("POST", "/api/v1/prompt/confirm", { who }); $("prompt").close(); }
  catch (e) { $("prompt-msg").textContent = e.message; }
});
$("run-filters").addEventListener("submit", (ev) => { ev.preventDefault(); loadRuns(true); });
$("runs-more").addEventListener("click", () => loadRuns(false));
$("compare-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const f = new FormData(ev.target);
  compare(f.get("a"), f.get("b")).catch((e) => showError(e.message));
});
$("page-error-close").addEventListener("click", () => { $("page-error").hidden = true; });
window.addEventListener("hashchange", route);

route();
refreshStatus();
loadSweeps().catch(() => {});
connectEvents();  // rigd pushes the status over the stream whenever it changes: no polling
