// The timeline's prompts for the experimenter (open the door, remove the lid, remove the box), on every
// page: the list with its buttons, a banner above every page but the live one (which shows the same list
// beside the tank), a sound when a prompt falls due (can be muted) and a countdown to the next timed
// prompt. A prompt disappears from every open page the moment it is answered, by anyone: the service
// sends the acknowledgement as an event to every page (live_connection.js drops the prompt). The banner also lists the
// prompts waiting on every other tank, with the tank's name: the service pushes them to every page on its
// live connection (the "prompts" messages, live.labPrompts), nothing is polled.
import { h, setChildren, clock } from "./dom.js";
import { post, errorSlot, meta } from "./api.js";

const MUTE_KEY = "tankside.mute";

export function muted() {
  try { return localStorage.getItem(MUTE_KEY) === "1"; } catch { return false; }
}
function setMuted(v) {
  try { if (v) localStorage.setItem(MUTE_KEY, "1"); else localStorage.removeItem(MUTE_KEY); } catch { /* private mode */ }
}

let audio = null;
/** A short two-tone chime (Web Audio; no file). Counted in window.tankside.chimes. */
export function chime() {
  const stats = window.tankside;
  if (stats) stats.chimes = (stats.chimes || 0) + 1;
  if (muted()) return;
  try {
    audio ||= new AudioContext();
    const t0 = audio.currentTime;
    for (const [i, f] of [[0, 880], [1, 660]]) {
      const osc = audio.createOscillator();
      const gain = audio.createGain();
      osc.frequency.value = f;
      gain.gain.setValueAtTime(0.0001, t0 + i * 0.18);
      gain.gain.exponentialRampToValueAtTime(0.2, t0 + i * 0.18 + 0.02);
      gain.gain.exponentialRampToValueAtTime(0.0001, t0 + i * 0.18 + 0.16);
      osc.connect(gain).connect(audio.destination);
      osc.start(t0 + i * 0.18);
      osc.stop(t0 + i * 0.18 + 0.17);
    }
  } catch { /* no audio device: the banner still shows */ }
}

/**
 * The next timed prompt of the running trial: {kind, text, inS (wall-clock seconds)} or null. The trial's
 * worker says which prompt comes next and when (its "next_prompt" message, and GET /api/live's
 * next_prompt): the panel keeps no copy of the timeline, it only counts down to due_at_s (track time).
 */
export function nextTimedPrompt(live) {
  const trial = live.trial, m = live.last, next = live.nextPrompt;
  if (!trial || !m || !next || next.trial_id !== trial.id || !next.kind || typeof next.due_at_s !== "number") return null;
  if (live.prompts.some((p) => p.kind === next.kind)) return null; // due already: it is waiting
  const speed = (live.live && live.live.sim_speed) || 1;
  const text = next.text || meta.prompts.find((p) => p.kind === next.kind)?.text || next.kind;
  return { kind: next.kind, text, inS: Math.max(0, (next.due_at_s - m.t_s) / speed) };
}

/**
 * Fill `list` (a <ul>) with the pending prompts of `live` and their buttons; `onError` is not needed:
 * each button has its error line beside it. Returns the number shown.
 */
export function renderPromptList(list, live) {
  const trial = live.trial;
  list.replaceChildren();
  if (!trial || !live.prompts.length) {
    list.appendChild(h("li", { class: "muted", text: "No prompt waiting." }));
    return 0;
  }
  const simulated = live.live && live.live.tank === "sim"; // the simulated experimenter answers by itself
  for (const p of live.prompts) {
    if (simulated) {
      list.appendChild(h("li", { class: "prompt" }, h("span", { class: "prompt-text", text: p.text }), " ",
        h("span", { class: "muted", text: "(simulated tank: the simulated experimenter does this)" })));
      continue;
    }
    const btn = h("button", { type: "button", class: "primary", text: meta.prompts.find((q) => q.kind === p.kind).done });
    const err = errorSlot(btn);
    btn.addEventListener("click", () => err.run(async () => {
      try {
        await post(`/api/trials/${trial.id}/events`, { type: p.kind });
      } catch (e) {
        // answered meanwhile by someone else: it is gone, nothing to do
        if (e.status === 409 && !live.prompts.some((q) => q.kind === p.kind)) return;
        throw e;
      }
      live.dropPrompt(p.kind);
    }));
    list.appendChild(h("li", { class: "prompt" }, h("span", { class: "prompt-text", text: p.text }), " ", btn, err.el));
  }
  return live.prompts.length;
}

/** The countdown line ("Next prompt: Remove the lid … in 2:10"), or "" when none is timed. */
export function countdownText(live) {
  const next = nextTimedPrompt(live);
  if (!next) return "";
  const cond = next.kind === "door_opened" ? "" : " (if the fish is still in the box)";
  return `Next prompt: “${next.text}” in ${clock(next.inS)}${cond}`;
}

/** The mute toggle (aria-pressed), kept in the browser. */
export function muteButton() {
  const b = h("button", { type: "button", class: "small mute" });
  const show = () => {
    const m = muted();
    b.textContent = m ? "Sound off" : "Sound on";
    b.setAttribute("aria-pressed", String(!m));
    b.title = m ? "Prompts are silent: click to hear a chime when a prompt falls due" : "A chime sounds when a prompt falls due: click to mute";
  };
  b.addEventListener("click", () => { setMuted(!muted()); show(); for (const o of document.querySelectorAll("button.mute")) if (o !== b) o.dispatchEvent(new Event("tankside:mute")); });
  b.addEventListener("tankside:mute", show);
  show();
  return b;
}

