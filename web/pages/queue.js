// Queue page: per experiment, the trials queued, running and finished (mode, fish); queue one or a batch;
// start the next.
import { h, setChildren, field, when } from "../dom.js";
import { get, post, errorSlot } from "../api.js";

export function mount(root, { live }) {
  const body = h("div");
  const pageErr = errorSlot(null);
  setChildren(root, h("h1", { text: "Queue" }), pageErr.el, body);
  let alive = true;

  async function load() {
    let experiments, trials, due;
    try {
      [experiments, trials, due] = await Promise.all([get("/api/experiments"), get("/api/trials"), get("/api/fish?due=true")]);
    } catch (err) {
      pageErr.show(err);
      return;
    }
    if (!alive) return;
    pageErr.clear();
    if (!experiments.length) {
      setChildren(body, h("p", {}, "No experiment yet. ", h("a", { href: "#/experiments", text: "Create one on the Experiments page" }), "."));
      return;
    }
    const running = trials.find((t) => t.status === "running");
    setChildren(body, ...experiments.map((ex) => experimentSection(ex, trials.filter((t) => t.experiment_id === ex.id), due, running)));
  }

  function experimentSection(ex, trials, due, running) {
    const queued = trials.filter((t) => t.status === "queued");
    const active = trials.filter((t) => t.status === "running");
    const finished = trials.filter((t) => t.status !== "queued" && t.status !== "running");

    // queue one trial
    const fishSel = field("Fish", { kind: "select", name: "fish_id", options: [["", "next fish due"], ...due.map((f) => [String(f.id), f.tag])] });
    const queueBtn = h("button", { type: "submit", class: "primary", text: "Queue a trial" });
    const queueErr = errorSlot(queueBtn);
    const queueForm = h("form", { novalidate: true, class: "inline", "aria-label": `Queue a trial in ${ex.name}` }, fishSel.wrap, queueBtn, queueErr.el);
    queueForm.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = fishSel.input.value ? { fish_id: Number(fishSel.input.value) } : {};
      await queueErr.run(() => post(`/api/experiments/${ex.id}/trials`, body), queueBtn);
      if (!queueErr.failed) load();
    });

    // queue a batch
    const count = field("Number of trials", { type: "number", name: "count", value: 2, min: 1, max: 100, step: 1 });
    const batchBtn = h("button", { type: "submit", text: "Queue a batch" });
    const batchErr = errorSlot(batchBtn);
    const batchForm = h("form", { novalidate: true, class: "inline", "aria-label": `Queue a batch in ${ex.name}` }, count.wrap, batchBtn, batchErr.el);
    batchForm.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const n = Number(count.input.value);
      if (!Number.isInteger(n) || n < 1) { batchErr.show("Number of trials: enter a whole number of at least 1."); return; }
      await batchErr.run(() => post(`/api/experiments/${ex.id}/trials/batch`, { count: n }), batchBtn);
      if (!batchErr.failed) load();
    });

    // start the next
    const startBtn = h("button", { type: "button", class: "primary", text: "Start next trial", disabled: !queued.length || !!running });
    const startErr = errorSlot(startBtn);
    startBtn.addEventListener("click", async () => {
      await startErr.run(() => post(`/api/trials/${queued[0].id}/start`), startBtn);
      if (!startErr.failed) location.hash = "#/live";
    });
    const startNote = running ? `Trial #${running.id} is running; start the next one when it has ended.` : (queued.length ? `Next: trial #${queued[0].id}.` : "Nothing queued.");

    return h("section", { class: "card", "aria-label": `Experiment ${ex.name}` },
      h("h2", {}, h("span", { text: ex.name }), " ", h("span", { class: "muted", text: `(competent vs ${ex.control_mode})` })),
      h("div", { class: "forms" }, queueForm, batchForm),
      h("div", { class: "controls" }, startBtn, h("span", { class: "muted", text: " " + startNote }), startErr.el),
      trialTable("Running", active), trialTable("Queued", queued), trialTable("Finished", finished));
  }

  function trialTable(caption, trials) {
    if (!trials.length) return h("p", { class: "muted", text: `${caption}: none.` });
    return h("table", {},
      h("caption", { text: `${caption} (${trials.length})` }),
      h("thead", {}, h("tr", {}, ...["Trial", "Fish", "Mode", "Status", "Queued", "Started", "Ended"].map((c) => h("th", { scope: "col", text: c })))),
      h("tbody", {}, ...trials.map((t) => h("tr", {},
        h("td", {}, h("a", { href: `#/trials/${t.id}`, text: `#${t.id}` })),
        h("td", { text: String(t.fish_tag ?? t.fish_id ?? "–") }),
        h("td", { text: t.mode }),
        h("td", {}, h("span", { class: `status status-${t.status}`, text: t.status })),
        h("td", { text: when(t.created_at) }),
        h("td", { text: when(t.started_at) }),
        h("td", { text: when(t.ended_at) })))));
  }

  const off = live.on("trial", () => load());
  load();
  return () => { alive = false; off(); };
}
