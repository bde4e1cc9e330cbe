// Dashboard entry point: hash router, shared context (robots, experts, config) and the one
// EventSource on /api/events that keeps every view live without reloading.

import { api, vocabulary } from "./api.js";
import { clear, h, hideBanner, hidePageBanner, showBanner } from "./dom.js";
import { renderJob } from "./job.js";
import { renderJobs, settleJobBanner } from "./jobs.js";
import { renderResults } from "./results.js";
import { renderRobots } from "./robots.js";
import { mountTokenControl } from "./token.js";

// every job change also settles a banner about that job ("cancel requested" -> "cancelled")
const listeners = new Set([settleJobBanner]);
let cleanups = [];

const ctx = {
  robots: [],
  experts: [],
  config: null,
  vocab: null, // GET /api/vocabulary: the names of kinds, variants, suites, ... (cenav/vocabulary.py)
  /** Subscribe to job changes from the SSE stream; returns the unsubscribe function. */
  onJob(fn) {
    listeners.add(fn);
    return () => listeners.delete(fn);
  },
  addCleanup(fn) {
    cleanups.push(fn);
  },
};

function connectEvents() {
  const live = document.getElementById("live");
  if (!window.EventSource) return;
  const es = new EventSource(api.eventsUrl());
  es.onopen = () => { live.textContent = "live"; live.classList.add("on"); };
  es.onerror = () => { live.textContent = "reconnecting…"; live.classList.remove("on"); };
  es.addEventListener("job", (ev) => {
    let job;
    try { job = JSON.parse(ev.data); } catch { return; }
    for (const fn of listeners) fn(job);
  });
}

async function loadContext() {
  const [robots, experts, config, vocab] = await Promise.allSettled(
    [api.robots(), api.experts(), api.config(), api.vocabulary()]);
  if (vocab.status === "fulfilled") ctx.vocab = vocabulary.current = vocab.value;
  if (robots.status === "fulfilled") ctx.robots = (robots.value.items || []).map((r) => r.name);
  if (experts.status === "fulfilled") ctx.experts = experts.value.items || [];
  if (config.status === "fulfilled") {
    ctx.config = config.value;
    const link = document.getElementById("viewer-link");
    if (ctx.config.viewer_url) { link.href = ctx.config.viewer_url; link.hidden = false; }
  }
  const failed = [robots, experts, config, vocab].filter((r) => r.status === "rejected");
  // app-wide (every page lacks robots, experts or names): kept across route changes
  if (failed.length) showBanner(`server error: ${failed[0].reason.message}`, "error", { sticky: true });
}

async function route() {
  for (const fn of cleanups) fn();
  cleanups = [];
  hidePageBanner(); // a banner belongs to the page that raised it
  const main = document.getElementById("main");
  const hash = location.hash || "#/jobs";
  const parts = hash.replace(/^#\/?/, "").split("/");
  for (const a of document.querySelectorAll("nav a[data-route]")) {
    if (a.dataset.route === parts[0]) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  }
  try {
    if (parts[0] === "jobs" && parts[1]) await renderJob(main, decodeURIComponent(parts[1]), ctx);
    else if (parts[0] === "results") await renderResults(main, ctx);
    else if (parts[0] === "robots") await renderRobots(main, ctx);
    else await renderJobs(main, ctx);
  } catch (err) {
    clear(main).appendChild(h("p", { class: "error-text" }, "This page failed to render."));
    showBanner(`error: ${err.message}`);
  }
}

document.getElementById("banner-close").addEventListener("click", hideBanner);
mountTokenControl(document.querySelector("header.topbar"));
window.addEventListener("hashchange", route);
window.addEventListener("unhandledrejection", (ev) => showBanner(`error: ${ev.reason?.message ?? ev.reason}`));
const ready = Promise.race([loadContext(), new Promise((r) => setTimeout(r, 3000))]);
connectEvents();
ready.then(route);
