// The timeline: fault events (injected, diagnosed with the detector's evidence, cleared),
// recovery runs and deployments (each with its genome's simulated distance on the body
// as diagnosed), newest first, from /api/faults, /api/runs and /api/deployments. Fetched
// again when the push channel's "events" counter changes, not polled.

import { api } from "./api.js";

const MARK_COLOURS = { injected: "#b42318", diagnosis: "#b54708", cleared: "#157f3b", deployment: "#2454d6" };

function seconds(iso) {
  const t = Date.parse(iso);
  return Number.isFinite(t) ? t / 1000 : null;
}

function clock(iso) {
  const t = Date.parse(iso);
  if (!Number.isFinite(t)) return iso || "-";
  const d = new Date(t);
  const today = new Date().toDateString() === d.toDateString();
  return (today ? "" : d.toLocaleDateString() + " ") + d.toLocaleTimeString();
}

function faultText(e) {
  const params = Array.isArray(e.params) && e.params.length ? "@" + e.params.join(",") : "";
  return `${e.target}:${e.kind}${params}`;
}

function metres(v) {
  return typeof v === "number" ? v.toFixed(3) + " m" : "-";
}

export class Timeline {
  constructor(list) {
    this.list = list;
    this.marks = [];
    this.injected = [];  // active injections: [{id, text}]
    this.loading = null;
  }

  // Fetches the three lists and redraws; resolves when done. Overlapping calls share one.
  async refresh() {
    if (this.loading) return this.loading;
    this.loading = this.load().finally(() => {
      this.loading = null;
    });
    return this.loading;
  }

  async load() {
    const [faults, runs, deployments] = await Promise.all([
      api("/api/faults?limit=100"), api("/api/runs?limit=30"), api("/api/deployments?limit=50")]);
    const items = [];
    const marks = [];
    this.injected = [];
    for (const e of faults.faults) {
      const detected = e.source === "detected";
      const kind = detected ? "diagnosis" : "injected";
      const item = { at: e.at, kind, title: `${detected ? "diagnosed" : "injected"} ${faultText(e)}` };
      if (detected && e.confidence !== null && e.confidence !== undefined) item.title += ` (confidence ${e.confidence.toFixed(2)})`;
      if (detected && e.evidence) item.evidence = e.evidence;
      items.push(item);
      marks.push({ t: seconds(e.at), colour: MARK_COLOURS[kind] });
      if (e.cleared_at) {
        items.push({ at: e.cleared_at, kind: "cleared", title: `${detected ? "no longer seen" : "cleared"}: ${faultText(e)}` });
        marks.push({ t: seconds(e.cleared_at), colour: MARK_COLOURS.cleared, dash: true });
      }
      if (!detected && e.active) this.injected.push({ id: e.id, text: faultText(e) });
    }
    for (const r of runs.runs) {
      if (r.kind !== "recover") continue;
      const body = r.body_condition ? r.body_condition.faults || "intact" : "-";
      items.push({ at: r.started_at, kind: "recovery", title: `recovery run ${r.id} on ${body} started` });
      if (r.ended_at)
        items.push({ at: r.ended_at, kind: "recovery",
                     title: `recovery run ${r.id} ${r.status}` + (r.best_genome ? `, best ${r.best_genome.substring(0, 10)}` : "") });
    }
    for (const d of deployments.deployments) {
      const body = d.faults === null || d.faults === undefined ? "-" : d.faults || "intact";
      const distance = d.outcome ? metres(d.outcome.distance_m) : "not evaluated";
      items.push({ at: d.at, kind: "deployment",
                   title: `deployed ${d.genome.substring(0, 10)}: ${distance} simulated on ${body} (${d.reason})` });
      marks.push({ t: seconds(d.at), colour: MARK_COLOURS.deployment });
    }
    items.sort((a, b) => (Date.parse(b.at) || 0) - (Date.parse(a.at) || 0));
    this.marks = marks.filter((m) => m.t !== null);
    this.draw(items);
  }

  draw(items) {
    const rows = items.map((item) => {
      const li = document.createElement("li");
      li.className = item.kind;
      const time = document.createElement("time");
      time.dateTime = item.at;
      time.textContent = clock(item.at);
      const kind = document.createElement("span");
      kind.className = "kind " + item.kind;
      kind.textContent = item.kind;
      const body = document.createElement("div");
      body.textContent = item.title;
      if (item.evidence) {
        const details = document.createElement("details");
        const summary = document.createElement("summary");
        summary.textContent = "evidence";
        const pre = document.createElement("pre");
        pre.textContent = JSON.stringify(item.evidence, null, 1);
        details.append(summary, pre);
        body.append(details);
      }
      li.append(time, kind, body);
      return li;
    });
    if (rows.length === 0) {
      const li = document.createElement("li");
      li.className = "dim";
      li.textContent = "nothing yet";
      rows.push(li);
    }
    this.list.replaceChildren(...rows);
  }
}
