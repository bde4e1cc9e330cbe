// Job page (#/jobs/ID): spec, state history, following log tail, metric curves, artifacts;
// a "not found" page for an id the API does not know.

import { api, isFinal } from "./api.js";
import { lineChart } from "./chart.js";
import { clear, fmtHours, h, parseTime, showBanner } from "./dom.js";
import { jobActions, progressBar, stateBadge } from "./jobs.js";


// Metric families drawn together; x axis "wall" = minutes since the first point, "step".
const GROUPS = [
  { key: "reward", title: "Training reward", test: /reward|return/i, x: "step" },
  { key: "val", title: "Validation SR / SPL", test: /(^|_)(val|sr|spl|msr|mspl)($|_)|^sr|^spl|^msr|^mspl/i, x: "wall" },
  { key: "lambda", title: "Guidance weight λ", test: /lambda|λ/i, x: "step" },
  { key: "nll", title: "NLL (stage 1)", test: /nll/i, x: "step" },
  { key: "loss", title: "Losses", test: /loss/i, x: "step" },
];

/** Group metric names into chart panels; unknown names get their own panel. */
export function groupMetrics(metrics) {
  const panels = new Map();
  for (const name of Object.keys(metrics).sort()) {
    const g = GROUPS.find((gr) => gr.test.test(name)) || { key: name, title: name, x: "step" };
    if (!panels.has(g.key)) panels.set(g.key, { ...g, names: [] });
    panels.get(g.key).names.push(name);
  }
  return [...panels.values()];
}

function drawCharts(box, metrics, xMode) {
  clear(box);
  const names = Object.keys(metrics);
  if (!names.length) {
    box.appendChild(h("p", { class: "muted" }, "No metrics logged yet."));
    return;
  }
  let t0 = Infinity;
  for (const pts of Object.values(metrics)) for (const p of pts) t0 = Math.min(t0, Number(p.timestamp));
  for (const panel of groupMetrics(metrics)) {
    const x = xMode === "auto" ? panel.x : xMode;
    // wall-clock x = (timestamp - t0) / 60000 [min]  (MLflow timestamps are ms)
    const series = panel.names.map((name) => ({
      name,
      points: metrics[name].map((p) => ({ x: x === "wall" ? (Number(p.timestamp) - t0) / 60000 : Number(p.step), y: Number(p.value) })),
    }));
    box.appendChild(h("figure", { class: "chart-box", "data-metric-group": panel.key },
      lineChart({ title: panel.title, xLabel: x === "wall" ? "wall-clock [min]" : "step", series })));
  }
}

/** The page of a job the API could not load: "not found" for a 404, else the error (and a
 * banner); a link back to the list either way, no empty sections. */
function renderUnloaded(root, id, err) {
  const missing = err.status === 404;
  clear(root).append(
    h("section", { class: "card", id: missing ? "job-not-found" : "job-unavailable" },
      h("h1", {}, missing ? `job ${id} not found` : `job ${id} could not be loaded`),
      h("p", { class: "muted" }, missing ? "No job has this id: it may be mistyped, or from another server."
        : `The server answered: ${err.message}`),
      h("p", {}, h("a", { href: "#/jobs" }, "← all jobs"))));
  if (!missing) showBanner(`could not load job ${id}: ${err.message}`);
}

