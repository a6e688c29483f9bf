// Experiments page: create one (control mode, trial duration); counts per mode and status.
import { h, setChildren, field } from "../dom.js";
import { get, post, errorSlot } from "../api.js";

const STATUSES = ["queued", "running", "completed", "stopped", "aborted", "interrupted"];

export function mount(root) {
  const name = field("Name", { name: "name", required: true, placeholder: "e.g. Experiment 1" });
  const control = field("Control mode", { kind: "select", name: "control_mode", options: [["fixed", "fixed (experiment 1)"], ["random", "random (experiment 2)"], ["inverse", "inverse (experiment 3)"]] });
  const duration = field("Trial duration (s)", { type: "number", name: "trial_duration_s", value: 600, min: 1, step: 1 });
  const first = field("First mode", { kind: "select", name: "first_mode", options: [["competent", "competent"], ["control", "the control mode"]] });
  const create = h("button", { type: "submit", class: "primary", text: "Create experiment" });
  const err = errorSlot(create);
  const form = h("form", { novalidate: true, class: "grid-form", "aria-label": "Create an experiment" }, name.wrap, control.wrap, duration.wrap, first.wrap, h("div", { class: "field" }, create), err.el);
  const list = h("div");
  const listErr = errorSlot(null);
  setChildren(root, h("h1", { text: "Experiments" }), h("section", { class: "card" }, h("h2", { text: "Create an experiment" }), form), h("section", { class: "card" }, h("h2", { text: "Experiments" }), listErr.el, list));

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!name.input.value.trim()) { err.show("Name: enter a name for the experiment."); name.input.focus(); return; }
    const body = { name: name.input.value.trim(), control_mode: control.input.value, trial_duration_s: Number(duration.input.value) };
    body.first_mode = first.input.value === "control" ? control.input.value : "competent";
    await err.run(() => post("/api/experiments", body), create);
    if (!err.failed) { name.input.value = ""; load(); }
  });

  async function load() {
    let exps;
    try { exps = await get("/api/experiments"); } catch (e) { listErr.show(e); return; }
    listErr.clear();
    if (!exps.length) { setChildren(list, h("p", { class: "muted", text: "No experiment yet." })); return; }
    // Counts come with GET /api/experiments/{id}.
    const details = await Promise.all(exps.map((ex) => get(`/api/experiments/${ex.id}`).catch(() => ex)));
    setChildren(list, ...details.map(experimentCard));
  }

  function experimentCard(ex) {
    const counts = normaliseCounts(ex);
    const modes = ["competent", ex.control_mode];
    return h("article", { class: "experiment", "aria-label": `Experiment ${ex.name}` },
      h("h3", { text: ex.name }),
      h("p", {}, `Competent vs ${ex.control_mode} · trial duration ${ex.trial_duration_s} s · first mode ${ex.first_mode ?? "competent"}${ex.next_mode ? ` · the next trial queued gets ${ex.next_mode}` : ""} · `, h("a", { href: "#/queue", text: "its trial queue" })),
      h("table", {},
        h("caption", { text: "Trials per mode and status" }),
        h("thead", {}, h("tr", {}, h("th", { scope: "col", text: "Mode" }), ...STATUSES.map((s) => h("th", { scope: "col", text: s })), h("th", { scope: "col", text: "total" }))),
        h("tbody", {}, ...modes.map((m) => {
          const row = counts[m] || {};
          const total = STATUSES.reduce((a, s) => a + (row[s] || 0), 0);
          return h("tr", {}, h("th", { scope: "row", text: m }), ...STATUSES.map((s) => h("td", { text: String(row[s] || 0) })), h("td", { text: String(total) }));
        }))));
  }

  load();
}

/**
 * Counts as {mode: {status: n}} whatever shape the service sends: {counts: {mode: {status: n}}},
 * {counts: [{mode, status, count}]} or {counts: {"mode/status": n}}.
 */
export function normaliseCounts(ex) {
  const raw = ex.counts ?? ex.trial_counts ?? {};
  const out = {};
  const add = (mode, status, n) => { (out[mode] ||= {})[status] = (out[mode][status] || 0) + Number(n || 0); };
  if (Array.isArray(raw)) {
    for (const r of raw) add(r.mode, r.status, r.count ?? r.n);
  } else if (raw && typeof raw === "object") {
    for (const [k, v] of Object.entries(raw)) {
      if (v && typeof v === "object") for (const [s, n] of Object.entries(v)) add(k, s, n);
      else if (k.includes("/")) { const [m, s] = k.split("/"); add(m, s, v); }
    }
  }
  return out;
}
