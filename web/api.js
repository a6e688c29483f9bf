// REST client for /api. Every failure becomes an ApiError whose message a person can act on.
import { h } from "./dom.js";

const TOKEN_KEY = "tankside.token";

export function getToken() {
  try { return localStorage.getItem(TOKEN_KEY) || ""; } catch { return ""; }
}
/** Save (or, with "", forget) the token; the 3-D view's cookie follows at once (shareTokenAt). */
export function setToken(token) {
  try {
    if (token) localStorage.setItem(TOKEN_KEY, token); else localStorage.removeItem(TOKEN_KEY);
  } catch { /* private mode: keep going without persisting */ }
  const paths = new Set(sharedPaths());
  if (!token) paths.add(VIEWER_PATH); // cleared: no copy of the old token stays anywhere
  for (const path of paths) tokenCookie(path, token);
  if (!token) rememberPaths([]);
}

// The 3-D view (an iframe, and viser's own client on its WebSocket) cannot send the token as a header:
// it gets a copy as the cookie "tankside_token" for the view's path only. The paths it was set for are
// kept with the token, so that clearing or changing the token clears or updates the copy, even after a
// reload (a page at "/" cannot read a cookie of the path /viewer).
const VIEWER_COOKIE = "tankside_token";
const VIEWER_PATH = "/viewer";
const COOKIE_PATHS_KEY = "tankside.token-cookie-paths";
let pathsInMemory = []; // where localStorage is refused (private mode)

function sharedPaths() {
  try {
    const v = JSON.parse(localStorage.getItem(COOKIE_PATHS_KEY) || "[]");
    return Array.isArray(v) ? v.filter((p) => typeof p === "string") : [];
  } catch { return pathsInMemory; }
}
function rememberPaths(paths) {
  pathsInMemory = paths;
  try {
    if (paths.length) localStorage.setItem(COOKIE_PATHS_KEY, JSON.stringify(paths)); else localStorage.removeItem(COOKIE_PATHS_KEY);
  } catch { /* private mode: kept in memory */ }
}
function tokenCookie(path, token) {
  const secure = location.protocol === "https:" ? "; Secure" : "";
  document.cookie = token
    ? `${VIEWER_COOKIE}=${encodeURIComponent(token)}; Path=${path}; SameSite=Strict${secure}`
    : `${VIEWER_COOKIE}=; Path=${path}; Max-Age=0; SameSite=Strict${secure}`;
}

/** Put the saved token in the cookie "tankside_token" for `path` (the 3-D view's; none saved: remove it);
 * from then on setToken clears or updates it there too. */
export function shareTokenAt(path) {
  const token = getToken();
  tokenCookie(path, token);
  const paths = sharedPaths();
  if (token && !paths.includes(path)) rememberPaths([...paths, path]);
}

export class ApiError extends Error {
  constructor(message, status, detail) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
  }
}

const FIELD_NAMES = {
  tag: "Tag", holding_tank: "Holding tank", sex: "Sex", arrived_on: "Arrived on", notes: "Notes",
  standard_length_mm: "Standard length (mm)", name: "Name", control_mode: "Control mode",
  trial_duration_s: "Trial duration (s)", first_mode: "First mode", fish_id: "Fish", count: "Number of trials",
  fish_ids: "Fish", type: "Event type", text: "Text", session: "Session", archived: "Archived",
};

/** Turn FastAPI's {"detail": ...} into one readable sentence. */
export function describeDetail(status, detail) {
  if (Array.isArray(detail)) {
    // 422 from validation: [{loc: ["body", "tag"], msg: "..."}]
    const parts = detail.map((d) => {
      const loc = Array.isArray(d.loc) ? d.loc.filter((p) => p !== "body" && p !== "query" && p !== "path") : [];
      const key = loc.length ? String(loc[loc.length - 1]) : "";
      const label = FIELD_NAMES[key] || key;
      const msg = String(d.msg || "is not valid").replace(/^Value error, /, "");
      return label ? `${label}: ${msg}` : msg;
    });
    return parts.join("; ");
  }
  if (detail && typeof detail === "object") return detail.message || JSON.stringify(detail);
  if (typeof detail === "string" && detail) return detail;
  if (status === 404) return "Not found: it may have been deleted. Reload the page.";
  if (status === 409) return "That conflicts with the current state. Reload the page and try again.";
  if (status === 401 || status === 403) return "This service needs an access token: enter it under “Access token” at the bottom of the page.";
  if (status >= 500) return "The service had an internal error; see its log. Nothing was changed.";
  return `The request failed (HTTP ${status}).`;
}

