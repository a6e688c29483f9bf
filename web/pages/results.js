// Results page of one experiment (#/experiments/ID/results): the paper-style comparison first (copyable
// sentences), the body-size t-test and the pooled figures, the paper's figures, then the per-trial table
// (sortable, each row linking to its trial). It reloads by itself when a trial of this experiment ends.
import { h, setChildren, num } from "../dom.js";
import { get, errorSlot, meta, measureLabel } from "../api.js";

const FIGURE_TEXT = {
  avoidance: "Avoidance score over trial time per mode, mean with a 68 % confidence band",
  follow: "Mean follow time over the approach index (first 15) with approach counts; per-trial totals as half-violins",
  approaches: "Approaches needed for following of at least X seconds, with linear regressions and marginals",
  episodes: "Follow episodes over their start time, and episode duration over start time",
  speeds: "Robot and fish speed in approach phases over the approach index; per-trial means",
  carefulness: "Carefulness values per mode against the reference distribution",
};
const TRIAL_COLUMNS = [
  ["trial_id", "Trial"], ["fish_tag", "Fish"], ["mode", "Mode"], ["status", "Status"], ["body_size_mm", "Body size (mm)"],
  ["follow_mean_s", "Mean follow (s)"], ["follow_total_s", "Total following (s)"], ["approach_count", "Approaches"],
  ["avoidance_mean", "Mean avoidance"], ["carefulness_mean", "Mean carefulness"],
];

