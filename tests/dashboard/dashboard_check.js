// One check of the dashboard in a real browser, for tests/dashboard/dashboard_test.cpp:
//   node dashboard_check.js CHECK WS_ENDPOINT BASE_URL [ARGS...]
// connects playwright-core over CDP to a headless chromium the test started (and owns:
// it kills it on every exit path), opens BASE_URL, does CHECK, and prints one line
// "RESULT {json}" with what it measured; on failure "FAIL message" and exit code 1.
// Every wait has a deadline. Console errors and page errors, and any request that leaves
// BASE_URL's origin, are collected and reported in every RESULT.
//
// CHECK:
//   load                      the page loads, goes live, draws
//   canvas                    pixels of the 3D view, twice, two seconds apart
//   fitness RUN_ID            the fitness plot of run RUN_ID: its points
//   inject TOKEN JOINT        the page's control injects JOINT:locked (TOKEN into the
//                             dialog); waits for the timeline's diagnosis of JOINT
//                             [SCREENSHOT_PATH] then a screenshot of the page
//   restart                   prints "LIVE" when live, waits for the link to drop and come
//                             back (the test restarts the daemon meanwhile)
"use strict";

const { chromium } = require("playwright-core");

const [check, endpoint, base, ...args] = process.argv.slice(2);

function fail(message) {
  process.stdout.write("FAIL " + message + "\n");
  process.exit(1);
}

// Polls `f` (async, truthy when done) every 100 ms for at most `ms`: its value, or null.
async function poll(f, ms) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() > end) return null;
    await new Promise((r) => setTimeout(r, 100));
  }
}

// The same, failing the check at the deadline.
async function until(what, f, ms) {
  const v = await poll(f, ms);
  if (!v) fail(`${what}: not within ${ms / 1000} s`);
  return v;
}

// Pixels of the 3D view's canvas: how many differ from the background, and a checksum.
function sampleCanvas() {
  const canvas = document.querySelector("#robot canvas");
  if (!canvas) return null;
  const copy = document.createElement("canvas");
  copy.width = canvas.width;
  copy.height = canvas.height;
  const ctx = copy.getContext("2d");
  ctx.drawImage(canvas, 0, 0);
  const data = ctx.getImageData(0, 0, copy.width, copy.height).data;
  const [r0, g0, b0] = [data[0], data[1], data[2]];
  let differing = 0, sum = 0;
  for (let i = 0; i < data.length; i += 4) {
    if (Math.abs(data[i] - r0) + Math.abs(data[i + 1] - g0) + Math.abs(data[i + 2] - b0) > 24) ++differing;
    sum = (sum * 31 + data[i] + 3 * data[i + 1] + 7 * data[i + 2]) % 1000000007;
  }
  return { width: copy.width, height: copy.height, differing, sum, rendered: window.regaitDashboard.rendered };
}

