// Replays page (#/replays, #/replays/NAME): track files from elsewhere (robofish HDF5 put into the data
// folder's replays/ folder) replayed like a trial: the tank, the trails and the chart along a time slider.
import { h, setChildren, when } from "../dom.js";
import { get, errorSlot, meta } from "../api.js";
import { TankView, legend as tankLegend } from "../tank.js";
import { ScoreChart, leadIntervals } from "../charts.js";
import { Replay } from "../replay.js";

export function mount(root, { params, live }) {
  const name = params[0] ? decodeURIComponent(params[0]) : null;
  const err = errorSlot(null);
  if (!name) {
    const list = h("div");
    setChildren(root, h("h1", { text: "Replays" }), err.el, list);
    get("/api/replays").then((res) => {
      const files = res.files || [];
      setChildren(list, h("section", { class: "card" },
        h("p", {}, "Track files that are not a trial's (robofish HDF5 files from elsewhere) replay here: put them into ",
          h("code", { text: res.folder }), ". A trial's own track replays on its page."),
        files.length ? h("table", {}, h("caption", { text: `Track files (${files.length})` }),
          h("thead", {}, h("tr", {}, ...["File", "Size", "Changed"].map((c) => h("th", { scope: "col", text: c })))),
          h("tbody", {}, ...files.map((f) => h("tr", {},
            h("td", {}, h("a", { href: `#/replays/${encodeURIComponent(f.name)}`, text: f.name })),
            h("td", { text: `${(f.size_bytes / 1e6).toFixed(1)} MB` }), h("td", { text: when(f.modified_at) })))))
          : h("p", { class: "muted", text: "No track file there yet." })));
    }).catch((e) => err.show(e));
    return undefined;
  }
  const canvas = h("canvas", { class: "tank paths", role: "img", "aria-label": `The tank of ${name}: every individual of the file at the replay's moment, with their paths` });
  const replayBox = h("section", { class: "card", "aria-label": "Replay" }, h("h2", { text: "Replay" }), h("p", { class: "muted", text: "Reading the track file…" }));
  const chartBox = h("div", { class: "chart" });
  const legendBox = h("div");
  setChildren(root, h("h1", { text: `Replay of ${name}` }), err.el,
    h("p", {}, h("a", { href: "#/replays", text: "All track files to replay" })),
    h("div", { class: "live-grid" },
      h("div", { class: "side-col" }, replayBox),
      h("div", { class: "tank-col" }, canvas, legendBox)),
    h("section", { class: "card" }, h("h2", { text: "Recorded scores (Tankside files only)" }), chartBox));
  const tank = new TankView(canvas);
  tank.setGeometry(live.geometry || meta.geometry);
  let replay = null, chart = null, alive = true;
  get(`/api/replays/${encodeURIComponent(name)}/trace`).then((tr) => {
    if (!alive) return;
    chart = new ScoreChart(chartBox, { threshold: meta.geometry?.follow_threshold ?? 0.4 });
    chart.update({ t: tr.t_s, c: tr.carefulness, e: tr.avoidance_score, o: tr.follow_score, lead: leadIntervals(tr.t_s, tr.phase || []) });
    // draw what the file holds: each fish by name, a robot and a start box only if it has them
    tank.setShowBox(tr.start_box !== false);
    const fishes = Array.isArray(tr.fish) ? tr.fish : [];
    const items = fishes.map((f, k) => [k === 0 ? "fish" : `fish-${k}`, `fish ${f.name}`]);
    if (tr.robot) items.push(["robot", `robot ${tr.robot.name}`]);
    if (tr.start_box) items.push(["box", "start box"], ["door", "door"]);
    setChildren(legendBox, tankLegend(items.length ? items : [["fish", "fish"]]),
      tr.notes && tr.notes.length ? h("ul", { class: "notes muted", "aria-label": "What the file holds" }, ...tr.notes.map((n) => h("li", { text: n }))) : null);
    replay = new Replay(tank, chart, tr, tr.events || []);
    setChildren(replayBox, h("h2", { text: "Replay" }), h("p", { class: "muted", text: `${tr.t_s.length} samples, recorded at ${tr.frequency_hz} Hz` }), replay.el);
    replay.setTime(tr.t_s[0] ?? 0); // from the start: the slider at the beginning
  }).catch((e) => { err.show(e); setChildren(replayBox, h("h2", { text: "Replay" }), h("p", { class: "muted", text: "Nothing to replay." })); });
  return () => { alive = false; if (replay) replay.destroy(); if (chart) chart.destroy(); };
}
