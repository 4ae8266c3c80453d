// The controls: inject a fault into the SimHal (POST /api/faults), clear an injected one
// (DELETE /api/faults/{id}), deploy an archived genome (PUT /api/controller). The token
// and the refusals are api.js's.

import { api, forgetToken, notify } from "./api.js";

function option(value, text) {
  const o = document.createElement("option");
  o.value = value;
  o.textContent = text === undefined ? value : text;
  return o;
}

export class Controls {
  // `changed()`: after a successful call (the timeline is fetched again).
  constructor({ changed }) {
    this.changed = changed;
    this.condition = null;
    document.getElementById("inject").addEventListener("submit", (e) => {
      e.preventDefault();
      this.inject();
    });
    document.getElementById("deploy").addEventListener("submit", (e) => {
      e.preventDefault();
      this.deploy();
    });
    document.getElementById("forget-token").addEventListener("click", (e) => {
      e.preventDefault();
      forgetToken();
      notify("the API token is forgotten: the next call asks for it", true);
    });
  }

  // The targets the model offers: its joints, then its sensor channels.
  setModel(model) {
    const select = document.getElementById("inject-target");
    const keep = select.value;
    select.replaceChildren(...model.joints.map((j) => option(j.name)));
    const channels = [];
    if (model.sensors && model.sensors.imu) channels.push("imu.orientation", "imu.rate", "imu.accel");
    if (model.sensors && model.sensors.psd) channels.push("psd");
    if (model.sensors && model.sensors.camera) channels.push("camera");
    for (const b of model.bodies) if (b.foot) channels.push(b.name + ".contact");
    for (const j of model.joints) channels.push(j.name + ".position", j.name + ".load", j.name + ".temperature");
    for (const c of channels) select.append(option(c));
    if (keep) select.value = keep;
    if (!select.value) select.value = model.joints.length > 3 ? model.joints[3].name : model.joints[0].name;
  }

  async inject() {
    const target = document.getElementById("inject-target").value;
    const kind = document.getElementById("inject-kind").value;
    const text = document.getElementById("inject-params").value.trim();
    const params = text === "" ? [] : text.split(/[\s,;]+/).map(Number);
    if (params.some((p) => !Number.isFinite(p))) {
      notify(`the parameter "${text}" is not a number (several: separated by commas)`);
      return;
    }
    const body = { kind, params };
    body[target.includes(".") ? "target" : "joint"] = target;
    try {
      const answer = await api("/api/faults", { method: "POST", body });
      notify(`injected ${answer.fault} (fault event ${answer.id})`, true);
      this.changed();
    } catch {
      // shown by api()
    }
  }

  // Active injections, each with a button that clears it.
  showInjected(injected) {
    const list = document.getElementById("injected");
    if (injected.length === 0) {
      const li = document.createElement("li");
      li.className = "dim";
      li.textContent = "none";
      list.replaceChildren(li);
      return;
    }
    list.replaceChildren(...injected.map((f) => {
      const li = document.createElement("li");
      const label = document.createElement("span");
      label.textContent = `${f.text} (event ${f.id})`;
      const button = document.createElement("button");
      button.type = "button";
      button.className = "quiet";
      button.textContent = "clear";
      button.addEventListener("click", async () => {
        try {
          await api(`/api/faults/${f.id}`, { method: "DELETE" });
          notify(`cleared ${f.text}`, true);
          this.changed();
        } catch {
          // shown by api()
        }
      });
      li.append(label, button);
      return li;
    }));
  }

  // The best archived genomes for the body condition now (GET /api/genomes).
  async setCondition(condition) {
    if (condition === this.condition) return;
    this.condition = condition;
    const select = document.getElementById("deploy-genome");
    try {
      const answer = await api("/api/genomes?limit=20&faults=" + encodeURIComponent(condition || ""));
      select.replaceChildren(option("", answer.genomes.length ? "(choose)" : "(none archived for this body)"),
                             ...answer.genomes.map((g) => option(g.hash,
                               `${g.hash.substring(0, 10)}: ${g.evaluation.distance_m.toFixed(3)} m, fitness ${g.evaluation.fitness.toFixed(3)}`)));
    } catch {
      this.condition = null;
    }
  }

  async deploy() {
    const typed = document.getElementById("deploy-hash").value.trim();
    const genome = typed || document.getElementById("deploy-genome").value;
    if (!genome) {
      notify("choose a genome or type a hash prefix (8 or more hex characters)");
      return;
    }
    try {
      const answer = await api("/api/controller", { method: "PUT", body: { genome } });
      const o = answer.outcome || {};
      notify(`deployed ${answer.genome.substring(0, 10)}: ${typeof o.distance_m === "number" ? o.distance_m.toFixed(3) + " m" : "-"} simulated on ${answer.condition || "intact"}`, true);
      this.changed();
    } catch {
      // shown by api()
    }
  }
}
