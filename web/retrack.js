// The trial page's re-track of the video (docs/video.md, "Re-tracking from the panel"): a button starts a
// re-track of the finished trial's video in the service (POST /api/trials/{id}/retrack), a progress bar
// follows it (GET .../retracks, every half second while one runs), and the finished re-tracks can be
// drawn in the replay instead of the live track or over it (dashed outlines), with the median distance
// of the fish between the two tracks. The live track is never replaced.
import { h, setChildren, num } from "./dom.js";
import { get, post, errorSlot } from "./api.js";

const POLL_MS = 500;

export class RetrackPanel {
  constructor(trialId, replay) {
    this.id = trialId;
    this.replay = replay;
    this.traces = new Map(); // job id -> its trace
    this.button = h("button", { type: "button", text: "Re-track the video" });
    this.err = errorSlot(this.button);
    this.button.addEventListener("click", () => this.start());
    this.progress = h("div", { class: "retrack-progress" });
    this.choice = h("div", { class: "retrack-choice" });
    this.el = h("section", { class: "card retrack", "aria-label": "Re-track" }, h("h2", { text: "Re-track" }),
      h("p", { class: "muted small", text: "Tracks the stored video again with the trial's own tracking settings; the new track is kept beside the live one." }),
      h("p", { class: "controls" }, this.button), this.err.el, this.progress, this.choice);
    this.timer = 0;
    this.alive = true;
    this.refresh();
  }

  async start() {
    const job = await this.err.run(() => post(`/api/trials/${this.id}/retrack`, {}), this.button);
    if (!this.err.failed && job) this.refresh();
  }

  async refresh() {
    clearTimeout(this.timer);
    let jobs;
    try { jobs = (await get(`/api/trials/${this.id}/retracks`)).retracks || []; } catch (e) { this.err.show(e); return; }
    if (!this.alive) return;
    const running = jobs.find((j) => j.state === "tracking");
    this.button.disabled = Boolean(running);
    const failed = jobs.filter((j) => j.state === "failed");
    setChildren(this.progress,
      running ? h("p", {}, h("label", { for: `retrack-bar-${this.id}`, text: `Re-tracking (job ${running.job_id}): ${running.frames_done} of ${running.frames_total ?? "?"} frames ` }),
        h("progress", { id: `retrack-bar-${this.id}`, max: running.frames_total || 1, value: running.frames_done || 0 })) : null,
      ...failed.map((j) => h("p", { class: "error", text: `Re-track ${j.job_id} failed: ${j.error}` })));
    this.renderChoice(jobs.filter((j) => j.state === "done"));
    if (running) this.timer = setTimeout(() => this.refresh(), POLL_MS);
  }

  renderChoice(done) {
    if (!done.length) { setChildren(this.choice); return; }
    const sel = h("select", { id: `retrack-track-${this.id}` },
      h("option", { value: "live", text: "the live track" }),
      ...done.flatMap((j) => [h("option", { value: `second:${j.job_id}`, text: `re-track ${j.job_id}` }),
        h("option", { value: `both:${j.job_id}`, text: `both: the live track, re-track ${j.job_id} as outlines` })]));
    sel.value = this.chosen && [...sel.options].some((o) => o.value === this.chosen) ? this.chosen : "live";
    sel.addEventListener("change", () => this.choose(sel.value));
    const rows = done.map((j) => {
      const d = j.result?.fish_distance_median_cm;
      return h("li", {}, `Re-track ${j.job_id}: ${j.result?.frames ?? "?"} frames, ${j.result?.frames_lost ?? "?"} lost; `,
        h("strong", { text: `median distance of the fish to the live track ${d === null || d === undefined ? "–" : `${num(d, 2)} cm`}` }), " ",
        h("a", { href: `/api/trials/${this.id}/retracks/${j.job_id}/track`, download: `trial-${this.id}-retrack-${j.job_id}.hdf5`, text: "download" }));
    });
    setChildren(this.choice, h("ul", { class: "retracks" }, ...rows),
      h("div", { class: "field" }, h("label", { for: sel.id, text: "Track in the replay" }), sel));
  }

  async choose(value) {
    this.chosen = value;
    const [track, job] = value.split(":");
    if (track === "live") { this.replay.useTrack("live", null); return; }
    let trace = this.traces.get(job);
    if (!trace) {
      try { trace = await get(`/api/trials/${this.id}/retracks/${job}/trace`); } catch (e) { this.err.show(e); return; }
      this.traces.set(job, trace);
    }
    if (this.alive && this.chosen === value) this.replay.useTrack(track, trace);
  }

  destroy() { this.alive = false; clearTimeout(this.timer); }
}
