// Jobs view (#/jobs): live table with filters and pagination, submit form, cancel / retry.

import { api, ApiError, isFinal } from "./api.js";
import { age, bannerJob, clear, fmtHours, h, hideBanner, showBanner } from "./dom.js";
import { FIELDS, validateSpec } from "./validate.js";

const PAGE = 50;
const NO_VOCAB = { job_kinds: [], job_states: [], variants: [], expert_kinds: [], presets: [], suites: [], tables: [], policies: [], mujoco_robots: [], baselines: [] };

export function stateBadge(state) {
  return h("span", { class: `state state-${state}` }, state);
}

export function progressBar(job) {
  const p = Math.max(0, Math.min(1, Number(job.progress) || 0));
  return h(
    "span",
    { class: "progress-cell" },
    h("progress", { max: 1, value: p, "aria-label": `progress ${Math.round(p * 100)}%` }),
    h("span", { class: "pct" }, `${Math.round(p * 100)}%`),
  );
}

/** What a job's final state says in a banner: "j-1 cancelled". */
const endedText = (job) => `${job.id} ${job.state}`;

/**
 * Buttons for the actions a job's state allows. A cancel answers with the job as it is now:
 * a queued job is cancelled at once ("j-1 cancelled"), a running one only asked to stop
 * ("cancel requested for j-1"; `settleJobBanner` says how it ended).
 */
export function jobActions(job, onChanged) {
  const act = async (fn, label, describe) => {
    try {
      const updated = await fn(job.id);
      hideBanner();
      onChanged(updated);
      const pending = updated.id === job.id && !isFinal(updated);
      showBanner(describe(updated), "info", { job: pending ? String(job.id) : "" });
    } catch (err) {
      showBanner(`${label} failed: ${err.message}`);
    }
  };
  const cancelled = (u) => (isFinal(u) ? endedText(u) : `cancel requested for ${job.id}; it stops within seconds`);
  const retried = (u) => `retry of ${job.id}: new job ${u.id}`;
  const out = [];
  if (!isFinal(job)) {
    out.push(h("button", { type: "button", class: "btn-small", "data-action": "cancel", onclick: () => act(api.cancel, "cancel", cancelled) }, "Cancel"));
  }
  if (job.state === "failed" || job.state === "cancelled") {
    out.push(h("button", { type: "button", class: "btn-small", "data-action": "retry", onclick: () => act(api.retry, "retry", retried) }, "Retry"));
  }
  return out;
}

/** When `job` (a change from the SSE streams) ended and the banner is about it ("cancel
 * requested for ..."), say how it ended. */
export function settleJobBanner(job) {
  if (job && isFinal(job) && bannerJob() === String(job.id)) showBanner(endedText(job), "info");
}

function ett(job) {
  return fmtHours(job.ett_h);
}

function rowCells(job, onChanged) {
  const spec = job.spec || {};
  return [
    h("td", {}, h("a", { href: `#/jobs/${encodeURIComponent(job.id)}` }, String(job.id))),
    h("td", {}, job.kind),
    h("td", {}, spec.robot ?? "–"),
    h("td", {}, spec.variant ?? (job.kind === "evaluate" ? spec.policy : null) ?? "–"),
    h("td", {}, stateBadge(job.state)),
    h("td", {}, progressBar(job)),
    h("td", { class: "age", "data-created": job.created_at || "" }, age(job.created_at)),
    h("td", {}, ett(job)),
    h("td", { class: "actions" }, jobActions(job, onChanged)),
  ];
}

/**
 * The label of an adapt's "no expert" option: the expert the server then uses, by the rule
 * of server/planning.py (`_adapt`, `_expert_source`): the variant's expert kind
 * (vocabulary `variant_experts`); of that kind the shipped General Expert "ge-<kind>", else
 * the newest trained one, else a pretrain queued first. An unguided variant uses none.
 * @param {string} variant
 * @param {{vocab: any, experts: {id: string, kind: string}[]}} ctx  experts: newest first
 */
