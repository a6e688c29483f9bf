// The live connection: WebSocket /ws/live with reconnect and back-off, catch-up from GET /api/live,
// the running trial's state (latest telemetry, whole-trial series, trails, prompts), and the pages' data
// kept fresh (keepFresh: fetched again on a reconnect and on a record change of any tank).
import { get, getToken } from "./api.js";
import { Series, Trail } from "./series.js";

export { Series, Trail };

/**
 * One live connection for the whole panel, to one tank at a time (``setTank``). Listeners:
 * on("status"|"state"|"telemetry"|"event"|"prompt"|"trial"|"health"|"tank"|"lab-prompts"|"opened"|"reconnected"|"body-size"|"record", fn);
 * "opened": the stream (re)opened; "reconnected": it is back after a loss; "record": a record changed on any
 * tank (a ``record`` message: {change: "trial"|"note"|"session"|"queue", trial_id, trial_ids, experiment_id, fish_id, ...}, or a
 * ``body_size`` message as {change: "body_size", fish_id, fish_tag, ...}). Pages use keepFresh for these.
 * state: {connection, live (last GET /api/live or hello), trial, last, stage, prompts, geometry, camera
 * (the running trial gives camera pictures), labPrompts (the prompts waiting on every tank)}
 */
const TANK_KEY = "tankside.tank";
const FIRST_OPEN_WAIT_MS = 3000; // a page's first fetch waits this long at most for the stream's first open

function initialTank() {
  const m = location.search.match(/[?&]tank=([^&]+)/);
  if (m) return decodeURIComponent(m[1]);
  try { return localStorage.getItem(TANK_KEY) || "default"; } catch { return "default"; }
}

export class LiveConnection {
  constructor({ trailSeconds = 5, rateHz = 25 } = {}) {
    this.listeners = new Map();
    this.ws = null;
    this.attempt = 0;
    this.retryTimer = null;
    this.retryAt = null;
    this.connection = "connecting";
    this.live = null;
    this.trial = null;
    this.last = null;
    this.stage = null;
    this.prompts = [];
    this.nextPrompt = null; // the worker's next timed prompt: {trial_id, kind, text, due_at_s}
    this.geometry = null;
    this.viewerUrl = null;
    this.series = new Series();
    this.trailSize = Math.round(trailSeconds * rateHz);
    this.trailSeconds = trailSeconds;
    this.fishTrails = [];
    this.robotTrail = new Trail(this.trailSize, this.trailSeconds);
    this.stats = { messages: 0, telemetry: 0, reconnects: 0, lastStep: null, lastArrival: 0, maxHandleMs: 0 };
    // counts the stream's messages that set the trial (hello, trial): a GET /api/live answer asked for
    // before one of them is older than it and is dropped (see refresh)
    this.pushedStates = 0;
    this.stopped = false;
    this.tank = initialTank(); // the tank this panel follows (the tank switcher, web/tanks.js)
    this.health = null; // the tank's robot link, latency and tracking quality (health messages)
    this.camera = null; // the running trial gives camera pictures: true|false, null until the service says
    // the prompts waiting on every tank, by tank name: the service's "prompts" messages (lab-wide)
    this.labPrompts = new Map();
  }

  /** Follow another tank: its stream (/ws/live?tank=NAME) and state replace this one's. */
  setTank(name) {
    if (!name || name === this.tank) return;
    this.tank = name;
    try { localStorage.setItem(TANK_KEY, name); } catch { /* private mode */ }
    this.trial = this.lastTrial = this.last = this.stage = this.health = this.camera = this.nextPrompt = null;
    this.prompts = [];
    this.series.reset();
    this._clearTrails();
    this.emit("tank", name);
    this.emit("prompts", this.prompts);
    this.emit("state", this);
    this.reconnectNow();
  }

  /** ``?tank=NAME`` for the live routes. */
  get tankQuery() {
    return `tank=${encodeURIComponent(this.tank)}`;
  }

  on(type, fn) {
    if (!this.listeners.has(type)) this.listeners.set(type, new Set());
    this.listeners.get(type).add(fn);
    return () => this.listeners.get(type).delete(fn);
  }
  emit(type, payload) {
    for (const fn of this.listeners.get(type) || []) {
      try { fn(payload); } catch (err) { console.error(err); }
    }
  }

