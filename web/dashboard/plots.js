// The plots (uPlot): a run's fitness and program length per tournament (the paper's
// Fig. 4a, 4b and 5, from GET /api/runs/{id}/stats), and, live from the push channel,
// per-joint servo temperature and load over the last minutes and the walked distance
// (its minutes before the page opened from GET /api/odometry) with the moments of faults,
// diagnoses and deployments marked on it.

import uPlot from "uplot";

const LIVE_WINDOW_S = 300;     // the live plots' span
const LIVE_SAMPLE_S = 0.25;    // one sample this often (the stream has ~30 a second)
const JOINT_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                       "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939"];

function width(el) {
  return Math.max(200, el.clientWidth || 300);
}

// Keeps a plot as wide as its box.
function fit(plot, el, height) {
  new ResizeObserver(() => plot.setSize({ width: width(el), height })).observe(el);
}

// Vertical lines at event times (seconds), coloured by kind, drawn over the plot.
function marksPlugin(getMarks) {
  return {
    hooks: {
      draw: [(u) => {
        const ctx = u.ctx;
        const { left, top, width: w, height: h } = u.bbox;
        ctx.save();
        ctx.lineWidth = 2 * uPlot.pxRatio;
        for (const mark of getMarks()) {
          const x = u.valToPos(mark.t, "x", true);
          if (x < left || x > left + w) continue;
          ctx.strokeStyle = mark.colour;
          ctx.setLineDash(mark.dash ? [5 * uPlot.pxRatio, 4 * uPlot.pxRatio] : []);
          ctx.beginPath();
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + h);
          ctx.stroke();
        }
        ctx.restore();
      }],
    },
  };
}

export class FitnessPlots {
  constructor(fitnessEl, lengthEl) {
    this.fitnessEl = fitnessEl;
    this.lengthEl = lengthEl;
    this.fitness = new uPlot({
      width: width(fitnessEl), height: 220,
      scales: { x: { time: false } },
      axes: [{ label: "tournament" }, { label: "fitness" }],
      series: [{ label: "tournament" },
               { label: "best", stroke: "#d62728", width: 2 },
               { label: "tournament best", stroke: "#1f77b4", width: 1 }],
    }, [[], [], []], fitnessEl);
    this.length = new uPlot({
      width: width(lengthEl), height: 160,
      scales: { x: { time: false } },
      axes: [{ label: "tournament" }, { label: "instructions" }],
      series: [{ label: "tournament" }, { label: "mean program length", stroke: "#2ca02c", width: 2 }],
    }, [[], []], lengthEl);
    fit(this.fitness, fitnessEl, 220);
    fit(this.length, lengthEl, 160);
  }

  // `stats`: the rows of /api/runs/{id}/stats.
  show(stats) {
    const x = stats.map((r) => r.tournament);
    this.fitness.setData([x, stats.map((r) => r.best_fitness), stats.map((r) => r.tournament_best_fitness)]);
    this.length.setData([x, stats.map((r) => r.mean_length)]);
    // what the Dashboard test counts: the points drawn
    this.fitnessEl.dataset.points = String(this.fitness.data[0].length);
  }
}

// A ring of live samples: x (wall seconds) and one array per series.
class LiveSeries {
  constructor(count) {
    this.x = [];
    this.ys = Array.from({ length: count }, () => []);
  }
  push(t, values) {
    this.x.push(t);
    values.forEach((v, i) => this.ys[i].push(v));
    const from = t - LIVE_WINDOW_S;
    let drop = 0;
    while (drop < this.x.length && this.x[drop] < from) ++drop;
    if (drop > 0) {
      this.x.splice(0, drop);
      for (const y of this.ys) y.splice(0, drop);
    }
  }
  data() {
    return [this.x, ...this.ys];
  }
}

export class LivePlots {
  constructor({ temperatureEl, loadEl, distanceEl, getMarks }) {
    this.els = { temperatureEl, loadEl, distanceEl };
    this.getMarks = getMarks;
    this.lastSample = 0;
    this.dirty = false;
    this.joints = null;
    this.distance = new LiveSeries(1);
    this.distancePlot = new uPlot({
      width: width(distanceEl), height: 200,
      axes: [{}, { label: "m" }],
      series: [{}, { label: "forward (odometry)", stroke: "#2454d6", width: 2, points: { show: false } }],
      plugins: [marksPlugin(getMarks)],
    }, this.distance.data(), distanceEl);
    fit(this.distancePlot, distanceEl, 200);
    setInterval(() => this.redraw(), 500);
  }

  setJoints(names) {
    if (this.joints && this.joints.join() === names.join()) return;
    this.joints = names;
    const { temperatureEl, loadEl } = this.els;
    temperatureEl.replaceChildren();
    loadEl.replaceChildren();
    const series = [{}, ...names.map((n, i) => ({ label: n, stroke: JOINT_COLOURS[i % JOINT_COLOURS.length], width: 1.5, points: { show: false } }))];
    this.temperature = new LiveSeries(names.length);
    this.load = new LiveSeries(names.length);
    this.temperaturePlot = new uPlot({ width: width(temperatureEl), height: 220, axes: [{}, { label: "\u00b0C" }], series },
                                     this.temperature.data(), temperatureEl);
    this.loadPlot = new uPlot({ width: width(loadEl), height: 220, axes: [{}, { label: "load" }],
                                scales: { y: { range: [0, 1] } }, series }, this.load.data(), loadEl);
    fit(this.temperaturePlot, temperatureEl, 220);
    fit(this.loadPlot, loadEl, 220);
  }

  // The walked distance before the page opened (or reconnected): /api/odometry's samples
  // ([t, robot_s, forward_m]); the frames that came meanwhile follow them.
  setHistory(samples) {
    const history = samples.filter((s) => s[0] !== null);
    const first = this.distance.x.length ? this.distance.x[0] : Infinity;
    const older = history.filter((s) => s[0] < first);
    this.distance.x.unshift(...older.map((s) => s[0]));
    this.distance.ys[0].unshift(...older.map((s) => s[2]));
    // what the Dashboard test counts: the samples the history gave
    this.els.distanceEl.dataset.historyPoints = String(older.length);
    this.dirty = true;
  }

  // One frame of the push channel.
  add(frame) {
    if (!frame.t || frame.t - this.lastSample < LIVE_SAMPLE_S) return;
    this.lastSample = frame.t;
    if (this.temperature && frame.temperature_c) {
      this.temperature.push(frame.t, frame.temperature_c);
      this.load.push(frame.t, frame.load.map(Math.abs));
    }
    this.distance.push(frame.t, [frame.odometry ? frame.odometry.forward_m : null]);
    this.dirty = true;
  }

  redraw() {
    if (!this.dirty) return;
    this.dirty = false;
    if (this.temperaturePlot) {
      this.temperaturePlot.setData(this.temperature.data());
      this.loadPlot.setData(this.load.data());
    }
    this.distancePlot.setData(this.distance.data());
  }

  // The marks changed (the timeline was fetched again).
  marksChanged() {
    this.distancePlot.redraw(false, false);
  }
}
