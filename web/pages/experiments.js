// Experiments page: create one (kind, control mode, reference pre-trials, trial duration); counts per
// mode and status; a link to each experiment's results.
import { h, setChildren, field } from "../dom.js";
import { get, post, patch, del, errorSlot, meta } from "../api.js";

/** Shorter than this, a trial duration is probably a typo (the paper's trials last 600 s). */
const SHORT_TRIAL_S = 60;

/** The control modes an experiment may name: the paper's (experiments 1, 2, 3), then the plug-in leaders
 * the service knows (GET /api/meta: experiment_control_modes, leaders; docs/leaders.md). */
function controlOptions() {
  const names = meta.experiment_control_modes || meta.control_modes;
  const leaders = new Map((meta.leaders || []).map((l) => [l.name, l]));
  return names.map((m) => {
    const paper = meta.control_modes.indexOf(m);
    if (paper >= 0) return [m, `${m} (experiment ${paper + 1})`];
    const l = leaders.get(m);
    return [m, `${m} (plug-in leader${l ? ` ${l.version}` : ""})`];
  });
}

export function mount(root) {
  const name = field("Name", { name: "name", required: true, placeholder: "e.g. Experiment 1" });
  const control = field("Control mode", { kind: "select", name: "control_mode", options: controlOptions() });
  const duration = field("Trial duration (s)", { type: "number", name: "trial_duration_s", value: 600, min: 1, step: 1 });
  const first = field("First mode", { kind: "select", name: "first_mode", options: [["competent", "competent"], ["control", "the control mode"]] });
  const kind = field("Kind", { kind: "select", name: "kind", options: [["experiment", "experiment: competent against the control mode"], ["pretrial", "pre-trials: competent only, they measure the reference"]] });
  const reference = field("Reference pre-trials", { kind: "select", name: "reference_experiment_id", options: [["", "the configured reference"]], hint: "fixed value and reference distribution of the control mode" });
  const forExperiment = [control.wrap, first.wrap, reference.wrap];
  kind.input.addEventListener("change", () => { for (const w of forExperiment) w.hidden = kind.input.value === "pretrial"; });
  const create = h("button", { type: "submit", class: "primary", text: "Create experiment" });
  const err = errorSlot(create);
  const warn = h("p", { class: "warn", role: "alert", hidden: true });
  let warnedFor = null;
  const form = h("form", { novalidate: true, class: "grid-form", "aria-label": "Create an experiment" }, name.wrap, kind.wrap, control.wrap, reference.wrap, duration.wrap, first.wrap, h("div", { class: "field" }, create), err.el, warn);
  duration.input.addEventListener("input", () => { warn.hidden = true; warnedFor = null; create.textContent = "Create experiment"; });
  const list = h("div");
  const listErr = errorSlot(null);
  setChildren(root, h("h1", { text: "Experiments" }), h("section", { class: "card" }, h("h2", { text: "Create an experiment" }), form), h("section", { class: "card" }, h("h2", { text: "Experiments" }), listErr.el, list));

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!name.input.value.trim()) { err.show("Name: enter a name for the experiment."); name.input.focus(); return; }
    const seconds = Number(String(duration.input.value).replace(",", "."));
    if (!Number.isFinite(seconds) || seconds <= 0) { err.show("Trial duration (s): enter the trial's length in seconds, e.g. 600."); duration.input.focus(); return; }
    if (seconds < SHORT_TRIAL_S && warnedFor !== seconds) {
      // a short trial is allowed (tests, demos) but asked about once
      warnedFor = seconds;
      warn.textContent = `A trial of ${seconds} s is very short (the paper's trials last 600 s). Press “Create anyway” if that is what you want.`;
      warn.hidden = false;
      create.textContent = "Create anyway";
      return;
    }
    const body = { name: name.input.value.trim(), control_mode: control.input.value, trial_duration_s: seconds };
    body.first_mode = first.input.value === "control" ? control.input.value : "competent";
    if (kind.input.value === "pretrial") { body.kind = "pretrial"; delete body.control_mode; delete body.first_mode; }
    else if (reference.input.value) body.reference_experiment_id = Number(reference.input.value);
    await err.run(() => post("/api/experiments", body), create);
    if (!err.failed) { name.input.value = ""; warn.hidden = true; warnedFor = null; create.textContent = "Create experiment"; load(); }
  });

  async function load() {
    let exps;
    try { exps = await get("/api/experiments"); } catch (e) { listErr.show(e); return; }
    listErr.clear();
    const chosen = reference.input.value;
    setChildren(reference.input, h("option", { value: "", text: "the configured reference" }),
      ...exps.filter((e) => e.kind === "pretrial").map((e) => h("option", { value: String(e.id), text: e.name })));
    reference.input.value = chosen;
    if (!exps.length) { setChildren(list, h("p", { class: "muted", text: "No experiment yet." })); return; }
    const open = exps.filter((e) => !e.archived), archived = exps.filter((e) => e.archived);
    setChildren(list, ...open.map(experimentCard),
      archived.length ? h("details", { class: "archived" }, h("summary", { text: `Archived experiments (${archived.length})` }), ...archived.map(experimentCard)) : null);
  }

  function experimentCard(ex) {
    const statuses = meta.statuses;
    const total = Object.values(ex.counts).reduce((a, row) => a + Object.values(row).reduce((x, y) => x + y, 0), 0);
    const rename = h("button", { type: "button", class: "small", text: "Rename", "aria-label": `Rename ${ex.name}` });
    const archive = h("button", { type: "button", class: "small", text: ex.archived ? "Take out of the archive" : "Archive", "aria-label": `${ex.archived ? "Take out of the archive" : "Archive"} ${ex.name}` });
    const remove = total ? null : h("button", { type: "button", class: "small danger", text: "Delete", "aria-label": `Delete ${ex.name}` });
    const fields = h("button", { type: "button", class: "small", text: "Session fields", "aria-label": `Session fields of ${ex.name}` });
    const actErr = errorSlot(rename);
    const editBox = h("div");
    rename.addEventListener("click", () => {
      const f = field("New name", { value: ex.name });
      const save = h("button", { type: "submit", class: "primary", text: "Save name" });
      const e = errorSlot(save);
      const form = h("form", { class: "inline", novalidate: true, "aria-label": `Rename ${ex.name}` }, f.wrap, save, h("button", { type: "button", text: "Cancel", onclick: () => setChildren(editBox) }), e.el);
      form.addEventListener("submit", async (ev) => {
        ev.preventDefault();
        if (!f.input.value.trim()) { e.show("Name: enter a name for the experiment."); return; }
        await e.run(() => patch(`/api/experiments/${ex.id}`, { name: f.input.value.trim() }), save);
        if (!e.failed) load();
      });
      setChildren(editBox, form);
      f.input.focus();
    });
    fields.addEventListener("click", () => {
      // one field a line: a name (text), or "name [unit]" for a number with its unit
      const lines = (ex.session_field_types || (ex.session_fields || []).map((name) => ({ name, kind: "text" })))
        .map((t) => (t.kind === "number" ? `${t.name} [${t.unit || ""}]` : t.name));
      const f = field("Session fields (one per line)", { kind: "textarea", value: lines.join("\n"), hint: "recorded with each trial on its page; a name for text (experimenter), name [unit] for a number (water temperature [°C])" });
      const save = h("button", { type: "submit", class: "primary", text: "Save session fields" });
      const e = errorSlot(save);
      const form = h("form", { class: "inline", novalidate: true, "aria-label": `Session fields of ${ex.name}` }, f.wrap, save, h("button", { type: "button", text: "Cancel", onclick: () => setChildren(editBox) }), e.el);
      form.addEventListener("submit", async (ev) => {
        ev.preventDefault();
        const names = f.input.value.split("\n").map((x) => x.trim()).filter(Boolean).map((x) => {
          const m = x.match(/^(.*\S)\s*\[([^\]]*)\]$/);
          return m ? { name: m[1], kind: "number", unit: m[2].trim() || null } : x;
        });
        await e.run(() => patch(`/api/experiments/${ex.id}`, { session_fields: names.length ? names : null }), save);
        if (!e.failed) load();
      });
      setChildren(editBox, form);
      f.input.focus();
    });
    archive.addEventListener("click", async () => { await actErr.run(() => patch(`/api/experiments/${ex.id}`, { archived: !ex.archived }), archive); if (!actErr.failed) load(); });
    if (remove) remove.addEventListener("click", async () => {
      if (!window.confirm(`Delete the experiment ${ex.name}? It has no trial; this cannot be undone.`)) return;
      await actErr.run(() => del(`/api/experiments/${ex.id}`), remove);
      if (!actErr.failed) load();
    });
    return h("article", { class: `experiment${ex.archived ? " archived" : ""}`, "aria-label": `Experiment ${ex.name}` },
      h("h3", {}, h("span", { text: ex.name }), ex.archived ? h("span", { class: "muted", text: " (archived)" }) : null),
      h("p", { class: "controls" }, rename, archive, fields, remove, total ? h("span", { class: "hint", text: "An experiment with trials is kept: rename or archive it." }) : null),
      actErr.el, editBox,
      h("p", {}, `${ex.kind === "pretrial" ? "Pre-trials (competent only)" : `Competent vs ${ex.control_mode}`} · trial duration ${ex.trial_duration_s} s · first mode ${ex.first_mode}${ex.next_mode ? ` · the next trial queued gets ${ex.next_mode}` : ""} · `, h("a", { href: "#/queue", text: "its trial queue" }), " · ", h("a", { href: `#/experiments/${ex.id}/results`, text: `Results of ${ex.name}` })),
      h("table", {},
        h("caption", { text: "Trials per mode and status" }),
        h("thead", {}, h("tr", {}, h("th", { scope: "col", text: "Mode" }), ...statuses.map((s) => h("th", { scope: "col", text: s })), h("th", { scope: "col", text: "total" }))),
        h("tbody", {}, ...ex.modes.map((m) => {
          const row = ex.counts[m];
          const total = statuses.reduce((a, s) => a + (row[s] || 0), 0);
          return h("tr", {}, h("th", { scope: "row", text: m }), ...statuses.map((s) => h("td", { text: String(row[s] || 0) })), h("td", { text: String(total) }));
        }))));
  }

  load();
}
