// Trial page: the per-trial summary, the recorded traces and paths, the events, the track file.
import { h, setChildren, when, num } from "../dom.js";
import { get, errorSlot } from "../api.js";
import { TankView } from "../tank.js";
import { ScoreChart, leadIntervals } from "../charts.js";
import { askBodySize, measurable } from "../bodysize.js";

const SUMMARY_LABELS = {
  mode: "Mode",
  status: "Status",
  fish: "Fish (in the track)",
  frequency_hz: "Frame rate (Hz)",
  file_duration_s: "Recorded (s)",
  duration_s: "Trial duration (s)",
  left_start_box_s: "Time to leave the start box (s)",
  follow_episodes: "Follow episodes (start–end, s)",
  follow_count: "Follow episodes",
  follow_total_s: "Total following (s)",
  follow_mean_s: "Mean follow episode (s)",
  approach_count: "Approach phases",
  approaches_before_follow: "Approaches before following",
  follow_before_approaches_s: "… counted until this much following (s)",
  approach_duration_mean_s: "Mean approach duration (s)",
  follow_by_approach_s: "Following after each approach (s)",
  avoidance_mean: "Mean avoidance score",
  carefulness_mean: "Mean carefulness",
  robot_speed_approach_mean: "Mean robot speed in approach (cm/s)",
  fish_speed_approach_mean: "Mean fish speed in approach (cm/s)",
  fish_speed_mean: "Mean fish speed (cm/s)",
};

export function mount(root, { params, live }) {
  const id = Number(params[0]);
  const err = errorSlot(null);
  const head = h("div");
  const summary = h("section", { class: "card", "aria-label": "Summary" });
  const chartBox = h("div", { class: "chart" });
  const canvas = h("canvas", { class: "tank paths", role: "img", "aria-label": "Paths of the fish and the replica over the trial" });
  const events = h("section", { class: "card", "aria-label": "Events" });
  setChildren(root, h("h1", { text: `Trial #${id}` }), err.el, head,
    h("div", { class: "live-grid" },
      h("div", { class: "tank-col" }, h("section", { class: "card" }, h("h2", { text: "Paths" }), canvas, h("p", { class: "legend" }, h("span", { class: "key fish" }), "fish  ", h("span", { class: "key robot" }), "replica"))),
      h("div", { class: "side-col" }, summary)),
    h("section", { class: "card" }, h("h2", { text: "Recorded scores" }), chartBox), events);
  let chart = null;
  const tank = new TankView(canvas);
  tank.setGeometry(live.geometry);
  let alive = true;

  async function load() {
    let trial;
    try { trial = await get(`/api/trials/${id}`); } catch (e) { err.show(e); return; }
    if (!alive) return;
    err.clear();
    setChildren(head, h("section", { class: "card" },
      h("p", {}, "Fish ", h("strong", { text: String(trial.fish_tag ?? trial.fish_id ?? "–") }), " · mode ", h("strong", { text: trial.mode }),
        " · status ", h("span", { class: `status status-${trial.status}`, text: trial.status }), " · experiment ", h("span", { text: String(trial.experiment_id) })),
      h("p", { class: "muted", text: `Queued ${when(trial.created_at)} · started ${when(trial.started_at)} · ended ${when(trial.ended_at)}` }),
      trial.track_available ? h("p", {}, h("a", { href: `/api/trials/${id}/track`, download: `trial-${id}.hdf5`, class: "button", text: "Download the track file" })) : h("p", { class: "muted", text: "No track file (yet)." }),
      measurable(trial) ? h("p", {}, h("button", { type: "button", text: "Enter body size", onclick: () => askBodySize(trial) })) : null));
    renderSummary(trial.summary, trial.status);
    renderEvents(trial.events || []);
    if (trial.track_available || trial.status === "running") loadTrace();
  }

  function renderSummary(s, status) {
    if (!s) { setChildren(summary, h("h2", { text: "Summary" }), h("p", { class: "muted", text: status === "aborted" ? "Aborted trials are not analysed." : "No summary yet: it is computed when the trial ends." })); return; }
    const rows = [];
    const notes = Array.isArray(s.notes) ? s.notes : [];
    for (const [k, v] of Object.entries(s)) {
      if (k === "notes" || (v !== null && typeof v === "object" && !Array.isArray(v))) continue;
      const label = SUMMARY_LABELS[k] || k.replaceAll("_", " ");
      const text = typeof v === "number" ? (Number.isInteger(v) ? String(v) : num(v, 3)) : Array.isArray(v) ? v.map((x) => (Array.isArray(x) ? `${num(x[0], 1)}–${num(x[1], 1)}` : String(x))).join(", ") || "none" : String(v ?? "–");
      rows.push(h("tr", {}, h("th", { scope: "row", text: label }), h("td", { text })));
    }
    setChildren(summary, h("h2", { text: "Summary" }), h("table", { class: "summary" }, h("tbody", {}, ...rows)),
      notes.length ? h("ul", { class: "notes" }, ...notes.map((n) => h("li", { text: String(n) }))) : null);
  }

  function renderEvents(evs) {
    setChildren(events, h("h2", { text: `Events (${evs.length})` }),
      evs.length ? h("div", { class: "scroll" }, h("table", {}, h("thead", {}, h("tr", {}, ...["t (s)", "type", "text"].map((c) => h("th", { scope: "col", text: c })))),
        h("tbody", {}, ...evs.map((e) => h("tr", {}, h("td", { text: num(e.t_s, 2) }), h("td", { text: e.type }), h("td", { text: e.text }))))))
        : h("p", { class: "muted", text: "No events." }));
  }

  async function loadTrace() {
    let tr;
    try { tr = await get(`/api/trials/${id}/trace`); } catch (e) { chartBox.textContent = e.message; return; }
    if (!alive || !tr || !Array.isArray(tr.t_s)) return;
    if (!chart) chart = new ScoreChart(chartBox, { threshold: live.geometry?.follow_threshold ?? 0.4 });
    chart.update({ t: tr.t_s, c: tr.carefulness, e: tr.avoidance_score, o: tr.follow_score, lead: leadIntervals(tr.t_s, tr.phase || []) });
    const fish = firstPath(tr.fish_xy);
    const robot = firstPath(tr.robot_xy);
    tank.drawPaths(fish, robot);
  }

  load();
  return () => { alive = false; if (chart) chart.destroy(); };
}

/** [[x, y], ...] from [[x, y], ...], [[[x, y], ...] per fish] or {x: [...], y: [...]}. */
function firstPath(p) {
  if (!p) return [];
  if (Array.isArray(p.x) && Array.isArray(p.y)) return p.x.map((x, i) => [x, p.y[i]]);
  if (Array.isArray(p) && p.length && Array.isArray(p[0]) && Array.isArray(p[0][0])) return p[0];
  return Array.isArray(p) ? p : [];
}
