// batrig's web page, lab operations: the nightly jobs (schedule, next due time, state, history,
// run now / enable / disable), the calibration records (values, the active one, activation and
// roll-back, a comparison of two) and rig health (state, clearing, the last judgement, a trend
// plot over the judged runs with the baseline band). Uses app.js's helpers ($, api, el, fill,
// fmt); its views register in batrig.views and refresh on the "job", "calibration" and "health"
// events.
"use strict";

const who = () => localStorage.getItem("batrig.who") || "web";

function jobState(j) {
  if (j.running) return `running run ${j.run}`;
  if (j.run !== null && j.run !== undefined) return `interrupted run ${j.run} (resumes)`;
  if (j.pending) return `${j.deferred ? "deferred" : "waiting"} (due ${j.pending})`;
  return "—";
}

async function jobCommand(name, verb) {
  $("jobs-msg").textContent = "";
  try { await api("POST", `/api/v1/jobs/${encodeURIComponent(name)}/${verb}`, { who: who() }); }
  catch (e) { $("jobs-msg").textContent = e.message; }
  loadJobs();
}

async function loadJobs() {
  let list, hist;
  try {
    [list, hist] = await Promise.all([api("GET", "/api/v1/jobs"), api("GET", "/api/v1/job-history?limit=50")]);
  } catch (e) { $("jobs-msg").textContent = e.message; return; }
  $("jobs-now").textContent = list.now;
  fill($("jobs"), ["job", "sweep", "when", "time zone", "next due (UTC)", "enabled", "state", ""],
    list.jobs.map((j) => el("tr", { "data-job": j.name },
      el("td", { title: j.description || "" }, j.name), el("td", {}, j.sweep), el("td", {}, j.when), el("td", {}, j.time_zone),
      el("td", {}, j.next_due || "—"), el("td", {}, j.enabled ? "yes" : "no"), el("td", { class: "job-state" }, jobState(j)),
      el("td", {}, el("button", { class: "job-run", onclick: () => jobCommand(j.name, "run") }, "Run now"), " ",
         el("button", { class: "job-toggle", onclick: () => jobCommand(j.name, j.enabled ? "disable" : "enable") },
            j.enabled ? "Disable" : "Enable")))));
  $("jobs-problems").replaceChildren(...list.problems.map((p) => el("li", {}, p)));
  fill($("job-history"), ["at (UTC)", "job", "what", "due", "run", "detail"],
    hist.history.map((h) => el("tr", { class: "hist-" + h.kind },
      el("td", {}, h.at), el("td", {}, h.job), el("td", {}, h.kind), el("td", {}, h.due || ""),
      el("td", {}, h.run !== null ? el("a", { href: `#runs/${h.run}` }, h.run) : ""),
      el("td", {}, historyDetail(h.detail)))));
}

function historyDetail(d) {
  const parts = [];
  for (const k of ["why", "who", "exit_code", "outcome", "url", "error"]) if (d && d[k] !== undefined) parts.push(`${k} ${d[k]}`);
  if (d && d.reports && d.reports.junit) parts.push(`JUnit ${d.reports.junit}`);
  return parts.join(", ");
}

async function loadCalibrations() {
  let list;
  try { list = await api("GET", "/api/v1/calibrations"); } catch (e) { $("cal-msg").textContent = e.message; return; }
  fill($("calibrations"), ["id", "created (UTC)", "from run", "active", "velocity scale", "baseline [m]", "kit drift [ppm]", "hash", ""],
    list.calibrations.map((c) => el("tr", { "data-calibration": c.id, class: c.active ? "active" : "" },
      el("td", {}, c.id), el("td", {}, c.created_at), el("td", {}, c.source_run !== null ? el("a", { href: `#runs/${c.source_run}` }, c.source_run) : "—"),
      el("td", {}, c.active ? "active" : ""), el("td", { class: "num" }, fmt(c.velocity_scale, 4)),
      el("td", { class: "num" }, fmt(c.baseline_m, 5)), el("td", { class: "num" }, fmt(c.kit_clock_drift_ppm, 1)),
      el("td", { title: c.hash }, c.hash.slice(0, 12)),
      el("td", {}, c.active ? "" : el("button", { class: "cal-activate", onclick: () => activateCalibration(c.id) }, "Activate")))));
  fill($("cal-log"), ["at (UTC)", "calibration", "who", "why"],
    list.log.map((l) => el("tr", {}, el("td", {}, l.at), el("td", {}, l.calibration), el("td", {}, l.who), el("td", {}, l.why || ""))));
}

async function activateCalibration(id) {
  const why = prompt(`Activate calibration ${id}: why? (recorded)`);
  if (why === null) return;
  $("cal-msg").textContent = "";
  try { await api("POST", `/api/v1/calibrations/${id}/activate`, { who: who(), why }); }
  catch (e) { $("cal-msg").textContent = e.message; }
  loadCalibrations();
}

async function compareCalibrations(a, b) {
  $("cal-msg").textContent = "";
  try {
    const r = await api("GET", `/api/v1/calibrations/${a}/compare${b ? `?with=${b}` : ""}`);
    fill($("cal-compare"), ["value", `calibration ${r.a}`, `calibration ${r.b}`, "delta", "σ", "z"],
      Object.entries(r.deltas).map(([name, d]) => el("tr", { class: d.z !== null && Math.abs(d.z) > 3 ? "moved" : "" },
        el("td", {}, name), el("td", { class: "num" }, fmt(d.a, 6)), el("td", { class: "num" }, fmt(d.b, 6)),
        el("td", { class: "num" }, fmt(d.delta, 6)), el("td", { class: "num" }, fmt(d.sigma, 6)), el("td", { class: "num" }, fmt(d.z, 1)))));
  } catch (e) { $("cal-msg").textContent = e.message; }
}

