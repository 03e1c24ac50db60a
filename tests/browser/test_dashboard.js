// Browser test of the web page in headless Chromium (Debian's chromium, driven by playwright-core
// from web/node_modules): open the dashboard, start the demo sweep with operator prompts, answer
// every prompt in the dialog, wait for the run to finish, open it and check that the paper's plots
// rendered with data and the MSE table has numbers; then the jobs, calibrations and health views
// (two judged job runs fill the health history and its trend plot). The bench protects reads (api.protect_reads),
// so the page's live events work only through a stream ticket (EventSource cannot send the
// token); the run's "finished" event reaches the page only that way. Synchronises on page state,
// never on sleeps.
//
//   node tests/browser/test_dashboard.js BIN_DIR SOURCE_DIR
"use strict";
const { spawn } = require("child_process");
const fs = require("fs");
const os = require("os");
const path = require("path");

const [binDir, srcDir] = process.argv.slice(2);
const { chromium } = require(path.join(srcDir, "web", "node_modules", "playwright-core"));
const TOKEN = JSON.parse(fs.readFileSync(path.join(srcDir, "fixtures", "bench-sim.json"), "utf8")).api.token;

function fail(msg) {
  console.error("FAIL: " + msg);
  process.exitCode = 1;
  throw new Error(msg);
}

function startRigd() {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), "batrig-browser-"));
  const bench = JSON.parse(fs.readFileSync(path.join(srcDir, "fixtures", "bench-sim.json"), "utf8"));
  bench.sim_config = path.join(srcDir, "fixtures", "sim.json");
  bench.api.protect_reads = true;
  const benchFile = path.join(dir, "bench.json");
  fs.writeFileSync(benchFile, JSON.stringify(bench));
  fs.symlinkSync(path.join(srcDir, "fixtures", "sweeps"), path.join(dir, "sweeps"));
  fs.mkdirSync(path.join(dir, "jobs"));
  fs.writeFileSync(path.join(dir, "jobs", "nightly.json"), JSON.stringify(
    { name: "nightly", sweep: "demo.json", when: "0 2 * * *", time_zone: "Europe/Zurich", window_h: 6 }));
  // Judged against the page's own demo run (run 1): rig health's history and trend.
  fs.writeFileSync(path.join(dir, "jobs", "judged.json"), JSON.stringify(
    { name: "judged", sweep: "demo.json", when: "0 2 * * *", time_zone: "Europe/Zurich", window_h: 6, baseline: { run: 1 } }));
  const p = spawn(path.join(binDir, "rigd"), ["--bench", benchFile, "--serve",
    "--http", "127.0.0.1:0", "--db", path.join(dir, "b.sqlite")], { stdio: ["ignore", "pipe", "pipe"] });
  let out = "";
  const url = new Promise((resolve, reject) => {
    const onData = (b) => {
      out += b.toString();
      const m = out.match(/listening on (http:\/\/127\.0\.0\.1:\d+)\//);
      if (m) resolve(m[1]);
    };
    p.stdout.on("data", onData);
    p.stderr.on("data", onData);
    p.on("exit", (code) => reject(new Error(`rigd exited (${code}) before listening:\n${out}`)));
  });
  return { p, url, log: () => out, dir };
}

