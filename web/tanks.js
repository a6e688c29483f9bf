// Several tanks in the panel: the tank switcher and the emergency stop in the header (every page), the
// overview of all tanks and the camera view with the tracking drawn over it (the live page).
import { h, setChildren } from "./dom.js";
import { ApiError, get, getToken, post } from "./api.js";

const OVERVIEW_MS = 1000; // the overview polls GET /api/tanks this often
const CAMERA_MS = 250; // the camera picture is fetched at most this often (the worker sends ~4/s)

let tanksCache = [];
const tankListeners = new Set();

/** GET /api/tanks, shared by the switcher and the overview (one request per second in all). */
export async function refreshTanks() {
  try {
    tanksCache = await get("/api/tanks");
    for (const fn of tankListeners) { try { fn(tanksCache); } catch (err) { console.error(err); } }
  } catch { /* the connection badge says why */ }
  return tanksCache;
}
export function onTanks(fn) { tankListeners.add(fn); if (tanksCache.length) fn(tanksCache); return () => tankListeners.delete(fn); }

function fmtClock(s) {
  if (s === null || s === undefined) return "–";
  const m = Math.floor(s / 60), r = Math.floor(s % 60);
  return `${m}:${String(r).padStart(2, "0")}`;
}

// --- header: the tank switcher and the emergency stop ------------------------------------------------------
export function installTankTools(live) {
  const tools = document.getElementById("header-tools");
  const select = h("select", { id: "tank-switcher", "aria-label": "Tank", title: "The tank this panel shows" });
  const estop = h("button", { type: "button", id: "estop", class: "estop", text: "Emergency stop",
    title: "Stop and hold the robot of the tank shown at once; its trial ends as stopped" });
  const said = h("span", { class: "estop-said", "aria-live": "assertive" });
  select.addEventListener("change", () => live.setTank(select.value));
  estop.addEventListener("click", async () => {
    const tank = live.tank;
    said.textContent = `Stopping the robot of tank ${tank}…`;
    estop.disabled = true;
    try {
      const r = await post(`/api/tanks/${encodeURIComponent(tank)}/estop`);
      said.textContent = r.trial_id ? `Emergency stop: trial ${r.trial_id} on tank ${tank} stopped, the robot holds.`
        : `Emergency stop sent to tank ${tank} (no trial was running).`;
    } catch (err) {
      said.textContent = `Emergency stop of tank ${tank} failed: ${err instanceof ApiError ? err.message : err}`;
    } finally {
      estop.disabled = false;
    }
  });
  tools.append(h("label", { class: "tank-pick" }, "Tank ", select), estop, said);
  const render = (tanks) => {
    const names = tanks.map((t) => t.name);
    // a service that does not serve the tank "default" (tankside serve --tanks ...): follow its own default
    const own = tanks.find((t) => t.default);
    if (own && live.tank === "default" && !names.includes("default")) { live.setTank(own.name); return; }
    if (!names.includes(live.tank)) names.unshift(live.tank);
    const have = [...select.options].map((o) => o.value).join("\n");
    if (have !== names.join("\n")) setChildren(select, ...names.map((n) => h("option", { value: n, text: n })));
    select.value = live.tank;
  };
  onTanks(render);
  live.on("tank", () => render(tanksCache));
  live.on("record", (c) => { if (c.change === "trial") refreshTanks(); }); // a trial started or ended on some tank
  refreshTanks();
  setInterval(refreshTanks, OVERVIEW_MS * 5);
}

// --- the live page: all tanks at a glance --------------------------------------------------------------------
export function mountOverview(container, live) {
  const list = h("ul", { class: "tank-overview", "aria-label": "All tanks" });
  const box = h("section", { class: "card tanks-card", "aria-label": "Tanks" }, h("h2", { text: "Tanks" }), list);
  container.prepend(box);
  const render = (tanks) => {
    setChildren(list, ...tanks.map((t) => {
      const l = t.live;
      const waiting = l.prompts_waiting.length ? `prompt waiting: ${l.prompts_waiting.join(", ")}` : "";
      const state = l.state === "running" ? `trial ${l.trial_id} (${l.mode}), ${l.stage || ""} ${fmtClock(l.trial_time_s)}` : l.state;
      const item = h("li", { class: `tank-item ${l.state}${t.name === live.tank ? " current" : ""}${waiting ? " waiting" : ""}`,
        dataset: { tank: t.name } },
        h("button", { type: "button", class: "link", text: t.name, "aria-label": `Show tank ${t.name}`, onclick: () => live.setTank(t.name) }),
        h("span", { class: "muted", text: ` ${t.kind} · ` }), h("span", { class: "tank-state", text: state }),
        waiting ? h("strong", { class: "tank-waiting", text: ` · ${waiting}` }) : null,
        l.tracking_poor ? h("span", { class: "warn", text: " · tracking poor" }) : null,
        " ", h("a", { href: `#/tanks/${encodeURIComponent(t.name)}`, text: "set up" }));
      return item;
    }));
  };
  const off = onTanks(render);
  const timer = setInterval(refreshTanks, OVERVIEW_MS);
  refreshTanks();
  return () => { off(); clearInterval(timer); box.remove(); };
}

