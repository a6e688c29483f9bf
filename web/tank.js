// The tank to scale on a canvas: walls, start box and door, corner targets, fish and replica with
// headings and trails, the robot's current target; or, for the trial page, the whole recorded paths.

export const DEFAULT_GEOMETRY = {
  width_cm: 100,
  height_cm: 100,
  box_triangle: [[-50, -50], [-31, -50], [-50, -31]],
  door: [-40.5, -40.5],
  corner_targets: [[40, 40], [40, -40], [-40, -40], [-40, 40]],
  follow_threshold: 0.4,
};

const COLORS = {
  water: "#f4f8fb",
  wall: "#1d2b36",
  box: "rgba(160, 120, 60, 0.25)",
  boxEdge: "#8a6a33",
  door: "#c0392b",
  corner: "#7f8c8d",
  cornerActive: "#8e44ad",
  fish: "#e67e22",
  robot: "#1f6fb2",
  target: "#16a085",
};
export const FISH_COLORS = ["#e67e22", "#c2185b", "#6d4c41", "#d35400"];
const FISH_HUES = [28, 330, 15, 20];
/** The colour of the k-th fish (the first is the panel's fish orange). */
export function fishColor(k) { return FISH_COLORS[k % FISH_COLORS.length]; }

export class TankView {
  constructor(canvas, { padPx = 12 } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.pad = padPx;
    this.geometry = DEFAULT_GEOMETRY;
    this.cssW = 0;
    this.cssH = 0;
  }

  setGeometry(g) { if (g) this.geometry = g; }

  /** Match the backing store to the element's size (call before drawing; cheap when unchanged). */
  fit() {
    const rect = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(50, Math.round(rect.width));
    const g = this.geometry;
    const h = Math.round(w * (g.height_cm / g.width_cm));
    if (w !== this.cssW || h !== this.cssH) {
      this.cssW = w; this.cssH = h;
      this.canvas.style.height = `${h}px`;
      this.canvas.width = Math.round(w * dpr);
      this.canvas.height = Math.round(h * dpr);
    }
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const g2 = this.geometry;
    this.scale = Math.min((this.cssW - 2 * this.pad) / g2.width_cm, (this.cssH - 2 * this.pad) / g2.height_cm);
  }

  px(x) { return this.pad + (x + this.geometry.width_cm / 2) * this.scale; }
  py(y) { return this.pad + (this.geometry.height_cm / 2 - y) * this.scale; }

  /** Draw the start box and its door (false: a file whose trials have none, e.g. a live pair). */
  setShowBox(show) { this.showBox = show; }

