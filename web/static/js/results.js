// Results (#/results): the paper's Tables 1-3 with measured values beside the paper's,
// and the robots page (#/robots): limits and measured vs paper tracking error.

import { api } from "./api.js";
import { clear, fmtNum, h } from "./dom.js";

const TABLES = [
  ["ablation", "Table 1 — ablation (Go2)"],
  ["main", "Table 2 — main comparison (Go2)"],
  ["cross", "Table 3 — cross-embodiment"],
];

function cell(c) {
  if (!c) return h("td", { class: "muted" }, "–");
  const measured = c.value === null || c.value === undefined ? "–" : fmtNum(c.value, 4);
  const value = c.job_id
    ? h("a", { href: `#/jobs/${encodeURIComponent(c.job_id)}`, title: `job ${c.job_id}` }, measured)
    : h("span", {}, measured);
  return h("td", {},
    h("span", { class: "measured" }, value),
    c.paper === null || c.paper === undefined ? null : h("span", { class: "paper", title: "paper value" }, `paper ${fmtNum(c.paper, 4)}`));
}

export function resultsTable(data, caption) {
  const cols = data.columns || [];
  return h("div", { class: "table-wrap" },
    h("table", { class: "results", "data-table": data.table },
      h("caption", {}, caption),
      h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "method"), cols.map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, (data.rows || []).map((r) =>
        h("tr", {}, h("th", { scope: "row" }, r.method), cols.map((c) => cell((r.cells || {})[c])))))));
}

export async function renderResults(root) {
  const sections = TABLES.map(([table, title]) => {
    const box = h("section", { class: "card", id: `results-${table}` }, h("h2", {}, title), h("p", { class: "muted" }, "loading…"));
    return [table, title, box];
  });
  clear(root).append(
    h("h1", {}, "Results"),
    h("p", { class: "muted" }, "Measured value (link: the job that produced it) beside the paper's value."),
    ...sections.map(([, , box]) => box));
  await Promise.all(sections.map(async ([table, title, box]) => {
    try {
      const data = await api.results(table);
      clear(box).append(h("h2", {}, title), resultsTable(data, title));
    } catch (err) {
      clear(box).append(h("h2", {}, title), h("p", { class: "error-text", role: "alert" }, `could not load: ${err.message}`));
    }
  }));
}

function limit(v) {
  if (Array.isArray(v)) return `${fmtNum(v[0], 2)} … ${fmtNum(v[1], 2)}`;
  if (v && typeof v === "object") return `${fmtNum(v.min, 2)} … ${fmtNum(v.max, 2)}`;
  return `±${fmtNum(v, 2)}`;
}

export async function renderRobots(root) {
  clear(root).append(h("h1", {}, "Robots"), h("p", { class: "muted" }, "loading…"));
  let items;
  try {
    items = (await api.robots()).items || [];
  } catch (err) {
    clear(root).append(h("h1", {}, "Robots"), h("p", { class: "error-text", role: "alert" }, `could not load robots: ${err.message}`));
    return;
  }
  const cols = ["robot", "vx [m/s]", "vy [m/s]", "vyaw [rad/s]", "radius [m]", "tracking error [m]", "paper [m]", "source"];
  clear(root).append(
    h("h1", {}, "Robots"),
    h("div", { class: "table-wrap" },
      h("table", { class: "robots", id: "robots-table" },
        h("caption", { class: "sr-only" }, "Robot profiles"),
        h("thead", {}, h("tr", {}, cols.map((c) => h("th", { scope: "col" }, c)))),
        h("tbody", {}, items.map((r) => h("tr", {},
          h("th", { scope: "row" }, r.name),
          h("td", {}, limit(r.limits?.vx)), h("td", {}, limit(r.limits?.vy)), h("td", {}, limit(r.limits?.vyaw)),
          h("td", {}, fmtNum(r.radius, 2)),
          h("td", {}, fmtNum(r.tracking_error_m, 3)),
          h("td", {}, fmtNum(r.paper_tracking_error_m, 2)),
          h("td", {}, r.builtin ? "built-in" : "user")))))));
}