// --- the live page: the camera and the tracking over it ------------------------------------------------------
/** A homography (row-major 3x3) applied to (x, y). */
export function applyH(H, x, y) {
  const w = H[6] * x + H[7] * y + H[8];
  return [(H[0] * x + H[1] * y + H[2]) / w, (H[3] * x + H[4] * y + H[5]) / w];
}

/** The grid of the tank (every 10 cm) drawn through ``toPx`` (world cm -> canvas px). */
export function drawGrid(ctx, toPx, width_cm, height_cm, step_cm = 10) {
  const hw = width_cm / 2, hh = height_cm / 2;
  ctx.save();
  ctx.strokeStyle = "rgba(255, 200, 0, 0.65)";
  ctx.lineWidth = 1;
  for (let x = -hw; x <= hw + 1e-9; x += step_cm) {
    ctx.beginPath();
    for (let i = 0; i <= 20; i++) { const [u, v] = toPx(x, -hh + (height_cm * i) / 20); if (i) ctx.lineTo(u, v); else ctx.moveTo(u, v); }
    ctx.stroke();
  }
  for (let y = -hh; y <= hh + 1e-9; y += step_cm) {
    ctx.beginPath();
    for (let i = 0; i <= 20; i++) { const [u, v] = toPx(-hw + (width_cm * i) / 20, y); if (i) ctx.lineTo(u, v); else ctx.moveTo(u, v); }
    ctx.stroke();
  }
  ctx.restore();
}

function drawAnimal(ctx, toPx, pose, length_cm, colour, label) {
  const c = Math.cos(pose.heading_rad), s = Math.sin(pose.heading_rad);
  const half = length_cm / 2, wide = length_cm * 0.15;
  const outline = [[half, 0], [0, wide], [-half, 0], [0, -wide]].map(([a, b]) => toPx(pose.x_cm + a * c - b * s, pose.y_cm + a * s + b * c));
  ctx.save();
  ctx.strokeStyle = colour;
  ctx.lineWidth = 2;
  ctx.beginPath();
  outline.forEach(([u, v], i) => (i ? ctx.lineTo(u, v) : ctx.moveTo(u, v)));
  ctx.closePath();
  ctx.stroke();
  const [u0, v0] = toPx(pose.x_cm, pose.y_cm);
  const [u1, v1] = toPx(pose.x_cm + c * length_cm * 1.2, pose.y_cm + s * length_cm * 1.2);
  ctx.beginPath(); ctx.moveTo(u0, v0); ctx.lineTo(u1, v1); ctx.stroke(); // heading
  ctx.fillStyle = colour;
  ctx.font = "12px sans-serif";
  ctx.fillText(label, u0 + 6, v0 - 6);
  ctx.restore();
}

function fetchImage(url) {
  const token = getToken();
  return fetch(url, { headers: token ? { Authorization: `Bearer ${token}` } : {}, cache: "no-store" });
}

