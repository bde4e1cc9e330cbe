// REST client for the CE-Nav API (docs/API.md). Every call goes through `request`, which
// turns HTTP errors into ApiError so views can show a banner or per-field messages.

const BASE = "/api";

/** The names of GET /api/vocabulary (cenav/vocabulary.py) once app.js loaded them, else null. */
export const vocabulary = { current: null };

/** Whether a job is final (its state is one of the vocabulary's final_states; before the
 * vocabulary is loaded: whether it has finished_at). */
export function isFinal(job) {
  const v = vocabulary.current;
  return v ? v.final_states.includes(job.state) : Boolean(job && job.finished_at);
}

export class ApiError extends Error {
  /** @param {number} status @param {any} detail */
  constructor(status, detail) {
    super(ApiError.describe(status, detail));
    this.status = status;
    this.detail = detail;
  }

  /** One-line human message from FastAPI's error body. */
  static describe(status, detail) {
    if (Array.isArray(detail)) {
      return detail.map((d) => `${(d.loc || []).slice(-1)[0] ?? ""}: ${d.msg}`).join("; ");
    }
    if (typeof detail === "string") return `${status}: ${detail}`;
    return `request failed with status ${status}`;
  }

  /** Field name -> message for a 422 body ({detail: [{loc: [..., field], msg}]}). */
  fieldErrors() {
    const out = {};
    if (!Array.isArray(this.detail)) return out;
    for (const d of this.detail) {
      const loc = (d.loc || []).filter((p) => !["body", "spec"].includes(p));
      // the field is the last name in loc: ["body", "spec", "seeds", 1] is the field seeds
      const names = loc.filter((p) => typeof p === "string");
      const field = names.length ? names[names.length - 1] : loc.length ? String(loc[loc.length - 1]) : "_";
      out[field] = d.msg;
    }
    return out;
  }
}

/** Authorization header when the user stored a token (CENAV_API_TOKEN on the server). */
function authHeaders() {
  const token = localStorage.getItem("cenav-token");
  return token ? { Authorization: `Bearer ${token}` } : {};
}

/**
 * @param {string} path  path below /api, e.g. "/jobs?limit=50"
 * @param {RequestInit & {json?: any}} [opts]
 */
export async function request(path, opts = {}) {
  const headers = { Accept: "application/json", ...authHeaders(), ...(opts.headers || {}) };
  const init = { ...opts, headers };
  if (opts.json !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(opts.json);
    delete init.json;
  }
  let resp;
  try {
    resp = await fetch(BASE + path, init);
  } catch (err) {
    throw new ApiError(0, `server unreachable (${err.message})`);
  }
  const text = await resp.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = text;
  }
  if (resp.status === 401) window.dispatchEvent(new CustomEvent("cenav-unauthorized")); // token.js asks for it
  if (!resp.ok) throw new ApiError(resp.status, body && body.detail !== undefined ? body.detail : body);
  return body;
}

/** Query string from an object, skipping empty values. */
export function query(params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== "" && v !== null && v !== undefined) q.set(k, String(v));
  }
  const s = q.toString();
  return s ? `?${s}` : "";
}

export const api = {
  config: () => request("/config"),
  vocabulary: () => request("/vocabulary"),
  jobs: (params) => request(`/jobs${query(params)}`),
  job: (id) => request(`/jobs/${encodeURIComponent(id)}`),
  submit: (kind, spec, key) =>
    request("/jobs", {
      method: "POST",
      json: { kind, spec, submitted_by: "dashboard" },
      headers: key ? { "Idempotency-Key": key } : {},
    }),
  cancel: (id) => request(`/jobs/${encodeURIComponent(id)}/cancel`, { method: "POST" }),
  retry: (id) => request(`/jobs/${encodeURIComponent(id)}/retry`, { method: "POST" }),
  logs: (id, tail = 200) => request(`/jobs/${encodeURIComponent(id)}/logs${query({ tail })}`),
  metrics: (id) => request(`/jobs/${encodeURIComponent(id)}/metrics`),
  history: (id) => request(`/jobs/${encodeURIComponent(id)}/history`),
  artifacts: (id) => request(`/jobs/${encodeURIComponent(id)}/artifacts`),
  artifactUrl: (id, path) =>
    `${BASE}/jobs/${encodeURIComponent(id)}/artifacts/${path.split("/").map(encodeURIComponent).join("/")}`,
  robots: () => request("/robots"),
  /** Load a job's rollouts into the viewer (token-checked POST); resolves to {run, url}. */
  openViewer: (run) => request("/viewer", { method: "POST", json: { run } }),
  addRobot: (doc) => request("/robots", { method: "POST", json: doc }),
  experts: () => request("/experts"),
  results: (table) => request(`/results${query({ table })}`),
  resultsFiles: (table) => request(`/results/files${query({ table })}`),
  eventsUrl: (id) => (id ? `${BASE}/jobs/${encodeURIComponent(id)}/events` : `${BASE}/events`),
};
