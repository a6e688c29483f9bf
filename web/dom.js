// Small DOM helpers. Text always goes in through textContent / text nodes, never innerHTML,
// so fish tags, notes and event texts from the database can never inject markup.

/**
 * h("button", {class: "primary", onclick: fn, "aria-describedby": "x"}, "Start") -> HTMLElement
 * Attributes: "class", "text" (textContent), "on<event>" (listener), "dataset" (object),
 * boolean true/false for boolean attributes, anything else via setAttribute.
 */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key === "class") el.className = value;
    else if (key === "text") el.textContent = String(value);
    else if (key === "dataset") Object.assign(el.dataset, value);
    else if (key.startsWith("on") && typeof value === "function") el.addEventListener(key.slice(2), value);
    else if (key === "value") el.value = value;
    else if (value === true) el.setAttribute(key, "");
    else el.setAttribute(key, String(value));
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const child of children) {
    if (child === undefined || child === null || child === false) continue;
    if (Array.isArray(child)) append(el, child);
    else if (child instanceof Node) el.appendChild(child);
    else el.appendChild(document.createTextNode(String(child)));
  }
}

/** Replace all children of el. */
export function setChildren(el, ...children) {
  el.replaceChildren();
  append(el, children);
  return el;
}

let uid = 0;
/** A unique id for label/field pairs. */
export function newId(prefix = "f") {
  uid += 1;
  return `${prefix}-${uid}`;
}

/**
 * A labelled form field: returns {wrap, input}. The visible label is the field's accessible name.
 * kind: "input" (default), "select" (options: [[value, label]...]) or "textarea".
 */
export function field(label, { kind = "input", type = "text", name, value, options, required, min, max, step, placeholder, hint } = {}) {
  const id = newId(name || "field");
  let input;
  if (kind === "select") {
    input = h("select", { id, name });
    for (const [v, l] of options || []) input.appendChild(h("option", { value: v, text: l }));
    if (value !== undefined && value !== null) input.value = value;
  } else if (kind === "textarea") {
    input = h("textarea", { id, name, rows: 2, placeholder });
    if (value !== undefined && value !== null) input.value = value;
  } else {
    input = h("input", { id, name, type, required, min, max, step, placeholder });
    if (value !== undefined && value !== null) input.value = value;
  }
  const hintEl = hint ? h("span", { class: "hint", id: `${id}-hint`, text: hint }) : null;
  if (hintEl) input.setAttribute("aria-describedby", hintEl.id);
  const wrap = h("div", { class: "field" }, h("label", { for: id, text: label }), input, hintEl);
  return { wrap, input };
}

/** Format seconds as m:ss (or h:mm:ss). */
export function clock(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return "–";
  const s = Math.max(0, Math.floor(seconds));
  const hh = Math.floor(s / 3600);
  const mm = Math.floor((s % 3600) / 60);
  const ss = String(s % 60).padStart(2, "0");
  return hh > 0 ? `${hh}:${String(mm).padStart(2, "0")}:${ss}` : `${mm}:${ss}`;
}

/** A date-time string from the API shown in local time, or "–". */
export function when(iso) {
  if (!iso) return "–";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return String(iso);
  // one format everywhere, local time: 2026-12-22 00:05:57 (dates alone, e.g. arrival, as 2026-12-22)
  const p = (n) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())} ${p(d.getHours())}:${p(d.getMinutes())}:${p(d.getSeconds())}`;
}

/**
 * An event of a trial in the panel's words: a prompt by what it asks, an acknowledgement by what was
 * done, the end of the trial by its real status ({type, text} of the event log; `prompts`: GET /api/meta's).
 */
export function eventWords(e, prompts = []) {
  const p = prompts.find((x) => x.kind === (e.prompt ?? e.text));
  if (e.type === "prompt") return { type: "prompt", text: p ? p.text : String(e.text) };
  if (e.type === "ack") return { type: "done", text: p ? p.done : String(e.text) };
  if (e.type === "stage") {
    const m = /^ended \(([^)]*)\)(: )?(.*)$/.exec(String(e.text));
    if (m) return { type: "end", text: `The trial ended (${m[1]})${m[3] ? `: ${m[3]}` : ""}` };
    return { type: "stage", text: String(e.text) }; // already in words ("trial: the fish left the start box ...")
  }
  if (e.type === "phase") return { type: "phase", text: `Robot: ${e.text}` };
  return { type: String(e.type), text: String(e.text) };
}

/** A number with fixed decimals, or "–" for null/NaN. */
export function num(x, digits = 2) {
  if (x === null || x === undefined || typeof x !== "number" || !Number.isFinite(x)) return "–";
  return x.toFixed(digits);
}