export function mountCameraView(container, live) {
  const img = h("img", { class: "camera-img", alt: "The camera's picture of the tank" });
  const overlay = h("canvas", { class: "camera-overlay", "aria-hidden": "true" });
  const frame = h("div", { class: "camera-frame", hidden: true }, img, overlay); // shown once a picture has loaded
  const note = h("p", { class: "muted camera-note" });
  const warning = h("p", { class: "warn tracking-warning", role: "alert", hidden: true });
  const numbers = h("dl", { class: "values health-values" });
  const box = h("section", { class: "card camera-card", "aria-label": "Camera and tracking" },
    h("h2", { text: "Camera and tracking" }), frame, note, warning, numbers);
  container.append(box);
  let busy = false, url = null, info = null, stopped = false;

  // The picture is asked for only while the tank's live state says the running trial gives one
  // (live.camera: GET /api/live, the hello and the health messages); a trial tracked without a camera
  // (from the simulation's truth, or by an outside tracker) is never asked.
  async function tick() {
    if (stopped || busy) return;
    if (!live.trial) { frame.hidden = true; note.textContent = `No trial is running on tank ${live.tank}: no camera picture.`; return; }
    if (live.camera !== true) {
      frame.hidden = true;
      note.textContent = live.camera === false
        ? `Tank ${live.tank}: no camera picture for this trial (it is tracked without a camera: from the simulation's truth or by an outside tracker).`
        : `Tank ${live.tank}: waiting for the trial's first report…`;
      return;
    }
    busy = true;
    try {
      const res = await fetchImage(`/api/tanks/${encodeURIComponent(live.tank)}/camera.jpg?t=${Date.now()}`);
      if (!res.ok) {
        frame.hidden = true;
        const data = await res.json().catch(() => ({}));
        note.textContent = data.detail || `No camera picture (HTTP ${res.status}).`; // e.g. before the first picture
        return;
      }
      info = { w: +res.headers.get("X-Camera-Width"), h: +res.headers.get("X-Camera-Height"), scale: +res.headers.get("X-Scale") };
      const blob = await res.blob();
      const next = URL.createObjectURL(blob);
      const loaded = await new Promise((ok) => { img.onload = () => ok(true); img.onerror = () => ok(false); img.src = next; });
      if (url) URL.revokeObjectURL(url);
      url = next;
      if (!loaded) { frame.hidden = true; note.textContent = `Tank ${live.tank}: the camera's picture could not be shown.`; return; } // no broken-image icon
      frame.hidden = false;
      note.textContent = `Tank ${live.tank}: the camera, ${info.w} × ${info.h} px, with the tracking drawn over it.`;
      draw();
    } catch { /* the next tick retries */ } finally { busy = false; }
  }

  function draw() {
    const cal = live.live && live.live.calibration;
    if (!info || !img.naturalWidth) return;
    overlay.width = img.naturalWidth;
    overlay.height = img.naturalHeight;
    const ctx = overlay.getContext("2d");
    ctx.clearRect(0, 0, overlay.width, overlay.height);
    if (!cal) return;
    const toPx = (x, y) => { const [u, v] = applyH(cal.cm_to_px, x, y); return [u * info.scale, v * info.scale]; };
    drawGrid(ctx, toPx, cal.width_cm, cal.height_cm);
    const m = live.last;
    if (!m) return;
    (m.fish || []).forEach((p, i) => { if (p) drawAnimal(ctx, toPx, p, 3.0, "#00e5ff", `fish ${i + 1}`); });
    if (m.robot) drawAnimal(ctx, toPx, m.robot, 3.5, "#ff4081", "replica");
  }

  function renderHealth() {
    const hm = live.health;
    const rows = [];
    const fmt = (v, unit = "", k = 1, d = 1) => (v === null || v === undefined ? "–" : `${(v * k).toFixed(d)}${unit}`);
    if (hm && hm.link) {
      const l = hm.link;
      rows.push(["Robot link", `${l.connected ? "connected" : "no reports"}${l.held ? " (holding)" : ""} · ${l.address || ""}`],
        ["Last report", l.last_report_age_s === null ? "none yet" : `${fmt(l.last_report_age_s, " s ago", 1, 2)}`],
        ["Round trip", fmt(l.rtt_s, " ms", 1000)]);
    } else {
      rows.push(["Robot link", live.live && live.live.tank === "real" ? "–" : "simulated robot (no link)"]);
    }
    const lat = hm && hm.latency;
    if (lat && lat.latency_n) rows.push(["Latency (frame → command)", `median ${fmt(lat.latency_median_s, " ms", 1000)}, p99 ${fmt(lat.latency_p99_s, " ms", 1000)}`]);
    const t = hm && hm.tracking;
    if (t) {
      rows.push(["Frames lost", `${t.frames_lost} of ${t.frames + t.frames_lost}`], ["Predicted", t.predicted ?? "–"],
        ["Identity confidence", t.identity_confidence ?? "–"], ["Tracking quality", t.quality ?? "–"]);
    }
    setChildren(numbers, ...rows.flatMap(([k, v]) => [h("dt", { text: k }), h("dd", { text: String(v) })]));
    const poor = !!(t && t.poor);
    warning.hidden = !poor;
    warning.textContent = poor ? "Tracking is poor: frames are lost or the animals are only predicted. The robot holds when tracking stays lost." : "";
  }

  const timer = setInterval(tick, CAMERA_MS);
  const offs = [live.on("health", renderHealth), live.on("state", renderHealth), live.on("telemetry", () => { if (!frame.hidden) draw(); })];
  renderHealth();
  tick();
  return () => { stopped = true; clearInterval(timer); offs.forEach((f) => f()); if (url) URL.revokeObjectURL(url); box.remove(); };
}