  _background({ showCorners = false, activeCorner = null } = {}) {
    const ctx = this.ctx, g = this.geometry;
    ctx.clearRect(0, 0, this.cssW, this.cssH);
    ctx.fillStyle = COLORS.water;
    ctx.fillRect(this.px(-g.width_cm / 2), this.py(g.height_cm / 2), g.width_cm * this.scale, g.height_cm * this.scale);
    // 10 cm grid
    ctx.strokeStyle = "rgba(0,0,0,0.06)";
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let x = -g.width_cm / 2 + 10; x < g.width_cm / 2; x += 10) { ctx.moveTo(this.px(x), this.py(g.height_cm / 2)); ctx.lineTo(this.px(x), this.py(-g.height_cm / 2)); }
    for (let y = -g.height_cm / 2 + 10; y < g.height_cm / 2; y += 10) { ctx.moveTo(this.px(-g.width_cm / 2), this.py(y)); ctx.lineTo(this.px(g.width_cm / 2), this.py(y)); }
    ctx.stroke();
    // start box
    const tri = g.box_triangle;
    const box = this.showBox !== false;
    if (box && tri && tri.length === 3) {
      ctx.beginPath();
      ctx.moveTo(this.px(tri[0][0]), this.py(tri[0][1]));
      ctx.lineTo(this.px(tri[1][0]), this.py(tri[1][1]));
      ctx.lineTo(this.px(tri[2][0]), this.py(tri[2][1]));
      ctx.closePath();
      ctx.fillStyle = COLORS.box;
      ctx.fill();
      ctx.strokeStyle = COLORS.boxEdge;
      ctx.lineWidth = 1.5;
      ctx.stroke();
    }
    if (box && g.door) {
      ctx.fillStyle = COLORS.door;
      ctx.beginPath();
      ctx.arc(this.px(g.door[0]), this.py(g.door[1]), 3, 0, 2 * Math.PI);
      ctx.fill();
    }
    if (showCorners && g.corner_targets) {
      g.corner_targets.forEach(([x, y], i) => {
        const active = activeCorner === i;
        ctx.strokeStyle = active ? COLORS.cornerActive : COLORS.corner;
        ctx.lineWidth = active ? 2.5 : 1.5;
        const r = active ? 7 : 5;
        ctx.beginPath();
        ctx.moveTo(this.px(x) - r, this.py(y) - r); ctx.lineTo(this.px(x) + r, this.py(y) + r);
        ctx.moveTo(this.px(x) - r, this.py(y) + r); ctx.lineTo(this.px(x) + r, this.py(y) - r);
        ctx.stroke();
      });
    }
    // walls
    ctx.strokeStyle = COLORS.wall;
    ctx.lineWidth = 3;
    ctx.strokeRect(this.px(-g.width_cm / 2), this.py(g.height_cm / 2), g.width_cm * this.scale, g.height_cm * this.scale);
  }

  _trail(trail, color) {
    if (!trail || trail.n < 2) return;
    const ctx = this.ctx;
    ctx.strokeStyle = color;
    ctx.lineWidth = 1.5;
    ctx.globalAlpha = 0.55;
    ctx.beginPath();
    trail.forEach((x, y, i) => { if (i === 0) ctx.moveTo(this.px(x), this.py(y)); else ctx.lineTo(this.px(x), this.py(y)); });
    ctx.stroke();
    ctx.globalAlpha = 1;
  }

  /** A fish-shaped marker of body length `lengthCm`, nose along the heading. */
  _animal(pose, color, lengthCm, outline) {
    if (!pose) return;
    const ctx = this.ctx;
    const L = Math.max(14, lengthCm * this.scale * 1.3); // drawn a little larger than life to stay visible
    const x = this.px(pose.x_cm), y = this.py(pose.y_cm);
    const a = -(pose.heading_rad || 0); // canvas y points down
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(a);
    ctx.fillStyle = color;
    ctx.beginPath();
    ctx.ellipse(0, 0, L / 2, L / 5, 0, 0, 2 * Math.PI);
    ctx.fill();
    ctx.beginPath(); // tail
    ctx.moveTo(-L / 2 + 1, 0); ctx.lineTo(-L * 0.8, -L / 5); ctx.lineTo(-L * 0.8, L / 5); ctx.closePath();
    ctx.fill();
    if (outline) {
      ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.ellipse(0, 0, L / 2, L / 5, 0, 0, 2 * Math.PI); ctx.stroke();
    }
    ctx.strokeStyle = color; ctx.lineWidth = 2; // heading tick
    ctx.beginPath(); ctx.moveTo(L / 2, 0); ctx.lineTo(L / 2 + 8, 0); ctx.stroke();
    ctx.restore();
  }

  _target(t) {
    if (!t) return;
    const ctx = this.ctx, x = this.px(t[0]), y = this.py(t[1]);
    ctx.strokeStyle = COLORS.target; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(x, y, 6, 0, 2 * Math.PI);
    ctx.moveTo(x - 9, y); ctx.lineTo(x + 9, y); ctx.moveTo(x, y - 9); ctx.lineTo(x, y + 9);
    ctx.stroke();
  }

  /** Live frame: telemetry `m` (or null), trails from the LiveConnection. */
  drawLive(m, fishTrails, robotTrail, { fishLengthCm = 3, robotLengthCm = 3.5 } = {}) {
    this.fit();
    const lead = m && m.phase === "lead";
    this._background({ showCorners: lead, activeCorner: lead ? this._nearestCorner(m.target_cm) : null });
    if (!m) return;
    (fishTrails || []).forEach((tr, i) => this._trail(tr, FISH_COLORS[i % FISH_COLORS.length]));
    this._trail(robotTrail, COLORS.robot);
    if (m.target_cm) {
      if (m.robot) { // a faint line robot -> target
        const ctx = this.ctx;
        ctx.strokeStyle = COLORS.target; ctx.setLineDash([4, 4]); ctx.lineWidth = 1;
        ctx.beginPath(); ctx.moveTo(this.px(m.robot.x_cm), this.py(m.robot.y_cm)); ctx.lineTo(this.px(m.target_cm[0]), this.py(m.target_cm[1])); ctx.stroke();
        ctx.setLineDash([]);
      }
      this._target(m.target_cm);
    }
    (m.fish || []).forEach((f, i) => this._animal(f, FISH_COLORS[i % FISH_COLORS.length], fishLengthCm, false));
    this._animal(m.robot, COLORS.robot, robotLengthCm, true);
  }

  _nearestCorner(t) {
    const c = this.geometry.corner_targets;
    if (!t || !c) return null;
    // In lead the target lies on the way to the current corner: the corner nearest to it is the one.
    let best = null, bestD = Infinity;
    c.forEach(([x, y], i) => { const d = (x - t[0]) ** 2 + (y - t[1]) ** 2; if (d < bestD) { bestD = d; best = i; } });
    return best;
  }

  /** Replay: the poses at one moment with trails (arrays of [x, y] up to now) and the recent target. */
  drawFrame({ fish, robot, fishTrail, robotTrail, phase, keep = false, fishes = null, outlines = [] }) {
    if (!keep) { // keep: draw over what is there (the paths)
      this.fit();
      this._background({ showCorners: phase === "lead" });
    }
    const line = (pts, color) => {
      if (!pts || pts.length < 2) return;
      const ctx = this.ctx;
      ctx.strokeStyle = color; ctx.lineWidth = 1.5; ctx.globalAlpha = 0.55;
      ctx.beginPath();
      let pen = false;
      for (const p of pts) {
        if (!p) { pen = false; continue; }
        if (!pen) { ctx.moveTo(this.px(p[0]), this.py(p[1])); pen = true; } else ctx.lineTo(this.px(p[0]), this.py(p[1]));
      }
      ctx.stroke();
      ctx.globalAlpha = 1;
    };
    // fishes: [{pose, trail}] of every fish, each in its colour (FISH_COLORS); else the one fish
    const all = fishes || [{ pose: fish, trail: fishTrail }];
    all.forEach((f, k) => line(f.trail, fishColor(k)));
    line(robotTrail, COLORS.robot);
    all.forEach((f, k) => { if (f.pose) this._animal(f.pose, fishColor(k), 3, false); });
    if (robot) this._animal(robot, COLORS.robot, 3.5, true);
    // a second track of the same moment (a re-track of the video): its animals as dashed outlines
    for (const o of outlines) if (o.pose) this._outline(o.pose, o.robot ? COLORS.robot : fishColor(o.k || 0), o.robot ? 3.5 : 3);
  }

  /** An animal's shape as a dashed outline only (a second track drawn over the first). */
  _outline(pose, color, lengthCm) {
    const ctx = this.ctx;
    const L = Math.max(14, lengthCm * this.scale * 1.3);
    ctx.save();
    ctx.translate(this.px(pose.x_cm), this.py(pose.y_cm));
    ctx.rotate(-(pose.heading_rad || 0));
    ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.setLineDash([3, 2]);
    ctx.beginPath(); ctx.ellipse(0, 0, L / 2 + 3, L / 5 + 3, 0, 0, 2 * Math.PI); ctx.stroke();
    ctx.restore();
  }

  /**
   * Trial page: whole paths, arrays of [x, y] (null / NaN for lost samples). With `times` (s, one per
   * point) and `window` [t0, t1], only that part is drawn; each segment is coloured by its time (light
   * early, dark late) so that 10 minutes of path do not become one blot.
   */
  drawPaths(fishXY, robotXY, { times = null, window = null, moreFish = [] } = {}) {
    this.fit();
    this._background({ showCorners: true });
    if (times && times.length) {
      const t0 = window ? window[0] : times[0], t1 = window ? window[1] : times[times.length - 1];
      const span = Math.max(1e-9, t1 - t0);
      const byTime = (pts, hue) => {
        if (!pts) return;
        const ctx = this.ctx;
        ctx.lineWidth = 1.6;
        for (let i = 1; i < pts.length; i++) {
          const a = pts[i - 1], b = pts[i], t = times[i];
          if (t < t0 || t > t1 || !a || !b || !Number.isFinite(a[0]) || !Number.isFinite(b[0])) continue;
          const f = (t - t0) / span; // 0 early .. 1 late
          ctx.strokeStyle = `hsl(${hue}, 85%, ${78 - 50 * f}%)`;
          ctx.beginPath(); ctx.moveTo(this.px(a[0]), this.py(a[1])); ctx.lineTo(this.px(b[0]), this.py(b[1])); ctx.stroke();
        }
      };
      byTime(robotXY, 207);
      byTime(fishXY, 28);
      moreFish.forEach((xy, k) => byTime(xy, FISH_HUES[(k + 1) % FISH_HUES.length]));
      return;
    }
    const path = (pts, color, width) => {
      if (!pts || !pts.length) return;
      const ctx = this.ctx;
      ctx.strokeStyle = color; ctx.lineWidth = width; ctx.globalAlpha = 0.7;
      ctx.beginPath();
      let pen = false;
      for (const p of pts) {
        const ok = p && Number.isFinite(p[0]) && Number.isFinite(p[1]);
        if (!ok) { pen = false; continue; }
        if (!pen) { ctx.moveTo(this.px(p[0]), this.py(p[1])); pen = true; } else ctx.lineTo(this.px(p[0]), this.py(p[1]));
      }
      ctx.stroke();
      ctx.globalAlpha = 1;
    };
    path(robotXY, COLORS.robot, 1.5);
    path(fishXY, COLORS.fish, 1.5);
    moreFish.forEach((xy, k) => path(xy, fishColor(k + 1), 1.5));
  }
}

