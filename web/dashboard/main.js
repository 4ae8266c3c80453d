// The dashboard (docs/api.md, "Dashboard"): wires the push channel to the 3D view, the
// live plots and the header; fetches the model, the timeline and the runs when the
// channel (re)opens, and the timeline again whenever the frames' event counter moves.

import "uplot/dist/uPlot.min.css";
import "./style.css";
import { api } from "./api.js";
import { Controls } from "./controls.js";
import { FitnessPlots, LivePlots } from "./plots.js";
import { RobotView } from "./robot_view.js";
import { LiveStream } from "./stream.js";
import { Timeline } from "./timeline.js";

const $ = (id) => document.getElementById(id);

// Sets a header pill; touches the page only when it changes (30 times a second).
function pill(id, text, cls = "") {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
  if (el.className !== "pill " + cls) el.className = "pill " + cls;
  el.hidden = false;
}

function setText(id, text) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
}

let view = null;
try {
  view = new RobotView($("robot"));
} catch (e) {
  $("robot").textContent = "no 3D view: this browser has no WebGL (" + e.message + ")";
}
const timeline = new Timeline($("timeline"));
const plots = new LivePlots({ temperatureEl: $("temperature-plot"), loadEl: $("load-plot"), distanceEl: $("distance-plot"),
                              getMarks: () => timeline.marks });
const fitness = new FitnessPlots($("fitness-plot"), $("length-plot"));
let lastEvents = null;
let lastRecovery;

async function refreshTimeline() {
  try {
    await timeline.refresh();
    controls.showInjected(timeline.injected);
    plots.marksChanged();
  } catch {
    // the daemon went away: the stream's reconnection brings the next try
  }
}
const controls = new Controls({ changed: refreshTimeline });

// The runs of the archive; `keep` the one shown if it is still there.
async function refreshRuns() {
  const select = $("run");
  const keep = select.value;
  try {
    const answer = await api("/api/runs?limit=200");
    select.replaceChildren(...answer.runs.map((r) => {
      const o = document.createElement("option");
      o.value = String(r.id);
      const body = r.body_condition && r.body_condition.faults ? " on " + r.body_condition.faults : "";
      o.textContent = `run ${r.id}: ${r.kind}${body}, ${r.status}`;
      return o;
    }));
    if (keep && [...select.options].some((o) => o.value === keep)) select.value = keep;
    if (select.value && select.value !== keep) await showRun(select.value);
    if (!select.value) $("run-note").textContent = "no runs archived yet";
  } catch {
    // as above
  }
}

async function showRun(id) {
  if (!id) return;
  try {
    const answer = await api(`/api/runs/${id}/stats`);
    fitness.show(answer.stats);
    const r = answer.run;
    $("run-note").textContent = `${answer.stats.length} tournaments; seed ${r.seed}; ` +
      (r.best_genome ? "best " + r.best_genome.substring(0, 10) : "no best genome yet");
  } catch {
    // as above
  }
}
$("run").addEventListener("change", (e) => showRun(e.target.value));

$("colour-by").addEventListener("change", (e) => {
  if (!view) return;
  view.colourBy = e.target.value;
  $("legend").textContent = e.target.value === "load" ? "blue: idle, red: at stall torque" : "blue: 25 \u00b0C, red: 70 \u00b0C (shutdown)";
});
$("legend").textContent = "blue: 25 \u00b0C, red: 70 \u00b0C (shutdown); red ring: fault injected; orange: diagnosed";

async function opened() {
  lastEvents = null;
  try {
    const model = await api("/api/model");
    if (view) {
      view.setModel(model);
      view.resetPath();
    }
    plots.setJoints(model.joints.map((j) => j.name));
    controls.setModel(model);
    $("robot-note").textContent = `${model.name}, ${model.bodies.length} bodies, ${model.joints.length} joints`;
  } catch {
    // as above
  }
  try {
    plots.setHistory((await api("/api/odometry?seconds=300")).samples);
  } catch {
    // as above; a daemon without odometry has no history
  }
  refreshRuns();
}

let frameMs = 0;
function onFrame(frame) {
  const t0 = performance.now();
  handleFrame(frame);
  frameMs += performance.now() - t0;
}

function handleFrame(frame) {
  const stateClass = frame.state === "running" ? "good" : frame.state === "fallback" || frame.state === "starting" ? "warn" : "bad";
  pill("state", frame.state, stateClass);
  pill("condition", frame.condition ? "body: " + frame.condition : "body: intact", frame.condition ? "warn" : "good");
  pill("genome", frame.genome ? `${frame.genome.substring(0, 10)}: ${frame.distance_m.toFixed(3)} m simulated` : "no genome: fallback");
  if (frame.recovery) pill("recovery", `recovering: run ${frame.recovery}`, "warn");
  else if (!$("recovery").hidden) $("recovery").hidden = true;
  if (view && frame.units)
    view.pose(frame.units, frame.imu_rad, frame.odometry, frame.faults, frame.temperature_c, frame.load);
  plots.add(frame);
  if (frame.odometry)
    setText("odometry", `odometry: ${frame.odometry.forward_m.toFixed(3)} m forward, path ${frame.odometry.path_m.toFixed(3)} m` +
      (frame.odometry.tracking ? "" : " (not tracking)"));
  if (frame.events !== lastEvents) {
    lastEvents = frame.events;
    refreshTimeline();
  }
  if (frame.recovery !== lastRecovery) {
    lastRecovery = frame.recovery;
    refreshRuns();
  }
  controls.setCondition(frame.condition);
}

const stream = new LiveStream({
  onFrame,
  onOpen: opened,
  onState: (text, good) => pill("link", text, good ? "good" : "bad"),
});
setInterval(() => {
  $("fps").textContent = `${stream.fps.toFixed(0)} fps`;
}, 1000);

// For the Dashboard tests (tests/dashboard/) and the curious: what the page has seen.
window.regaitDashboard = {
  stream, timeline, fitness, showRun, refreshRuns,
  get rendered() { return view ? view.rendered : 0; },
  get timing() { return { frame_ms: frameMs, render_ms: view ? view.renderMs : 0 }; },
};