export function defaultExpertLabel(variant, ctx) {
  const kinds = (ctx.vocab || {}).variant_experts;
  if (!kinds || !(variant in kinds)) return "default: chosen by the server";
  const kind = kinds[variant];
  if (!kind) return `none (${variant} is unguided)`;
  const experts = ctx.experts || [];
  // the expert's name first: a narrow select shows the start of its label
  if (experts.some((e) => e.id === `ge-${kind}`)) return `default: ge-${kind} (shipped)`;
  const newest = experts.find((e) => e.kind === kind);
  if (newest) return `default: ${newest.id} (the newest ${kind} expert)`;
  return `default: a ${kind} pretrain, queued first`;
}

/** Fields of the submit form: label and input widget for each spec key. */
function fieldWidget(name, ctx, kind) {
  const select = (options, value) =>
    h("select", { id: `f-${name}`, name, "aria-describedby": `err-${name}` },
      options.map(([v, label]) => h("option", { value: v, selected: v === value }, label)));
  const text = (value, mode, placeholder) =>
    h("input", { id: `f-${name}`, name, type: "text", inputmode: mode, value, placeholder, autocomplete: "off", "aria-describedby": `err-${name}` });
  const opts = (xs) => xs.map((x) => [x, x]);
  const vocab = ctx.vocab || NO_VOCAB; // names from GET /api/vocabulary
  switch (name) {
    case "robot": {
      if (kind === "pretrain") // the data's agent: the ideal 0.2 m disc, or a robot for a baseline
        return ["robot", select(opts(["ideal", ...(ctx.robots.length ? ctx.robots : ["go2"])]), "ideal")];
      const robots = kind === "experiment" ? ["go2"] : ctx.robots.length ? ctx.robots : ["go2"];
      return ["robot", select(opts(robots), robots.includes("go2") ? "go2" : robots[0])];
    }
    case "baseline":
      return ["baseline", select([["", "none (a General Expert)"], ...opts(vocab.baselines || [])], "")];
    case "variant":
      return ["variant", select(opts(vocab.variants), "cenav")];
    case "expert": // the first option's label follows the variant (submitForm: syncExpertDefault)
      return ["expert", select([["", defaultExpertLabel("cenav", ctx)], ...ctx.experts.map((e) => [String(e.id), `${e.id} (${e.kind})`])], "")];
    case "expert_kind":
      return ["expert (a baseline sets its own)", select(opts(vocab.expert_kinds), "velflow")];
    case "preset":
      return ["preset", select(opts(vocab.presets), "quick")];
    case "minutes":
      return ["minutes", text(kind === "adapt" || kind === "experiment" ? "10" : "", "decimal", "e.g. 10")];
    case "iterations":
      return ["iterations", text("", "numeric", "or iterations")];
    case "seed":
      return ["seed", text("0", "numeric")];
    case "num_envs":
      return ["num_envs", text("1024", "numeric")];
    case "threads":
      return ["threads", text("1", "numeric")];
    case "validation_suite": // the curve behind time-to-90 % and the ETT ratio
      return ["validation suite", select([["", "none"], ...opts(vocab.suites)], "quick")];
    case "validation_every":
      return ["validate every [iterations]", text("50", "numeric")];
    case "policy": {
      const list = h("datalist", { id: "policy-options" }, [...vocab.policies, ...vocab.variants].map((p) => h("option", { value: p })));
      const input = text("dwa", "text", `${vocab.policies.join(", ")}, a variant or a job id`);
      input.setAttribute("list", "policy-options");
      return ["policy", h("span", {}, input, list)];
    }
    case "suite":
      return ["suite", select(opts(vocab.suites), "quick")];
    case "table":
      return ["table", select(opts(vocab.tables), "main")];
    case "seeds":
      return ["seeds", text("0", "text", "e.g. 0,1,2")];
    case "rows":
      // filled by loadRowOptions once the chosen table's labels are fetched
      return ["rows", h("div", { id: "f-rows", class: "checklist", role: "group", "aria-label": "rows (none checked: all)", "aria-describedby": "err-rows" },
        h("span", { class: "muted" }, "loading the table's rows…"))];
    case "mujoco":
      return ["MuJoCo robot", select(opts(vocab.mujoco_robots), "hummingbird")];
    case "duration":
      return ["duration [s]", text("300", "decimal")];
    case "driver": // DAgger: this expert drives while DWA labels the states it reaches
      return ["driver (DAgger)", select([["", "none: DWA drives"], ...ctx.experts.map((e) => [String(e.id), `${e.id} (${e.kind})`])], "")];
    case "init":
      return ["start from", select([["", "fresh weights"], ...ctx.experts.map((e) => [String(e.id), `${e.id} (${e.kind})`])], "")];
    case "steps":
      return ["steps", text("", "numeric", "the preset's")];
    case "lr":
      return ["learning rate", text("", "decimal", "5e-4")];
    case "lr_final": // cosine decay to this fraction of lr; 1 keeps it constant
      return ["final lr fraction", text("", "decimal", "0.1")];
    case "weighting": // what one epoch visits once (cenav/expert/dataset.py)
      return ["weighting", select([["", "default (pairs)"], ...opts(vocab.weightings || [])], "")];
    case "register_robot":
      return ["register as robot", select([["no", "no"], ["yes", "yes"]], "no")];
    default:
      return [name, text("", "text")];
  }
}

