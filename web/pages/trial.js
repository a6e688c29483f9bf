// Trial page: the per-trial summary, the recorded traces and paths, the events, the track file.
import { h, setChildren, when, num, clock, field } from "../dom.js";
import { get, post, patch, errorSlot, meta } from "../api.js";
import { TankView, legend as tankLegend } from "../tank.js";
import { Replay } from "../replay.js";
import { TrialVideo } from "../video.js";
import { trialStartFromEvents } from "./live.js";
import { ScoreChart, leadIntervals } from "../charts.js";
import { askBodySize, measurable } from "../bodysize.js";

const SUMMARY_LABELS = {
  mode: "Mode",
  status: "Status",
  fish: "Fish (in the track)",
  frequency_hz: "Frame rate (Hz)",
  file_duration_s: "Recorded (s)",
  duration_s: "Trial duration (s)",
  left_start_box_s: "Time to leave the start box (s)",
  follow_episodes: "Follow episodes (start–end, s)",
  follow_count: "Follow episodes",
  follow_total_s: "Total following (s)",
  follow_mean_s: "Mean follow episode (s)",
  approach_count: "Approach phases",
  approaches_before_follow: "Approaches before following",
  follow_before_approaches_s: "… counted until this much following (s)",
  approach_duration_mean_s: "Mean approach duration (s)",
  follow_by_approach_s: "Following after each approach (s)",
  avoidance_mean: "Mean avoidance score",
  carefulness_mean: "Mean carefulness",
  robot_speed_approach_mean: "Mean robot speed in approach (cm/s)",
  fish_speed_approach_mean: "Mean fish speed in approach (cm/s)",
  fish_speed_mean: "Mean fish speed (cm/s)",
};