export async function renderJob(root, id, ctx) {
  clear(root).appendChild(h("p", { class: "muted" }, `Loading job ${id}…`));
  const hash = location.hash;
  let first;
  try {
    first = await api.job(id);
  } catch (err) {
    if (location.hash === hash) renderUnloaded(root, id, err);
    return;
  }
  if (location.hash !== hash) return; // the user went to another page meanwhile
  const header = h("div", { class: "job-header" });
  const history = h("ol", { class: "history", id: "job-history" });
  const specBox = h("pre", { class: "spec", id: "job-spec" });
  const logBox = h("pre", { class: "log", id: "job-log", tabindex: 0, "aria-label": "log tail" });
  const follow = h("input", { type: "checkbox", id: "log-follow", checked: true });
  const charts = h("div", { class: "charts", id: "job-charts" });
  const xSel = h("select", { id: "chart-x" },
    [["auto", "auto"], ["step", "step"], ["wall", "wall-clock"]].map(([v, l]) => h("option", { value: v }, l)));
  const artifacts = h("ul", { class: "artifacts", id: "job-artifacts" });
  let metrics = {};
  let job = null;
  let historyState = null; // the job state the history was last loaded at
  let historyShown = "";

  // The state history from GET /jobs/ID/history: every change, a suspension, a requeue, a
  // resume and a cancel request included (the job's three timestamps hid them); those
  // timestamps only when the history cannot be read.
  const loadHistory = async (j) => {
    let items;
    try {
      items = (await api.history(id)).items || [];
    } catch {
      items = [{ state: "queued", at: j.created_at }];
      if (j.started_at) items.push({ state: "running", at: j.started_at });
      if (isFinal(j)) items.push({ state: j.state, at: j.finished_at });
    }
    const key = JSON.stringify(items);
    if (key === historyShown) return;
    historyShown = key;
    clear(history);
    for (const it of items) {
      history.appendChild(h("li", {}, stateBadge(it.state), " ", it.at ? new Date(parseTime(it.at)).toLocaleString() : "now",
        it.detail ? h("span", { class: "muted" }, ` — ${it.detail}`) : null));
    }
  };

  const renderHeader = (j) => {
    job = j;
    const links = [];
    if (j.mlflow_url) links.push(h("a", { href: j.mlflow_url, target: "_blank", rel: "noopener", id: "mlflow-link" }, "MLflow run"));
    // only an evaluation saves rollouts; a failed or cancelled one has none to show
    const rollouts = j.kind === "evaluate" && j.state !== "failed" && j.state !== "cancelled";
    if (ctx.config && ctx.config.viewer_url && rollouts) {
      // POST /api/viewer (with the token) loads this job's rollouts, then the viewer opens
      // in a new tab (server/api/routes/viewer.py)
      links.push(h("button", { type: "button", class: "secondary", id: "viewer-open",
                               onclick: () => openInViewer(j.id) }, "Open in viewer"));
    }
    const jobLink = (id) => h("a", { href: `#/jobs/${encodeURIComponent(id)}` }, String(id));
    // "a, b, c": one link per job, comma-separated (adjacent links read as one long id)
    const deps = (j.depends_on || []).flatMap((d, i) => (i ? [", ", jobLink(d)] : [jobLink(d)]));
    clear(header).append(
      h("h1", {}, `${j.kind} job `, h("code", {}, String(j.id)), " ", stateBadge(j.state)),
      h("div", { class: "job-meta" },
        progressBar(j),
        j.message ? h("span", { class: "muted" }, j.message) : null,
        j.ett_h !== null && j.ett_h !== undefined ? h("span", {}, `ETT ${fmtHours(j.ett_h)}`) : null,
        deps.length ? h("span", {}, "depends on ", deps) : null,
        j.parent_id ? h("span", {}, "parent ", jobLink(j.parent_id)) : null,
        j.retry_of ? h("span", { id: "job-retry-of" }, "retry of ", jobLink(j.retry_of)) : null,
        links,
        jobActions(j, (updated) => (updated.id === j.id ? renderHeader(updated) : (location.hash = `#/jobs/${updated.id}`)))),
      ...(j.error ? [h("pre", { class: "error-box", role: "alert" }, j.error)] : []),
    );
    specBox.textContent = JSON.stringify(j.spec, null, 2);
    if (j.state !== historyState) { // each change of state, and the first render
      historyState = j.state;
      loadHistory(j);
    }
  };

  const appendLog = (lines) => {
    const atBottom = logBox.scrollTop + logBox.clientHeight >= logBox.scrollHeight - 4;
    logBox.textContent += lines.map((l) => `${l}\n`).join("");
    // keep the tail bounded: last 2000 lines
    const all = logBox.textContent.split("\n");
    if (all.length > 2000) logBox.textContent = all.slice(-2000).join("\n");
    if (follow.checked && atBottom) logBox.scrollTop = logBox.scrollHeight;
  };

  const loadMetrics = async () => {
    try {
      metrics = (await api.metrics(id)).metrics || {};
      drawCharts(charts, metrics, xSel.value);
    } catch (err) {
      clear(charts).appendChild(h("p", { class: "muted" }, `metrics unavailable: ${err.message}`));
    }
  };
  const loadArtifacts = async () => {
    try {
      const list = (await api.artifacts(id)).artifacts || [];
      clear(artifacts).append(...(list.length ? list.map((a) =>
        h("li", {}, h("a", { href: api.artifactUrl(id, a.path), download: a.path.split("/").pop() }, a.path), ` (${fmtSize(a.size)})`))
        : [h("li", { class: "muted" }, "none yet")]));
    } catch (err) {
      clear(artifacts).appendChild(h("li", { class: "muted" }, `artifacts unavailable: ${err.message}`));
    }
  };
  xSel.addEventListener("change", () => drawCharts(charts, metrics, xSel.value));

  clear(root).append(
    h("p", {}, h("a", { href: "#/jobs" }, "← all jobs")),
    header,
    h("div", { class: "job-grid" },
      h("section", { class: "card" }, h("h2", {}, "Spec"), specBox, h("h2", {}, "State history"), history),
      h("section", { class: "card log-card" },
        h("h2", {}, "Log ", h("label", { class: "inline" }, follow, " follow")), logBox)),
    h("section", { class: "card" },
      h("h2", {}, "Metrics ", h("label", { class: "inline", for: "chart-x" }, "x axis"), " ", xSel), charts),
    h("section", { class: "card" }, h("h2", {}, "Artifacts"), artifacts),
  );

  renderHeader(first);
  try {
    appendLog((await api.logs(id, 200)).lines || []);
  } catch (err) {
    logBox.textContent = `logs unavailable: ${err.message}`;
  }
  await Promise.all([loadMetrics(), loadArtifacts()]);

  // follow: SSE for this job (log lines + state changes); it ends when the job is final
  if (!isFinal(job) && window.EventSource) {
    const es = new EventSource(api.eventsUrl(id));
    es.addEventListener("log", (ev) => {
      try { appendLog([JSON.parse(ev.data).line]); } catch { /* ignore malformed line */ }
    });
    es.addEventListener("job", (ev) => {
      try {
        const j = JSON.parse(ev.data);
        renderHeader(j);
        if (isFinal(j)) { es.close(); loadMetrics(); loadArtifacts(); }
      } catch { /* ignore malformed event */ }
    });
    es.onerror = () => { if (job && isFinal(job)) es.close(); };
    ctx.addCleanup(() => es.close());
    const timer = setInterval(() => { if (!isFinal(job)) loadMetrics(); }, 10000);
    ctx.addCleanup(() => clearInterval(timer));
  }
}

/** Load the job's rollouts into the viewer, then open the viewer in a new tab. The tab is
 * opened at once (inside the click) so that no popup blocker stops it, and pointed at the
 * viewer when the API answers. */
async function openInViewer(id) {
  const tab = window.open("about:blank", "_blank");
  try {
    const { url } = await api.openViewer(id);
    if (tab) tab.location.href = url;
    else window.location.href = url;
  } catch (err) {
    if (tab) tab.close();
    showBanner(err.status === 404 ? `no rollouts for ${id} yet (an evaluate job writes them when it succeeds)`
      : `viewer: ${err.message}`);
  }
}

function fmtSize(n) {
  const b = Number(n) || 0;
  if (b < 1024) return `${b} B`;
  if (b < 1024 ** 2) return `${(b / 1024).toFixed(1)} KiB`;
  return `${(b / 1024 ** 2).toFixed(1)} MiB`;
}