// ---------------------------------------------------------------------------------------------
// Health

let healthRows = [];

async function loadHealth() {
  let st, hist;
  try {
    [st, hist] = await Promise.all([api("GET", "/api/v1/health"), api("GET", "/api/v1/health/history?limit=200")]);
  } catch (e) { $("health-msg").textContent = e.message; return; }
  $("health-state").textContent = st.state;
  $("health-state").className = "health-" + st.state;
  $("health-why").textContent = (st.since ? `since ${st.since}: ` : "") + (st.why || "");
  $("health-clear").hidden = st.state === "good";
  healthRows = hist.history.slice().reverse();  // oldest first
  const judged = healthRows.filter((h) => h.event === "judged" && h.detail && h.detail.metrics);
  const last = judged[judged.length - 1];
  $("health-last").textContent = last ? `run ${last.run_id} against run ${last.baseline_run}: ${last.detail.level}` : "none yet";
  fill($("health-metrics"), ["metric", "of", "baseline", "this run", "ratio", "95 % interval", "level"],
    (last ? last.detail.metrics : []).map((m) => el("tr", { class: m.judged && m.level !== "ok" ? "moved" : "" },
      el("td", {}, m.metric + (m.judged ? "" : " (not judged)")), el("td", {}, m.subject), el("td", { class: "num" }, fmt(m.baseline, 5)),
      el("td", { class: "num" }, fmt(m.value, 5)), el("td", { class: "num" }, fmt(m.ratio, 2)),
      el("td", { class: "num" }, `${fmt(m.lo, 2)} – ${fmt(m.hi, 2)}`), el("td", {}, m.level))));
  fill($("health-history"), ["at (UTC)", "event", "state", "run", "baseline", "level", "why / who"],
    hist.history.map((h) => el("tr", { class: "health-" + h.state },
      el("td", {}, h.at), el("td", {}, h.event), el("td", {}, h.state),
      el("td", {}, h.run_id !== null ? el("a", { href: `#runs/${h.run_id}` }, h.run_id) : ""),
      el("td", {}, h.baseline_run !== null ? h.baseline_run : ""), el("td", {}, (h.detail && h.detail.level) || ""),
      el("td", {}, (h.why || "") + (h.who ? ` (${h.who})` : "")))));
  const keys = [...new Set(judged.flatMap((h) => h.detail.metrics.map((m) => `${m.metric} ${m.subject}`)))].sort();
  const sel = $("health-metric"), keep = sel.value || "abs_bias batrig";
  sel.replaceChildren(...keys.map((k) => el("option", { value: k }, k)));
  sel.value = keys.includes(keep) ? keep : keys[0] || "";
  plotHealth();
}

// The chosen metric per judged run (x: run id), its baseline and the degrade limit as a band.
function plotHealth() {
  const [metric, subject] = ($("health-metric").value || " ").split(" ");
  const pts = healthRows.filter((h) => h.event === "judged" && h.detail && h.detail.metrics)
    .map((h) => [h, h.detail.metrics.find((m) => m.metric === metric && m.subject === subject)]).filter(([, m]) => m)
    .sort(([a], [b]) => a.run_id - b.run_id);  // uPlot's x must ascend
  const runs = pts.map(([h]) => h.run_id), value = pts.map(([, m]) => m.value), base = pts.map(([, m]) => m.baseline);
  // The band: from the baseline to where the metric counts as degraded (the rule's ratio).
  const limit = pts.map(([, m]) => m.degrade_limit);
  if (batrig.plots.health) batrig.plots.health.destroy();
  const target = $("plot-health");
  const opts = { title: `${metric} of ${subject}: each judged run against its baseline`, width: Math.max(400, target.clientWidth || 900), height: 260,
    series: [{ label: "run" }, { label: "this run", stroke: "#c0392b", width: 2, points: { show: true } },
             { label: "baseline", stroke: "#2c7fb8" }, { label: "degraded beyond", stroke: "#999999", dash: [4, 4] }],
    bands: [{ series: [3, 2], fill: "rgba(44, 127, 184, 0.15)" }],
    axes: [{ label: "run" }, { label: metric }], scales: { x: { time: false } } };
  batrig.plots.health = new uPlot(opts, [runs, value, base, limit], target);
}

async function clearHealth() {
  const why = prompt("Clear the rig's health: why? (recorded with your name)");
  if (why === null) return;
  $("health-msg").textContent = "";
  try { await api("POST", "/api/v1/health/clear", { who: who(), why }); }
  catch (e) { $("health-msg").textContent = e.message; }
  loadHealth();
}

batrig.views.health = loadHealth;
batrig.onEvent.health = () => { if (!$("view-health").hidden) loadHealth(); };
$("health-metric").addEventListener("change", plotHealth);
$("health-clear").addEventListener("click", clearHealth);
batrig.views.jobs = loadJobs;
batrig.views.calibrations = loadCalibrations;
batrig.onEvent.job = () => { if (!$("view-jobs").hidden) loadJobs(); };
batrig.onEvent.calibration = () => { if (!$("view-calibrations").hidden) loadCalibrations(); };
$("cal-compare-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const f = new FormData(ev.target);
  compareCalibrations(f.get("a"), f.get("b"));
});