export async function api(method, path, body) {
  const headers = { Accept: "application/json" };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  let payload;
  if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    payload = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(path, { method, headers, body: payload });
  } catch {
    throw new ApiError("Cannot reach the Tankside service. Is it still running? Check the connection and try again.", 0, null);
  }
  const text = await res.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!res.ok) {
    const detail = data && typeof data === "object" && "detail" in data ? data.detail : (typeof data === "string" ? data : null);
    // 422 from Tankside: {"detail": "field: reason; ...", "errors": [{field, reason}]}: name fields by their labels
    if (data && Array.isArray(data.errors) && data.errors.length) {
      const text = data.errors.map((e) => {
        const key = String(e.field || "").split(".").pop();
        const label = FIELD_NAMES[key] || key;
        return label ? `${label}: ${e.reason}` : String(e.reason);
      }).join("; ");
      throw new ApiError(text, res.status, detail);
    }
    throw new ApiError(describeDetail(res.status, detail), res.status, detail);
  }
  return data;
}

export const get = (path) => api("GET", path);

/**
 * The service's vocabulary, GET /api/meta: modes, control_modes, statuses, finished_statuses,
 * includable_statuses, default_included_statuses, measures [{key, label, unit}], prompts [{kind, text, done}],
 * stages, phases, trace_fields, geometry. Loaded once before the first page (app.js).
 */
export let meta = null;
export async function loadMeta() {
  meta = await get("/api/meta");
  return meta;
}

/** A summary key as people read it, "Label (unit)", from GET /api/meta measures (one set of labels). */
export function measureLabel(key) {
  const m = meta && (meta.measures || []).find((x) => x.key === key);
  if (!m) return key.replaceAll("_", " ");
  return m.unit ? `${m.label} (${m.unit})` : m.label;
}

export const post = (path, body = {}) => api("POST", path, body);
export const patch = (path, body) => api("PATCH", path, body);
export const del = (path) => api("DELETE", path);

/**
 * A place for the error of one control: an element placed right next to it.
 * run(fn) clears the message, disables the control while fn runs, and shows fn's error, if any.
 */
export function errorSlot(control) {
  const el = h("p", { class: "error", role: "alert", hidden: true });
  if (control) {
    if (!el.id) el.id = `err-${Math.random().toString(36).slice(2, 9)}`;
    const described = control.getAttribute("aria-describedby");
    control.setAttribute("aria-describedby", described ? `${described} ${el.id}` : el.id);
  }
  const slot = {
    el,
    show(err) {
      const text = err instanceof Error ? err.message : String(err);
      el.textContent = text.charAt(0).toUpperCase() + text.slice(1); // a sentence: the service's messages start lowercase
      el.hidden = false;
      // "cannot reach the service": cleared by itself when the live connection is back (app.js)
      if (err instanceof ApiError && err.status === 0) el.dataset.network = "1"; else delete el.dataset.network;
    },
    clear() {
      el.textContent = "";
      el.hidden = true;
      delete el.dataset.network;
    },
    failed: false,
    async run(fn, busyControl = control) {
      slot.clear();
      slot.failed = false;
      if (busyControl) busyControl.disabled = true;
      try {
        return await fn();
      } catch (err) {
        slot.failed = true;
        slot.show(err);
        return undefined;
      } finally {
        if (busyControl) busyControl.disabled = false;
      }
    },
  };
  return slot;
}
