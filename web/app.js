// The panel's entry: hash routing, the one live connection, the connection badge and the global
// notices (the body size request after a trial ends).
import { h, setChildren } from "./dom.js";
import { getToken, loadMeta, meta, setToken } from "./api.js";
import { askBodySize, measurable, askForUnmeasured, bodySizeMeasured } from "./bodysize.js";
import { installPromptBanner } from "./prompts.js";
import { LiveConnection } from "./live_connection.js";
import * as livePage from "./pages/live.js";
import * as queuePage from "./pages/queue.js";
import * as fishPage from "./pages/fish.js";
import * as experimentsPage from "./pages/experiments.js";
import * as trialPage from "./pages/trial.js";
import * as resultsPage from "./pages/results.js";
import * as tanksPage from "./pages/tanks.js";
import * as replaysPage from "./pages/replays.js";
import { installTankTools } from "./tanks.js";

const live = new LiveConnection();
window.tankside = { live, stats: live.stats };

const ROUTES = [
  [/^#\/live$/, livePage, "live"],
  [/^#\/queue$/, queuePage, "queue"],
  [/^#\/fish$/, fishPage, "fish"],
  [/^#\/experiments$/, experimentsPage, "experiments"],
  [/^#\/trials\/(\d+)$/, trialPage, "queue"],
  [/^#\/experiments\/(\d+)\/results$/, resultsPage, "experiments"],
  [/^#\/tanks$/, tanksPage, "tanks"],
  [/^#\/replays$/, replaysPage, "replays"],
  [/^#\/replays\/([^/]+)$/, replaysPage, "replays"],
  [/^#\/tanks\/([^/]+)$/, tanksPage, "tanks"],
];

let unmount = null;

function route() {
  const hash = location.hash || "#/live";
  let match = null;
  for (const [re, page, nav] of ROUTES) {
    const m = hash.match(re);
    if (m) { match = { page, nav, params: m.slice(1) }; break; }
  }
  const main = document.getElementById("main");
  if (unmount) { try { unmount(); } catch (err) { console.error(err); } unmount = null; }
  setChildren(main);
  if (!match) {
    main.appendChild(h("section", {}, h("h1", { text: "Page not found" }), h("p", {}, "There is no page at this address. ", h("a", { href: "#/live", text: "Go to the live page" }), ".")));
    return;
  }
  document.body.dataset.page = match.nav === "live" && /^#\/live/.test(hash) ? "live" : match.nav;
  for (const a of document.querySelectorAll("nav a")) {
    if (a.dataset.page === match.nav) a.setAttribute("aria-current", "page"); else a.removeAttribute("aria-current");
  }
  unmount = match.page.mount(main, { live, params: match.params }) || null;
  // no focus moved into the page: Tab goes the document's way, the header, the notices (a body-size
  // field), then the page ("Skip to content" jumps to it); focusing <main> here put both after the page
}

// --- connection badge --------------------------------------------------------------------------------
const connEl = document.getElementById("connection");
let connTimer = null;
function showConnection({ status, retryAt }) {
  clearInterval(connTimer);
  connEl.className = `connection ${status}`;
  if (status === "connected") {
    setChildren(connEl, "Live: connected");
  } else if (status === "disconnected") {
    const button = h("button", { type: "button", class: "small", onclick: () => live.reconnectNow(), text: "Reconnect now" });
    const text = h("span");
    const tick = () => { text.textContent = `Live connection lost: reconnecting in ${Math.max(0, Math.ceil((retryAt - Date.now()) / 1000))} s `; };
    tick();
    connTimer = setInterval(tick, 500);
    setChildren(connEl, text, button);
  } else {
    setChildren(connEl, status === "reconnecting" ? "Reconnecting…" : "Connecting…");
  }
  document.body.classList.toggle("offline", status !== "connected");
  if (status === "connected") {
    // errors that said "cannot reach the service" are no longer true
    for (const el of document.querySelectorAll(".error[data-network]")) { el.textContent = ""; el.hidden = true; delete el.dataset.network; }
  }
}
live.on("status", (s) => { if (s.status) showConnection(s); });

live.on("trial", (trial) => {
  if (trial && measurable(trial)) askBodySize(trial);
});
// the notices (e.g. the body-size question) take height from the tank, not the tank's lower edge off screen
const noticesEl = document.getElementById("notices");
if (noticesEl && window.ResizeObserver) {
  new ResizeObserver(() => {
    document.documentElement.style.setProperty("--notices-h", `${noticesEl.children.length ? noticesEl.offsetHeight : 0}px`);
    window.dispatchEvent(new Event("resize")); // the canvases fit their new size
  }).observe(noticesEl);
}
// what a fresh page would ask, an open page asks too: at each open of the stream (the first, and back after a
// loss, e.g. the service restarted and a trial was interrupted) and when a trial ends on any tank, also one
// this page does not follow (its "record" message; the followed tank's own "trial" message asked already)
live.on("opened", () => askForUnmeasured());
live.on("record", (c) => {
  if (c.change === "trial" && meta.finished_statuses.includes(c.status) && c.status !== "aborted") askForUnmeasured({ trialId: c.trial_id });
});
live.on("body-size", (m) => bodySizeMeasured(m)); // measured in another tab: the question goes here too

// --- access token ----------------------------------------------------------------------------------------
const tokenForm = document.getElementById("token-form");
const tokenInput = document.getElementById("token-input");
tokenInput.value = getToken();
tokenForm.addEventListener("submit", (ev) => {
  ev.preventDefault();
  setToken(tokenInput.value.trim());
  tokenForm.appendChild(h("span", { class: "ok", text: " Saved." }));
});

if (!location.hash) history.replaceState(null, "", "#/live");
try {
  await loadMeta(); // the names every page uses (GET /api/meta)
  window.addEventListener("hashchange", route);
  installPromptBanner(live);
  installTankTools(live); // the tank switcher and the emergency stop, on every page (web/tanks.js)
  route();
  live.start(); // its first open asks for a body size still to measure ("opened" above)
} catch (err) {
  setChildren(document.getElementById("main"), h("section", {}, h("h1", { text: "The service does not answer" }),
    h("p", { text: `${err.message} Start it (tankside serve) and reload this page.` })));
}