/** The prompts waiting on the tanks the panel does not follow, from the service's "prompts" messages
 * (live.labPrompts.values()): [{tank, kind (tank's kind), trialId, prompt}]. */
export function otherTanksPrompts(labPrompts, followed) {
  const out = [];
  for (const m of labPrompts) {
    if (m.tank === followed || m.trial_id === null) continue;
    for (const p of m.prompts || []) out.push({ tank: m.tank, kind: m.tank_kind, trialId: m.trial_id, prompt: p.kind });
  }
  return out;
}

/** Fill `list` with the other tanks' prompts ("Tank b: Open the door (trial #12)") and their buttons. */
function renderOtherTanks(list, waiting, live) {
  list.replaceChildren();
  for (const w of waiting) {
    const p = meta.prompts.find((q) => q.kind === w.prompt) || { text: w.prompt, done: "Done" };
    const head = [h("strong", { class: "prompt-tank", text: `Tank ${w.tank}: ` }), h("span", { class: "prompt-text", text: p.text }),
      h("span", { class: "muted", text: ` (trial #${w.trialId}) ` })];
    if (w.kind === "sim") {
      list.appendChild(h("li", { class: "prompt", dataset: { tank: w.tank } }, ...head,
        h("span", { class: "muted", text: "(simulated tank: the simulated experimenter does this)" })));
      continue;
    }
    const btn = h("button", { type: "button", class: "primary", text: p.done, "aria-label": `${p.done} (tank ${w.tank}, trial #${w.trialId})` });
    const err = errorSlot(btn);
    btn.addEventListener("click", () => err.run(async () => {
      try {
        await post(`/api/trials/${w.trialId}/events`, { type: w.prompt });
      } catch (e) {
        if (e.status !== 409) throw e; // 409: answered meanwhile by someone else, or the trial has ended
      }
      live.dropLabPrompt(w.tank, w.prompt); // the tank's "prompts" message follows
    }));
    list.appendChild(h("li", { class: "prompt", dataset: { tank: w.tank } }, ...head, btn, err.el));
  }
}

/** The banner above every page (hidden on the live page, which has the same list beside the tank, and
 * all tanks' waiting prompts in its overview): the followed tank's prompts, then every other tank's. */
export function installPromptBanner(live) {
  const el = document.getElementById("prompt-banner");
  const list = h("ul", { class: "prompts", "aria-label": "Prompts waiting", "aria-live": "assertive" });
  const others = h("ul", { class: "prompts other-tanks", "aria-label": "Prompts waiting on other tanks", "aria-live": "assertive" });
  const count = h("p", { class: "countdown" });
  const title = h("strong");
  setChildren(el, h("div", { class: "banner-head" }, title, " ", h("a", { href: "#/live", text: "Open the live page" }), " ", muteButton()), list, others, count);
  let shown = new Set();
  let drawn = null; // the prompts the list shows: rebuilt only when they change (screen readers hear each once)
  let elsewhere = []; // the other tanks' waiting prompts (the service's "prompts" messages)
  let drawnElsewhere = null;
  function render() {
    const key = `${live.trial?.id}:${live.prompts.map((p) => p.kind).join(",")}:${live.live?.tank}`;
    const n = key === drawn ? live.prompts.length * (live.trial ? 1 : 0) : renderPromptList(list, live);
    drawn = key;
    const keyElsewhere = elsewhere.map((w) => `${w.tank}:${w.trialId}:${w.prompt}`).join(",");
    if (keyElsewhere !== drawnElsewhere) renderOtherTanks(others, elsewhere, live);
    drawnElsewhere = keyElsewhere;
    const m = elsewhere.length;
    const here = n ? `${n === 1 ? "A prompt is" : `${n} prompts are`} waiting for you (trial #${live.trial.id}${m ? `, tank ${live.tank}` : ""})` : "";
    const tanksThere = new Set(elsewhere.map((w) => w.tank));
    const there = m ? `${m === 1 ? "a prompt is" : `${m} prompts are`} waiting on ${tanksThere.size === 1 ? `tank ${elsewhere[0].tank}` : "other tanks"}` : "";
    title.textContent = here && there ? `${here}; ${there}:` : here ? `${here}:` : there ? `${there[0].toUpperCase()}${there.slice(1)}:` : "";
    list.hidden = !n;
    others.hidden = !m;
    count.textContent = live.trial ? countdownText(live) : "";
    el.hidden = !n && !m && !count.textContent;
    el.classList.toggle("due", n + m > 0);
    // a chime for each prompt that newly falls due (on the live page too), on any tank
    const now = new Set([...live.prompts.map((p) => `${live.tank}:${live.trial?.id}:${p.kind}`),
      ...elsewhere.map((w) => `${w.tank}:${w.trialId}:${w.prompt}`)]);
    for (const k of now) if (!shown.has(k)) { chime(); break; }
    shown = now;
  }
  live.on("prompts", render);
  live.on("state", render);
  const fromService = () => { elsewhere = otherTanksPrompts(live.labPrompts.values(), live.tank); render(); };
  live.on("tank", fromService);
  live.on("lab-prompts", fromService);
  setInterval(() => {
    if (live.trial) count.textContent = countdownText(live);
    el.hidden = !live.prompts.length && !elsewhere.length && !count.textContent;
  }, 1000);
  render();
}