export function mount(root, { params, live }) {
  const id = Number(params[0]);
  const err = errorSlot(null);
  const title = h("h1", { text: `Results of experiment ${id}` });
  const head = h("div");
  const comparison = h("section", { class: "card", "aria-label": "Comparison" });
  const figures = h("section", { class: "card", "aria-label": "Figures" });
  const trials = h("section", { class: "card", "aria-label": "Trials" });
  // the statuses the results may analyse, and the default ones: GET /api/meta (controller/statuses.py)
  const defaults = meta.default_included_statuses;
  const finished = new Set(meta.finished_statuses);
  const include = new Set(defaults);
  const boxes = meta.includable_statuses.map((s) => {
    const input = h("input", { type: "checkbox", id: `include-${s}`, checked: include.has(s), onchange: () => { if (input.checked) include.add(s); else include.delete(s); if (!include.size) { include.add(s); input.checked = true; } load(); } });
    return h("label", { for: `include-${s}`, class: "inline" }, input, ` ${s}`);
  });
  setChildren(root, title, err.el, head,
    h("fieldset", { class: "card" }, h("legend", { text: "Trials analysed (aborted trials never are)" }), ...boxes),
    comparison, figures, trials);
  let alive = true;
  let version = 0;
  let sort = { key: "trial_id", dir: 1 };
  let last = null;

  const query = () => (include.size === defaults.length && defaults.every((s) => include.has(s)) ? "" : `include=${[...include].join(",")}`);

  let fresh = null;
  const load = () => fresh.load(); // after a change of what is analysed (the boxes above)

  async function show() {
    let res;
    const q = query();
    try { res = await get(`/api/experiments/${id}/results${q ? `?${q}` : ""}`); } catch (e) { err.show(e); return; }
    if (!alive) return;
    err.clear();
    version += 1;
    last = res;
    const ex = res.experiment;
    title.textContent = `Results of ${ex.name}`;
    document.title = `Results of ${ex.name} · Tankside`;
    renderHead(res);
    renderComparison(res);
    renderFigures(res, q);
    renderTrials(res);
  }

  function renderHead(res) {
    const ex = res.experiment;
    const n = Object.entries(res.N).map(([m, k]) => `${m}: N=${k}`).join(", ");
    const what = ex.kind === "pretrial" ? "Pre-trials (competent mode only)" : `Competent vs ${ex.control_mode}`;
    setChildren(head, h("section", { class: "card" },
      h("p", {}, `${what} · ${n} · `, h("a", { href: "#/experiments", text: "all experiments" })),
      res.message ? h("p", { class: "notice", role: "status", text: res.message }) : null,
      res.left_out.length ? h("details", { open: res.left_out.some((r) => r.excluded) }, h("summary", { text: `${res.left_out.length} trial(s) left out` }),
        h("ul", {}, ...res.left_out.map((r) => h("li", {}, h("a", { href: `#/trials/${r.trial_id}`, text: `Trial #${r.trial_id}` }), ` (${r.status}${r.excluded ? ", excluded" : ""}): ${r.reason}`)))) : null,
      h("p", {}, h("a", { class: "button", href: res.links.csv, download: `experiment-${ex.id}-trials.csv`, text: "Download trials.csv" }), " ",
        h("a", { class: "button", href: res.links.archive, download: `experiment-${ex.id}.zip`, text: "Download the archive (tracks, CSV, results, report)" }))));
  }

  function copyButton(text, label) {
    const b = h("button", { type: "button", class: "small", "aria-label": label, text: "Copy" });
    b.addEventListener("click", async () => {
      try { await navigator.clipboard.writeText(text); b.textContent = "Copied"; } catch { b.textContent = "Select the text to copy"; }
    });
    return b;
  }

  function renderComparison(res) {
    const rows = Object.entries(res.comparison || {});
    const parts = [h("h2", { text: "Comparison" })];
    if (!rows.length) {
      parts.push(h("p", { class: "muted", text: res.experiment.kind === "pretrial" ? "A pre-trial has one mode: nothing to compare." : res.message || "Nothing to compare yet." }));
    } else {
      const names = res.modes;
      parts.push(h("table", { class: "comparison" },
        h("caption", { text: `Two-sided Mann-Whitney U, median [min max]; CLES = P(${names[0]} > ${names[1]}) + 0.5 P(=)` }),
        h("thead", {}, h("tr", {}, h("th", { scope: "col", text: "Measure" }), h("th", { scope: "col", text: "Result (as the paper prints it)" }), h("th", { scope: "col", text: "" }))),
        h("tbody", {}, ...rows.map(([key, c]) => {
          const label = measureLabel(key);
          const text = c.text || c.missing;
          return h("tr", {}, h("th", { scope: "row", text: label }), h("td", {}, c.text ? h("code", { text }) : h("span", { class: "muted", text })),
            h("td", {}, c.text ? copyButton(`${label}: ${text}`, `Copy the ${label} result`) : null));
        }))));
    }
    const body = res.body_size_t;
    if (body) parts.push(h("p", {}, "Body size (standard length), unpaired t-test: ", body.text ? h("code", { text: body.text }) : h("span", { class: "muted", text: body.missing })));
    if (res.pooled && res.pooled.text) parts.push(h("p", { text: `Pooled: ${res.pooled.text}.` }));
    if (res.reference_distribution) {
      parts.push(h("table", { class: "reference" }, h("caption", { text: `Reference distribution of carefulness (mean ${num(res.reference_mean, 3)})` }),
        h("thead", {}, h("tr", {}, h("th", { scope: "col", text: "Interval" }), h("th", { scope: "col", text: "Normalised frequency" }))),
        h("tbody", {}, ...res.reference_distribution.map((f, i) => h("tr", {}, h("td", { text: `${i ? "(" : "["}${(i / 10).toFixed(1)}, ${((i + 1) / 10).toFixed(1)}]` }), h("td", { text: num(f, 6) }))))));
    }
    const perIndex = (res.follow_by_approach_t || []).filter((r) => r.N1 || r.N2);
    if (perIndex.length) {
      parts.push(h("details", {}, h("summary", { text: "Follow time after the k-th approach, Student t per approach index" }),
        h("table", {}, h("thead", {}, h("tr", {}, ...["k", "N1/N2", `mean ${res.modes[0]} (s)`, `mean ${res.modes[1]} (s)`, "t"].map((c) => h("th", { scope: "col", text: c })))),
          h("tbody", {}, ...perIndex.map((r) => h("tr", {}, h("td", { text: String(r.index) }), h("td", { text: `${r.N1}/${r.N2}` }), h("td", { text: num(r.mean_1, 1) }), h("td", { text: num(r.mean_2, 1) }), h("td", { text: r.text || "–" })))))));
    }
    setChildren(comparison, ...parts);
  }

  function renderFigures(res, q) {
    const sep = q ? `?${q}&` : "?";
    setChildren(figures, h("h2", { text: "Figures" }), h("div", { class: "figures" },
      ...Object.entries(res.links.figures).map(([name, url]) => {
        const base = url.split("?")[0];
        return h("figure", { class: "figure", id: `figure-${name}` },
          h("img", { src: `${base}${sep}v=${version}`, alt: FIGURE_TEXT[name] || name, loading: "lazy" }),
          h("figcaption", {}, FIGURE_TEXT[name] || name, " · ", h("a", { href: `${base}${sep}v=${version}`, target: "_blank", text: "SVG" }), " · ",
            h("a", { href: `${base.replace(/\.svg$/, ".png")}${q ? `?${q}` : ""}`, target: "_blank", text: "PNG" })));
      })));
  }

  function renderTrials(res) {
    const rows = [...res.trials].sort((a, b) => {
      const x = a[sort.key], y = b[sort.key];
      if (x === y) return 0;
      if (x === null || x === undefined) return 1;
      if (y === null || y === undefined) return -1;
      return (x < y ? -1 : 1) * sort.dir;
    });
    const header = TRIAL_COLUMNS.map(([key, label]) => {
      const active = sort.key === key;
      return h("th", { scope: "col", "aria-sort": active ? (sort.dir > 0 ? "ascending" : "descending") : "none" },
        h("button", { type: "button", class: "sort", text: label, onclick: () => { sort = { key, dir: active ? -sort.dir : 1 }; renderTrials(last); } }));
    });
    const cell = (r, key) => {
      const v = r[key];
      if (key === "trial_id") return h("td", {}, h("a", { href: `#/trials/${v}`, text: `Trial #${v}` }));
      return h("td", { text: typeof v === "number" ? (Number.isInteger(v) ? String(v) : num(v, 3)) : String(v ?? "–") });
    };
    setChildren(trials, h("h2", { text: `Trials (${rows.length})` }),
      rows.length ? h("div", { class: "scroll" }, h("table", { class: "trials" }, h("caption", { text: "Analysed trials; select a column to sort" }),
        h("thead", {}, h("tr", {}, ...header)), h("tbody", {}, ...rows.map((r) => h("tr", {}, ...TRIAL_COLUMNS.map(([k]) => cell(r, k)))))))
        : h("p", { class: "muted", text: "No analysed trial yet." }));
  }

  // fetched again when the service is back after a loss, when a trial of this experiment ends or is excluded
  // or included again (on any tank), and when one of its fish is measured
  fresh = live.keepFresh(show, {
    concerns: (c) => (c.change === "body_size" ? !last || last.trials.some((r) => r.fish_tag === c.fish_tag)
      : c.change === "trial" && c.experiment_id === id && finished.has(c.status)),
  });
  return () => { alive = false; fresh.stop(); };
}
