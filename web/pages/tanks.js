// Tanks page (#/tanks): the service's tanks and a form for another; a tank's page (#/tanks/NAME): its
// set-up and its calibration: a snapshot of the camera, the four corners clicked on it (with a zoom), the
// grid of the homography drawn back on the picture, the background image, saved to the tank.
import { h, setChildren } from "../dom.js";
import { del, errorSlot, get, getToken, meta, patch, post } from "../api.js";
import { drawGrid, applyH } from "../tanks.js";

const ZOOM = 4; // the loupe's magnification
const LOUPE_PX = 160;
const CORNER_NAMES = ["top-left", "top-right", "bottom-right", "bottom-left"];

export function mount(root, { live, params }) {
  if (params && params[0]) return mountTank(root, decodeURIComponent(params[0]), live);
  return mountList(root, live);
}

// --- the list -----------------------------------------------------------------------------------------------
function mountList(root, live) {
  const list = h("ul", { class: "tank-list" });
  const name = h("input", { id: "tank-name", required: true, maxlength: 64, autocomplete: "off" });
  const kind = h("select", { id: "tank-kind" }, ...meta.tank_kinds.map((k) => h("option", { value: k, text: k })));
  const tracking = h("select", { id: "tank-tracking" }, h("option", { value: "truth", text: "simulation's truth" }),
    h("option", { value: "camera", text: "its rendered camera" }));
  const camera = h("input", { id: "tank-camera", autocomplete: "off", placeholder: "0, rtsp://…, basler:SERIAL" });
  const robot = h("input", { id: "tank-robot", autocomplete: "off", placeholder: "host:port" });
  const add = h("button", { type: "submit", class: "primary", text: "Add tank" });
  const err = errorSlot(add);
  const form = h("form", { class: "card", "aria-label": "Add a tank", novalidate: true },
    h("h2", { text: "Add a tank" }),
    field("Name", name, "tank-name"), field("Kind", kind, "tank-kind"), field("Simulated tank tracked from", tracking, "tank-tracking"),
    field("Camera (real tank)", camera, "tank-camera"), field("Robot address (real tank)", robot, "tank-robot"), add, err.el);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const body = { name: name.value.trim(), kind: kind.value, tracking: tracking.value };
    if (camera.value.trim()) body.camera = camera.value.trim();
    if (robot.value.trim()) body.robot_udp = robot.value.trim();
    const made = await err.run(() => post("/api/tanks", body), add);
    if (made) { location.hash = `#/tanks/${encodeURIComponent(made.name)}`; }
  });
  setChildren(root, h("h1", { class: "page-title shown", text: "Tanks" }), h("section", { class: "card" }, list), form);
  (async () => {
    const tanks = await get("/api/tanks");
    setChildren(list, ...tanks.map((t) => h("li", {},
      h("a", { href: `#/tanks/${encodeURIComponent(t.name)}`, text: t.name }),
      h("span", { class: "muted", text: ` ${t.kind}${t.default ? " (default)" : ""} · ${t.live.state}${t.corners ? " · calibrated" : ""}` }))));
  })();
  return null;
}

function field(label, input, id) {
  return h("div", { class: "field" }, h("label", { for: id, text: label }), input);
}

// --- one tank: its calibration ------------------------------------------------------------------------------
/** The homography mapping src[i] -> dst[i] (four point pairs), row-major 3x3 with H[8] = 1. */
export function homography(src, dst) {
  const A = [], b = [];
  for (let i = 0; i < 4; i++) {
    const [x, y] = src[i], [u, v] = dst[i];
    A.push([x, y, 1, 0, 0, 0, -u * x, -u * y]); b.push(u);
    A.push([0, 0, 0, x, y, 1, -v * x, -v * y]); b.push(v);
  }
  for (let c = 0; c < 8; c++) { // Gaussian elimination with partial pivoting
    let p = c;
    for (let r = c + 1; r < 8; r++) if (Math.abs(A[r][c]) > Math.abs(A[p][c])) p = r;
    [A[c], A[p]] = [A[p], A[c]]; [b[c], b[p]] = [b[p], b[c]];
    for (let r = c + 1; r < 8; r++) {
      const f = A[r][c] / A[c][c];
      for (let k = c; k < 8; k++) A[r][k] -= f * A[c][k];
      b[r] -= f * b[c];
    }
  }
  const x = new Array(8).fill(0);
  for (let r = 7; r >= 0; r--) {
    let s = b[r];
    for (let k = r + 1; k < 8; k++) s -= A[r][k] * x[k];
    x[r] = s / A[r][r];
  }
  return [...x, 1];
}