export const TANK_COLORS = COLORS;

/**
 * A legend symbol drawn by the same code as the tank (so it matches): "fish", "robot", "target",
 * "corner", "door", "box". A small canvas with role img and the given label.
 */
export function legendIcon(kind, label) {
  const c = document.createElement("canvas");
  c.className = "legend-icon";
  c.setAttribute("role", "img");
  c.setAttribute("aria-label", label);
  const W = 26, H = 18, dpr = window.devicePixelRatio || 1;
  c.width = W * dpr; c.height = H * dpr;
  c.style.width = `${W}px`; c.style.height = `${H}px`;
  const v = Object.create(TankView.prototype);
  v.canvas = c; v.ctx = c.getContext("2d"); v.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  v.geometry = { width_cm: W, height_cm: H }; v.pad = 0; v.scale = 1; v.cssW = W; v.cssH = H;
  const ctx = v.ctx;
  if (kind === "fish") v._animal({ x_cm: -2, y_cm: 0, heading_rad: 0 }, COLORS.fish, 10, false);
  else if (kind.startsWith("fish-")) v._animal({ x_cm: -2, y_cm: 0, heading_rad: 0 }, fishColor(Number(kind.slice(5))), 10, false);
  else if (kind === "robot") v._animal({ x_cm: -2, y_cm: 0, heading_rad: 0 }, COLORS.robot, 10, true);
  else if (kind === "target") v._target([0, 0]);
  else if (kind === "corner") {
    ctx.strokeStyle = COLORS.cornerActive; ctx.lineWidth = 2.5;
    const x = W / 2, y = H / 2, r = 6;
    ctx.beginPath(); ctx.moveTo(x - r, y - r); ctx.lineTo(x + r, y + r); ctx.moveTo(x - r, y + r); ctx.lineTo(x + r, y - r); ctx.stroke();
  } else if (kind === "door") {
    ctx.fillStyle = COLORS.door; ctx.beginPath(); ctx.arc(W / 2, H / 2, 3, 0, 2 * Math.PI); ctx.fill();
  } else if (kind === "box") {
    ctx.beginPath(); ctx.moveTo(5, H - 2); ctx.lineTo(W - 5, H - 2); ctx.lineTo(5, 2); ctx.closePath();
    ctx.fillStyle = COLORS.box; ctx.fill(); ctx.strokeStyle = COLORS.boxEdge; ctx.lineWidth = 1.5; ctx.stroke();
  }
  return c;
}

/** A legend line: [[kind, label], ...] -> a <p class="legend"> with the symbols and words. */
export function legend(items) {
  const p = document.createElement("p");
  p.className = "legend";
  for (const [kind, label] of items) {
    const item = document.createElement("span");
    item.className = "legend-item";
    item.append(legendIcon(kind, ""), document.createTextNode(label));
    item.firstChild.setAttribute("aria-hidden", "true");
    item.firstChild.removeAttribute("role");
    p.appendChild(item);
  }
  return p;
}