  start() {
    this.stopped = false;
    this._open();
  }
  stop() {
    this.stopped = true;
    clearTimeout(this.retryTimer);
    if (this.ws) this.ws.close();
  }
  /** Reconnect now (the "Reconnect now" button). */
  reconnectNow() {
    clearTimeout(this.retryTimer);
    this.attempt = 0;
    if (this.ws && this.ws.readyState <= 1) { const old = this.ws; this.ws = null; old.close(); }
    this._open();
  }

  _setConnection(status) {
    this.connection = status;
    this.emit("status", { status, retryAt: this.retryAt, attempt: this.attempt });
  }

  _open() {
    if (this.stopped) return;
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    this._setConnection(this.attempt ? "reconnecting" : "connecting");
    let ws;
    try {
      // a browser cannot set headers on a WebSocket: the token goes as the sub-protocol "bearer.<token>"
      const token = getToken();
      const url = `${scheme}://${location.host}/ws/live?${this.tankQuery}`;
      ws = token ? new WebSocket(url, ["tankside", `bearer.${token}`]) : new WebSocket(url);
    } catch {
      this._scheduleRetry();
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      const wasRetry = this.attempt > 0;
      this.attempt = 0;
      this.retryAt = null;
      if (wasRetry) this.stats.reconnects++;
      this._setConnection("connected");
      // Catch up: the hello message carries the state too, but the REST call also fills in what
      // happened while we were away even if the hello is dropped or the server is older.
      this.refresh();
      // every open page fetches its state again: the service may have restarted meanwhile (a trial
      // interrupted by a crash, a fish to measure) and a fresh page would show that
      this.emit("opened", this);
      if (wasRetry) this.emit("reconnected", this);
    };
    ws.onmessage = (ev) => { if (this.ws === ws) this._onMessage(ev.data); }; // not an old tank's
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      this._scheduleRetry();
    };
    ws.onerror = () => { /* onclose follows */ };
  }

  _scheduleRetry() {
    if (this.stopped) return;
    this.attempt++;
    const delay = Math.min(10000, 500 * 2 ** (this.attempt - 1)) * (0.8 + 0.4 * Math.random());
    this.retryAt = Date.now() + delay;
    this._setConnection("disconnected");
    clearTimeout(this.retryTimer);
    this.retryTimer = setTimeout(() => this._open(), delay);
  }

  /** GET /api/live and replace the state with it, unless the stream has said newer meanwhile. */
  async refresh() {
    try {
      const tank = this.tank;
      const pushed = this.pushedStates;
      const live = await get(`/api/live?${this.tankQuery}`);
      if (tank !== this.tank) return; // switched meanwhile
      // a hello or trial message came while the answer was on its way: it is the newer state (a slow answer
      // from before a trial started would otherwise hide the running trial until the next trial message)
      if (pushed !== this.pushedStates) return;
      this._applyLive(live);
    } catch (err) {
      this.emit("status", { status: this.connection, error: err.message });
    }
  }

  _applyLive(live) {
    if (!live) return;
    this.live = live;
    if (live.geometry) this.geometry = live.geometry;
    this.viewerUrl = live.viewer_url || null;
    this.health = live.health || null;
    this.camera = typeof live.camera === "boolean" ? live.camera : null;
    const prevTrialId = this.trial ? this.trial.id : null;
    // /api/live names the last trial even when it has ended; only a running one is "the trial" here.
    this.lastTrial = live.trial || null;
    this.trial = live.running && live.trial && live.trial.status === "running" ? live.trial : null;
    this.stage = live.stage || null;
    this.last = live.last || null;
    this.prompts = live.pending_prompts.slice();
    this.nextPrompt = live.running && live.next_prompt && live.trial ? { trial_id: live.trial.id, ...live.next_prompt } : null;
    // The REST trace is downsampled; keep our own full-rate samples when they cover it.
    const trace = live.trace;
    const newTrial = !this.trial || this.trial.id !== prevTrialId;
    if (newTrial || !this.series.n || (trace && trace.t_s && trace.t_s.length && this.series.t[0] > trace.t_s[0] + 1e-9)) {
      this.series.load(trace);
    } else if (trace && trace.t_s && trace.t_s.length) {
      // Append what we missed while disconnected (samples later than ours).
      const lastT = this.series.last;
      for (let i = 0; i < trace.t_s.length; i++) {
        if (trace.t_s[i] > lastT) this.series.push(trace.t_s[i], trace.carefulness[i], trace.avoidance_score[i], trace.follow_score[i], trace.phase[i]);
      }
    }
    if (newTrial) this._clearTrails();
    this.emit("prompts", this.prompts);
    this.emit("state", this);
  }

  _clearTrails() {
    this.robotTrail.clear();
    for (const t of this.fishTrails) t.clear();
  }

  _onMessage(data) {
    const t0 = performance.now();
    let msg;
    try { msg = JSON.parse(data); } catch { return; }
    this.stats.messages++;
    switch (msg.type) {
      case "hello":
        this.pushedStates++;
        this._applyLive(msg.live);
        if (Array.isArray(msg.prompts)) {
          this.labPrompts = new Map(msg.prompts.map((p) => [p.tank, p]));
          this.emit("lab-prompts", this.labPrompts);
        }
        break;
      case "body_size": // a fish was measured (in any tab, on any tank): its body-size question is answered
        this.emit("body-size", msg);
        this.emit("record", { ...msg, change: "body_size" });
        break;
      case "record": // a trial's record changed (on any tank): the pages that show it fetch it again
        this.emit("record", msg);
        break;
      case "prompts": // the prompts waiting on one tank (any tank, not only the one followed)
        this.labPrompts.set(msg.tank, msg);
        this.emit("lab-prompts", this.labPrompts);
        break;
      case "telemetry":
        this._onTelemetry(msg);
        break;
      case "health":
        this.health = msg;
        if (typeof msg.camera === "boolean") this.camera = msg.camera;
        this.emit("health", msg);
        break;
      case "event":
        if (this.trial && msg.trial_id === this.trial.id) {
          this.trial.events.push(msg.event);
          // an acknowledgement, by anyone (this page, another tab, the simulated experimenter): the
          // prompt is answered, every page drops it at once
          if (msg.event.type === "ack") this.dropPrompt(msg.event.prompt_kind);
        } else if (this.lastTrial && msg.trial_id === this.lastTrial.id && this.lastTrial !== this.trial) {
          (this.lastTrial.events ||= []).push(msg.event);
        }
        this.emit("event", msg);
        break;
      case "next_prompt": // the worker's next timed prompt ({kind, text, due_at_s}; kind null: none)
        // kept with its trial's id: it may come before the "trial" message that makes the trial this page's
        this.nextPrompt = { trial_id: msg.trial_id, kind: msg.kind, text: msg.text, due_at_s: msg.due_at_s };
        this.emit("prompts", this.prompts);
        break;
      case "prompt":
        if (!this.prompts.some((p) => p.kind === msg.kind)) this.prompts.push({ kind: msg.kind, text: msg.text, due_at_s: msg.due_at_s });
        this.emit("prompt", msg);
        this.emit("prompts", this.prompts);
        this.emit("state", this);
        break;
      case "trial": {
        this.pushedStates++;
        const tr = msg.trial;
        if (tr && tr.status === "running") {
          if (!this.trial || this.trial.id !== tr.id) {
            this.series.reset();
            this._clearTrails();
            this.prompts = [];
            this.camera = null; // the new trial's health messages say
          }
          this.trial = tr;
        } else if (tr && this.trial && this.trial.id === tr.id) {
          this.trial = null;
          this.prompts = [];
          this.nextPrompt = null;
          this.camera = false;
          this.stage = "ended";
        }
        if (tr && (tr.status !== "queued")) this.lastTrial = tr; // running, or just ended (with its summary)
        this.emit("trial", tr);
        this.emit("prompts", this.prompts);
        this.emit("state", this);
        break;
      }
      default:
        break;
    }
    const dt = performance.now() - t0;
    if (dt > this.stats.maxHandleMs) this.stats.maxHandleMs = dt;
  }

  _onTelemetry(m) {
    this.stats.telemetry++;
    this.stats.lastStep = m.step;
    this.stats.lastT = m.t_s;
    this.stats.lastArrival = performance.now();
    this.last = m;
    this.stage = m.stage;
    const fish = m.fish || [];
    while (this.fishTrails.length < fish.length) this.fishTrails.push(new Trail(this.trailSize, this.trailSeconds));
    for (let i = 0; i < fish.length; i++) if (fish[i]) this.fishTrails[i].push(fish[i].x_cm, fish[i].y_cm, m.t_s);
    if (m.robot) this.robotTrail.push(m.robot.x_cm, m.robot.y_cm, m.t_s);
    this.series.push(m.t_s, m.carefulness, m.avoidance_score, m.follow_score, m.phase);
    this.emit("telemetry", m);
  }

  /**
   * A page's data kept fresh, one mechanism for every page: ``fetch`` (async: fetch and show) runs now (while
   * the stream's first open is on its way: at that open, once), again each time the stream opens (a
   * reconnect: the service may have restarted, a trial been interrupted), and
   * again on a record change of any tank (on("record")) that ``concerns(change)`` the page, unless
   * ``known(change)`` says the page shows it already (its own edit coming back). A change or a reconnect
   * while a fetch is in flight may not be in what that fetch gets: the page fetches once more when it is done.
   * Returns {load, stop}: load() fetches on the page's own account (after it changed something; during a
   * fetch it just asks for the one more), stop() when the page goes.
   */
  keepFresh(fetch, { concerns = () => true, known = () => false } = {}) {
    let loading = null; // the fetch in flight (a promise), else null
    let again = false;
    let stopped = false;
    const load = () => {
      if (stopped) return Promise.resolve();
      if (loading) { again = true; return loading; }
      loading = (async () => {
        try {
          do {
            again = false;
            try { await fetch(); } catch (err) { console.error(err); }
          } while (again && !stopped);
        } finally { loading = null; }
      })();
      return loading;
    };
    const offs = [
      this.on("opened", () => load()),
      this.on("record", (change) => {
        if (stopped || !concerns(change)) return;
        if (loading) again = true; else if (!known(change)) load();
      }),
    ];
    if (this.connection === "connecting") {
      // the stream's first open is on its way (the panel starting, a tank switch): the first fetch is the
      // open's ("opened" above), once the stream hears every change, so nothing between the two is missed
      // and the page fetches once, not now and again at the open. A stream that does not open (the service
      // away, a proxy that holds it) does not hold the page: it fetches when the stream fails or after 3 s.
      const timer = setTimeout(() => { offStatus(); load(); }, FIRST_OPEN_WAIT_MS);
      const offStatus = this.on("status", ({ status }) => {
        if (status === "connecting") return;
        clearTimeout(timer);
        offStatus();
        if (status !== "connected") load();
      });
      offs.push(offStatus, () => clearTimeout(timer));
    } else {
      load();
    }
    return { load, stop() { stopped = true; offs.forEach((off) => off()); } };
  }

  /** The prompt was acknowledged through the API: drop it here at once. */
  dropPrompt(kind) {
    const before = this.prompts.length;
    this.prompts = this.prompts.filter((p) => p.kind !== kind);
    if (this.prompts.length !== before) this.emit("prompts", this.prompts);
  }

  /** A prompt of another tank was acknowledged through the API: drop it here at once (its "prompts"
   * message follows). */
  dropLabPrompt(tank, kind) {
    const m = this.labPrompts.get(tank);
    if (!m || !m.prompts.some((p) => p.kind === kind)) return;
    this.labPrompts.set(tank, { ...m, prompts: m.prompts.filter((p) => p.kind !== kind) });
    this.emit("lab-prompts", this.labPrompts);
  }

  /** The track time (s since the fish was placed) at which the trial clock started, or null. */
  get trialStartS() {
    const m = this.last;
    if (m && m.trial_time_s !== null && m.trial_time_s !== undefined) return m.t_s - m.trial_time_s;
    return null;
  }
}
