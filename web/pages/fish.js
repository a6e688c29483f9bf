// Fish page: register fish, see which are due, edit them, enter body sizes.
import { h, setChildren, field, when } from "../dom.js";
import { get, post, patch, del, errorSlot } from "../api.js";
import { LENGTH_MESSAGE, lengthInput, parseLength } from "../bodysize.js";

const SEX = [["", "not recorded"], ["unknown", "unknown"], ["female", "female"], ["male", "male"]];
const today = () => new Date().toISOString().slice(0, 10);

export function mount(root) {
  const tag = field("Tag", { name: "tag", required: true, placeholder: "e.g. G-014" });
  const tank = field("Holding tank", { name: "holding_tank" });
  const sex = field("Sex", { kind: "select", name: "sex", options: SEX });
  const arrived = field("Arrived on", { type: "date", name: "arrived_on" });
  arrived.input.max = today(); // an arrival in the future is refused (by the service too)
  const kept = h("p", { class: "hint", hidden: true });
  const notes = field("Notes", { kind: "textarea", name: "notes" });
  const register = h("button", { type: "submit", class: "primary", text: "Register fish" });
  const err = errorSlot(register);
  const form = h("form", { novalidate: true, class: "grid-form", "aria-label": "Register a fish" }, tag.wrap, tank.wrap, sex.wrap, arrived.wrap, notes.wrap, h("div", { class: "field" }, register), err.el, kept);

  const dueOnlyId = "due-only";
  const dueOnly = h("input", { type: "checkbox", id: dueOnlyId });
  const list = h("div");
  const listErr = errorSlot(null);
  setChildren(root, h("h1", { text: "Fish" }),
    h("section", { class: "card" }, h("h2", { text: "Register a fish" }), form),
    h("section", { class: "card" }, h("h2", { text: "Fish" }),
      h("p", {}, dueOnly, " ", h("label", { for: dueOnlyId, text: "Show only fish that are due (never tested, not queued)" })),
      listErr.el, list));

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!tag.input.value.trim()) { err.show("Tag: enter the fish's tag."); tag.input.focus(); return; }
    await err.run(() => post("/api/fish", clean({ tag: tag.input.value.trim(), holding_tank: tank.input.value, sex: sex.input.value, arrived_on: arrived.input.value, notes: notes.input.value })), register);
    if (!err.failed) {
      tag.input.value = ""; notes.input.value = "";
      // holding tank and arrival usually stay the same for a group of fish: kept, and said so
      const same = [tank.input.value && `holding tank ${tank.input.value}`, arrived.input.value && `arrival ${arrived.input.value}`, sex.input.value && `sex ${sex.input.value}`].filter(Boolean);
      if (same.length) {
        const clear = h("button", { type: "button", class: "small", text: "Clear them" });
        clear.addEventListener("click", () => { tank.input.value = ""; arrived.input.value = ""; sex.input.value = ""; kept.hidden = true; tag.input.focus(); });
        setChildren(kept, `Kept for the next fish: ${same.join(", ")}. `, clear);
        kept.hidden = false;
      } else kept.hidden = true;
      load(); tag.input.focus();
    }
  });
  dueOnly.addEventListener("change", () => load());

  async function load() {
    let fish, due;
    try { [fish, due] = await Promise.all([get("/api/fish"), get("/api/fish?due=true")]); } catch (e) { listErr.show(e); return; }
    listErr.clear();
    const dueIds = new Set(due.map((f) => f.id));
    const rows = dueOnly.checked ? due : fish;
    if (!rows.length) { setChildren(list, h("p", { class: "muted", text: dueOnly.checked ? "No fish is due." : "No fish registered yet." })); return; }
    setChildren(list, h("table", {},
      h("caption", { text: dueOnly.checked ? `Fish due, oldest arrival first (${rows.length})` : `All fish (${rows.length}); ${due.length} due` }),
      h("thead", {}, h("tr", {}, ...["Tag", "Holding tank", "Sex", "Arrived on", "Notes", "Due", "Body size (mm), measured", "Actions"].map((c) => h("th", { scope: "col", text: c })))),
      h("tbody", {}, ...rows.map((f) => fishRow(f, dueIds.has(f.id))))));
  }

  function fishRow(f, isDue) {
    const tr = h("tr");
    const edit = h("button", { type: "button", class: "small", text: "Edit", "aria-label": `Edit fish ${f.tag}` });
    const remove = h("button", { type: "button", class: "small", text: "Delete", "aria-label": `Delete fish ${f.tag}` });
    const addSize = h("button", { type: "button", class: "small", text: "Add size", "aria-label": `Add body size of fish ${f.tag}` });
    const rowErr = errorSlot(edit);
    const size = f.body_size_mm ?? f.standard_length_mm ?? f.latest_body_size_mm ?? (Array.isArray(f.body_sizes) && f.body_sizes.length ? f.body_sizes[f.body_sizes.length - 1].standard_length_mm : null);
    setChildren(tr,
      h("td", { class: "tag", text: f.tag }), h("td", { text: f.holding_tank ?? "" }), h("td", { text: f.sex ?? "not recorded", class: f.sex ? null : "muted" }),
      h("td", { text: f.arrived_on ?? "" }), h("td", { class: "notes", text: f.notes ?? "" }),
      h("td", { text: isDue ? "yes" : f.trial_id ? `no (trial #${f.trial_id}, ${f.trial_status})` : "no" }),
      h("td", { text: size === null || size === undefined ? "–" : `${size}${f.standard_length_measured_at ? ` (${when(f.standard_length_measured_at)})` : ""}` }),
      h("td", { class: "actions" }, edit, " ", addSize, " ", remove, rowErr.el));
    remove.addEventListener("click", async () => {
      if (!window.confirm(`Delete fish ${f.tag}? This cannot be undone.`)) return;
      await rowErr.run(() => del(`/api/fish/${f.id}`), remove);
      if (!rowErr.failed) load();
    });
    edit.addEventListener("click", () => editRow(tr, f));
    addSize.addEventListener("click", () => sizeRow(tr, f));
    return tr;
  }

  function editRow(tr, f) {
    const t = field("Tag", { value: f.tag });
    const ht = field("Holding tank", { value: f.holding_tank ?? "" });
    const sx = field("Sex", { kind: "select", options: SEX, value: f.sex ?? "" });
    const ar = field("Arrived on", { type: "date", value: f.arrived_on ?? "" });
    ar.input.max = today();
    const nt = field("Notes", { kind: "textarea", value: f.notes ?? "" });
    const save = h("button", { type: "submit", class: "primary", text: "Save changes" });
    const cancel = h("button", { type: "button", text: "Cancel" });
    const e = errorSlot(save);
    const form = h("form", { novalidate: true, class: "grid-form", "aria-label": `Edit fish ${f.tag}` }, t.wrap, ht.wrap, sx.wrap, ar.wrap, nt.wrap, h("div", { class: "field" }, save, " ", cancel), e.el);
    setChildren(tr, h("td", { colspan: 8 }, form));
    cancel.addEventListener("click", () => load());
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      await e.run(() => patch(`/api/fish/${f.id}`, { tag: t.input.value.trim(), holding_tank: ht.input.value || null, sex: sx.input.value || null, arrived_on: ar.input.value || null, notes: nt.input.value || null }), save);
      if (!e.failed) load();
    });
    t.input.focus();
  }

  function sizeRow(tr, f) {
    const mmInput = lengthInput(`size-${f.id}`);
    const mm = { input: mmInput, wrap: h("div", { class: "field" }, h("label", { for: mmInput.id, text: "Standard length (mm)" }), mmInput) };
    const save = h("button", { type: "submit", class: "primary", text: "Save body size" });
    const cancel = h("button", { type: "button", text: "Cancel" });
    const e = errorSlot(save);
    const history = h("p", { class: "muted" });
    const form = h("form", { novalidate: true, class: "inline", "aria-label": `Body size of fish ${f.tag}` }, h("strong", { text: f.tag }), " ", mm.wrap, save, " ", cancel, e.el, history);
    setChildren(tr, h("td", { colspan: 8 }, form));
    get(`/api/fish/${f.id}/body-sizes`).then((sizes) => {
      history.textContent = sizes.length ? `Measured before: ${sizes.map((s) => `${s.standard_length_mm} mm on ${when(s.measured_at)}`).join("; ")}` : "No body size yet.";
    }).catch(() => {});
    cancel.addEventListener("click", () => load());
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const v = parseLength(mm.input.value);
      if (v === null) { e.show(LENGTH_MESSAGE); mm.input.focus(); return; }
      await e.run(() => post(`/api/fish/${f.id}/body-sizes`, { standard_length_mm: v }), save);
      if (!e.failed) load();
    });
    mm.input.focus();
  }

  load();
}

function clean(obj) {
  const out = {};
  for (const [k, v] of Object.entries(obj)) if (v !== "" && v !== null && v !== undefined) out[k] = v;
  return out;
}
