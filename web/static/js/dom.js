// DOM helpers: element builder (text is never parsed as HTML), banner, time formatting.

/**
 * h("a", {href: "#/jobs", class: "x"}, "text", childNode)
 * Attributes starting with "on" are event listeners; `null`/`false` attributes are skipped.
 */
export function h(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === null || v === undefined || v === false) continue;
    if (k.startsWith("on") && typeof v === "function") node.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(node.dataset, v);
    else node.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    node.appendChild(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return node;
}

/**
 * Show a message banner (server errors never leave a blank page). A banner belongs to the
 * page that raised it: app.js hides it on the next route change (`hidePageBanner`) unless
 * it is `sticky` (an app-wide message: the context failed to load). `job`: the id of the
 * job the message is about (jobs.js `settleJobBanner` rewrites it when that job ends).
 * @param {string} message
 * @param {"error" | "info"} [kind]
 * @param {{sticky?: boolean, job?: string}} [opts]
 */
export function showBanner(message, kind = "error", { sticky = false, job = "" } = {}) {
  const banner = document.getElementById("banner");
  document.getElementById("banner-text").textContent = message;
  banner.className = `banner banner-${kind}`;
  banner.dataset.sticky = sticky ? "1" : "";
  banner.dataset.job = job;
  banner.hidden = false;
}

export function hideBanner() {
  document.getElementById("banner").hidden = true;
}

/** Hide the banner unless it is sticky (called on every route change). */
export function hidePageBanner() {
  if (!document.getElementById("banner").dataset.sticky) hideBanner();
}

/** The id of the job the shown banner is about, or "" (none shown, or about no job). */
export function bannerJob() {
  const banner = document.getElementById("banner");
  return banner.hidden ? "" : banner.dataset.job || "";
}

/** "3 min", "2 h", "4 d" since an ISO timestamp. */
export function age(iso, now = Date.now()) {
  if (!iso) return "";
  const t = Date.parse(iso.endsWith("Z") || /[+-]\d\d:\d\d$/.test(iso) ? iso : `${iso}Z`);
  if (!Number.isFinite(t)) return "";
  const s = Math.max(0, (now - t) / 1000);
  if (s < 60) return `${Math.round(s)} s`;
  if (s < 3600) return `${Math.round(s / 60)} min`;
  if (s < 86400) return `${(s / 3600).toFixed(1)} h`;
  return `${(s / 86400).toFixed(1)} d`;
}

/** Parse API timestamps (naive ISO strings are UTC). */
export function parseTime(iso) {
  if (!iso) return Number.NaN;
  return Date.parse(iso.endsWith("Z") || /[+-]\d\d:\d\d$/.test(iso) ? iso : `${iso}Z`);
}

/**
 * A duration the API gives in hours (`ett_h`), in a readable unit: seconds below 1 min,
 * minutes below 0.1 h, else hours with 2 decimals ("14.4 s", "3 min", "1.50 h").
 * @param {number | null | undefined} hours
 * @param {number} [like]  pick the unit `like` would get (a std shown beside its mean)
 */
export function fmtHours(hours, like = hours) {
  if (hours === null || hours === undefined || hours === "") return "–";
  const v = Number(hours);
  if (!Number.isFinite(v)) return String(hours);
  const ref = Math.abs(Number(like)) * 3600; // [s]
  if (ref < 60) return `${fmtNum(v * 3600, 1)} s`;
  if (ref < 360) return `${fmtNum(v * 60, 1)} min`;
  return `${v.toFixed(2)} h`;
}

export function fmtNum(v, digits = 3) {
  if (v === null || v === undefined || v === "") return "–";
  const n = Number(v);
  return Number.isFinite(n) ? String(+n.toFixed(digits)) : String(v);
}

export function clear(node) {
  while (node.firstChild) node.removeChild(node.firstChild);
  return node;
}