/** Row labels per table, as the API lists them (cached for the page's life). */
const rowLabelCache = new Map();

/**
 * The row labels of `table` and where they came from. GET /api/vocabulary does not list
 * them; GET /api/results/files builds every row of the table (cenav.results.paper ROWS, the
 * labels ExperimentSpec.rows is checked against); if that fails (a malformed results file:
 * 409), GET /api/results, whose rows are the newest experiment's (all rows when there is none).
 * @param {string} table
 * @returns {Promise<{labels: string[], note: string}>}
 */
async function tableRowLabels(table) {
  if (rowLabelCache.has(table)) return rowLabelCache.get(table);
  let out;
  try {
    out = { labels: (await api.resultsFiles(table)).rows.map((r) => r.method), note: "" };
  } catch (err) {
    const rows = (await api.results(table)).rows.map((r) => r.method);
    out = { labels: rows, note: `rows of the newest ${table} experiment (GET /api/results/files failed: ${err.message})` };
  }
  rowLabelCache.set(table, out);
  return out;
}

function submitForm(ctx, onSubmitted) {
  const kinds = (ctx.vocab || NO_VOCAB).job_kinds.filter((k) => k in FIELDS);
  // evaluate first: the cheap kind (a pretrain takes hours at paper scale)
  const kindSel = h("select", { id: "f-kind", name: "kind" },
    kinds.map((k) => h("option", { value: k, selected: k === "evaluate" }, k)));
  const fieldsBox = h("div", { class: "fields" });
  const status = h("p", { class: "form-status", "aria-live": "polite" });

  const renderFields = () => {
    clear(fieldsBox);
    for (const name of FIELDS[kindSel.value] || []) {
      const [label, widget] = fieldWidget(name, ctx, kindSel.value);
      fieldsBox.appendChild(
        h("div", { class: "field", "data-field": name },
          h("label", { for: `f-${name}` }, label),
          widget,
          h("span", { class: "field-error", id: `err-${name}`, role: "alert" })),
      );
    }
  };
  // experiment: the rows checklist follows the chosen table; null while (or if not) loaded
  let rowLabels = null;
  const loadRowOptions = async () => {
    const tableSel = fieldsBox.querySelector("#f-table");
    const box = fieldsBox.querySelector("#f-rows");
    if (!tableSel || !box) return;
    const table = tableSel.value;
    rowLabels = null;
    box.dataset.table = "";
    clear(box).appendChild(h("span", { class: "muted" }, "loading the table's rows…"));
    let got;
    try {
      got = await tableRowLabels(table);
    } catch (err) {
      if (tableSel.value === table && box.isConnected) {
        clear(box).appendChild(h("span", { class: "muted" }, `could not load the rows of ${table} (${err.message}); all rows will run`));
      }
      return;
    }
    if (tableSel.value !== table || !box.isConnected) return; // the table or kind changed meanwhile
    rowLabels = got.labels;
    clear(box).append(
      ...got.labels.map((label, i) =>
        h("label", { class: "check" },
          h("input", { type: "checkbox", name: "rows", value: label, id: `f-rows-${i}` }), ` ${label}`)),
      h("span", { class: "muted hint" }, got.note || "none checked: all rows"),
    );
    box.dataset.table = table;
  };
  const renderFieldsAndRows = () => {
    renderFields();
    rowLabels = null;
    const tableSel = fieldsBox.querySelector("#f-table");
    if (tableSel && fieldsBox.querySelector("#f-rows")) {
      tableSel.addEventListener("change", loadRowOptions);
      loadRowOptions();
    }
  };
  // adapt: the default expert's label names the one the chosen variant gets
  const syncExpertDefault = () => {
    const variant = fieldsBox.querySelector("#f-variant");
    const first = fieldsBox.querySelector("#f-expert option[value='']");
    if (variant && first) first.textContent = defaultExpertLabel(variant.value, ctx);
  };
  fieldsBox.addEventListener("change", (ev) => { if (ev.target.id === "f-variant") syncExpertDefault(); });
  kindSel.addEventListener("change", () => { renderFieldsAndRows(); syncExpertDefault(); });

  const form = h("form", { id: "submit-form", class: "card", novalidate: true, "aria-labelledby": "submit-title" },
    h("h2", { id: "submit-title" }, "Submit a job"),
    h("div", { class: "field" }, h("label", { for: "f-kind" }, "kind"), kindSel),
    fieldsBox,
    h("button", { type: "submit", id: "submit-btn" }, "Submit"),
    status,
  );

  const showErrors = (errors) => {
    for (const span of form.querySelectorAll(".field-error")) span.textContent = "";
    for (const input of form.querySelectorAll("[aria-invalid]")) input.removeAttribute("aria-invalid");
    for (const [field, msg] of Object.entries(errors)) {
      const span = form.querySelector(`#err-${CSS.escape(field)}`) || form.querySelector("#err-kind");
      const input = form.querySelector(`#f-${CSS.escape(field)}`);
      if (input) input.setAttribute("aria-invalid", "true");
      if (span) span.textContent = msg;
      else status.textContent = `${field}: ${msg}`;
    }
  };

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const kind = kindSel.value;
    const raw = {};
    for (const el of fieldsBox.querySelectorAll("input, select")) {
      if (!el.name) continue;
      if (el.type === "checkbox") {
        if (!(el.name in raw)) raw[el.name] = [];
        if (el.checked) raw[el.name].push(el.value);
      } else raw[el.name] = el.value;
    }
    const { spec, errors } = validateSpec(kind, raw, { robots: ctx.robots, vocab: ctx.vocab, tableRows: rowLabels });
    showErrors(errors);
    status.textContent = "";
    if (Object.keys(errors).length) {
      const first = form.querySelector("[aria-invalid]");
      if (first) first.focus();
      return;
    }
    const btn = form.querySelector("#submit-btn");
    btn.disabled = true;
    try {
      const job = await api.submit(kind, spec, crypto.randomUUID ? crypto.randomUUID() : String(Math.random()));
      status.textContent = `submitted ${kind} job ${job.id}`;
      onSubmitted(job);
    } catch (err) {
      if (err instanceof ApiError && err.status === 422) {
        const fe = err.fieldErrors();
        if (fe.expert && kind === "pretrain") fe.expert_kind = fe.expert;
        showErrors(fe);
        status.textContent = `rejected by the server: ${err.message}`;
      } else {
        showBanner(`submit failed: ${err.message}`);
      }
    } finally {
      btn.disabled = false;
    }
  });
  renderFieldsAndRows();
  syncExpertDefault();
  return form;
}