(async () => {
  const browser = await chromium.connectOverCDP(endpoint, { timeout: 30000 });
  const context = await browser.newContext({ viewport: { width: 1280, height: 1000 } });
  const page = await context.newPage();
  page.setDefaultTimeout(30000);
  const errors = [];
  const foreign = [];
  const origin = new URL(base).origin;
  page.on("console", (m) => {
    if (m.type() === "error") errors.push("console: " + m.text());
  });
  page.on("pageerror", (e) => errors.push("pageerror: " + e.message));
  page.on("request", (r) => {
    if (!r.url().startsWith(origin) && !r.url().startsWith("data:")) foreign.push(r.url());
  });
  const result = { check };
  const finish = async () => {
    result.console_errors = errors;
    result.foreign_requests = foreign;
    process.stdout.write("RESULT " + JSON.stringify(result) + "\n");
    await context.close().catch(() => {});
    await browser.close().catch(() => {});
    process.exit(0);
  };
  const live = () => page.evaluate(() => document.getElementById("link").textContent === "live");
  const frames = () => page.evaluate(() => window.regaitDashboard ? window.regaitDashboard.stream.frames : 0);

  await page.goto(base + "/", { waitUntil: "load" });
  await until("the push channel live", live, 30000);
  await until("a frame drawn", async () => (await frames()) > 3 && page.evaluate(() => window.regaitDashboard.rendered > 1), 30000);

  if (check === "load") {
    await until("the timeline drawn", () => page.evaluate(() => document.querySelectorAll("#timeline li").length > 0), 20000);
    // frames received per second, over three seconds or more: counted against the
    // daemon's publication stamps (frame.t) from the first frame to the last, so that
    // what is measured is the channel's delivery to the page, not the latency of these
    // page.evaluate calls on a loaded machine; a frame the server dropped for a slow
    // reader lowers it. The same against the page's own clock, for the record.
    const sample = () => page.evaluate(() => {
      const s = window.regaitDashboard.stream;
      return { frames: s.frames, published: s.lastPublished };
    });
    const s0 = await sample(), t0 = Date.now();
    await new Promise((r) => setTimeout(r, 3000));
    const s1 = await sample();
    result.fps = (s1.frames - s0.frames) / (s1.published - s0.published);
    result.fps_page_clock = (s1.frames - s0.frames) / ((Date.now() - t0) / 1000);
    result.published_span_s = s1.published - s0.published;
    result.title = await page.title();
    // the walked distance before the page opened, from /api/odometry
    result.history_points = Number(await page.evaluate(() => document.getElementById("distance-plot").dataset.historyPoints || 0));
  } else if (check === "canvas") {
    const first = await page.evaluate(sampleCanvas);
    const t0 = Date.now();
    const state0 = await page.evaluate(() => document.getElementById("odometry").textContent);
    // two seconds at least, and three more pictures drawn (on a loaded machine the
    // drawing rate falls, to 0.8 a second seen with the suite beside: wait for it)
    await new Promise((r) => setTimeout(r, 2000));
    const drawn = () => page.evaluate(() => window.regaitDashboard.rendered);
    await until("three more pictures", async () => (await drawn()) >= first.rendered + 3, 20000);
    const second = await page.evaluate(sampleCanvas);
    result.seconds = (Date.now() - t0) / 1000;
    result.first = first;
    result.second = second;
    result.odometry_before = state0;
    result.odometry_after = await page.evaluate(() => document.getElementById("odometry").textContent);
  } else if (check === "fitness") {
    const run = args[0];
    await until("the run in the list", () => page.evaluate((id) => [...document.querySelectorAll("#run option")].some((o) => o.value === id), run), 20000);
    await page.selectOption("#run", run);
    result.points = Number(await until("the fitness plot drawn", () => page.evaluate(() => {
      const el = document.getElementById("fitness-plot");
      return el.dataset.points && el.dataset.points !== "0" ? el.dataset.points : null;
    }), 20000));
    result.note = await page.evaluate(() => document.getElementById("run-note").textContent);
  } else if (check === "inject") {
    const [token, joint, screenshot] = args;
    await until("the joint in the control", () => page.evaluate((j) => [...document.querySelectorAll("#inject-target option")].some((o) => o.value === j), joint), 20000);
    await page.selectOption("#inject-target", joint);
    await page.selectOption("#inject-kind", "locked");
    await page.click("#inject button[type=submit]");
    await page.waitForSelector("#token-dialog[open]", { timeout: 10000 });
    await page.fill("#token-input", token);
    await page.click("#token-ok");
    result.injected_listed = await until("the injection listed", () => page.evaluate(
      (j) => [...document.querySelectorAll("#injected li")].map((li) => li.textContent).find((t) => t.includes(j)), joint), 20000);
    const started = Date.now();
    result.diagnosis = await until("the diagnosis on the timeline", () => page.evaluate(
      (j) => [...document.querySelectorAll("#timeline li.diagnosis")].map((li) => li.textContent).find((t) => t.includes(j)), joint),
      90000);
    result.diagnosis_after_s = (Date.now() - started) / 1000;
    result.evidence = await page.evaluate(() => !!document.querySelector("#timeline li.diagnosis details pre"));
    if (screenshot) {
      // the recovery under way: wait (a while, not forever) for its run on the timeline
      await poll(() => page.evaluate(() => document.querySelectorAll("#timeline li.recovery").length > 0), 60000);
      await new Promise((r) => setTimeout(r, 3000));
      await page.screenshot({ path: screenshot, fullPage: true });
      result.screenshot = screenshot;
    }
  } else if (check === "restart") {
    process.stdout.write("LIVE\n");
    const before = await frames();
    await until("the link lost", async () => !(await live()), 60000);
    result.lost_text = await page.evaluate(() => document.getElementById("link").textContent);
    const lostAt = Date.now();
    await until("the link back", live, 60000);
    const back = await frames();
    await until("frames again", async () => (await frames()) > back + 10, 30000);
    result.reconnected_after_s = (Date.now() - lostAt) / 1000;
    result.frames_before = before;
    result.rendered = await page.evaluate(() => window.regaitDashboard.rendered);
  } else {
    fail("unknown check " + check);
  }
  await finish();
})().catch((e) => fail(String(e && e.stack ? e.stack : e).replace(/\n/g, " | ")));
