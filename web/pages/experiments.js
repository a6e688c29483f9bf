// Experiments page: create one (kind, control mode, reference pre-trials, trial duration); counts per
// mode and status; a link to each experiment's results.
import { h, setChildren, field } from "../dom.js";
import { get, post, errorSlot, meta } from "../api.js";

export function mount(root) {
  const name = field("Name", { name: "name", required: true, placeholder: "e.g. Experiment 1" });
  const control = field("Control mode", { kind: "select", name: "control_mode", options: meta.control_modes.map((m, i) => [m, `${m} (experiment ${i + 1})`]) });
  const duration = field("Trial duration (s)", { type: "number", name: "trial_duration_s", value: 600, min: 1, step: 1 });
  const first = field("First mode", { kind: "select", name: "first_mode", options: [["competent", "competent"], ["control", "the control mode"]] });
  const kind = field("Kind", { kind: "select", name: "kind", options: [["experiment", "experiment: competent against the control mode"], ["pretrial", "pre-trials: competent only, they measure the reference"]] });
  const reference = field("Reference pre-trials", { kind: "select", name: "reference_experiment_id", options: [["", "the configured reference"]], hint: "fixed value and reference distribution of the control mode" });
  const forExperiment = [control.wrap, first.wrap, reference.wrap];
  kind.input.addEventListener("change", () => { for (const w of forExperiment) w.hidden = kind.input.value === "pretrial"; });
  const create = h("button", { type: "submit", class: "primary", text: "Create experiment" });
  const err = errorSlot(create);
  const form = h("form", { novalidate: true, class: "grid-form", "aria-label": "Create an experiment" }, name.wrap, kind.wrap, control.wrap, reference.wrap, duration.wrap, first.wrap, h("div", { class: "field" }, create), err.el);
  const list = h("div");
  const listErr = errorSlot(null);
  setChildren(root, h("h1", { text: "Experiments" }), h("section", { class: "card" }, h("h2", { text: "Create an experiment" }), form), h("section", { class: "card" }, h("h2", { text: "Experiments" }), listErr.el, list));

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!name.input.value.trim()) { err.show("Name: enter a name for the experiment."); name.input.focus(); return; }
    const body = { name: name.input.value.trim(), control_mode: control.input.value, trial_duration_s: Number(duration.input.value) };
    body.first_mode = first.input.value === "control" ? control.input.value : "competent";
    if (kind.input.value === "pretrial") { body.kind = "pretrial"; delete body.control_mode; delete body.first_mode; }
    else if (reference.input.value) body.reference_experiment_id = Number(reference.input.value);
    await err.run(() => post("/api/experiments", body), create);
    if (!err.failed) { name.input.value = ""; load(); }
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
    setChildren(list, ...exps.map(experimentCard));
  }

  function experimentCard(ex) {
    const statuses = meta.statuses;
    return h("article", { class: "experiment", "aria-label": `Experiment ${ex.name}` },
      h("h3", { text: ex.name }),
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
