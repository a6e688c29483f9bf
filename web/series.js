// The running trial's data kept in the browser: the whole-trial scores (Series) and the recent paths (Trail),
// filled by the live connection (web/live_connection.js).
import { meta } from "./api.js";

// The series keep each phase as its index in the service's list of phases (GET /api/meta).
const phaseCode = (name) => Math.max(0, meta.phases.indexOf(name));

/**
 * The per-trial series, one sample per telemetry message (every step is kept).
 * Memory is bounded: past `cap` samples the series is halved (every second sample kept) and the
 * stride doubles, so a trial of any length costs at most `cap` samples per series.
 */
export class Series {
  constructor(cap = 40000) {
    this.cap = cap;
    this.reset();
  }
  reset() {
    this.n = 0;
    this.stride = 1;
    this.skip = 0;
    this.t = new Float64Array(1024);
    this.c = new Float32Array(1024);
    this.e = new Float32Array(1024);
    this.o = new Float32Array(1024);
    this.p = new Uint8Array(1024);
    this.version = 0;
  }
  _grow() {
    const size = Math.min(this.t.length * 2, this.cap);
    for (const k of ["t", "c", "e", "o", "p"]) {
      const next = new this[k].constructor(size);
      next.set(this[k].subarray(0, this.n));
      this[k] = next;
    }
  }
  _halve() {
    const m = Math.floor(this.n / 2);
    for (const k of ["t", "c", "e", "o", "p"]) {
      const a = this[k];
      for (let i = 0; i < m; i++) a[i] = a[2 * i];
    }
    this.n = m;
    this.stride *= 2;
  }
  push(t, c, e, o, phase) {
    if (this.stride > 1) {
      this.skip = (this.skip + 1) % this.stride;
      if (this.skip !== 0) return;
    }
    if (this.n && t < this.t[this.n - 1]) return; // out of order (late message after catch-up)
    if (this.n === this.t.length) {
      if (this.t.length < this.cap) this._grow();
      else this._halve();
    }
    const i = this.n++;
    this.t[i] = t;
    this.c[i] = c ?? NaN;
    this.e[i] = e ?? NaN;
    this.o[i] = o ?? NaN;
    this.p[i] = phaseCode(phase);
    this.version++;
  }
  /** Replace everything with a trace object of GET /api/live ({t_s, phase, carefulness, ...}). */
  load(trace) {
    this.reset();
    if (!trace || !Array.isArray(trace.t_s)) return;
    const { t_s, phase = [], carefulness = [], avoidance_score = [], follow_score = [] } = trace;
    for (let i = 0; i < t_s.length; i++) this.push(t_s[i], carefulness[i], avoidance_score[i], follow_score[i], phase[i]);
  }
  get last() { return this.n ? this.t[this.n - 1] : -Infinity; }
  /**
   * At most `points` samples for drawing (plain arrays for uPlot) and the lead intervals
   * [[t0, t1], ...] computed from every stored sample.
   */
  view(points = 1200) {
    const n = this.n;
    const k = Math.max(1, Math.ceil(n / points));
    const m = Math.ceil(n / k);
    const t = new Array(m), c = new Array(m), e = new Array(m), o = new Array(m);
    for (let j = 0, i = 0; i < n; i += k, j++) {
      t[j] = this.t[i]; c[j] = nan(this.c[i]); e[j] = nan(this.e[i]); o[j] = nan(this.o[i]);
    }
    if (n && (n - 1) % k !== 0) { // always end on the newest sample
      t.push(this.t[n - 1]); c.push(nan(this.c[n - 1])); e.push(nan(this.e[n - 1])); o.push(nan(this.o[n - 1]));
    }
    const lead = [];
    const LEAD = phaseCode("lead");
    let start = null;
    for (let i = 0; i < n; i++) {
      const inLead = this.p[i] === LEAD;
      if (inLead && start === null) start = this.t[i];
      if (!inLead && start !== null) { lead.push([start, this.t[i]]); start = null; }
    }
    if (start !== null) lead.push([start, this.t[n - 1]]);
    return { t, c, e, o, lead };
  }
}

function nan(x) { return Number.isNaN(x) ? null : x; }

/**
 * The recent (x, y) points of one animal with their times: a ring of fixed size, drawn only back to
 * `windowS` seconds of trial-record time before the newest point (so a trail spans the same time at
 * any simulation speed).
 */
export class Trail {
  constructor(size, windowS) {
    this.size = size;
    this.windowS = windowS;
    this.x = new Float32Array(size);
    this.y = new Float32Array(size);
    this.t = new Float64Array(size);
    this.n = 0;
    this.head = 0;
  }
  clear() { this.n = 0; this.head = 0; }
  push(x, y, t) {
    this.x[this.head] = x;
    this.y[this.head] = y;
    this.t[this.head] = t;
    this.head = (this.head + 1) % this.size;
    if (this.n < this.size) this.n++;
  }
  /** Calls fn(x, y, i) from the oldest point within the window to the newest. */
  forEach(fn) {
    if (!this.n) return;
    const newest = this.t[(this.head - 1 + this.size) % this.size];
    const start = (this.head - this.n + this.size) % this.size;
    let k = 0;
    for (let i = 0; i < this.n; i++) {
      const j = (start + i) % this.size;
      if (newest - this.t[j] > this.windowS) continue;
      fn(this.x[j], this.y[j], k++);
    }
  }
}
