// Time series of carefulness, avoidance score and follow score with the follow threshold, shaded
// where the robot was in lead. Drawn with uPlot (web/node_modules, served at /vendor).

let uPlotPromise = null;
function loadUPlot() {
  if (!uPlotPromise) uPlotPromise = import("/vendor/uplot/dist/uPlot.esm.js").then((m) => m.default);
  return uPlotPromise;
}

export const SERIES_COLORS = { carefulness: "#8e44ad", avoidance: "#c0392b", follow: "#1f6fb2", threshold: "#555", lead: "rgba(39, 174, 96, 0.16)" };

/**
 * A score chart inside `container`. update({t, c, e, o, lead}) redraws; lead = [[t0, t1], ...].
 * Width follows the container.
 */
export class ScoreChart {
  constructor(container, { threshold = 0.4, height = 220, xLabel = "time since the fish was placed (s)" } = {}) {
    this.container = container;
    this.threshold = threshold;
    this.height = height;
    this.xLabel = xLabel;
    this.lead = [];
    this.marks = []; // [[t, label], ...]: vertical lines (the trial's start)
    this.cursorT = null; // a vertical line at this time (the replay's moment)
    this.plot = null;
    this.pending = null;
    this.failed = false;
    this.ready = loadUPlot().then((uPlot) => this._create(uPlot)).catch(() => {
      this.failed = true;
      container.textContent = "The charts could not be loaded (the charting library is missing: run scripts/setup).";
    });
    this._onResize = () => this.resize();
    window.addEventListener("resize", this._onResize);
  }

  _create(uPlot) {
    const chart = this;
    const shade = (u) => {
      const { ctx } = u;
      const { left, top, width, height } = u.bbox;
      ctx.save();
      ctx.fillStyle = SERIES_COLORS.lead;
      for (const [t0, t1] of chart.lead) {
        const x0 = Math.max(left, u.valToPos(t0, "x", true));
        const x1 = Math.min(left + width, u.valToPos(t1, "x", true));
        if (x1 > x0) ctx.fillRect(x0, top, Math.max(1, x1 - x0), height);
      }
      ctx.restore();
    };
    const marks = (u) => {
      const { ctx } = u;
      const { left, top, width, height } = u.bbox;
      ctx.save();
      const dpr = window.devicePixelRatio || 1;
      ctx.font = `${11 * dpr}px system-ui, sans-serif`;
      for (const [t, label] of chart.marks) {
        const x = u.valToPos(t, "x", true);
        if (!(x >= left && x <= left + width)) continue;
        ctx.strokeStyle = "#14324a"; ctx.lineWidth = 1.5 * dpr; ctx.setLineDash([3 * dpr, 3 * dpr]);
        ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
        ctx.setLineDash([]); ctx.fillStyle = "#14324a"; ctx.fillText(label, x + 4 * dpr, top + 12 * dpr);
      }
      if (chart.cursorT !== null) {
        const x = u.valToPos(chart.cursorT, "x", true);
        if (x >= left && x <= left + width) {
          ctx.strokeStyle = "#d35400"; ctx.lineWidth = 2 * dpr;
          ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
        }
      }
      ctx.restore();
    };
    const opts = {
      width: this._width(),
      height: this.height,
      scales: { x: { time: false }, y: { range: [0, 1] } },
      axes: [{ label: this.xLabel }, { label: "score" }],
      cursor: { drag: { x: false, y: false } },
      series: [
        { label: "t (s)", value: (u, v) => (v == null ? "–" : v.toFixed(1)) },
        { label: "carefulness", stroke: SERIES_COLORS.carefulness, width: 1.5, value: fmt },
        { label: "avoidance score", stroke: SERIES_COLORS.avoidance, width: 1.5, value: fmt },
        { label: "follow score", stroke: SERIES_COLORS.follow, width: 1.5, value: fmt },
        { label: `follow threshold ${this.threshold}`, stroke: SERIES_COLORS.threshold, width: 1, dash: [6, 4], value: fmt },
      ],
      hooks: { drawClear: [shade], draw: [marks] },
    };
    this.plot = new uPlot(opts, [[], [], [], [], []], this.container);
    const legendNote = document.createElement("p");
    legendNote.className = "chart-note";
    legendNote.textContent = "Green shading: the robot was in lead. Dashed line: the trial clock's start (the fish left the start box).";
    this.container.appendChild(legendNote);
    if (this.pending) { const p = this.pending; this.pending = null; this.update(p); }
  }

  _width() { return Math.max(280, Math.floor(this.container.getBoundingClientRect().width || 600)); }

  /** Move the replay's line to time t (s) without new data. */
  setCursor(t) {
    this.cursorT = t;
    if (this.plot) this.plot.redraw(false, false);
  }

  resize() { if (this.plot) this.plot.setSize({ width: this._width(), height: this.height }); }

  update(view) {
    if (!this.plot) { this.pending = view; return; }
    this.lead = view.lead || [];
    const thr = view.t.map(() => this.threshold);
    this.plot.setData([view.t, view.c, view.e, view.o, thr]);
    this.view = view;
    if (this.from !== null && this.from !== undefined) this.showFrom(this.from); // (else setData's own range)
  }

  /** Show the time axis from `t0` (s) to the end (null: the whole recording), e.g. from the trial clock's start. */
  showFrom(t0) {
    this.from = t0 ?? null;
    const t = this.view && this.view.t;
    if (!this.plot || !t || !t.length) return;
    const last = t[t.length - 1];
    if (this.from === null) { this.plot.setData(this.plot.data); return; } // auto range again
    const min = Math.min(this.from, last);
    this.plot.setScale("x", { min, max: last > min ? last : min + 1 });
  }

  destroy() {
    window.removeEventListener("resize", this._onResize);
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}

function fmt(u, v) { return v == null ? "–" : v.toFixed(3); }

/** Lead intervals from parallel arrays of times and phase names. */
export function leadIntervals(t, phase) {
  const out = [];
  let start = null;
  for (let i = 0; i < t.length; i++) {
    const lead = phase[i] === "lead";
    if (lead && start === null) start = t[i];
    if (!lead && start !== null) { out.push([start, t[i]]); start = null; }
  }
  if (start !== null && t.length) out.push([start, t[t.length - 1]]);
  return out;
}
