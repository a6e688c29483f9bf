// After a trial ends the panel asks for the fish's body size (standard length, mm) and stores it
// with POST /api/fish/{id}/body-sizes. The request sits in the notices bar, visible on every page.
import { h, setChildren } from "./dom.js";
import { post, errorSlot, meta } from "./api.js";

/** A trial whose fish is measured: it has ended (GET /api/meta finished_statuses) and was not aborted. */
export function measurable(trial) {
  return meta.finished_statuses.includes(trial.status) && trial.status !== "aborted";
}
const asked = new Set();

export function askBodySize(trial) {
  if (!trial || trial.fish_id === null || trial.fish_id === undefined) return;
  if (asked.has(trial.id)) { document.getElementById(`bs-${trial.id}`)?.focus(); return; }
  asked.add(trial.id);
  const input = h("input", { id: `bs-${trial.id}`, type: "number", min: 5, max: 80, step: "any", inputmode: "decimal" });
  const save = h("button", { type: "submit", class: "primary", text: "Save body size" });
  const later = h("button", { type: "button", text: "Later" });
  const err = errorSlot(input);
  const box = h("section", { class: "notice", "aria-label": `Body size of fish ${trial.fish_tag ?? trial.fish_id}` });
  const form = h("form", { class: "inline", novalidate: true },
    h("label", { for: input.id, text: "Standard length (mm)" }), input, save, later);
  setChildren(box,
    h("p", {}, h("strong", { text: `Trial #${trial.id} ended (${trial.status}).` }), " Measure fish ",
      h("strong", { text: String(trial.fish_tag ?? trial.fish_id) }), " and enter its body size (standard length)."),
    form, err.el);
  later.addEventListener("click", () => { asked.delete(trial.id); box.remove(); });
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const mm = Number(input.value);
    if (!input.value || !Number.isFinite(mm) || mm < 5 || mm > 80) { err.show("Standard length: enter the length in millimetres between 5 and 80, e.g. 21.5."); input.focus(); return; }
    const res = await err.run(() => post(`/api/fish/${trial.fish_id}/body-sizes`, { standard_length_mm: mm }), save);
    if (!err.failed) {
      setChildren(box, h("p", { class: "ok" }, `Saved: fish `, h("strong", { text: String(trial.fish_tag ?? trial.fish_id) }), ` is ${res?.standard_length_mm ?? mm} mm long. `,
        h("button", { type: "button", class: "small", onclick: () => box.remove(), text: "Dismiss" })));
    }
  });
  document.getElementById("notices").appendChild(box);
  input.focus();
}