function mountTank(root, name, live) {
  const title = h("h1", { class: "page-title shown", text: `Tank ${name}` });
  const info = h("p", { class: "muted" });
  const snapBtn = h("button", { type: "button", class: "primary", text: "Take snapshot" });
  const resetBtn = h("button", { type: "button", text: "Clear corners" });
  const saveBtn = h("button", { type: "button", text: "Save corners", disabled: true });
  const bgBtn = h("button", { type: "button", text: "Take background" });
  const err = errorSlot(saveBtn);
  const said = h("p", { class: "ok", role: "status" });
  const canvas = h("canvas", { class: "calibration", role: "img", "aria-label": "Snapshot of the tank's camera: click the four corners" });
  const loupe = h("canvas", { class: "loupe", width: LOUPE_PX, height: LOUPE_PX, "aria-label": "Zoom around the pointer", role: "img" });
  const cornersText = h("p", { class: "corners-text", "aria-live": "polite" });
  const bgImg = h("img", { class: "background-img", alt: "The tank's background image", hidden: true });
  // the tank's set-up, edited between trials (PATCH /api/tanks/NAME)
  const eKind = h("select", { id: "edit-kind" }, ...meta.tank_kinds.map((k) => h("option", { value: k, text: k })));
  const eTracking = h("select", { id: "edit-tracking" }, h("option", { value: "truth", text: "simulation's truth" }),
    h("option", { value: "camera", text: "its rendered camera" }));
  const eCamera = h("input", { id: "edit-camera", autocomplete: "off" });
  const eRobot = h("input", { id: "edit-robot", autocomplete: "off" });
  const eDesc = h("input", { id: "edit-description", autocomplete: "off", maxlength: 500 });
  const eSave = h("button", { type: "submit", text: "Save set-up" });
  const eDelete = h("button", { type: "button", class: "danger", text: "Delete tank" });
  const eErr = errorSlot(eSave);
  const eSaid = h("p", { class: "ok", role: "status" });
  const editForm = h("form", { class: "card", "aria-label": "Set-up", novalidate: true }, h("h2", { text: "Set-up" }),
    field("Kind", eKind, "edit-kind"), field("Simulated tank tracked from", eTracking, "edit-tracking"),
    field("Camera", eCamera, "edit-camera"), field("Robot address", eRobot, "edit-robot"),
    field("Description", eDesc, "edit-description"), h("div", { class: "controls" }, eSave, eDelete), eErr.el, eSaid);
  let edited = false; // the set-up form holds changes that are not saved yet
  editForm.addEventListener("input", () => { edited = true; });
  editForm.addEventListener("change", () => { edited = true; });
  editForm.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const body = { kind: eKind.value, tracking: eTracking.value, camera: eCamera.value.trim() || null,
      robot_udp: eRobot.value.trim() || null, description: eDesc.value.trim() || null };
    const saved = await eErr.run(() => patch(`/api/tanks/${encodeURIComponent(name)}`, body), eSave);
    if (saved) { edited = false; eSaid.textContent = `Set-up of tank ${name} saved.`; load(); }
  });
  eDelete.addEventListener("click", async () => {
    if (!window.confirm(`Delete tank ${name}? Its trials stay.`)) return;
    const done = await eErr.run(() => del(`/api/tanks/${encodeURIComponent(name)}`), eDelete);
    if (done !== undefined || !eErr.failed) location.hash = "#/tanks";
  });
  setChildren(root, title, info,
    h("section", { class: "card calibration-card", "aria-label": "Calibration" },
      h("h2", { text: `Calibration of tank ${name}` }),
      h("p", { text: "Take a snapshot, then click the tank's four corners clockwise from the top-left. The grid of the calibration is drawn back on the picture; save the corners when it lies on the tank." }),
      h("div", { class: "controls" }, snapBtn, resetBtn, saveBtn, bgBtn),
      err.el, said, cornersText,
      h("div", { class: "calibration-view" }, canvas, loupe)),
    h("section", { class: "card", "aria-label": "Background" }, h("h2", { text: "Background" }), bgImg), editForm);

  let picture = null; // {img, w, h}
  let corners = [];
  let tank = null;
  let scale = 1; // canvas px per camera px

  async function load() {
    tank = await get(`/api/tanks/${encodeURIComponent(name)}`);
    info.textContent = `${tank.kind}${tank.kind === "real" ? ` · camera ${tank.camera || "none"} · robot ${tank.robot_udp || "none"}` : ` · tracked from ${tank.tracking === "camera" ? "its rendered camera" : "the simulation's truth"}`} · ${tank.live.state}`;
    if (tank.corners && !corners.length) corners = tank.corners.split(";").map((p) => p.split(",").map(Number));
    if (!edited) { // what the experimenter has changed but not saved stays (the page may load after it)
      eKind.value = tank.kind; eTracking.value = tank.tracking; eCamera.value = tank.camera || "";
      eRobot.value = tank.robot_udp || ""; eDesc.value = tank.description || "";
    }
    eDelete.disabled = tank.default;
    if (tank.background) showBackground();
    render();
  }

  async function showBackground() {
    const token = getToken();
    const res = await fetch(`/api/tanks/${encodeURIComponent(name)}/background.png?t=${Date.now()}`, { headers: token ? { Authorization: `Bearer ${token}` } : {} });
    if (!res.ok) return;
    bgImg.src = URL.createObjectURL(await res.blob());
    bgImg.hidden = false;
  }

  function render() {
    const ctx = canvas.getContext("2d");
    if (!picture) { canvas.width = 640; canvas.height = 60; ctx.fillStyle = "#666"; ctx.fillText("No snapshot yet: take one.", 10, 30); }
    else {
      const maxW = Math.min(800, root.clientWidth - 40 || 800);
      scale = Math.min(1, maxW / picture.w);
      canvas.width = Math.round(picture.w * scale);
      canvas.height = Math.round(picture.h * scale);
      ctx.drawImage(picture.img, 0, 0, canvas.width, canvas.height);
    }
    ctx.save();
    ctx.fillStyle = "#ff1744"; ctx.strokeStyle = "#ff1744"; ctx.lineWidth = 2;
    corners.forEach(([x, y], i) => {
      ctx.beginPath(); ctx.arc(x * scale, y * scale, 5, 0, 2 * Math.PI); ctx.fill();
      ctx.fillText(`${i + 1}`, x * scale + 7, y * scale - 7);
    });
    if (corners.length > 1) {
      ctx.beginPath();
      corners.forEach(([x, y], i) => (i ? ctx.lineTo(x * scale, y * scale) : ctx.moveTo(x * scale, y * scale)));
      if (corners.length === 4) ctx.closePath();
      ctx.stroke();
    }
    ctx.restore();
    if (corners.length === 4) {
      const w = 100, hh = 100; // the world frame of the corners: (-50, 50), (50, 50), (50, -50), (-50, -50) cm
      const H = homography([[-w / 2, hh / 2], [w / 2, hh / 2], [w / 2, -hh / 2], [-w / 2, -hh / 2]], corners);
      drawGrid(ctx, (x, y) => { const [u, v] = applyH(H, x, y); return [u * scale, v * scale]; }, w, hh);
    }
    saveBtn.disabled = corners.length !== 4;
    cornersText.textContent = corners.length < 4
      ? `Click the ${CORNER_NAMES[corners.length]} corner (${corners.length} of 4).`
      : `Corners: ${cornersString()}`;
  }

  const cornersString = () => corners.map(([x, y]) => `${Math.round(x * 10) / 10},${Math.round(y * 10) / 10}`).join(";");

  function cameraPoint(ev) {
    const r = canvas.getBoundingClientRect();
    const cx = ((ev.clientX - r.left) * canvas.width) / r.width, cy = ((ev.clientY - r.top) * canvas.height) / r.height;
    return [cx / scale, cy / scale];
  }

  canvas.addEventListener("click", (ev) => {
    if (!picture) return;
    if (corners.length >= 4) corners = [];
    corners.push(cameraPoint(ev));
    said.textContent = "";
    render();
  });
  canvas.addEventListener("mousemove", (ev) => {
    if (!picture) return;
    const [x, y] = cameraPoint(ev);
    const ctx = loupe.getContext("2d");
    const half = LOUPE_PX / ZOOM / 2; // camera px around the pointer
    ctx.imageSmoothingEnabled = false;
    ctx.clearRect(0, 0, LOUPE_PX, LOUPE_PX);
    ctx.drawImage(picture.img, x - half, y - half, 2 * half, 2 * half, 0, 0, LOUPE_PX, LOUPE_PX);
    ctx.strokeStyle = "#ff1744";
    ctx.beginPath(); ctx.moveTo(LOUPE_PX / 2, 0); ctx.lineTo(LOUPE_PX / 2, LOUPE_PX); ctx.moveTo(0, LOUPE_PX / 2); ctx.lineTo(LOUPE_PX, LOUPE_PX / 2); ctx.stroke();
  });

  snapBtn.addEventListener("click", () => err.run(async () => {
    const token = getToken();
    const res = await fetch(`/api/tanks/${encodeURIComponent(name)}/snapshot.jpg?t=${Date.now()}`, { headers: token ? { Authorization: `Bearer ${token}` } : {} });
    if (!res.ok) { const d = await res.json().catch(() => ({})); throw new Error(d.detail || `No snapshot (HTTP ${res.status}).`); }
    const img = new Image();
    const src = URL.createObjectURL(await res.blob());
    await new Promise((ok, bad) => { img.onload = ok; img.onerror = () => bad(new Error("The snapshot is not a picture.")); img.src = src; });
    picture = { img, w: img.naturalWidth, h: img.naturalHeight };
    canvas.dataset.cameraWidth = String(picture.w);
    render();
  }, snapBtn));
  resetBtn.addEventListener("click", () => { corners = []; said.textContent = ""; err.clear(); render(); });
  saveBtn.addEventListener("click", async () => {
    const saved = await err.run(() => patch(`/api/tanks/${encodeURIComponent(name)}`, { corners: cornersString() }), saveBtn);
    if (saved) { said.textContent = `Corners saved to tank ${name}.`; tank = saved; }
  });
  bgBtn.addEventListener("click", async () => {
    const saved = await err.run(() => post(`/api/tanks/${encodeURIComponent(name)}/background`), bgBtn);
    if (saved) { said.textContent = `Background saved to tank ${name} (${saved.background}).`; showBackground(); }
  });
  load().catch((e) => err.show(e));
  return null;
}
