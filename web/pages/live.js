// Live page: the running trial as it happens, and Start / Stop / Abort / prompt acknowledgements.
import { mountCameraView, mountOverview } from "../tanks.js";
import { h, setChildren, clock, num, eventWords } from "../dom.js";
import { get, post, errorSlot, meta, shareTokenAt } from "../api.js";
import { TankView, legend as tankLegend } from "../tank.js";
import { ScoreChart } from "../charts.js";
import { renderPromptList, countdownText, muteButton } from "../prompts.js";

const CHART_INTERVAL_MS = 500;
const TEXT_INTERVAL_MS = 100;

/** Frame statistics read by the benchmark (window.tankside.frames). */
const frames = { count: 0, ms: new Float32Array(240), i: 0 };

export function mount(root, { live }) {
  window.tankside.frames = frames;
  const durations = new Map(); // experiment id -> trial duration (s)

  // --- layout ---------------------------------------------------------------------------------------------
  // The controls come first in the page's order (the first Tab lands on Start), drawn beside the tank.
  const title = h("h1", { class: "page-title", text: "Live" });
  const idle = h("section", { class: "idle card", "aria-label": "No trial running" });
  const lastBox = h("section", { class: "card last-trial", "aria-label": "The last trial", hidden: true });
  const phaseBadge = h("span", { class: "badge phase", "aria-label": "Robot phase" });
  const modeBadge = h("span", { class: "badge mode", "aria-label": "Mode" });
  const stageEl = h("span", { class: "stage" });
  const clockEl = h("span", { class: "clock", role: "timer", "aria-label": "Trial clock" });
  const sinceEl = h("span", { class: "since muted" });
  const trialLine = h("p", { class: "trial-line" });
  const values = h("dl", { class: "values" });
  // the track file's disk (health messages' "track": null while it takes every flush, docs/api.md)
  const diskWarning = h("p", { class: "warn disk-warning", role: "alert", hidden: true });
  const cVal = h("dd"), eVal = h("dd"), oVal = h("dd");
  values.append(h("dt", { text: "Carefulness" }), cVal, h("dt", { text: "Avoidance score" }), eVal, h("dt", { text: "Follow score" }), oVal);

  const startBtn = h("button", { type: "button", class: "primary", text: "Start" });
  const stopBtn = h("button", { type: "button", text: "Stop" });
  const abortBtn = h("button", { type: "button", class: "danger", text: "Abort" });
  const controlsErr = errorSlot(startBtn);
  const nextLine = h("p", { class: "next-line" });
  const confirmBox = h("div", { class: "confirm", role: "alertdialog", "aria-label": "Confirm", hidden: true });
  const promptsList = h("ul", { class: "prompts", "aria-label": "Prompts", "aria-live": "assertive" });
  const countdownEl = h("p", { class: "countdown" });
  const promptsBox = h("section", { class: "card prompts-box", "aria-label": "Prompts for the experimenter" },
    h("div", { class: "banner-head" }, h("h2", { text: "Prompts" }), muteButton()), promptsList, countdownEl);

  const canvas = h("canvas", { class: "tank", role: "img", "aria-label": "The tank seen from above: walls, start box, fish, replica and target" });
  const legend = tankLegend([["fish", "fish"], ["robot", "replica"], ["target", "robot target"], ["corner", "corner target (lead)"], ["box", "start box"], ["door", "door"]]);
  const chartBox = h("div", { class: "chart" });
  const chartTitle = h("h2", { text: "Scores over the trial" });
  const eventsTitle = h("h2", { text: "Events" });
  const eventsList = h("ol", { class: "events", "aria-label": "Events of the running trial" });
  const viewerBox = h("details", { class: "viewer" }, h("summary", { text: "3D view" }));
  const noteInput = h("input", { id: "live-note", type: "text", maxlength: 2000, autocomplete: "off" });
  const noteBtn = h("button", { type: "submit", text: "Add note" });
  const noteErr = errorSlot(noteInput);
  const noteForm = h("form", { class: "inline", novalidate: true, "aria-label": "Add a note to the running trial" },
    h("div", { class: "field" }, h("label", { for: "live-note", text: "Note" }), noteInput), noteBtn, noteErr.el);
  noteForm.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const target = live.trial || live.lastTrial;
    if (!target) { noteErr.show("No trial yet: notes are added to the running (or the last) trial."); return; }
    if (!noteInput.value.trim()) { noteErr.show("Note: write something first."); noteInput.focus(); return; }
    await noteErr.run(() => post(`/api/trials/${target.id}/events`, { type: "note", text: noteInput.value.trim() }), noteBtn);
    if (!noteErr.failed) noteInput.value = ""; // the note comes back as an event message, to every page
  });

  const tanksSlot = h("div", { class: "tanks-slot" });
  const status = h("section", { class: "card trial-status", "aria-label": "Running trial" },
    trialLine, h("p", { class: "badges" }, phaseBadge, " ", modeBadge, " ", stageEl),
    h("p", { class: "clock-line" }, clockEl, " ", sinceEl), values, diskWarning,
    h("div", { class: "controls" }, startBtn, stopBtn, abortBtn), nextLine, controlsErr.el, confirmBox);

  setChildren(root,
    title,
    h("div", { class: "live-grid" },
      h("div", { class: "side-col" }, status, promptsBox, lastBox, idle,
        h("section", { class: "card" }, eventsTitle, eventsList, noteForm), tanksSlot),
      h("div", { class: "tank-col" }, canvas, legend, viewerBox)),
    h("section", { class: "card" }, chartTitle, chartBox));

  const tank = new TankView(canvas);
  // all tanks at a glance, and the camera with the tracking drawn over it (web/tanks.js)
  // (after the controls, the prompts and the events: those stay beside the tank at 900 x 650)
  const unmountTanks = [mountOverview(tanksSlot, live),
    mountCameraView(root.querySelector(".tank-col"), live)];
  const chart = new ScoreChart(chartBox, { threshold: live.geometry?.follow_threshold ?? 0.4 });

  // --- controls -----------------------------------------------------------------------------------------
  let nextQueued = null;
  async function loadNext() {
    try {
      // this tank's queue: the trials queued to it, and those queued to any tank
      const queued = await get(`/api/trials?status=queued&tank=${encodeURIComponent(live.tank)}`);
      nextQueued = Array.isArray(queued) && queued.length ? queued[0] : null;
      if (!live.trial && !live.lastTrial) {
        // the service restarted (after a crash, say): the last trial is the one that ended last
        const ended = (await get("/api/trials")).filter((t) => t.ended_at).sort((a, b) => (a.ended_at < b.ended_at ? 1 : -1));
        if (ended.length && !live.trial && !live.lastTrial) live.lastTrial = ended[0];
      }
    } catch { nextQueued = null; }
    renderStatic();
  }

  startBtn.addEventListener("click", () => controlsErr.run(async () => {
    if (!nextQueued) await loadNext();
    if (!nextQueued) throw new Error("No trial is queued: queue one on the Queue page first.");
    await post(`/api/trials/${nextQueued.id}/start`, { tank: live.tank }); // on the tank this page shows
    await live.refresh();
  }));
  /** Ask first (Stop and Abort end the trial for good): the dialog's own buttons; Escape keeps it running. */
  function confirmEnd(kind) {
    if (!live.trial) { controlsErr.show("No trial is running."); return; }
    const id = live.trial.id;
    const abort = kind === "abort";
    const yes = h("button", { type: "button", class: abort ? "danger" : "primary", text: abort ? "Yes, abort the trial" : "Yes, stop the trial" });
    const no = h("button", { type: "button", text: "Keep running" });
    const err = errorSlot(yes);
    confirmBox.setAttribute("aria-label", abort ? "Confirm abort" : "Confirm stop");
    setChildren(confirmBox, h("p", { text: abort
      ? `Abort trial #${id}? The robot stops at once; the track is kept but the trial does not count.`
      : `Stop trial #${id} now? It ends for good; the data so far are kept and analysed (status stopped).` }), yes, " ", no, err.el);
    confirmBox.hidden = false;
    const back = abort ? abortBtn : stopBtn;
    no.addEventListener("click", () => { confirmBox.hidden = true; back.focus(); });
    confirmBox.onkeydown = (ev) => { if (ev.key === "Escape") no.click(); };
    yes.addEventListener("click", () => err.run(async () => {
      await post(`/api/trials/${id}/${abort ? "abort" : "stop"}`);
      confirmBox.hidden = true;
    }, yes));
    no.focus(); // the safe choice has the focus: Enter does not end the trial
  }
  stopBtn.addEventListener("click", () => confirmEnd("stop"));
  abortBtn.addEventListener("click", () => confirmEnd("abort"));

  let promptsDrawn = null; // rebuilt only when the prompts change (a button's error line stays, readers hear each once)
  function renderPrompts() {
    const key = `${live.trial?.id}:${live.prompts.map((p) => p.kind).join(",")}:${live.live?.tank}`;
    if (key !== promptsDrawn) renderPromptList(promptsList, live);
    promptsDrawn = key;
    countdownEl.textContent = countdownText(live);
  }

  /** "326.2 s" since the fish was placed, and the trial clock's time once it runs. */
  function timeText(t_s, startS) {
    if (t_s === null || t_s === undefined) return "after the trial";
    const trialT = startS !== null && startS !== undefined && t_s >= startS - 1e-6 ? ` · trial ${clock(t_s - startS)}` : "";
    return `${num(t_s, 1)} s${trialT}`;
  }

  function renderEvents() {
    const shown = live.trial || live.lastTrial;
    const evs = (shown && shown.events) || [];
    eventsTitle.textContent = !shown ? "Events" : live.trial ? `Events of trial #${shown.id}` : `Events of trial #${shown.id} (ended)`;
    eventsList.setAttribute("aria-label", live.trial ? "Events of the running trial" : "Events of the last trial");
    const startS = live.trial ? live.trialStartS : trialStartFromEvents(evs);
    const recent = evs.slice(-12).reverse();
    eventsList.replaceChildren(...(recent.length ? recent.map((e) => h("li", {}, h("span", { class: "t", text: timeText(e.t_s, startS) }), " ", h("span", { class: "type", text: eventWords(e, meta.prompts).type }), " ", h("span", { text: eventWords(e, meta.prompts).text }))) : [h("li", { class: "muted", text: "No events yet." })]));
  }

  /** The finished trial's key figures and a link, until the next trial starts. */
  function renderLast() {
    const t = !live.trial ? live.lastTrial : null;
    lastBox.hidden = !t || !meta.finished_statuses.includes(t.status);
    if (lastBox.hidden) return;
    const s = t.summary || {};
    const figures = t.summary ? h("dl", { class: "values" },
      h("dt", { text: "Total following" }), h("dd", { text: `${num(s.follow_total_s, 1)} s` }),
      h("dt", { text: "Follow episodes" }), h("dd", { text: String(s.follow_count ?? "–") }),
      h("dt", { text: "Approach phases" }), h("dd", { text: String(s.approach_count ?? "–") }),
      h("dt", { text: "Mean avoidance score" }), h("dd", { text: num(s.avoidance_mean, 3) }),
      h("dt", { text: "Left the start box at (s since placed)" }), h("dd", { text: s.left_start_box_s === null || s.left_start_box_s === undefined ? "–" : `${num(s.left_start_box_s, 1)} s` }))
      : h("p", { class: "muted", text: t.status === "aborted" ? "Aborted trials are not analysed." : "No summary (the track could not be analysed)." });
    const why = t.status === "interrupted"
      ? h("p", {}, "The trial was interrupted: ", h("span", { text: t.end_reason || "the service stopped while it was running" }), ". Its track up to then is kept and analysed.")
      : t.end_reason ? h("p", { class: "muted", text: t.end_reason }) : null;
    setChildren(lastBox,
      h("h2", {}, `Trial #${t.id} ended: `, h("span", { class: `status status-${t.status}`, text: t.status })),
      h("p", {}, "Fish ", h("strong", { class: "tag", text: String(t.fish_tag ?? t.fish_id) }), ", mode ", h("strong", { text: t.mode }), "."),
      why, figures,
      h("p", {}, h("a", { href: `#/trials/${t.id}`, text: `Open the page of trial #${t.id} (${t.fish_tag ?? t.fish_id})` })));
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
    const load = () => { if (!note.querySelector("iframe")) { shareTokenWithViewer(src); note.appendChild(h("iframe", { src, title: "3D view of the tank (viser)" })); } };
    const link = h("a", { href: src, target: "_blank", rel: "noopener", text: "Open the 3D view in its own tab" });
    link.addEventListener("click", () => shareTokenWithViewer(src));
    setChildren(note, h("p", {}, link));
    if (viewerBox.open) load();
  }
  // The 3-D view costs CPU (WebGL): it is loaded only while "3D view" is open, and unloaded when closed.
  viewerBox.addEventListener("toggle", () => {
    const body = viewerBox.querySelector(".viewer-body");
    const src = body && body.dataset.url;
    if (viewerBox.open && src) {
      if (!body.querySelector("iframe")) { shareTokenWithViewer(src); body.appendChild(h("iframe", { src, title: "3D view of the tank (viser)" })); }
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
          h("strong", { text: String(nextQueued.fish_tag ?? nextQueued.fish_id ?? "–") }), ", mode ", h("strong", { text: nextQueued.mode }),
          nextQueued.queued_tank ? ` (queued to tank ${nextQueued.queued_tank})` : ` (queued to any tank: it runs on tank ${live.tank})`,
          ". Put the fish in the start box and press Start."));
      } else {
        kids.push(h("p", {}, `The queue of tank ${live.tank} is empty. `, h("a", { href: "#/queue", text: "Queue a trial" }), " (fish are registered on the ", h("a", { href: "#/fish", text: "Fish page" }), ")."));
      }
      setChildren(idle, ...kids);
      setChildren(trialLine, "Idle");
      const lt = live.lastTrial;
      chartTitle.textContent = lt && meta.finished_statuses.includes(lt.status) ? `Scores of trial #${lt.id} (ended, ${lt.status})` : "Scores over the trial";
      setChildren(nextLine, nextQueued ? `Start runs trial #${nextQueued.id} (fish ${nextQueued.fish_tag ?? nextQueued.fish_id}, ${nextQueued.mode}).` : "");
    } else {
      setChildren(trialLine, h("strong", { text: `Trial #${trial.id}` }), " · fish ", h("strong", { text: String(trial.fish_tag ?? trial.fish_id ?? "–") }), " · ", h("a", { href: `#/trials/${trial.id}`, text: "its page" }));
      setChildren(nextLine);
      chartTitle.textContent = `Scores of trial #${trial.id} (running)`;
      if (!durations.has(trial.experiment_id)) {
        durations.set(trial.experiment_id, null);
        get(`/api/experiments/${trial.experiment_id}`).then((ex) => { durations.set(trial.experiment_id, ex.trial_duration_s); }).catch(() => {});
      }
    }
    tank.setGeometry(live.geometry);
    if (live.geometry && live.geometry.follow_threshold !== undefined) chart.threshold = live.geometry.follow_threshold;
    renderPrompts();
    renderEvents();
    renderLast();
    renderViewer();
    renderDisk();
    renderText(true);
    chartDirty = true;
    dirty = true;
  }

  /** The data disk under the track is full: the trial goes on, its track waits in memory (the health's "track"). */
  function renderDisk() {
    const d = live.trial && live.health ? live.health.track : null;
    diskWarning.hidden = !d;
    diskWarning.textContent = d
      ? `${d.text.charAt(0).toUpperCase()}${d.text.slice(1)}. The trial goes on; the track is written as soon as the disk has room` +
        ` (the trial ends if ${Math.round(d.limit_s / 60)} min of track are waiting).`
      : "";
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
    if (!trial) { clockEl.textContent = "Trial clock –"; sinceEl.textContent = ""; }
    else if (m && m.trial_time_s !== null && m.trial_time_s !== undefined) {
      clockEl.textContent = `Trial time ${clock(m.trial_time_s)}${dur ? ` / ${clock(dur)}` : ""}`;
      sinceEl.textContent = `· since the fish was placed ${num(m.t_s, 1)} s`;
    } else {
      clockEl.textContent = "Trial clock not started";
      sinceEl.textContent = `· since the fish was placed ${num(m?.t_s, 1)} s`;
    }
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
      const start = live.trial ? live.trialStartS : null;
      if (live.trial) chart.marks = start === null ? [] : [[start, "trial start"]];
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
    live.on("prompts", () => renderPrompts()),
    live.on("trial", () => loadNext()),
    live.on("health", () => renderDisk()),
  ];
  const countdownTimer = setInterval(() => { if (live.trial) countdownEl.textContent = countdownText(live); }, 1000);
  const onResize = () => { dirty = true; };
  window.addEventListener("resize", onResize);
  loadNext();
  renderStatic();

  return () => {
    unmountTanks.forEach((off) => off());
    cancelAnimationFrame(raf);
    clearInterval(countdownTimer);
    offs.forEach((off) => off());
    window.removeEventListener("resize", onResize);
    chart.destroy();
  };
}

/** The track time at which the trial clock started: the event that enters the stage "trial" (or null). */
export function trialStartFromEvents(evs) {
  const e = (evs || []).find((x) => x.type === "stage" && x.stage === "trial");
  return e ? e.t_s : null;
}

/** The 3-D view's address: the service serves it at the path "viewer_url" ("/viewer/"), on whatever host
 * and port this page came from (viser itself listens on the service's 127.0.0.1 only). */
export function viewerSrc(url) {
  try {
    return new URL(url, location.href).toString();
  } catch {
    return url;
  }
}

/** An iframe cannot send the token as a header, nor can viser's own client on its WebSocket: the saved
 * token goes along as the cookie "tankside_token", which the browser sends only to the 3-D view's path
 * (and not from other sites); the service accepts it there only, for reads (server/access/gate.py). Clearing
 * or changing the saved token clears or updates the cookie at once (web/api.js, setToken). */
export function shareTokenWithViewer(src) {
  let path = "/viewer";
  try { path = new URL(src, location.href).pathname.replace(/\/+$/, "") || "/"; } catch { /* keep /viewer */ }
  shareTokenAt(path);
}
