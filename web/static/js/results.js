// Results (#/results): the paper's Tables 1-3 with measured values beside the paper's
// (the robots page is robots.js).

import { api } from "./api.js";
import { clear, fmtHours, fmtNum, h } from "./dom.js";

// captions of the tables GET /api/vocabulary lists (a table not named here shows its name)
const TITLES = {
  ablation: "Table 1 — ablation (Go2)",
  main: "Table 2 — main comparison (Go2)",
  cross: "Table 3 — cross-embodiment",
};

/** Column -> how its values read: ETT is a duration in hours ("14.4 s", "1.50 h"), the
 * rest are rates shown with `digits` decimals. */
const isDuration = (column) => column === "ett_h";
const HEADERS = { msr: "mSR", mspl: "mSPL", ett_h: "ETT" };
/** A column's header as `cenav-cli results` prints it: "SR 100", "SPL 700", "mSR", "ETT". */
const columnHeader = (column) =>
  HEADERS[column] ?? column.replace(/^(sr|spl)_no(\d+)$/, (_, m, n) => `${m.toUpperCase()} ${n}`);

/** `value` (and `std`) of `column` as text: a duration in the mean's unit, else a number
 * (`fixed`: always `digits` decimals, as the CLI's tables print them). */
function fmtValue(column, value, digits, like = value, fixed = false) {
  if (isDuration(column)) return fmtHours(value, like);
  return fixed && Number.isFinite(Number(value)) ? Number(value).toFixed(digits) : fmtNum(value, digits);
}

/**
 * What a cell shows: "mean ± std (n=k)" over the seeds measured so far ("± std" from two
 * seeds on), else what the jobs behind it are doing
 * (cells: `{value, paper, job_id, state, n, std}`, GET /api/results).
 * @param {string} [column]  the cell's column (ett_h: a duration, "14.4 s" rather than "0")
 * @returns {{text: string, status: string}} status: measured | failed | cancelled | pending | running | missing | none
 */
export function cellStatus(c, column = "") {
  if (c && c.value !== null && c.value !== undefined) {
    const std = c.std === null || c.std === undefined ? "" : ` ± ${fmtValue(column, c.std, 4, c.value)}`;
    const n = c.n === null || c.n === undefined ? "" : ` (n=${c.n})`;
    return { text: `${fmtValue(column, c.value, 4)}${std}${n}`, status: "measured" };
  }
  const state = c ? c.state : null;
  if (state === "failed") return { text: "failed", status: "failed" };
  if (state === "cancelled") return { text: "cancelled", status: "cancelled" };
  if (state === "queued") return { text: "pending", status: "pending" };
  if (state === "running") return { text: "running", status: "running" };
  if (state === "succeeded") return { text: "n/a", status: "missing" };
  return { text: "–", status: "none" };
}

function cell(c, column) {
  const { text: measured, status } = cellStatus(c, column);
  if (!c) return h("td", { class: "muted", "data-status": status }, measured);
  const files = c.files && c.files.length ? `; from ${c.files.join(", ")}` : "";
  const jobs = c.job_ids && c.job_ids.length > 1 ? `jobs ${c.job_ids.join(", ")}` : `job ${c.job_id}`;
  const value = c.job_id
    ? h("a", { href: `#/jobs/${encodeURIComponent(c.job_id)}`, title: `${jobs} (${c.state ?? "?"})${files}` }, measured)
    : h("span", {}, measured);
  return h("td", { "data-status": status, class: `cell-${status}` },
    h("span", { class: "measured" }, value),
    paperValue(c, column));
}

/** The paper's value beside a measured one (none when the paper has none). */
function paperValue(c, column) {
  if (!c || c.paper === null || c.paper === undefined) return null;
  return h("span", { class: "paper", title: "paper value" }, `paper ${fmtValue(column, c.paper, 4)}`);
}