export function mount(root, { params, live }) {
  const id = Number(params[0]);
  const err = errorSlot(null);
  const title = h("h1", { text: `Trial #${id}` });
  const head = h("div");
  const summary = h("section", { class: "card", "aria-label": "Summary" });
  const chartBox = h("div", { class: "chart" });
  const canvas = h("canvas", { class: "tank paths", role: "img", "aria-label": "The tank during the trial: the fish and the replica at the replay's moment, with their paths" });
  const replayBox = h("section", { class: "card", "aria-label": "Replay" }, h("h2", { text: "Replay" }), h("p", { class: "muted", text: "Loading the recorded trace…" }));
  const videoBox = h("div", { class: "video-col" });
  const events = h("section", { class: "card", "aria-label": "Events" });
  const sessionBox = h("section", { class: "card", "aria-label": "Session" });
  const paramsBox = h("section", { class: "card", "aria-label": "Parameters" });
  const auditBox = h("section", { class: "card", "aria-label": "Audit log", hidden: true });
  setChildren(root, title, err.el, head,
    h("div", { class: "live-grid" },
      h("div", { class: "side-col" }, replayBox, summary),
      h("div", { class: "tank-col" }, canvas,
        tankLegend([["fish", "fish"], ["robot", "replica"], ["corner", "corner target (lead)"], ["box", "start box"], ["door", "door"]]),
        h("p", { class: "legend muted", text: "Paths coloured by time: light early, dark late." }), videoBox)),
    h("section", { class: "card" }, h("h2", { text: "Recorded scores" }), chartBox), events, sessionBox, paramsBox, auditBox);
  let chart = null;
  let replay = null;
  const tank = new TankView(canvas);
  tank.setGeometry(live.geometry || meta.geometry);
  let alive = true;
  let trial = null;

  async function load() {
    try { trial = await get(`/api/trials/${id}`); } catch (e) { err.show(e); return; }
    if (!alive) return;
    err.clear();
    const tag = String(trial.fish_tag ?? trial.fish_id ?? "–");
    const expName = trial.experiment_name || `experiment ${trial.experiment_id}`;
    title.textContent = `Trial #${id} · ${tag} · ${trial.mode}`;
    document.title = `Trial #${id} (${tag}) · Tankside`;
    setChildren(head, h("section", { class: "card" },
      h("p", {}, "Fish ", h("a", { href: "#/fish", class: "tag" }, h("strong", { text: tag })), " · mode ", h("strong", { text: trial.mode }),
        " · status ", h("span", { class: `status status-${trial.status}`, text: trial.status }), " · experiment ",
        h("a", { href: `#/experiments/${trial.experiment_id}/results`, text: expName })),
      trial.end_reason ? h("p", { class: "muted", text: `How it ended: ${trial.end_reason}` }) : null,
      h("p", { class: "muted", text: `Queued ${when(trial.created_at)} · started ${when(trial.started_at)} · ended ${when(trial.ended_at)}` }),
      h("p", { class: "controls" },
        trial.track_available ? h("a", { href: `/api/trials/${id}/track`, download: `trial-${id}.hdf5`, class: "button", text: "Download the track file" }) : h("span", { class: "muted", text: "No track file (yet)." }),
        measurable(trial) ? h("button", { type: "button", text: "Enter body size", onclick: () => askBodySize(trial) }) : null)));
    renderSummary(trial.summary, trial.status);
    renderEvents(trial.events || []);
    renderSession();
    renderParams();
    loadAudit();
    if (trial.track_available || trial.status === "running") loadTrace(); else setChildren(replayBox, h("h2", { text: "Replay" }), h("p", { class: "muted", text: "Nothing to replay: the trial has no track yet." }));
  }

  function renderSummary(s, status) {
    if (!s) { setChildren(summary, h("h2", { text: "Summary" }), h("p", { class: "muted", text: status === "aborted" ? "Aborted trials are not analysed." : "No summary yet: it is computed when the trial ends." })); return; }
    const rows = [h("tr", {}, h("th", { scope: "row", text: "Status" }), h("td", {}, h("span", { class: `status status-${status}`, text: status })))];
    const notes = Array.isArray(s.notes) ? s.notes : [];
    for (const [k, v] of Object.entries(s)) {
      // the trial's status is the service's (the track of an interrupted trial has no end of its own)
      if (k === "notes" || k === "status" || (v !== null && typeof v === "object" && !Array.isArray(v))) continue;
      const label = SUMMARY_LABELS[k] || k.replaceAll("_", " ");
      if (k === "fish") { rows.push(h("tr", {}, h("th", { scope: "row", text: "Fish" }), h("td", { class: "tag", text: String(trial.fish_tag ?? v) }))); continue; }
      const text = typeof v === "number" ? (Number.isInteger(v) ? String(v) : num(v, 3)) : Array.isArray(v) ? v.map((x) => (Array.isArray(x) ? `${num(x[0], 1)}–${num(x[1], 1)}` : String(x))).join(", ") || "none" : String(v ?? "–");
      rows.push(h("tr", {}, h("th", { scope: "row", text: label }), h("td", { text })));
    }
    setChildren(summary, h("h2", { text: "Summary" }), h("table", { class: "summary" }, h("tbody", {}, ...rows)),
      notes.length ? h("ul", { class: "notes" }, ...notes.map((n) => h("li", { text: String(n) }))) : null);
  }

  function renderEvents(evs) {
    const start = trialStartFromEvents(evs);
    const noteIn = h("input", { id: `note-${id}`, type: "text", maxlength: 2000, autocomplete: "off" });
    const noteBtn = h("button", { type: "submit", text: "Add note" });
    const noteErr = errorSlot(noteIn);
    const form = h("form", { class: "inline", novalidate: true, "aria-label": `Add a note to trial #${id}` },
      h("div", { class: "field" }, h("label", { for: noteIn.id, text: "Note" }), noteIn), noteBtn, noteErr.el);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      if (!noteIn.value.trim()) { noteErr.show("Note: write something first."); noteIn.focus(); return; }
      const res = await noteErr.run(() => post(`/api/trials/${id}/events`, { type: "note", text: noteIn.value.trim() }), noteBtn);
      if (!noteErr.failed && res) { trial = res; renderEvents(res.events); document.getElementById(`note-${id}`)?.focus(); }
    });
    const jumpBtn = (e) => (replay && e.t_s !== null && e.t_s !== undefined
      ? h("button", { type: "button", class: "small", text: "Replay here", "aria-label": `Replay from ${num(e.t_s, 1)} s`, onclick: () => { replay.jumpTo(e.t_s); replayBox.scrollIntoView({ block: "nearest" }); } }) : null);
    setChildren(events, h("h2", { text: `Events (${evs.length})` }),
      evs.length ? h("div", { class: "scroll" }, h("table", {}, h("thead", {}, h("tr", {}, ...["since placed (s)", "trial time", "type", "text", ""].map((c) => h("th", { scope: "col", text: c })))),
        h("tbody", {}, ...evs.map((e) => h("tr", {}, h("td", { text: e.t_s === null || e.t_s === undefined ? "after" : num(e.t_s, 2) }),
          h("td", { text: start !== null && e.t_s !== null && e.t_s >= start - 1e-6 ? clock(e.t_s - start) : "–" }),
          h("td", { text: e.type }), h("td", { text: e.text }), h("td", {}, jumpBtn(e)))))))
        : h("p", { class: "muted", text: "No events." }), form);
  }

  async function renderSession() {
    let fields = [];
    try { fields = (await get(`/api/experiments/${trial.experiment_id}`)).session_fields || []; } catch { /* shown without the list */ }
    const values = trial.session || {};
    const names = [...new Set([...fields, ...Object.keys(values)])];
    const inputs = names.map((n) => field(n, { name: n, value: values[n] ?? "" }));
    const save = h("button", { type: "submit", class: "primary", text: "Save session fields" });
    const e = errorSlot(save);
    const form = h("form", { class: "grid-form", novalidate: true, "aria-label": `Session fields of trial #${id}` }, ...inputs.map((i) => i.wrap), h("div", { class: "field" }, save), e.el);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = { session: Object.fromEntries(names.map((n, k) => [n, inputs[k].input.value.trim() || null])) };
      const res = await e.run(() => patch(`/api/trials/${id}`, body), save);
      if (!e.failed && res) { trial = res; form.appendChild(h("p", { class: "ok", text: "Saved." })); }
    });
    setChildren(sessionBox, h("h2", { text: "Session" }),
      h("p", { class: "muted", text: "Recorded with the trial, also after it (the list is the experiment's: Experiments page)." }), form);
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
    const keys = rows.length ? Object.keys(rows[0]).filter((k) => k !== "id") : [];
    setChildren(auditBox, h("h2", { text: `Audit log (${rows.length})` }),
      rows.length ? h("div", { class: "scroll" }, h("table", {}, h("thead", {}, h("tr", {}, ...keys.map((k) => h("th", { scope: "col", text: k.replaceAll("_", " ") })))),
        h("tbody", {}, ...rows.map((r) => h("tr", {}, ...keys.map((k) => h("td", { text: typeof r[k] === "object" && r[k] !== null ? JSON.stringify(r[k]) : String(r[k] ?? "") })))))))
        : h("p", { class: "muted", text: "Nothing recorded." }));
  }

  async function loadTrace() {
    let tr;
    try { tr = await get(`/api/trials/${id}/trace`); } catch (e) { chartBox.textContent = e.message; return; }
    if (!alive || !tr || !Array.isArray(tr.t_s)) return;
    if (!chart) chart = new ScoreChart(chartBox, { threshold: live.geometry?.follow_threshold ?? 0.4 });
    const i = (tr.trial_time_s || []).findIndex((x) => x !== null && x !== undefined);
    if (i >= 0) chart.marks = [[tr.t_s[i] - tr.trial_time_s[i], "trial start"]];
    chart.update({ t: tr.t_s, c: tr.carefulness, e: tr.avoidance_score, o: tr.follow_score, lead: leadIntervals(tr.t_s, tr.phase || []) });
    if (replay) replay.destroy();
    tr.fish_xy = firstPath(tr.fish_xy);
    replay = new Replay(tank, chart, tr, trial.events || []);
    if (trial.video_available) loadVideo(replay);
    setChildren(replayBox, h("h2", { text: "Replay" }), replay.el,
      h("p", { class: "muted small" }, "Track files from elsewhere (robofish HDF5) replay on the ", h("a", { href: "#/replays", text: "Replays page" }), "."));
    replay.setTime(tr.t_s[tr.t_s.length - 1] ?? 0);
    renderEvents(trial.events || []); // with "Replay here" buttons now
  }

  async function loadVideo(rp) {
    let index;
    try { index = await get(`/api/trials/${id}/video/index`); } catch (e) { setChildren(videoBox, h("p", { class: "muted", text: `No video: ${e.message}` })); return; }
    if (!alive || rp !== replay) return;
    const video = new TrialVideo(id, index);
    setChildren(videoBox, video.el);
    window.tankside.video = video; // read by the tests
    rp.followers.push((t, drawn) => video.follow(t, drawn));
    video.follow(rp.t, rp.drawn);
  }

  const onResize = () => { if (replay) replay.setTime(replay.t); };
  window.addEventListener("resize", onResize);
  load();
  return () => { alive = false; window.removeEventListener("resize", onResize); if (replay) replay.destroy(); if (chart) chart.destroy(); };
}

/** [[x, y], ...] from [[x, y], ...], [[[x, y], ...] per fish] or {x: [...], y: [...]}. */
function firstPath(p) {
  if (!p) return [];
  if (Array.isArray(p.x) && Array.isArray(p.y)) return p.x.map((x, i) => [x, p.y[i]]);
  if (Array.isArray(p) && p.length && Array.isArray(p[0]) && Array.isArray(p[0][0])) return p[0];
  return Array.isArray(p) ? p : [];
}
