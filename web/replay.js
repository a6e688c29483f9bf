// Replay of a recorded trial: the tank, the trails and the score chart moving together along a time
// slider (play, pause, speed, jump to an event). The data are the trial's trace (GET
// /api/trials/{id}/trace: every 5th frame of the track file at 25 Hz, exact positions, no interpolation),
// so what is drawn at a time is the track's own sample at or before that time.
import { h, clock, num, eventWords } from "./dom.js";
import { meta } from "./api.js";

const TRAIL_S = 10;
export const SPEEDS = [1, 2, 5, 10, 30, 60];

/** Index of the last sample with t <= x (0 if x is before the first). */
export function sampleAt(ts, x0) {
  const x = x0 + 1e-9; // a time written in other arithmetic (frame / Hz against frame * dt) still finds its sample
  let lo = 0, hi = ts.length - 1;
  if (hi < 0) return -1;
  if (x <= ts[0]) return 0;
  if (x >= ts[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (ts[mid] <= x) lo = mid; else hi = mid;
  }
  return lo;
}

function heading(pts, i) {
  // the direction of motion over the last samples (the trace carries positions only)
  const p = pts[i];
  if (!p) return 0;
  for (let j = i - 1; j >= Math.max(0, i - 10); j--) {
    const q = pts[j];
    if (q && Math.hypot(p[0] - q[0], p[1] - q[1]) > 0.3) return Math.atan2(p[1] - q[1], p[0] - q[0]);
  }
  for (let j = i + 1; j < Math.min(pts.length, i + 10); j++) {
    const q = pts[j];
    if (q && Math.hypot(q[0] - p[0], q[1] - p[1]) > 0.3) return Math.atan2(q[1] - p[1], q[0] - p[0]);
  }
  return 0;
}

/**
 * Replay(tankView, chart, trace, events) -> .el (the controls), .setTime(t), .play(), .pause().
 * `draw`: "moment" (10-second trails), "sofar" (the paths up to now, coloured by time) or "all".
 */
export class Replay {
  constructor(tank, chart, trace, events) {
    this.tank = tank;
    this.chart = chart;
    this.trace = trace;
    this.ts = trace.t_s.map((x) => (x === null ? NaN : x));
    this.fish = trace.fish_xy || [];
    this.robot = trace.robot ? trace.robot.xy : (trace.fish ? [] : trace.robot_xy || []);
    // every fish of the file (GET .../trace "fish": [{name, xy, heading_rad}]); the headings drawn are the
    // ones the service checked against the motion ("notes" say when the file's own were not used)
    this.fishes = Array.isArray(trace.fish) && trace.fish.length ? trace.fish : [{ name: "fish", xy: this.fish }];
    this.fish = this.fishes[0].xy || this.fish;
    this.robotHeadings = trace.robot ? trace.robot.heading_rad : null;
    this.live = { fishes: this.fishes, fish: this.fish, robot: this.robot, robotHeadings: this.robotHeadings };
    this.second = null; // a re-track of the video (same clock and samples): drawn instead of or over the live track
    this.track = "live"; // "live" | "second" | "both"
    this.t0 = this.ts[0] ?? 0;
    this.t1 = this.ts[this.ts.length - 1] ?? 0;
    this.t = this.t0;
    this.speed = 10;
    this.playing = false;
    this.mode = "moment";
    this.raf = 0;
    this.followers = []; // called with (t, drawn) after each setTime: the trial's video (web/video.js)
    const i = trace.trial_time_s.findIndex((x) => x !== null && x !== undefined);
    this.trialStart = i >= 0 ? this.ts[i] - trace.trial_time_s[i] : null;
    this._build(events || []);
    window.tankside.replay = this; // read by the tests (the drawn sample) and handy in the console
  }

  _build(events) {
    const step = this.ts.length > 1 ? Math.max(0.01, (this.t1 - this.t0) / (this.ts.length - 1)) : 0.2;
    // step "any": the slider holds exact times (a step would snap them off the samples); the keys step
    // by one sample (arrows) or 10 s (Page Up / Page Down) here
    this.slider = h("input", { id: "replay-time", type: "range", min: this.t0, max: this.t1, step: "any", value: this.t0 });
    this.slider.addEventListener("input", () => { this.setTime(Number(this.slider.value)); });
    this.slider.addEventListener("keydown", (ev) => {
      const by = { ArrowRight: step, ArrowUp: step, ArrowLeft: -step, ArrowDown: -step, PageUp: 10, PageDown: -10 }[ev.key];
      if (by === undefined) return;
      ev.preventDefault();
      const i = sampleAt(this.ts, this.t + 1e-9);
      this.setTime(Math.abs(by) === step ? this.ts[Math.min(this.ts.length - 1, Math.max(0, i + Math.sign(by)))] : this.t + by);
    });
    this.playBtn = h("button", { type: "button", class: "primary", text: "Play" });
    this.playBtn.addEventListener("click", () => (this.playing ? this.pause() : this.play()));
    const speed = h("select", { id: "replay-speed" }, ...SPEEDS.map((s) => h("option", { value: String(s), text: `${s}×` })));
    speed.value = String(this.speed);
    speed.addEventListener("change", () => { this.speed = Number(speed.value); });
    const jumpable = events.filter((e) => e.t_s !== null && e.t_s !== undefined && e.type !== "carefulness");
    const jump = h("select", { id: "replay-jump" }, h("option", { value: "", text: "choose an event…" }),
      ...jumpable.map((e, k) => h("option", { value: String(k), text: `${num(e.t_s, 1)} s ${eventWords(e, meta.prompts).type}: ${eventWords(e, meta.prompts).text}`.slice(0, 90) })));
    jump.addEventListener("change", () => { if (jump.value !== "") this.jumpTo(jumpable[Number(jump.value)].t_s); });
    const draw = h("select", { id: "replay-draw" },
      h("option", { value: "moment", text: "the moment, with 10-second trails" }),
      h("option", { value: "sofar", text: "the paths up to this moment, coloured by time" }),
      h("option", { value: "all", text: "the whole paths, coloured by time" }));
    draw.addEventListener("change", () => { this.mode = draw.value; this.setTime(this.t); });
    this.readout = h("p", { class: "replay-readout", "aria-live": "off" });
    const lab = (id, text) => h("label", { for: id, text });
    this.el = h("div", { class: "replay" },
      h("div", { class: "field" }, lab("replay-time", "Replay time (s since the fish was placed)"), this.slider),
      this.readout,
      h("div", { class: "controls" }, this.playBtn,
        h("span", { class: "field inline-field" }, lab("replay-speed", "Speed"), speed)),
      h("div", { class: "replay-choices" },
        h("div", { class: "field" }, lab("replay-jump", "Jump to an event"), jump),
        h("div", { class: "field" }, lab("replay-draw", "Draw"), draw)));
    // the keys, for the slider's screen-reader description and its tooltip
    const keys = h("span", { id: "replay-keys", class: "visually-hidden", text: "Arrows step one sample (0.2 s), Page Up / Page Down 10 s, Home / End go to the ends." });
    this.el.appendChild(keys);
    this.slider.setAttribute("aria-describedby", "replay-keys");
    this.slider.title = keys.textContent;
  }

  /** The entities of a trace (GET .../trace or .../retracks/{job}/trace). */
  static entities(trace) {
    const fish = trace.fish_xy || [];
    const fishes = Array.isArray(trace.fish) && trace.fish.length ? trace.fish : [{ name: "fish", xy: fish }];
    return { fishes, fish: fishes[0].xy || fish, robot: trace.robot ? trace.robot.xy : trace.robot_xy || [],
      robotHeadings: trace.robot ? trace.robot.heading_rad : null };
  }

  /** Which track to draw: "live", "second" (the re-track `second`, a trace) or "both" (the second as outlines). */
  useTrack(track, second = this.second) {
    this.second = second ? Replay.entities(second) : null;
    this.track = this.second ? track : "live";
    Object.assign(this, this.track === "second" ? this.second : this.live);
    this.setTime(this.t);
  }

  /** Draw the recorded moment at or before `t` (s since the fish was placed). */
  setTime(t) {
    const t_ = Math.min(this.t1, Math.max(this.t0, Number(t)));
    this.t = t_;
    if (Number(this.slider.value) !== t_) this.slider.value = String(t_);
    const i = sampleAt(this.ts, t_);
    this.i = i;
    if (i < 0) return;
    const pose = (pts, heads) => (pts && pts[i] ? { x_cm: pts[i][0], y_cm: pts[i][1],
      heading_rad: heads && heads[i] !== null && heads[i] !== undefined ? heads[i] : heading(pts, i) } : null);
    const phase = this.trace.phase ? this.trace.phase[i] : null;
    const robot = pose(this.robot, this.robotHeadings);
    const other = this.track === "both" && this.second ? this.second : null;
    const outlines = other ? [...other.fishes.map((f, k) => ({ k, pose: pose(f.xy, f.heading_rad) })),
      { robot: true, pose: pose(other.robot, other.robotHeadings) }] : [];
    if (this.mode === "moment") {
      let j = i;
      while (j > 0 && this.ts[j - 1] >= t_ - TRAIL_S) j--;
      const fishes = this.fishes.map((f) => ({ pose: pose(f.xy, f.heading_rad), trail: (f.xy || []).slice(j, i + 1) }));
      this.tank.drawFrame({ fishes, robot, robotTrail: this.robot.slice(j, i + 1), phase, outlines });
    } else {
      const end = this.mode === "all" ? this.ts.length : i + 1;
      this.tank.drawPaths(this.fish.slice(0, end), this.robot.slice(0, end), { times: this.ts.slice(0, end), window: [this.t0, this.mode === "all" ? this.t1 : Math.max(t_, this.t0 + 1e-6)],
        moreFish: this.fishes.slice(1).map((f) => (f.xy || []).slice(0, end)) });
      this.tank.drawFrame({ fishes: this.fishes.map((f) => ({ pose: pose(f.xy, f.heading_rad), trail: null })), robot, phase, keep: true, outlines });
    }
    this.drawn = { i, t_s: this.ts[i], fish: this.fish[i], robot: this.robot[i] ?? null,
      fishes: this.fishes.map((f) => ({ name: f.name, xy: f.xy ? f.xy[i] : null })), track: this.track,
      outlines: outlines.map((o) => (o.pose ? [o.pose.x_cm, o.pose.y_cm] : null)) };
    if (this.chart) this.chart.setCursor(this.ts[i]);
    for (const f of this.followers) f(t_, this.drawn);
    const tt = this.trialStart !== null && this.ts[i] >= this.trialStart - 1e-6 ? ` · trial time ${clock(this.ts[i] - this.trialStart)}` : " · trial clock not started";
    const sc = (k) => num(this.trace[k]?.[i], 3);
    this.readout.textContent = `${num(this.ts[i], 1)} s since the fish was placed${tt} · ${phase || "–"} · carefulness ${sc("carefulness")}, avoidance ${sc("avoidance_score")}, follow ${sc("follow_score")}`;
  }

  /** Go to an event: the first recorded sample at or after its time (so that what it says is seen). */
  jumpTo(t) {
    let i = sampleAt(this.ts, t);
    if (this.ts[i] < t - 1e-9 && i + 1 < this.ts.length) i += 1;
    this.setTime(this.ts[i]);
  }

  play() {
    if (this.t >= this.t1) this.setTime(this.t0);
    this.playing = true;
    this.playBtn.textContent = "Pause";
    let last = performance.now();
    const tick = (now) => {
      if (!this.playing) return;
      const dt = (now - last) / 1000;
      last = now;
      this.setTime(this.t + dt * this.speed);
      if (this.t >= this.t1) { this.pause(); return; }
      this.raf = requestAnimationFrame(tick);
    };
    this.raf = requestAnimationFrame(tick);
  }

  pause() {
    this.playing = false;
    cancelAnimationFrame(this.raf);
    this.playBtn.textContent = "Play";
  }

  destroy() { this.pause(); if (window.tankside.replay === this) window.tankside.replay = null; }
}
