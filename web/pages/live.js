// Live page: the running trial as it happens, and Start / Stop / Abort / prompt acknowledgements.
import { h, setChildren, clock, num } from "../dom.js";
import { get, post, errorSlot, meta } from "../api.js";
import { TankView } from "../tank.js";
import { ScoreChart } from "../charts.js";

const CHART_INTERVAL_MS = 500;
const TEXT_INTERVAL_MS = 100;

/** Frame statistics read by the benchmark (window.tankside.frames). */
const frames = { count: 0, ms: new Float32Array(240), i: 0 };

export function mount(root, { live }) {
  window.tankside.frames = frames;
  const durations = new Map(); // experiment id -> trial duration (s)

  // --- layout ---------------------------------------------------------------------------------------------
  const title = h("h1", { text: "Live" });
  const idle = h("section", { class: "idle card", "aria-label": "No trial running" });
  const phaseBadge = h("span", { class: "badge phase", "aria-label": "Robot phase" });
  const modeBadge = h("span", { class: "badge mode", "aria-label": "Mode" });
  const stageEl = h("span", { class: "stage" });
  const clockEl = h("span", { class: "clock", role: "timer", "aria-label": "Trial clock" });
  const trialLine = h("p", { class: "trial-line" });
  const values = h("dl", { class: "values" });
  const cVal = h("dd"), eVal = h("dd"), oVal = h("dd");
  values.append(h("dt", { text: "Carefulness" }), cVal, h("dt", { text: "Avoidance score" }), eVal, h("dt", { text: "Follow score" }), oVal);

  const startBtn = h("button", { type: "button", class: "primary", text: "Start" });
  const stopBtn = h("button", { type: "button", text: "Stop" });
  const abortBtn = h("button", { type: "button", class: "danger", text: "Abort" });
  const controlsErr = errorSlot(startBtn);
  const nextLine = h("p", { class: "next-line" });
  const confirmBox = h("div", { class: "confirm", role: "alertdialog", "aria-label": "Confirm abort", hidden: true });
  const promptsList = h("ul", { class: "prompts", "aria-label": "Prompts" });
  const promptsErr = errorSlot(null);
  const promptsBox = h("section", { class: "card prompts-box", "aria-label": "Prompts for the experimenter" },
    h("h2", { text: "Prompts" }), promptsList, promptsErr.el);

  const canvas = h("canvas", { class: "tank", role: "img", "aria-label": "The tank seen from above: walls, start box, fish, replica and target" });
  const legend = h("p", { class: "legend" },
    h("span", { class: "key fish" }), "fish  ", h("span", { class: "key robot" }), "replica  ",
    h("span", { class: "key target" }), "robot target  ", h("span", { class: "key corner" }), "corner targets (lead)");
  const chartBox = h("div", { class: "chart" });
  const eventsList = h("ol", { class: "events", "aria-label": "Events of the running trial" });
  const viewerBox = h("details", { class: "viewer" }, h("summary", { text: "3D view" }));
  const noteInput = h("input", { id: "live-note", type: "text", maxlength: 2000, autocomplete: "off" });
  const noteBtn = h("button", { type: "submit", text: "Add note" });
  const noteErr = errorSlot(noteInput);
  const noteForm = h("form", { class: "inline", novalidate: true, "aria-label": "Add a note to the running trial" },
    h("div", { class: "field" }, h("label", { for: "live-note", text: "Note" }), noteInput), noteBtn, noteErr.el);
  noteForm.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!live.trial) { noteErr.show("No trial is running: notes are added to the running trial."); return; }
    if (!noteInput.value.trim()) { noteErr.show("Note: write something first."); noteInput.focus(); return; }
    await noteErr.run(() => post(`/api/trials/${live.trial.id}/events`, { type: "note", text: noteInput.value.trim() }), noteBtn);
    if (!noteErr.failed) noteInput.value = "";
  });

  const status = h("section", { class: "card trial-status", "aria-label": "Running trial" },
    trialLine, h("p", { class: "badges" }, phaseBadge, " ", modeBadge, " ", stageEl), h("p", {}, clockEl), values,
    h("div", { class: "controls" }, startBtn, stopBtn, abortBtn), nextLine, controlsErr.el, confirmBox);

  setChildren(root,
    title,
    idle,
    h("div", { class: "live-grid" },
      h("div", { class: "tank-col" }, canvas, legend, viewerBox),
      h("div", { class: "side-col" }, status, promptsBox,
        h("section", { class: "card" }, h("h2", { text: "Events" }), eventsList, noteForm))),
    h("section", { class: "card" }, h("h2", { text: "Scores over the trial" }), chartBox));

  const tank = new TankView(canvas);
  const chart = new ScoreChart(chartBox, { threshold: live.geometry?.follow_threshold ?? 0.4 });

  // --- controls -----------------------------------------------------------------------------------------
  let nextQueued = null;
  async function loadNext() {
    try {
      const queued = await get("/api/trials?status=queued");
      nextQueued = Array.isArray(queued) && queued.length ? queued[0] : null;
    } catch { nextQueued = null; }
    renderStatic();
  }

  startBtn.addEventListener("click", () => controlsErr.run(async () => {
    if (!nextQueued) await loadNext();
    if (!nextQueued) throw new Error("No trial is queued: queue one on the Queue page first.");
    await post(`/api/trials/${nextQueued.id}/start`);
    await live.refresh();
  }));
  stopBtn.addEventListener("click", () => controlsErr.run(async () => {
    if (!live.trial) throw new Error("No trial is running.");
    await post(`/api/trials/${live.trial.id}/stop`);
  }, stopBtn));
  abortBtn.addEventListener("click", () => {
    if (!live.trial) { controlsErr.show("No trial is running."); return; }
    const yes = h("button", { type: "button", class: "danger", text: "Yes, abort the trial" });
    const no = h("button", { type: "button", text: "Keep running" });
    const err = errorSlot(yes);
    setChildren(confirmBox, h("p", { text: `Abort trial #${live.trial.id}? The robot stops at once; the track is kept but the trial does not count.` }), yes, " ", no, err.el);
    confirmBox.hidden = false;
    no.addEventListener("click", () => { confirmBox.hidden = true; abortBtn.focus(); });
    confirmBox.onkeydown = (ev) => { if (ev.key === "Escape") no.click(); };
    yes.addEventListener("click", () => err.run(async () => {
      await post(`/api/trials/${live.trial.id}/abort`);
      confirmBox.hidden = true;
    }, yes));
    no.focus();
  });

  function renderPrompts() {
    const trial = live.trial;
    promptsList.replaceChildren();
    if (!trial || !live.prompts.length) {
      promptsList.appendChild(h("li", { class: "muted", text: "No prompt waiting." }));
      return;
    }
    const simulated = live.live && live.live.tank === "sim"; // the simulated experimenter answers by itself
    for (const p of live.prompts) {
      if (simulated) {
        promptsList.appendChild(h("li", { class: "prompt" }, h("span", { class: "prompt-text", text: p.text }), " ",
          h("span", { class: "muted", text: "(simulated tank: the simulated experimenter does this)" })));
        continue;
      }
      const btn = h("button", { type: "button", class: "primary", text: meta.prompts.find((q) => q.kind === p.kind).done });
      const err = errorSlot(btn);
      btn.addEventListener("click", () => err.run(async () => {
        await post(`/api/trials/${trial.id}/events`, { type: p.kind });
        live.dropPrompt(p.kind);
      }));
      promptsList.appendChild(h("li", { class: "prompt" }, h("span", { class: "prompt-text", text: p.text }), " ", btn, err.el));
    }
  }

  function renderEvents() {
    const evs = (live.trial && live.trial.events) || [];
    const recent = evs.slice(-12).reverse();
    eventsList.replaceChildren(...(recent.length ? recent.map((e) => h("li", {}, h("span", { class: "t", text: `${num(e.t_s, 1)} s` }), " ", h("span", { class: "type", text: e.type }), " ", h("span", { text: e.text }))) : [h("li", { class: "muted", text: "No events yet." })]));
  }

  function renderViewer() {
    const url = live.viewerUrl;
    let note = viewerBox.querySelector(".viewer-body");
    if (!note) { note = h("div", { class: "viewer-body" }); viewerBox.appendChild(note); }
    if (!url) {
      if (note.dataset.url !== "") { note.dataset.url = ""; setChildren(note, h("p", { class: "muted", text: "The 3D view is off (the service was started without it)." })); }
      return;
    }
    const src = viewerSrc(url);
    if (note.dataset.url === src) return;
    note.dataset.url = src;
    const load = () => { if (!note.querySelector("iframe")) note.appendChild(h("iframe", { src, title: "3D view of the tank (viser)" })); };
    setChildren(note, h("p", {}, h("a", { href: src, target: "_blank", rel: "noopener", text: "Open the 3D view in its own tab" })));
    if (viewerBox.open) load();
  }
  // The 3-D view costs CPU (WebGL): it is loaded only while "3D view" is open, and unloaded when closed.
  viewerBox.addEventListener("toggle", () => {
    const body = viewerBox.querySelector(".viewer-body");
    const src = body && body.dataset.url;
    if (viewerBox.open && src) {
      if (!body.querySelector("iframe")) body.appendChild(h("iframe", { src, title: "3D view of the tank (viser)" }));
    } else if (body) {
      body.querySelector("iframe")?.remove();
    }
  });

  /** Everything that changes only with the state (not per telemetry message). */
  function renderStatic() {
    const trial = live.trial;
    const running = !!trial;
    idle.hidden = running;
    status.classList.toggle("is-idle", !running);
    stopBtn.disabled = !running;
    abortBtn.disabled = !running;
    startBtn.disabled = running;
    if (!running) {
      confirmBox.hidden = true;
      const kids = [h("h2", { text: "No trial is running" })];
      if (nextQueued) {
        kids.push(h("p", {}, "Next in the queue: ", h("strong", { text: `trial #${nextQueued.id}` }), ", fish ",
          h("strong", { text: String(nextQueued.fish_tag ?? nextQueued.fish_id ?? "–") }), ", mode ", h("strong", { text: nextQueued.mode }), ". Put the fish in the start box and press Start."));
      } else {
        kids.push(h("p", {}, "The queue is empty. ", h("a", { href: "#/queue", text: "Queue a trial" }), " (register fish on the ", h("a", { href: "#/fish", text: "Fish page" }), " first)."));
      }
      setChildren(idle, ...kids);
      setChildren(trialLine, "Idle");
      setChildren(nextLine, nextQueued ? `Start runs trial #${nextQueued.id} (fish ${nextQueued.fish_tag ?? nextQueued.fish_id}, ${nextQueued.mode}).` : "");
    } else {
      setChildren(trialLine, h("strong", { text: `Trial #${trial.id}` }), " · fish ", h("strong", { text: String(trial.fish_tag ?? trial.fish_id ?? "–") }), " · ", h("a", { href: `#/trials/${trial.id}`, text: "details" }));
      setChildren(nextLine);
      if (!durations.has(trial.experiment_id)) {
        durations.set(trial.experiment_id, null);
        get(`/api/experiments/${trial.experiment_id}`).then((ex) => { durations.set(trial.experiment_id, ex.trial_duration_s); }).catch(() => {});
      }
    }
    tank.setGeometry(live.geometry);
    if (live.geometry && live.geometry.follow_threshold !== undefined) chart.threshold = live.geometry.follow_threshold;
    renderPrompts();
    renderEvents();
    renderViewer();
    renderText(true);
    chartDirty = true;
    dirty = true;
  }

  let lastText = 0;
  function renderText(force = false) {
    const now = performance.now();
    if (!force && now - lastText < TEXT_INTERVAL_MS) return;
    lastText = now;
    const m = live.last;
    const trial = live.trial;
    const phase = trial && m ? m.phase : null;
    phaseBadge.textContent = phase || "idle";
    phaseBadge.dataset.phase = phase || "idle";
    modeBadge.textContent = (trial && (m?.mode || trial.mode)) || "–";
    stageEl.textContent = trial ? `stage: ${live.stage || m?.stage || "–"}` : "";
    const dur = trial ? durations.get(trial.experiment_id) : null;
    if (!trial) clockEl.textContent = "Trial clock –";
    else if (m && m.trial_time_s !== null && m.trial_time_s !== undefined) clockEl.textContent = `Trial clock ${clock(m.trial_time_s)}${dur ? ` / ${clock(dur)}` : ""}`;
    else clockEl.textContent = `Trial clock not started (fish placed ${clock(m?.t_s)} ago)`;
    cVal.textContent = trial ? num(m?.carefulness, 3) : "–";
    eVal.textContent = trial ? num(m?.avoidance_score, 3) : "–";
    oVal.textContent = trial ? num(m?.follow_score, 3) : "–";
  }

  // --- drawing loop: at most once per animation frame, only when something changed ---------------------
  let dirty = true, chartDirty = true, lastChart = 0, raf = 0;
  function frame() {
    raf = requestAnimationFrame(frame);
    const now = performance.now();
    if (chartDirty && now - lastChart >= CHART_INTERVAL_MS) {
      lastChart = now;
      chartDirty = false;
      chart.update(live.series.view(Math.max(300, Math.min(2000, chartBox.clientWidth || 1000))));
    }
    if (!dirty) return;
    dirty = false;
    const t0 = performance.now();
    tank.drawLive(live.trial ? live.last : null, live.fishTrails, live.robotTrail);
    renderText();
    const dt = performance.now() - t0;
    frames.ms[frames.i] = dt;
    frames.i = (frames.i + 1) % frames.ms.length;
    frames.count++;
  }
  raf = requestAnimationFrame(frame);

  const offs = [
    live.on("telemetry", () => { dirty = true; chartDirty = true; }),
    live.on("state", () => { loadNext(); renderStatic(); }),
    live.on("event", () => renderEvents()),
    live.on("trial", () => loadNext()),
  ];
  const onResize = () => { dirty = true; };
  window.addEventListener("resize", onResize);
  loadNext();
  renderStatic();

  return () => {
    cancelAnimationFrame(raf);
    offs.forEach((off) => off());
    window.removeEventListener("resize", onResize);
    chart.destroy();
  };
}

/** The viewer's address as seen from this browser (the service may report 0.0.0.0 or 127.0.0.1). */
export function viewerSrc(url) {
  try {
    const u = new URL(url, location.href);
    if (u.hostname === "0.0.0.0" || u.hostname === "::" || ((u.hostname === "127.0.0.1" || u.hostname === "localhost") && location.hostname !== "127.0.0.1" && location.hostname !== "localhost")) {
      u.hostname = location.hostname;
    }
    return u.toString();
  } catch {
    return url;
  }
}
