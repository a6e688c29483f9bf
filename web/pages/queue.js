// Queue page: per experiment, its progress (trials per mode, fish left), the trials running, queued (move
// up or down, remove) and finished (key figures, sortable; re-queue the fish of an aborted trial); queue
// one trial, a batch of the next fish due or a batch of chosen fish, to a tank's queue or to any tank;
// start the next (on the tank it is queued to, else on the tank the panel shows).
import { h, setChildren, field, when, num } from "../dom.js";
import { get, post, errorSlot, meta } from "../api.js";

/** The finished-trials table's columns: [key, header, value(trial), numeric]. */
const FINISHED_COLUMNS = [
  ["id", "Trial", (t) => t.id, true],
  ["fish", "Fish", (t) => t.fish_tag ?? "", false],
  ["mode", "Mode", (t) => t.mode, false],
  ["status", "Status", (t) => t.status, false],
  ["follow_total_s", "Total following (s)", (t) => t.summary?.follow_total_s ?? null, true],
  ["approach_count", "Approaches", (t) => t.summary?.approach_count ?? null, true],
  ["avoidance_mean", "Mean avoidance", (t) => t.summary?.avoidance_mean ?? null, true],
  ["ended", "Ended", (t) => t.ended_at ?? "", false],
];

export function trialLink(t) {
  return h("a", { href: `#/trials/${t.id}`, class: "tag", "aria-label": `Trial #${t.id}, fish ${t.fish_tag ?? t.fish_id}, ${t.mode}` },
    `#${t.id} ${t.fish_tag ?? ""}`.trim());
}

