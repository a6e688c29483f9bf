// After a trial ends the panel asks for the fish's body size (standard length, mm) and stores it
// with POST /api/fish/{id}/body-sizes. The request sits in the notices bar, visible on every page, and
// takes the focus unless the experimenter is typing in another field (a note keeps its keystrokes).
import { h, setChildren, when } from "./dom.js";
import { get, post, errorSlot, meta } from "./api.js";

/** The one message for a length that is not one (here and on the fish page). */
export const LENGTH_MESSAGE = "Standard length: enter the length in millimetres between 5 and 80, e.g. 21.5 (a decimal comma works too).";

/** "21,5" or "21.5" -> 21.5; null for anything that is not a length of 5 to 80 mm. */
export function parseLength(text) {
  const s = String(text ?? "").trim().replace(/\s+/g, "").replace(",", ".");
  if (!/^\d+(\.\d*)?$|^\.\d+$/.test(s)) return null;
  const mm = Number(s);
  return Number.isFinite(mm) && mm >= 5 && mm <= 80 ? mm : null;
}

/** A text field for a length in mm (a decimal comma is accepted; type=number would refuse it silently). */
export function lengthInput(id) {
  return h("input", { id, type: "text", inputmode: "decimal", autocomplete: "off", size: 6, placeholder: "e.g. 21.5" });
}

/** A trial whose fish is measured: it has ended (GET /api/meta finished_statuses) and was not aborted. */
export function measurable(trial) {
  return meta.finished_statuses.includes(trial.status) && trial.status !== "aborted";
}
const asked = new Set();
// fish id -> the latest measured_at (ISO) a body_size message said: a question fetched before that
// measurement was stored (its GET answered first) is not shown after it
const measuredAt = new Map();

/** The experimenter is typing somewhere else (a note, a form field): a notice must not take the focus from it. */
function typingElsewhere() {
  const el = document.activeElement;
  if (!el || el === document.body) return false;
  return el.isContentEditable || ["INPUT", "TEXTAREA", "SELECT"].includes(el.tagName);
}

export function askBodySize(trial, { focus = true } = {}) {
  if (!trial || trial.fish_id === null || trial.fish_id === undefined) return;
  if (asked.has(trial.id)) { if (focus) document.getElementById(`bs-${trial.id}`)?.focus(); return; }
  asked.add(trial.id);
  const input = lengthInput(`bs-${trial.id}`);
  const save = h("button", { type: "submit", class: "primary", text: "Save body size" });
  const later = h("button", { type: "button", text: "Later" });
  const err = errorSlot(input);
  const box = h("section", { class: "notice", "aria-label": `Body size of fish ${trial.fish_tag ?? trial.fish_id}`, "data-fish": String(trial.fish_id), "data-trial": String(trial.id) });
  const form = h("form", { class: "inline", novalidate: true },
    h("label", { for: input.id, text: "Standard length (mm)" }), input, save, later);
  setChildren(box,
    h("p", {}, h("strong", { text: `Trial #${trial.id} ended (${trial.status}).` }), " Measure fish ",
      h("strong", { text: String(trial.fish_tag ?? trial.fish_id) }), " and enter its body size (standard length)."),
    form, err.el);
  later.addEventListener("click", () => { asked.delete(trial.id); box.remove(); });
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const mm = parseLength(input.value);
    if (mm === null) { err.show(LENGTH_MESSAGE); input.focus(); return; }
    box.dataset.saving = "1";
    const res = await err.run(() => post(`/api/fish/${trial.fish_id}/body-sizes`, { standard_length_mm: mm }), save);
    if (err.failed) delete box.dataset.saving;
    if (!err.failed) {
      setChildren(box, h("p", { class: "ok" }, `Saved: fish `, h("strong", { text: String(trial.fish_tag ?? trial.fish_id) }), ` is ${res?.standard_length_mm ?? mm} mm long (measured ${when(res?.measured_at)}). `,
        h("button", { type: "button", class: "small", onclick: () => box.remove(), text: "Dismiss" })));
    }
  });
  document.getElementById("notices").appendChild(box);
  if (focus && !typingElsewhere()) input.focus();
}

/**
 * A fish was measured (a ``body_size`` message, from this tab or another): its open questions go away,
 * except one this tab answered itself (it shows "Saved"); questions never pile up for a measured fish.
 */
export function bodySizeMeasured(msg) {
  if (!msg || msg.fish_id === undefined) return;
  const at = String(msg.measured_at ?? "");
  if (at > (measuredAt.get(Number(msg.fish_id)) ?? "")) measuredAt.set(Number(msg.fish_id), at);
  for (const box of document.querySelectorAll(`#notices section.notice[data-fish="${Number(msg.fish_id)}"]`)) {
    if (box.dataset.saving || box.querySelector(".ok")) continue; // answered here: its "Saved" line stays
    box.remove();
  }
}

/**
 * The rule a fresh page asks by, and every open page on each (re)open of the stream and at the end of a
 * trial on any tank (app.js): the most recently ended trial (finished, not aborted), if its fish has not been
 * measured since the trial started (a trial that ended while no page was open, one interrupted by a crash
 * of the service, one that ended on a tank this page does not follow), asks. ``trialId``: ask only if that
 * trial is the one (a trial's end; an older trial's change asks nothing).
 */
export async function askForUnmeasured({ trialId = null } = {}) {
  try {
    const trials = await get("/api/trials");
    const ended = trials.filter((t) => t.ended_at && measurable(t)).sort((a, b) => (a.ended_at < b.ended_at ? 1 : -1));
    const last = ended[0];
    if (!last || (trialId !== null && last.id !== trialId) || asked.has(last.id)) return;
    const since = last.started_at || last.created_at;
    const sizes = await get(`/api/fish/${last.fish_id}/body-sizes`);
    if (sizes.some((s) => s.measured_at >= since) || (measuredAt.get(last.fish_id) ?? "") >= since) return;
    askBodySize(last, { focus: false });
  } catch { /* the service does not answer: the connection badge says so */ }
}