(async () => {
  const rigd = startRigd();
  let browser = null;
  try {
    browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium", headless: true,
                                      args: ["--no-sandbox", "--disable-gpu"] });
    const url = await rigd.url;
    // Protected reads: neither the status nor the stream answers without the token or a ticket.
    for (const route of ["/api/v1/status", "/api/v1/events", "/api/v1/events?ticket=1.forged"]) {
      const r = await fetch(url + route);
      if (r.status !== 401) fail(`GET ${route} without a token answered ${r.status}, not 401`);
    }
    const page = await browser.newPage({ viewport: { width: 1280, height: 1000 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(e.message));
    // The page reports errors in its banner, never in a modal dialog (alert, confirm aside).
    page.on("dialog", (d) => { if (d.type() === "alert") errors.push(`an alert() dialog: ${d.message()}`); d.dismiss(); });
    // The status arrives over the event stream: the page asks for it only on load, on a token
    // change and after its own commands, never on a timer or per event.
    let statusGets = 0;
    page.on("request", (r) => { if (new URL(r.url()).pathname === "/api/v1/status") statusGets++; });
    const pushedStatus = () => page.evaluate(() => window.batrig.status && window.batrig.status.run);
    await page.goto(url + "/");
    await page.fill("#token", TOKEN);
    await page.dispatchEvent("#token", "change");
    // The dashboard shows the four devices and the sweep list.
    await page.waitForFunction(() => document.querySelectorAll("#devices tbody tr").length === 4, null, { timeout: 30000 });
    await page.waitForSelector('#sweep-file option[value="demo.json"]', { state: "attached" });
    await page.selectOption("#sweep-file", "demo.json");
    await page.selectOption("#operator", "prompt");
    await page.click("#start");
    await page.waitForFunction(() => document.querySelector("#start-msg").textContent === "" &&
                               window.batrig.status && window.batrig.status.run && window.batrig.status.run.running,
                               null, { timeout: 30000 });
    // Answer prompts until the run finishes.
    let prompts = 0;
    const finished = () => page.evaluate(() => window.batrig.events.some((x) => x.kind === "state" && x.e.data.event === "finished"));
    const deadline = Date.now() + 240000;
    while (!(await finished())) {
      if (Date.now() > deadline) fail("the demo sweep did not finish; rigd said:\n" + rigd.log());
      const which = await Promise.race([
        page.waitForSelector("dialog#prompt[open]", { timeout: 240000 }).then(() => "prompt"),
        page.waitForFunction(() => window.batrig.events.some((x) => x.kind === "state" && x.e.data.event === "finished"),
                             null, { timeout: 240000 }).then(() => "done"),
      ]);
      if (which === "prompt") {
        const actions = await page.textContent("#prompt-actions");
        if (!actions.trim()) fail("the prompt dialog shows no actions");
        await page.fill("#prompt-who", "browser-test");
        await page.click("#prompt-confirm");
        await page.waitForSelector("dialog#prompt[open]", { state: "detached", timeout: 30000 })
          .catch(() => page.waitForFunction(() => !document.querySelector("#prompt").open, null, { timeout: 30000 }));
        prompts++;
      }
    }
    if (prompts < 1) fail("no operator prompt was shown");
    // The run's counts on the page came by push: they match the finished run, and the page made
    // a handful of status requests over a sweep of a minute or more (a 2 s poll makes 30 and more).
    await page.waitForFunction(() => window.batrig.status.run && !window.batrig.status.run.running &&
                               window.batrig.status.run.done + window.batrig.status.run.failed + (window.batrig.status.run.invalid || 0) === 4,
                               null, { timeout: 30000 }).catch(async () => fail(`the pushed status did not follow the run: ${JSON.stringify(await pushedStatus())}`));
    if (statusGets > 6) fail(`the page asked for the status ${statusGets} times during the sweep (it should be pushed)`);
    // The events came over a ticketed stream (the access log shows it; the ticket is not logged).
    if (!/POST \/api\/v1\/events\/ticket \[[^\]]*\] 200/.test(rigd.log())) fail("the page never asked for a stream ticket");
    if (!/GET \/api\/v1\/events \[stream\] 200/.test(rigd.log())) fail("the page's event stream was not admitted");
    if (/ticket=/.test(rigd.log())) fail("a ticket appears in rigd's log");
    // Open the run and check the plots.
    const runId = await page.evaluate(() => window.batrig.events.find((x) => x.kind === "state" && x.e.data.event === "finished").e.data.run);
    await page.goto(`${url}/#runs/${runId}`);
    await page.waitForFunction(() => {
      const p = window.batrig.plots;
      return p.velocity && p.phases && p.pulse && p.velocity.data[0].length > 50 && p.phases.data[0].length > 10;
    }, null, { timeout: 30000 });
    const check = await page.evaluate(() => {
      const v = window.batrig.plots.velocity;
      const labels = v.series.slice(1).map((s) => s.label);
      const nonNull = v.data.slice(1).map((col) => col.filter((x) => x != null).length);
      // Pixels drawn: non-transparent pixels of each chart's canvas.
      const pixels = (sel) => {
        const canvas = document.querySelector(sel + " canvas");
        const img = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
        let n = 0;
        for (let i = 3; i < img.length; i += 4) if (img[i] > 0) n++;
        return n;
      };
      const drawn = pixels("#plot-velocity"), drawnPhases = pixels("#plot-phases");
      const summary = [...document.querySelectorAll("#rv-summary td.num")].map((td) => td.textContent);
      const pulse = window.batrig.plots.pulse;
      const peak = pulse ? pulse.data[1].indexOf(Math.max(...pulse.data[1])) : -1;
      return { labels, nonNull, drawn, drawnPhases, summary,
               pulseAxis: pulse && pulse.axes[0].label, pulsePeakMs: pulse && pulse.data[0][peak] };
    });
    for (const l of ["truth", "paper", "batrig", "flow", "onboard"]) {
      const i = check.labels.indexOf(l);
      if (i < 0 || check.nonNull[i] < 20) fail(`velocity plot lacks data for ${l}: ${JSON.stringify(check)}`);
    }
    // The grid alone draws about 1500 pixels; lines add thousands.
    if (check.drawn < 8000) fail(`the velocity chart canvas is nearly blank (${check.drawn} pixels drawn)`);
    if (check.drawnPhases < 5000) fail(`the phase chart canvas is nearly blank (${check.drawnPhases} pixels drawn)`);
    // A number per method and surface with a graded point (on a busy host a point may be
    // invalid, not graded, and its surface then has no column).
    const run = await (await fetch(`${url}/api/v1/runs/${runId}`, { headers: { Authorization: `Bearer ${TOKEN}` } })).json();
    const graded = new Set(run.points.filter((p) => p.status === "done").map((p) => p.params.surface));
    if (graded.size < 1) fail(`run ${runId} has no graded point: ${JSON.stringify(run.points.map((p) => p.status))}`);
    if (check.summary.filter((s) => /^\d/.test(s)).length !== 4 * graded.size)
      fail(`the MSE table lacks numbers for ${[...graded]}: ${check.summary}`);
    // The raw record's x axis is time after transmit: the echo's peak lies near the round trip
    // 2h/c of the point's height (the first graded point is plotted).
    const first = run.points.find((p) => p.status === "done");
    const roundTripMs = (2 * first.params.height_m / 343) * 1e3;
    if (check.pulseAxis !== "time after transmit [ms]") fail(`the raw record's x axis is '${check.pulseAxis}'`);
    if (!(check.pulsePeakMs > 0.7 * roundTripMs && check.pulsePeakMs < 1.4 * roundTripMs))
      fail(`the raw record's echo peaks at ${check.pulsePeakMs} ms, the round trip at ${first.params.height_m} m is ${roundTripMs.toFixed(2)} ms`);
    // A request that fails shows in the banner.
    await page.goto(`${url}/#runs/999999`);
    await page.waitForSelector("#page-error:not([hidden])", { timeout: 30000 });
    const banner = await page.textContent("#page-error-text");
    if (!/HTTP 404/.test(banner)) fail(`the error banner says '${banner}'`);
    await page.click("#page-error-close");
    await page.waitForSelector("#page-error", { state: "hidden", timeout: 30000 });
    await page.screenshot({ path: path.join(rigd.dir, "run.png"), fullPage: true });
    // Jobs: the job file's job with its next due time; Disable is recorded in the history and the
    // table follows (the "job" event refreshes it).
    await page.goto(`${url}/#jobs`);
    await page.waitForSelector('#jobs tr[data-job="nightly"]', { timeout: 30000 });
    const due = await page.textContent('#jobs tr[data-job="nightly"] td:nth-child(5)');
    if (!/^\d{4}-\d\d-\d\dT0[01]:00:00Z$/.test(due)) fail(`the job's next due time is '${due}', not 02:00 in Zurich`);
    await page.click('#jobs tr[data-job="nightly"] .job-toggle');
    await page.waitForFunction(() => {
      const row = document.querySelector('#jobs tr[data-job="nightly"]');
      return row && row.children[5].textContent === "no" &&
             [...document.querySelectorAll("#job-history td")].some((td) => td.textContent === "disabled");
    }, null, { timeout: 30000 });
    // Calibrations: the view loads (this rig has none yet) without an error.
    await page.goto(`${url}/#calibrations`);
    await page.waitForFunction(() => document.querySelectorAll("#calibrations th").length === 9, null, { timeout: 30000 });
    const calMsg = await page.textContent("#cal-msg");
    if (calMsg) fail(`the calibrations view says: ${calMsg}`);
    // Health: two judged runs of the "judged" job (Run now on the jobs view, then the API) fill
    // the history; the view shows the state, the last judgement metric by metric and the trend
    // plot with its baseline band, refreshed by the "health" events.
    await page.goto(`${url}/#jobs`);
    await page.waitForSelector('#jobs tr[data-job="judged"]', { timeout: 30000 });
    await page.click('#jobs tr[data-job="judged"] .job-run');
    await page.goto(`${url}/#health`);
    const judgedRows = (n) => page.waitForFunction((k) =>
      [...document.querySelectorAll("#health-history tr")].filter((tr) => tr.children[1] && tr.children[1].textContent === "judged").length >= k,
      n, { timeout: 240000 });
    await judgedRows(1);
    const again = await fetch(`${url}/api/v1/jobs/judged/run`, { method: "POST", headers: { Authorization: `Bearer ${TOKEN}`, "Content-Type": "application/json" }, body: "{}" });
    if (again.status !== 200) fail(`POST /api/v1/jobs/judged/run answered ${again.status}`);
    await judgedRows(2);
    await page.waitForFunction(() => window.batrig.plots.health && window.batrig.plots.health.data[0].length >= 2, null, { timeout: 30000 });
    const health = await page.evaluate(() => {
      const canvas = document.querySelector("#plot-health canvas");
      const img = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
      let drawn = 0;
      for (let i = 3; i < img.length; i += 4) if (img[i] > 0) drawn++;
      const h = window.batrig.plots.health;
      return { state: document.querySelector("#health-state").textContent, metrics: document.querySelectorAll("#health-metrics tr").length,
               options: [...document.querySelectorAll("#health-metric option")].map((o) => o.value), chosen: document.querySelector("#health-metric").value,
               labels: h.series.slice(1).map((x) => x.label), baseline: h.data[2], value: h.data[1], drawn, msg: document.querySelector("#health-msg").textContent };
    });
    if (!["good", "degraded", "quarantined"].includes(health.state)) fail(`the health view shows state '${health.state}'`);
    if (health.msg) fail(`the health view says: ${health.msg}`);
    if (health.metrics < 15) fail(`the last judgement lists ${health.metrics - 1} metrics`);
    if (!health.options.includes("abs_bias batrig") || health.chosen !== "abs_bias batrig") fail(`trend metrics: ${JSON.stringify(health)}`);
    if (health.labels.join() !== "this run,baseline,degraded beyond") fail(`trend series: ${health.labels}`);
    if (!health.value.every((v) => v > 0) || !health.baseline.every((v) => v > 0)) fail(`trend values: ${JSON.stringify(health)}`);
    if (health.drawn < 3000) fail(`the trend chart canvas is nearly blank (${health.drawn} pixels drawn)`);
    if (errors.length) fail("page errors: " + errors.join("; "));
    console.log(`ok: ${prompts} prompts answered, ${statusGets} status requests, run ${runId} plotted (velocity ${check.drawn}, phases ${check.drawnPhases} pixels), jobs view disabled a job, calibrations view loaded, health view with ${health.value.length} judged runs (state ${health.state}), screenshot ${rigd.dir}/run.png`);
  } catch (e) {
    if (!process.exitCode) console.error("FAIL: " + e.message + "\nrigd said:\n" + rigd.log());
    process.exitCode = 1;
  } finally {
    if (browser) await browser.close();
    rigd.p.kill("SIGTERM");
  }
})();