/**
 * Render the jobs view into `root`.
 * @param {HTMLElement} root
 * @param {{robots: string[], experts: any[], onJob: (fn) => () => void, addCleanup: (fn) => void}} ctx
 */
export async function renderJobs(root, ctx) {
  const vocab = ctx.vocab || NO_VOCAB;
  const state = { offset: 0, total: 0, filters: { kind: "", robot: "", state: "" } };
  const rows = new Map();
  const tbody = h("tbody");
  const totalEl = h("span", { class: "muted", id: "jobs-total" });
  const prev = h("button", { type: "button", class: "btn-small", id: "page-prev" }, "‹ Newer");
  const next = h("button", { type: "button", class: "btn-small", id: "page-next" }, "Older ›");

  const matches = (job) => {
    const f = state.filters;
    return (!f.kind || job.kind === f.kind) && (!f.state || job.state === f.state) && (!f.robot || (job.spec || {}).robot === f.robot);
  };

  const upsert = (job, { prepend = false } = {}) => {
    const existing = rows.get(String(job.id));
    if (existing) {
      clear(existing).append(...rowCells(job, upsert));
      existing.className = `row-${job.state}`;
      return;
    }
    if (!prepend || state.offset !== 0 || !matches(job)) return;
    const tr = h("tr", { "data-id": String(job.id), class: `row-${job.state}` }, rowCells(job, upsert));
    rows.set(String(job.id), tr);
    tbody.insertBefore(tr, tbody.firstChild);
    state.total += 1;
    while (tbody.children.length > PAGE) {
      const last = tbody.lastElementChild;
      rows.delete(last.dataset.id);
      last.remove();
    }
    updatePager();
  };

  const updatePager = () => {
    const end = Math.min(state.offset + PAGE, state.total);
    totalEl.textContent = state.total ? `${state.offset + 1}–${end} of ${state.total}` : "no jobs";
    prev.disabled = state.offset === 0;
    next.disabled = end >= state.total;
  };

  const load = async () => {
    try {
      const page = await api.jobs({ ...state.filters, limit: PAGE, offset: state.offset });
      rows.clear();
      const frag = document.createDocumentFragment();
      for (const job of page.items) {
        const tr = h("tr", { "data-id": String(job.id), class: `row-${job.state}` }, rowCells(job, upsert));
        rows.set(String(job.id), tr);
        frag.appendChild(tr);
      }
      clear(tbody).appendChild(frag);
      state.total = page.total;
      updatePager();
    } catch (err) {
      showBanner(`could not load jobs: ${err.message}`);
    }
  };

  const filterSel = (name, options) =>
    h("label", { class: "filter" }, name,
      h("select", { id: `filter-${name}`, name, onchange: (ev) => { state.filters[name] = ev.target.value; state.offset = 0; load(); } },
        h("option", { value: "" }, "all"), options.map((o) => h("option", { value: o }, o))));

  prev.addEventListener("click", () => { state.offset = Math.max(0, state.offset - PAGE); load(); });
  next.addEventListener("click", () => { state.offset += PAGE; load(); });

  const table = h("table", { class: "jobs", id: "jobs-table" },
    h("caption", { class: "sr-only" }, "Jobs, newest first"),
    h("thead", {}, h("tr", {}, ["id", "kind", "robot", "variant / policy", "state", "progress", "age", "ETT", ""].map((c) => h("th", { scope: "col" }, c)))),
    tbody);

  clear(root).append(
    h("h1", {}, "Jobs"),
    h("div", { class: "jobs-layout" },
      h("section", { class: "jobs-list", "aria-label": "Job list" },
        h("form", { class: "filters", onsubmit: (e) => e.preventDefault() },
          filterSel("kind", vocab.job_kinds), filterSel("robot", ctx.robots), filterSel("state", vocab.job_states)),
        h("div", { class: "table-wrap" }, table),
        h("div", { class: "pager" }, prev, totalEl, next)),
      submitForm(ctx, (job) => upsert(job, { prepend: true }))),
  );

  // a job we have not seen is new only when it is queued (an update of an older job
  // on another page must not be prepended)
  ctx.addCleanup(ctx.onJob((job) => upsert(job, { prepend: job.state === "queued" })));
  const timer = setInterval(() => {
    for (const td of tbody.querySelectorAll("td.age")) td.textContent = age(td.dataset.created);
  }, 10000);
  ctx.addCleanup(() => clearInterval(timer));
  await load();
}