/** The table of a GET /api/results body, named by the heading whose id is `labelId` (the
 * title is shown once: in that heading, not again in a caption). */
export function resultsTable(data, labelId) {
  const cols = data.columns || [];
  return h("div", { class: "table-wrap" },
    h("table", { class: "results", "data-table": data.table, "aria-labelledby": labelId },
      h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "method"), cols.map((c) => h("th", { scope: "col" }, columnHeader(c))))),
      h("tbody", {}, (data.rows || []).map((r) =>
        h("tr", {}, h("th", { scope: "row" }, r.method), cols.map((c) => cell((r.cells || {})[c], c)))))));
}

/**
 * One cell of a table built from results files (GET /api/results/files): "mean ± std"
 * (n seeds) or "not measured", the paper's value beside; "N/A" for the ETT of a method
 * without training.
 * @param {string} [column]  the cell's column (ett_h: a duration)
 * @returns {{text: string, status: string}} status: measured | missing | na
 */
export function fileCellStatus(c, column = "") {
  if (c && c.applicable === false) return { text: "N/A", status: "na" };
  if (!c || c.mean === null || c.mean === undefined) return { text: "not measured", status: "missing" };
  const std = c.std === null || c.std === undefined ? "" : ` ± ${fmtValue(column, c.std, 3, c.mean, true)}`;
  return { text: `${fmtValue(column, c.mean, 3, c.mean, true)}${std} (n=${c.n})`, status: "measured" };
}

function fileCell(c, column) {
  const { text, status } = fileCellStatus(c, column);
  return h("td", { "data-status": status, class: `cell-${status}` },
    h("span", { class: "measured", title: c && c.jobs ? `jobs: ${c.jobs.join(", ")}` : "" }, text),
    paperValue(c, column));
}

/** The table of a GET /api/results/files body (the same rows and columns as the live one). */
export function filesTable(data, labelId) {
  const cols = data.columns || [];
  return h("div", { class: "table-wrap results" },  // .results: the live table's cell styles
    h("table", { class: "results-files", "data-table": data.table, "aria-labelledby": labelId },
      h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "method"), h("th", { scope: "col" }, "n"),
        cols.map((c) => h("th", { scope: "col" }, columnHeader(c))))),
      h("tbody", {}, (data.rows || []).map((r) =>
        h("tr", {}, h("th", { scope: "row" }, r.method), h("td", {}, String(r.n)),
          cols.map((c) => fileCell((r.cells || {})[c], c)))))));
}

async function renderFiles(table, box) {
  const id = `results-${table}-files`;
  try {
    const data = await api.resultsFiles(table);
    box.append(h("h3", { id }, `From the results files in ${data.results_dir}/ (mean ± std over seeds)`),
      filesTable(data, id));
  } catch (err) {
    box.append(h("p", { class: "error-text", role: "alert" }, `results files: ${err.message}`));
  }
}

export async function renderResults(root, ctx = {}) {
  const tables = ctx.vocab ? ctx.vocab.tables : Object.keys(TITLES);
  const sections = tables.map((table) => {
    const title = TITLES[table] || table;
    const box = h("section", { class: "card", id: `results-${table}` }, h("h2", { id: `results-${table}-title` }, title), h("p", { class: "muted" }, "loading…"));
    return [table, title, box];
  });
  clear(root).append(
    h("h1", {}, "Results"),
    h("p", { class: "muted" }, "Measured value (link: the job that produced it) beside the paper's value."),
    ...sections.map(([, , box]) => box));
  await Promise.all(sections.map(async ([table, title, box]) => {
    try {
      const data = await api.results(table);
      clear(box).append(h("h2", { id: `results-${table}-title` }, title), resultsTable(data, `results-${table}-title`));
      await renderFiles(table, box);
    } catch (err) {
      clear(box).append(h("h2", {}, title), h("p", { class: "error-text", role: "alert" }, `could not load: ${err.message}`));
    }
  }));
}