export function mount(root, { live }) {
  const body = h("div");
  const pageErr = errorSlot(null);
  setChildren(root, h("h1", { text: "Queue" }), pageErr.el, body);
  let alive = true;
  const sorts = new Map(); // experiment id -> {key, dir}

  let fresh = null;
  const load = () => fresh.load(); // after this page's own change (queue, move, remove)
  const shown = new Map(); // trial id -> "status|excluded" as last fetched

  async function show() {
    let experiments, trials, due, fish, tanks;
    try {
      [experiments, trials, due, fish, tanks] = await Promise.all([get("/api/experiments"), get("/api/trials"), get("/api/fish?due=true"), get("/api/fish"), get("/api/tanks")]);
    } catch (err) {
      pageErr.show(err);
      return;
    }
    if (!alive) return;
    pageErr.clear();
    shown.clear();
    for (const t of trials) shown.set(t.id, `${t.status}|${!!t.excluded}`);
    if (!experiments.length) {
      setChildren(body, h("p", {}, "No experiment yet. ", h("a", { href: "#/experiments", text: "Create one on the Experiments page" }), "."));
      return;
    }
    const running = trials.filter((t) => t.status === "running");
    const open = experiments.filter((ex) => !ex.archived);
    const archived = experiments.filter((ex) => ex.archived);
    const ctx = { due, fish, running, tanks: tanks.map((t) => t.name) };
    // which tank runs what, whichever experiment (a trial on another tank is not "none")
    const tankLine = h("p", { class: "card tanks-running", "aria-label": "What each tank runs" }, h("strong", { text: "Tanks: " }),
      ...tanks.map((tk, k) => {
        const t = running.find((r) => r.tank === tk.name);
        return h("span", { "data-tank": tk.name }, k ? " · " : "", `${tk.name}: `, t ? h("span", {}, "runs ", trialLink(t), ` (${t.mode}, ${t.experiment_name || `experiment ${t.experiment_id}`})`) : "idle");
      }));
    setChildren(body, tankLine,
      ...open.map((ex) => experimentSection(ex, trials.filter((t) => t.experiment_id === ex.id), ctx)),
      archived.length ? h("details", { class: "card archived" }, h("summary", { text: `Archived experiments (${archived.length})` }),
        ...archived.map((ex) => experimentSection(ex, trials.filter((t) => t.experiment_id === ex.id), ctx))) : null);
  }

  function progress(ex, trials, ctx) {
    const counted = trials.filter((t) => t.status !== "aborted");
    // analysed: the results' N, by the same rule (GET /api/experiments: analysed)
    const done = (m) => (ex.analysed || {})[m] ?? 0;
    const total = (m) => counted.filter((t) => t.mode === m).length;
    const items = ex.modes.map((m) => {
      const n = done(m), all = total(m);
      return h("span", {}, h("strong", { text: m }), `: ${n} analysed of ${all} `,
        h("span", { class: "bar", role: "img", "aria-label": `${n} of ${all}` }, h("span", { style: `width: ${all ? Math.round((100 * n) / all) : 0}%` })));
    });
    const aborted = trials.filter((t) => t.status === "aborted" && t.started_at).length;
    const left = counted.filter((t) => meta.finished_statuses.includes(t.status)).length - ex.modes.reduce((a, m) => a + done(m), 0);
    return h("p", { class: "progress", "aria-label": `Progress of ${ex.name}` }, ...items,
      h("span", { text: `fish left (never tested, not queued): ${ctx.due.length} of ${ctx.fish.length}` }),
      aborted ? h("span", { class: "muted", text: `aborted (not counted): ${aborted}` }) : null,
      left > 0 ? h("a", { class: "muted", href: `#/experiments/${ex.id}/results`, text: `finished but not analysed: ${left} (see the results)` }) : null);
  }

  function experimentSection(ex, trials, ctx) {
    const { due } = ctx;
    const queued = trials.filter((t) => t.status === "queued").sort((a, b) => (a.queue_position ?? 0) - (b.queue_position ?? 0));
    const active = trials.filter((t) => t.status === "running");
    // a trial taken off the queue never ran: not a finished trial
    const finished = trials.filter((t) => t.status !== "queued" && t.status !== "running" && !(t.status === "aborted" && !t.started_at));

    // queue one trial
    const fishSel = field("Fish", { kind: "select", name: "fish_id", options: [["", "next fish due"], ...due.map((f) => [String(f.id), f.tag])] });
    const tankOptions = [["", "any tank"], ...ctx.tanks.map((n) => [n, n])];
    const tankSel = field("Queue to tank", { kind: "select", name: "tank", options: tankOptions });
    const withTank = (body, sel) => (sel.input.value ? { ...body, tank: sel.input.value } : body);
    const queueBtn = h("button", { type: "submit", class: "primary", text: "Queue a trial" });
    const queueErr = errorSlot(queueBtn);
    const queueForm = h("form", { novalidate: true, class: "inline", "aria-label": `Queue a trial in ${ex.name}` }, fishSel.wrap, tankSel.wrap, queueBtn, queueErr.el);
    queueForm.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = withTank(fishSel.input.value ? { fish_id: Number(fishSel.input.value) } : {}, tankSel);
      await queueErr.run(() => post(`/api/experiments/${ex.id}/trials`, body), queueBtn);
      if (!queueErr.failed) load();
    });

    // queue a batch: the next N fish due, or the fish ticked
    const count = field("Number of trials", { type: "number", name: "count", value: 2, min: 1, max: 100, step: 1 });
    const batchTank = field("Queue to tank", { kind: "select", name: "tank", options: tankOptions });
    const picks = due.map((f) => {
      const box = h("input", { type: "checkbox", id: `pick-${ex.id}-${f.id}`, value: String(f.id) });
      return { f, box, el: h("label", { for: box.id }, box, " ", h("span", { class: "tag", text: f.tag })) };
    });
    const batchBtn = h("button", { type: "submit", text: "Queue a batch" });
    const batchErr = errorSlot(batchBtn);
    const pickNote = h("span", { class: "hint" });
    const updatePickNote = () => {
      const n = picks.filter((p) => p.box.checked).length;
      pickNote.textContent = n ? `${n} fish ticked: the batch queues them (in this order), not the number above.` : "None ticked: the batch takes the next fish due.";
    };
    picks.forEach((p) => p.box.addEventListener("change", updatePickNote));
    updatePickNote();
    const batchForm = h("form", { novalidate: true, class: "inline", "aria-label": `Queue a batch in ${ex.name}` }, count.wrap, batchTank.wrap,
      due.length ? h("fieldset", {}, h("legend", { text: "Or choose the fish" }), h("div", { class: "fish-picks" }, ...picks.map((p) => p.el)), pickNote) : null,
      batchBtn, batchErr.el);
    batchForm.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const ids = picks.filter((p) => p.box.checked).map((p) => p.f.id);
      if (ids.length) {
        await batchErr.run(() => post(`/api/experiments/${ex.id}/trials/batch`, withTank({ fish_ids: ids }, batchTank)), batchBtn);
      } else {
        const n = Number(count.input.value);
        if (!Number.isInteger(n) || n < 1) { batchErr.show("Number of trials: enter a whole number of at least 1."); return; }
        await batchErr.run(() => post(`/api/experiments/${ex.id}/trials/batch`, withTank({ count: n }, batchTank)), batchBtn);
      }
      if (!batchErr.failed) load();
    });

    // start the next: on the tank it is queued to, else on the tank the panel shows
    const next = queued[0];
    const startTank = next ? (next.queued_tank ?? live.tank) : live.tank;
    const running = ctx.running.find((t) => t.tank === startTank);
    const startBtn = h("button", { type: "button", class: "primary", text: "Start next trial", disabled: !queued.length || !!running });
    const startErr = errorSlot(startBtn);
    startBtn.addEventListener("click", async () => {
      await startErr.run(() => post(`/api/trials/${next.id}/start`, { tank: startTank }), startBtn);
      if (!startErr.failed) { live.setTank(startTank); location.hash = "#/live"; }
    });
    const startNote = running ? `Trial #${running.id} is running on tank ${startTank}; start the next one there when it has ended.`
      : (next ? `Next: trial #${next.id} (${next.fish_tag}, ${next.mode}) on tank ${startTank}${next.queued_tank ? "" : " (queued to any tank: the tank the panel shows)"}.` : "Nothing queued.");

    return h("section", { class: `card${ex.archived ? " archived" : ""}`, "aria-label": `Experiment ${ex.name}` },
      h("h2", {}, h("span", { text: ex.name }), " ", h("span", { class: "muted", text: ex.kind === "pretrial" ? "(pre-trials, competent only)" : `(competent vs ${ex.control_mode})` }),
        " ", h("a", { href: `#/experiments/${ex.id}/results`, class: "small", text: "results" })),
      progress(ex, trials, ctx),
      ex.archived ? h("p", { class: "muted", text: "Archived: take it out of the archive on the Experiments page to queue trials." })
        : h("div", { class: "forms" }, queueForm, batchForm),
      ex.archived ? null : h("div", { class: "controls" }, startBtn, h("span", { class: "muted", text: " " + startNote }), startErr.el),
      runningTable(active, ctx.running), queuedTable(queued), finishedTable(ex, finished, due));
  }

  function runningTable(trials, everywhere) {
    if (!trials.length) {
      // nothing of this experiment runs; what runs elsewhere is said, by tank
      const others = everywhere.map((t) => `tank ${t.tank} runs #${t.id} of ${t.experiment_name || `experiment ${t.experiment_id}`}`);
      return h("p", { class: "muted", text: others.length ? `Running: none of this experiment's trials (${others.join("; ")}).` : "Running: none." });
    }
    return h("table", {},
      h("caption", { text: `Running (${trials.length})` }),
      h("thead", {}, h("tr", {}, ...["Trial", "Fish", "Mode", "Tank", "Status", "Started"].map((c) => h("th", { scope: "col", text: c })))),
      h("tbody", {}, ...trials.map((t) => h("tr", {},
        h("td", {}, trialLink(t)), h("td", { class: "tag", text: String(t.fish_tag ?? t.fish_id ?? "–") }), h("td", { text: t.mode }), h("td", { text: t.tank }),
        h("td", {}, h("span", { class: `status status-${t.status}`, text: t.status })), h("td", { text: when(t.started_at) })))));
  }

  function queuedTable(trials) {
    if (!trials.length) return h("p", { class: "muted", text: "Queued: none." });
    return h("table", {},
      h("caption", { text: `Queued (${trials.length})` }),
      h("thead", {}, h("tr", {}, ...["Place", "Trial", "Fish", "Mode", "Tank", "Queued", "Change"].map((c) => h("th", { scope: "col", text: c })))),
      h("tbody", {}, ...trials.map((t, k) => {
        const up = h("button", { type: "button", class: "small", text: "Up", disabled: k === 0, "aria-label": `Move trial #${t.id} (${t.fish_tag}) up` });
        const down = h("button", { type: "button", class: "small", text: "Down", disabled: k === trials.length - 1, "aria-label": `Move trial #${t.id} (${t.fish_tag}) down` });
        const remove = h("button", { type: "button", class: "small danger", text: "Remove", "aria-label": `Remove trial #${t.id} (${t.fish_tag}) from the queue` });
        const err = errorSlot(up);
        const move = (pos) => err.run(async () => { await post(`/api/trials/${t.id}/move`, { position: pos }); load(); });
        up.addEventListener("click", () => move(t.queue_position - 1));
        down.addEventListener("click", () => move(t.queue_position + 1));
        remove.addEventListener("click", async () => {
          if (!window.confirm(`Remove trial #${t.id} (fish ${t.fish_tag}, ${t.mode}) from the queue? The fish becomes due again.`)) return;
          await err.run(() => post(`/api/trials/${t.id}/abort`), remove);
          if (!err.failed) load();
        });
        return h("tr", {}, h("td", { text: String(t.queue_position ?? k + 1) }), h("td", {}, trialLink(t)),
          h("td", { class: "tag", text: String(t.fish_tag ?? t.fish_id ?? "–") }), h("td", { text: t.mode }),
          h("td", { class: t.queued_tank ? null : "muted", text: t.queued_tank ?? "any" }),
          h("td", { text: when(t.created_at) }), h("td", { class: "actions" }, up, " ", down, " ", remove, err.el));
      })));
  }

  function finishedTable(ex, trials, due) {
    if (!trials.length) return h("p", { class: "muted", text: "Finished: none." });
    const sort = sorts.get(ex.id) || { key: "id", dir: 1 };
    const col = FINISHED_COLUMNS.find((c) => c[0] === sort.key) || FINISHED_COLUMNS[0];
    const rows = trials.slice().sort((a, b) => {
      const x = col[2](a), y = col[2](b);
      if (x === null && y === null) return 0;
      if (x === null) return 1; // missing values last, both ways
      if (y === null) return -1;
      return (x < y ? -1 : x > y ? 1 : 0) * sort.dir;
    });
    const dueIds = new Set(due.map((f) => f.id));
    const table = h("table", { class: "finished" },
      h("caption", { text: `Finished (${trials.length})` }),
      h("thead", {}, h("tr", {}, ...FINISHED_COLUMNS.map(([key, label, , numeric]) => {
        const active = key === sort.key;
        const btn = h("button", { type: "button", class: "sort", text: `${label}${active ? (sort.dir > 0 ? " ▲" : " ▼") : ""}` });
        btn.addEventListener("click", () => { sorts.set(ex.id, { key, dir: active ? -sort.dir : 1 }); table.replaceWith(finishedTable(ex, trials, due)); });
        return h("th", { scope: "col", class: numeric ? "num" : null, "aria-sort": active ? (sort.dir > 0 ? "ascending" : "descending") : "none" }, btn);
      }), h("th", { scope: "col", text: "" }))),
      h("tbody", {}, ...rows.map((t) => {
        const s = t.summary;
        let requeue = null;
        if (t.status === "aborted" && dueIds.has(t.fish_id) && !ex.archived) {
          const b = h("button", { type: "button", class: "small", text: "Re-queue the fish", "aria-label": `Re-queue fish ${t.fish_tag} (trial #${t.id} was aborted)` });
          const err = errorSlot(b);
          b.addEventListener("click", async () => { await err.run(() => post(`/api/experiments/${ex.id}/trials`, { fish_id: t.fish_id }), b); if (!err.failed) load(); });
          requeue = h("span", {}, b, err.el);
        }
        return h("tr", {}, h("td", {}, trialLink(t)), h("td", { class: "tag", text: String(t.fish_tag ?? t.fish_id ?? "–") }), h("td", { text: t.mode }),
          h("td", {}, h("span", { class: `status status-${t.status}`, text: t.status })),
          h("td", { class: "num", text: s ? num(s.follow_total_s, 1) : "–" }), h("td", { class: "num", text: s ? String(s.approach_count ?? "–") : "–" }),
          h("td", { class: "num", text: s ? num(s.avoidance_mean, 3) : "–" }), h("td", { text: when(t.ended_at) }), h("td", {}, requeue));
      })));
    return table;
  }

  // fetched again when the service is back after a loss, when a trial starts, ends or is excluded on any
  // tank, and at every queue edit made anywhere (queued, moved, taken off the queue: a "queue" record) (a
  // trial's change this page shows already is not fetched again)
  fresh = live.keepFresh(show, {
    concerns: (c) => c.change === "trial" || c.change === "queue",
    known: (c) => c.change === "trial" && shown.get(c.trial_id) === `${c.status}|${!!c.excluded}`,
  });
  return () => { alive = false; fresh.stop(); };
}
