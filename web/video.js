// The trial's camera video beside the tank drawing, following the replay (slider, play, event jumps):
// the <video> shows the frame taken at or before the replay's time. Frame i was taken at index.t_s[i]
// on the track file's clock and the video's own timestamps are those times (docs/video.md), so the
// video's time for the replay's time t is t_s[i] of the last frame at or before t. An overlay draws the
// tank's corners and the tracked fish and replica (from the trace) over the picture.
import { h } from "./dom.js";
import { sampleAt } from "./replay.js";

/** The video's time (s) that shows the frame at or before replay time `t`; null without frames. */
export function videoTimeAt(ts, t) {
  if (!ts.length) return null;
  const i = sampleAt(ts, t);
  // a millisecond into the frame: the decoder shows frame i, never the one before (times are in ms)
  return ts[i] - ts[0] + 0.001;
}

function project(m, x, y) {
  const w = m[6] * x + m[7] * y + m[8];
  return [(m[0] * x + m[1] * y + m[2]) / w, (m[3] * x + m[4] * y + m[5]) / w];
}

export class TrialVideo {
  constructor(trialId, index) {
    this.index = index;
    this.ts = index.t_s || [];
    this.video = h("video", { id: "trial-video", src: `/api/trials/${trialId}/video`, preload: "auto", muted: true, playsinline: true,
      "aria-label": "The camera's video of the trial at the replay's moment" });
    this.video.muted = true;
    this.overlay = h("canvas", { class: "video-overlay", "aria-hidden": "true" });
    this.overlayOn = h("input", { id: "video-overlay", type: "checkbox" });
    this.overlayOn.addEventListener("change", () => this.drawOverlay());
    this.video.addEventListener("seeked", () => this.drawOverlay());
    this.video.addEventListener("loadedmetadata", () => { if (this.want !== undefined) this.follow(this.want, this.pose); });
    const dropped = index.dropped ? `, ${index.dropped} dropped by the recorder` : "";
    this.el = h("section", { class: "card trial-video", "aria-label": "Video" },
      h("h2", { text: "Video" }),
      h("div", { class: "video-box" }, this.video, this.overlay),
      h("p", { class: "controls" },
        h("label", { for: "video-overlay" }, this.overlayOn, " Overlay the tank's corners and the tracked poses"),
        h("a", { href: `/api/trials/${trialId}/video`, download: `trial-${trialId}${index.codec === "vp9" ? ".webm" : ".mp4"}`, class: "button small", text: "Download the video" })),
      h("p", { class: "muted small", text: `${index.frames} frames at ${index.fps} Hz, ${index.width} × ${index.height} px${dropped}` }));
  }

  /** Show the frame at or before replay time `t`; `pose`: {fish: [x, y], robot: [x, y]} to overlay. */
  follow(t, pose) {
    this.want = t;
    this.pose = pose;
    const vt = videoTimeAt(this.ts, t);
    if (vt === null || this.video.readyState < 1) return;
    if (Math.abs(this.video.currentTime - vt) > 1e-4) this.video.currentTime = vt;
    else this.drawOverlay();
  }

  drawOverlay() {
    const c = this.overlay, v = this.video;
    const w = v.clientWidth, hgt = v.clientHeight;
    c.width = w; c.height = hgt;
    const ctx = c.getContext("2d");
    ctx.clearRect(0, 0, w, hgt);
    const m = this.index.cm_to_px;
    if (!this.overlayOn.checked || !m || !this.index.width) return;
    const s = w / this.index.width;
    const px = (x, y) => { const [u, q] = project(m, x, y); return [u * s, q * s]; };
    ctx.lineWidth = 2;
    ctx.strokeStyle = "#16a085";
    const corners = (this.index.corners_px || []).map(([u, q]) => [u * s, q * s]);
    if (corners.length === 4) {
      ctx.beginPath();
      corners.forEach(([u, q], k) => (k ? ctx.lineTo(u, q) : ctx.moveTo(u, q)));
      ctx.closePath();
      ctx.stroke();
    }
    const mark = (p, color) => {
      if (!p) return;
      const [u, q] = px(p[0], p[1]);
      ctx.strokeStyle = color;
      ctx.beginPath();
      ctx.arc(u, q, Math.max(4, 3 * s * (this.index.width / 100)), 0, 2 * Math.PI);
      ctx.stroke();
    };
    mark(this.pose?.fish, "#e67e22");
    mark(this.pose?.robot, "#1f6fb2");
  }
}
