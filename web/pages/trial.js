// Trial page: the per-trial summary, the recorded traces and paths, the events, the track file.
import { h, setChildren, when, num, clock, field, eventWords } from "../dom.js";
import { get, post, patch, errorSlot, meta, measureLabel } from "../api.js";
import { TankView, legend as tankLegend } from "../tank.js";
import { Replay } from "../replay.js";
import { TrialVideo } from "../video.js";
import { RetrackPanel } from "../retrack.js";
import { trialStartFromEvents } from "./live.js";
import { ScoreChart, leadIntervals } from "../charts.js";
import { askBodySize, measurable } from "../bodysize.js";

export function mount(root, { params, live }) {
  const id = Number(params[0]);
  const err = errorSlot(null);
  const title = h("h1", { text: `Trial #${id}` });
  const head = h("div");
  const summary = h("section", { class: "card summary-card", "aria-label": "Summary" });
  const chartBox = h("div", { class: "chart" });
  const canvas = h("canvas", { class: "tank paths", role: "img", "aria-label": "The tank during the trial: the fish and the replica at the replay's moment, with their paths" });
  const replayBox = h("section", { class: "card", "aria-label": "Replay" }, h("h2", { text: "Replay" }), h("p", { class: "muted", text: "Loading the recorded trace…" }));
  const videoBox = h("div", { class: "video-col" });
  const events = h("section", { class: "card", "aria-label": "Events" });
  const sessionBox = h("section", { class: "card", "aria-label": "Session" });
  const countsBox = h("section", { class: "card", "aria-label": "In the results" });
  const paramsBox = h("section", { class: "card", "aria-label": "Parameters" });
  const auditBox = h("section", { class: "card", "aria-label": "Audit log", hidden: true });
  root.classList.add("trial-page");
  setChildren(root, title, err.el, head,
    // the slider, the tank and the chart together on one screen; the summary and the rest below
    h("div", { class: "live-grid" },
      h("div", { class: "side-col" }, replayBox, h("section", { class: "card" }, h("h2", { text: "Recorded scores" }), chartBox)),
      h("div", { class: "tank-col" }, canvas,
        tankLegend([["fish", "fish"], ["robot", "replica"], ["corner", "corner target (lead)"], ["box", "start box"], ["door", "door"]]),
        h("p", { class: "legend muted", text: "Paths coloured by time: light early, dark late." }), videoBox)),
    summary, events, countsBox, sessionBox, paramsBox, auditBox);
  let chart = null;
  let replay = null;
  let retrack = null;
  const tank = new TankView(canvas);
  tank.setGeometry(live.geometry || meta.geometry);
  let alive = true;
  let trial = null;
  let loadedTrace = null; // the status and track availability the replay was made for

  async function loadOnce() {
    try { trial = await get(`/api/trials/${id}`); } catch (e) {
      err.show(e);
      if (!trial && alive) { // nothing to show (e.g. #/trials/999): say so instead of "Loading…"
        title.textContent = e && e.status === 404 ? `Trial #${id} not found` : `Trial #${id}`;
        setChildren(replayBox, h("h2", { text: "Replay" }), h("p", { class: "muted", text: e && e.status === 404 ? "There is no such trial: see the Queue page for the trials." : "The trial could not be loaded." }));
      }
      return;
    }
    if (!alive) return;
    err.clear();
    const tag = String(trial.fish_tag ?? trial.fish_id ?? "–");
    const expName = trial.experiment_name || `experiment ${trial.experiment_id}`;
    title.textContent = `Trial #${id} · ${tag} · ${trial.mode}`;
    document.title = `Trial #${id} (${tag}) · Tankside`;
    setChildren(head, h("section", { class: "card trial-head" },
      h("p", {}, "Fish ", h("a", { href: "#/fish", class: "tag" }, h("strong", { text: tag })), " · mode ", h("strong", { text: trial.mode }),
        " · status ", h("span", { class: `status status-${trial.status}`, text: trial.status }), " · experiment ",
        h("a", { href: `#/experiments/${trial.experiment_id}/results`, text: expName })),
      trial.end_reason ? h("p", { class: "muted", text: `How it ended: ${trial.end_reason}` }) : null,
      h("p", { class: "muted", text: `Queued ${when(trial.created_at)} · started ${when(trial.started_at)} · ended ${when(trial.ended_at)}` }),
      h("p", { class: "controls" },
        trial.track_available ? h("a", { href: `/api/trials/${id}/track`, download: `trial-${id}.hdf5`, class: "button", text: "Download the track file" })
          : h("span", { class: "muted", text: !trial.started_at ? "No track file: the trial never started." : trial.status === "running" ? "The track file can be downloaded when the trial has ended." : "No track file." }),
        measurable(trial) ? h("button", { type: "button", text: "Enter body size", onclick: () => askBodySize(trial) }) : null)));
    renderSummary(trial.summary, trial.status);
    renderEvents(trial.events || []);
    renderSession();
    renderCounts();
    renderParams();
    loadAudit();
    // the trace (and the replay's place) is loaded again only when the track changed: its status or availability
    const traceKey = `${trial.status}|${trial.track_available}`;
    if (traceKey === loadedTrace && replay) return;
    loadedTrace = traceKey;
    if (trial.track_available || trial.status === "running") loadTrace(); else setChildren(replayBox, h("h2", { text: "Replay" }), h("p", { class: "muted", text: trial.started_at ? "Nothing to replay: the trial has no track." : "Nothing to replay: the trial never started." }));
  }

  function renderSummary(s, status) {
    if (!s) { setChildren(summary, h("h2", { text: "Summary" }), h("p", { class: "muted", text: status === "aborted" ? "Aborted trials are not analysed." : "No summary yet: it is computed when the trial ends." })); return; }
    const rows = [h("tr", {}, h("th", { scope: "row", text: "Status" }), h("td", {}, h("span", { class: `status status-${status}`, text: status })))];
    const notes = Array.isArray(s.notes) ? s.notes : [];
    for (const [k, v] of Object.entries(s)) {
      // the trial's status is the service's (the track of an interrupted trial has no end of its own)
      if (k === "notes" || k === "status" || (v !== null && typeof v === "object" && !Array.isArray(v))) continue;
      const label = measureLabel(k);
      if (k === "fish") { rows.push(h("tr", {}, h("th", { scope: "row", text: "Fish" }), h("td", { class: "tag", text: String(trial.fish_tag ?? v) }))); continue; }
      const text = typeof v === "number" ? (Number.isInteger(v) ? String(v) : num(v, 3)) : Array.isArray(v) ? v.map((x) => (Array.isArray(x) ? `${num(x[0], 1)}–${num(x[1], 1)}` : String(x))).join(", ") || "none" : String(v ?? "–");
      rows.push(h("tr", {}, h("th", { scope: "row", text: label }), h("td", { text })));
    }
    setChildren(summary, h("h2", { text: "Summary" }), h("table", { class: "summary" }, h("tbody", {}, ...rows)),
      notes.length ? h("ul", { class: "notes" }, ...notes.map((n) => h("li", { text: String(n) }))) : null);
  }

  function renderEvents(evs) {
    const start = trialStartFromEvents(evs);
    const typed = typingIn(document.getElementById(`note-${id}`)); // a note being typed: kept through the re-render
    const noteIn = h("input", { id: `note-${id}`, type: "text", maxlength: 2000, autocomplete: "off" });
    const noteBtn = h("button", { type: "submit", text: "Add note" });
    const noteErr = errorSlot(noteIn);
    const form = h("form", { class: "inline", novalidate: true, "aria-label": `Add a note to trial #${id}` },
      h("div", { class: "field" }, h("label", { for: noteIn.id, text: "Note" }), noteIn), noteBtn, noteErr.el);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      if (!noteIn.value.trim()) { noteErr.show("Note: write something first."); noteIn.focus(); return; }
      const sent = noteIn.value.trim();
      const res = await noteErr.run(() => post(`/api/trials/${id}/events`, { type: "note", text: sent }), noteBtn);
      if (!noteErr.failed && res) {
        const now = document.getElementById(`note-${id}`); // (a refresh meanwhile may have replaced noteIn)
        if (now && now.value.trim() === sent) now.value = ""; // sent: not carried into the new field
        trial = res; renderEvents(res.events); document.getElementById(`note-${id}`)?.focus();
      }
    });
    const jumpBtn = (e) => (replay && e.t_s !== null && e.t_s !== undefined
      ? h("button", { type: "button", class: "small", text: "Replay here", "aria-label": `Replay from ${num(e.t_s, 1)} s`, onclick: () => { replay.jumpTo(e.t_s); replayBox.scrollIntoView({ block: "nearest" }); } }) : null);
    setChildren(events, h("h2", { text: `Events (${evs.length})` }),
      evs.length ? h("div", { class: "scroll" }, h("table", {}, h("thead", {}, h("tr", {}, ...["since placed (s)", "trial time", "type", "text", ""].map((c) => h("th", { scope: "col", text: c })))),
        h("tbody", {}, ...evs.map((e) => h("tr", {}, h("td", { text: e.t_s === null || e.t_s === undefined ? "after" : num(e.t_s, 2) }),
          h("td", { text: start !== null && e.t_s !== null && e.t_s >= start - 1e-6 ? clock(e.t_s - start) : "–" }),
          h("td", { text: eventWords(e, meta.prompts).type }), h("td", { text: eventWords(e, meta.prompts).text }), h("td", {}, jumpBtn(e)))))))
        : h("p", { class: "muted", text: "No events." }), form);
    carryTyping(typed, noteIn);
  }

  // Whether the results analyse this trial, and the experimenter's exclusion (PATCH excluded, with a reason).
  function renderCounts() {
    const finished = meta.finished_statuses.includes(trial.status) && trial.status !== "aborted";
    if (!finished) { countsBox.hidden = true; return; }
    countsBox.hidden = false;
    const typed = typingIn(countsBox.querySelector("input[name=excluded_reason]")); // a reason being typed: kept
    const reason = field("Reason to exclude", { name: "excluded_reason", value: "", hint: "e.g. the fish jumped out; the water was too warm" });
    const btn = h("button", { type: "submit", text: trial.excluded ? "Include it again" : "Exclude from the results" });
    const e = errorSlot(btn);
    const form = h("form", { class: "inline", novalidate: true, "aria-label": `Exclusion of trial #${id}` }, trial.excluded ? null : reason.wrap, btn, e.el);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = trial.excluded ? { excluded: false } : { excluded: true, excluded_reason: reason.input.value.trim() };
      if (!trial.excluded && !body.excluded_reason) { e.show("Reason to exclude: say why the trial is left out."); reason.input.focus(); return; }
      const res = await e.run(() => patch(`/api/trials/${id}`, body), btn);
      if (!e.failed && res) { trial = res; renderCounts(); loadAudit(); }
    });
    setChildren(countsBox, h("h2", { text: "In the results" }),
      trial.excluded
        ? h("p", {}, h("strong", { text: "Excluded by the experimenter: " }), String(trial.excluded_reason || ""), ". It is left out of the results, figures, CSV and report.")
        : h("p", { class: "muted", text: "The results analyse this trial unless its trial clock never started or its status is not analysed (the results page lists what is left out and why)." }),
      form);
    if (!trial.excluded) carryTyping(typed, reason.input);
  }

  // the session form as shown: {key (its field names), fields: Map name -> {input, shown (the value shown)}}
  let sessionForm = null;
  let sessionGen = 0;
  async function renderSession() {
    const gen = ++sessionGen;
    let types = [];
    try { types = (await get(`/api/experiments/${trial.experiment_id}`)).session_field_types || []; } catch { /* shown without the list */ }
    if (!alive || gen !== sessionGen) return; // a newer render is on its way
    const values = trial.session || {};
    const byName = new Map(types.map((f) => [f.name, f]));
    const names = [...new Set([...types.map((f) => f.name), ...Object.keys(values)])];
    const text = (n) => (values[n] === undefined || values[n] === null ? "" : String(values[n]));
    if (sessionForm && sessionForm.key === names.join("\n")) {
      // the same fields: the values recorded meanwhile (another tab's) are shown, except in a field being
      // typed in (it has the focus, or its value was changed since shown): the keystrokes are never lost
      let changed = false;
      for (const [n, f] of sessionForm.fields) {
        const typing = f.input === document.activeElement || f.input.value !== f.shown;
        if (typing || f.shown === text(n)) continue;
        f.input.value = f.shown = text(n);
        changed = true;
      }
      if (changed) sessionBox.querySelector("form .ok")?.remove(); // "Saved." no longer says what is shown
      return;
    }
    const before = sessionForm ? sessionForm.fields : new Map();
    const inputs = names.map((n) => {
      const f = byName.get(n);
      const number = f && f.kind === "number";
      const label = f && f.unit ? `${n} (${f.unit})` : n;
      const fl = field(label, { name: n, value: text(n), hint: number ? "a number; a decimal comma is fine (26,5)" : null });
      if (number) fl.input.setAttribute("inputmode", "decimal");
      const old = before.get(n);
      if (old && old.input.value !== old.shown) fl.input.value = old.input.value; // being typed: kept
      return fl;
    });
    const focused = [...before].find(([, f]) => f.input === document.activeElement)?.[0];
    sessionForm = { key: names.join("\n"), fields: new Map(names.map((n, k) => [n, { input: inputs[k].input, shown: text(n) }])) };
    const save = h("button", { type: "submit", class: "primary", text: "Save session fields" });
    const e = errorSlot(save);
    const form = h("form", { class: "grid-form", novalidate: true, "aria-label": `Session fields of trial #${id}` }, ...inputs.map((i) => i.wrap), h("div", { class: "field" }, save), e.el);
    const shownForm = sessionForm;
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = { session: Object.fromEntries(names.map((n, k) => [n, inputs[k].input.value.trim() || null])) };
      const res = await e.run(() => patch(`/api/trials/${id}`, body), save);
      if (!e.failed && res) {
        trial = res;
        // saved: shown as stored ("26,5" is 26.5), no longer being typed (a field typed in meanwhile stays)
        const stored = res.session || {};
        for (const [n, f] of shownForm.fields) {
          if (f.input.value.trim() !== (body.session[n] ?? "")) continue;
          f.input.value = f.shown = stored[n] === undefined || stored[n] === null ? "" : String(stored[n]);
        }
        form.querySelector(".ok")?.remove();
        form.appendChild(h("p", { class: "ok", text: "Saved." }));
      }
    });
    setChildren(sessionBox, h("h2", { text: "Session" }),
      h("p", { class: "muted", text: "Recorded with the trial, also after it (the list is the experiment's: Experiments page)." }), form);
    if (focused !== undefined) sessionForm.fields.get(focused)?.input.focus();
  }

  function renderParams() {
    const p = trial.run_parameters;
    const rows = [["Seed", String(trial.seed)]];
    if (trial.fixed_value !== null && trial.fixed_value !== undefined) rows.push(["Fixed carefulness", num(trial.fixed_value, 3)]);
    if (Array.isArray(trial.reference_distribution)) rows.push(["Reference distribution", trial.reference_distribution.map((w) => num(w, 3)).join(", ")]);
    if (p) {
      rows.unshift(["Tank", `${p.tank ?? "–"}${p.tank_kind && p.tank_kind !== p.tank ? ` (${p.tank_kind})` : ""}`], ["Simulation speed", p.sim_speed === null || p.sim_speed === undefined ? "–" : `${p.sim_speed}×`], ["Software version", String(p.software_version ?? "–")]);
    }
    setChildren(paramsBox, h("h2", { text: "Parameters the trial ran with" }),
      h("table", { class: "summary" }, h("tbody", {}, ...rows.map(([k, v]) => h("tr", {}, h("th", { scope: "row", text: k }), h("td", { text: v }))))),
      p && p.config ? h("details", {}, h("summary", { text: "Configuration" }), h("pre", { class: "config", text: JSON.stringify(p.config, null, 2) }))
        : h("p", { class: "muted", text: "The configuration is stored for trials started from this version on." }));
  }

  async function loadAudit() {
    // the audit log of the trial (who started, stopped, acknowledged ...), where the service keeps one
    let rows = trial.audit;
    if (!Array.isArray(rows)) {
      try { rows = await get(`/api/trials/${id}/audit`); } catch { rows = null; }
    }
    if (!alive || !Array.isArray(rows)) return;
    auditBox.hidden = false;
    // in words: when, who, what (no API paths, one time format)
    const ACTIONS = { queue: "queued it", start: "started it", stop: "stopped it", abort: "aborted it", acknowledge: "answered a prompt",
      note: "added a note", session: "recorded session fields", exclude: "excluded it from the results", include: "included it again", edit: "changed it" };
    setChildren(auditBox, h("h2", { text: `Audit log (${rows.length})` }),
      rows.length ? h("div", { class: "scroll" }, h("table", {}, h("thead", {}, h("tr", {}, ...["When", "Who", "What"].map((k) => h("th", { scope: "col", text: k })))),
        h("tbody", {}, ...rows.map((r) => h("tr", {}, h("td", { text: when(r.at) }), h("td", { text: String(r.actor ?? "") }),
          h("td", { text: ACTIONS[r.action] || String(r.action ?? "") }))))))
        : h("p", { class: "muted", text: "Nothing recorded." }));
  }

  async function loadTrace() {
    let tr;
    try { tr = await get(`/api/trials/${id}/trace`); } catch (e) { chartBox.textContent = e.message; return; }
    if (!alive || !tr || !Array.isArray(tr.t_s)) return;
    if (!chart) chart = new ScoreChart(chartBox, { threshold: live.geometry?.follow_threshold ?? 0.4, height: 170 });
    const i = (tr.trial_time_s || []).findIndex((x) => x !== null && x !== undefined);
    const trialStart = i >= 0 ? tr.t_s[i] - tr.trial_time_s[i] : null;
    if (i >= 0) chart.marks = [[trialStart, "trial start"]];
    // the time axis on the trial proper (from 10 s before the trial clock's start), the acclimatisation on request
    chart.from = trialStart !== null ? Math.max(tr.t_s[0] ?? 0, trialStart - 10) : null;
    chart.update({ t: tr.t_s, c: tr.carefulness, e: tr.avoidance_score, o: tr.follow_score, lead: leadIntervals(tr.t_s, tr.phase || []) });
    if (trialStart !== null && !chartBox.querySelector(".chart-range")) {
      const box = h("input", { type: "checkbox", id: `chart-all-${id}` });
      box.addEventListener("change", () => chart.showFrom(box.checked ? null : Math.max(tr.t_s[0] ?? 0, trialStart - 10)));
      chartBox.appendChild(h("p", { class: "chart-range small" }, box, " ", h("label", { for: box.id, text: "Show the whole recording (with the acclimatisation)" })));
    }
    if (replay) replay.destroy();
    tr.fish_xy = firstPath(tr.fish_xy);
    replay = new Replay(tank, chart, tr, trial.events || []);
    if (trial.video_available) loadVideo(replay);
    setChildren(replayBox, h("h2", { text: "Replay" }), replay.el,
    );
    replay.setTime(tr.t_s[tr.t_s.length - 1] ?? 0);
    renderEvents(trial.events || []); // with "Replay here" buttons now
  }

  async function loadVideo(rp) {
    let index;
    try { index = await get(`/api/trials/${id}/video/index`); } catch (e) { setChildren(videoBox, h("p", { class: "muted", text: `No video: ${e.message}` })); return; }
    if (!alive || rp !== replay) return;
    const video = new TrialVideo(id, index);
    if (retrack) retrack.destroy();
    retrack = trial.status !== "running" ? new RetrackPanel(id, rp) : null; // the live track stays; a re-track is drawn beside it
    setChildren(videoBox, video.el, retrack ? retrack.el : null);
    window.tankside.video = video; // read by the tests
    rp.followers.push((t, drawn) => video.follow(t, drawn));
    video.follow(rp.t, rp.drawn);
  }

  const onResize = () => { if (replay) replay.setTime(replay.t); };
  window.addEventListener("resize", onResize);
  // fetched again when the service is back after a loss and on a change of this trial made anywhere (another
  // tab's note or exclusion, its end; whatever tank it is on), except this page's own edit coming back
  const fresh = live.keepFresh(loadOnce, {
    concerns: (c) => c.trial_id === id || (c.trial_ids || []).includes(id), // (a queue edit may change its mode)
    known: (c) => !!trial && (c.change === "note" ? (trial.events || []).some((e) => e.type === "note" && e.text === c.text)
      : c.change === "trial" && c.status === trial.status && c.excluded === !!trial.excluded),
  });
  return () => { alive = false; fresh.stop(); root.classList.remove("trial-page"); window.removeEventListener("resize", onResize); if (replay) replay.destroy(); if (retrack) retrack.destroy(); if (chart) chart.destroy(); };
}

/** What is being typed in ``input`` (before a re-render replaces it): its value, focus and caret; else null. */
function typingIn(input) {
  if (!input || (!input.value && input !== document.activeElement)) return null;
  return { value: input.value, focused: input === document.activeElement, start: input.selectionStart, end: input.selectionEnd };
}

/** ``typed`` (typingIn of the input replaced) goes on in ``input``: the keystrokes, the focus, the caret. */
function carryTyping(typed, input) {
  if (!typed) return;
  input.value = typed.value;
  if (typed.focused && input.isConnected) {
    input.focus();
    try { input.setSelectionRange(typed.start, typed.end); } catch { /* not a text field */ }
  }
}

/** [[x, y], ...] from [[x, y], ...], [[[x, y], ...] per fish] or {x: [...], y: [...]}. */
function firstPath(p) {
  if (!p) return [];
  if (Array.isArray(p.x) && Array.isArray(p.y)) return p.x.map((x, i) => [x, p.y[i]]);
  if (Array.isArray(p) && p.length && Array.isArray(p[0]) && Array.isArray(p[0][0])) return p[0];
  return Array.isArray(p) ? p : [];
}
