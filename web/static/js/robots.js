// The robots page (#/robots): the profiles with their command ranges and tracking errors,
// and a form that adds a robot (POST /api/robots) from fields or from a JSON profile file.

import { ApiError, api } from "./api.js";
import { clear, fmtNum, h, showBanner } from "./dom.js";

const AXES = [
  ["vx", "m/s", -1.0, 1.0],
  ["vy", "m/s", 0.0, 0.0],
  ["vyaw", "rad/s", -1.0, 1.0],
];

/** A limit as the API gives it: s for (-s, s) -> "±s", [lo, hi] -> "lo … hi", 0 -> "0". */
export function limitText(v) {
  if (Array.isArray(v)) return Number(v[0]) === 0 && Number(v[1]) === 0 ? "0" : `${fmtNum(v[0], 2)} … ${fmtNum(v[1], 2)}`;
  if (Number(v) === 0) return "0";
  return `±${fmtNum(v, 2)}`;
}

/** (lo, hi) of a limit as written in a profile: s -> (-s, s), [lo, hi] as is. */
function range(v) {
  if (Array.isArray(v)) return [Number(v[0]), Number(v[1])];
  const s = Number(v);
  return [-s, s];
}

/**
 * The profile document from the form's raw values, and per-field errors (the rules of
 * cenav/embodiments/profiles.py: min <= 0 <= max, vx max > 0). A symmetric range is
 * written as its number, like the built-in profiles.
 * @param {Record<string, string>} raw  name, radius, vx_min, vx_max, ...
 * @param {Record<string, any>} base  a loaded profile file (controller, source) or {}
 */
export function robotDocument(raw, base = {}) {
  const errors = {};
  const doc = { ...base };
  const name = String(raw.name ?? "").trim();
  if (!/^[a-z0-9_-]{1,64}$/.test(name)) errors.name = "name must be 1-64 characters of a-z, 0-9, _ or -";
  doc.name = name;
  const radius = Number(raw.radius);
  if (String(raw.radius ?? "").trim() === "" || !Number.isFinite(radius) || radius <= 0) errors.radius = "radius must be a number > 0";
  doc.radius = radius;
  doc.limits = {};
  for (const [axis] of AXES) {
    const lo = Number(raw[`${axis}_min`]);
    const hi = Number(raw[`${axis}_max`]);
    const blank = [raw[`${axis}_min`], raw[`${axis}_max`]].some((v) => String(v ?? "").trim() === "");
    if (blank || !Number.isFinite(lo) || !Number.isFinite(hi)) errors[axis] = `${axis}: min and max must be numbers`;
    else if (lo > 0 || hi < 0) errors[axis] = `${axis}: need min <= 0 <= max (the robot must be able to stop)`;
    else if (axis === "vx" && hi <= 0) errors[axis] = "vx: max must be > 0 (forward motion)";
    doc.limits[axis] = lo === -hi ? hi : [lo, hi];
  }
  return { doc, errors };
}

function robotsTable(items) {
  const cols = ["robot", "vx [m/s]", "vy [m/s]", "vyaw [rad/s]", "radius [m]", "tracking error [m]", "paper [m]", "source"];
  return h("div", { class: "table-wrap" },
    h("table", { class: "robots", id: "robots-table" },
      h("caption", { class: "sr-only" }, "Robot profiles"),
      h("thead", {}, h("tr", {}, cols.map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, items.map((r) => h("tr", { "data-name": r.name },
        h("th", { scope: "row" }, r.name),
        AXES.map(([axis]) => h("td", { "data-axis": axis }, limitText(r.limits?.[axis]))),
        h("td", {}, fmtNum(r.radius, 2)),
        h("td", {}, fmtNum(r.tracking_error_m, 3)),
        h("td", {}, fmtNum(r.paper_tracking_error_m, 2)),
        h("td", {}, r.builtin ? "built-in" : "user"))))));
}

function numberInput(id, value, label) {
  return h("input", { id, name: id.slice(2).replace("-", "_"), type: "text", inputmode: "decimal", value: String(value),
    autocomplete: "off", "aria-label": label });
}

function addForm(onAdded) {
  let base = {}; // the loaded JSON profile (controller, source), if any
  const status = h("p", { class: "form-status", id: "robot-status", "aria-live": "polite" });
  const err = (field) => h("span", { class: "field-error", id: `rerr-${field}`, role: "alert" });
  const file = h("input", { id: "r-file", type: "file", accept: ".json,application/json", "aria-describedby": "rerr-file" });
  const form = h("form", { id: "robot-form", class: "card", novalidate: true, "aria-labelledby": "robot-form-title" },
    h("h2", { id: "robot-form-title" }, "Add a robot"),
    h("p", { class: "muted" }, "Limits per axis as min … max (0 … 0 for an axis the robot lacks, e.g. vy of a differential drive). ",
      "A JSON profile file fills the form and keeps its controller model; for YAML use ", h("code", {}, "cenav-cli robots add FILE"), "."),
    h("div", { class: "field" }, h("label", { for: "r-file" }, "profile file (.json)"), file, err("file")),
    h("div", { class: "field" }, h("label", { for: "r-name" }, "name"),
      h("input", { id: "r-name", name: "name", type: "text", autocomplete: "off", placeholder: "e.g. mybase", "aria-describedby": "rerr-name" }), err("name")),
    h("div", { class: "field" }, h("label", { for: "r-radius" }, "radius [m]"),
      h("input", { id: "r-radius", name: "radius", type: "text", inputmode: "decimal", value: "0.3", autocomplete: "off", "aria-describedby": "rerr-radius" }), err("radius")),
    AXES.map(([axis, unit, lo, hi]) => h("div", { class: "field", "data-field": axis },
      h("label", { for: `r-${axis}-min` }, `${axis} [${unit}] min … max`),
      h("span", { class: "range-inputs" },
        numberInput(`r-${axis}-min`, lo, `${axis} min`), " … ", numberInput(`r-${axis}-max`, hi, `${axis} max`)),
      err(axis))),
    h("button", { type: "submit", id: "robot-submit" }, "Add robot"),
    status);

  const showErrors = (errors) => {
    for (const span of form.querySelectorAll(".field-error")) span.textContent = "";
    for (const input of form.querySelectorAll("[aria-invalid]")) input.removeAttribute("aria-invalid");
    for (const [field, msg] of Object.entries(errors)) {
      const axis = field.replace(/\[\d\]$/, "");
      const span = form.querySelector(`#rerr-${CSS.escape(axis)}`);
      for (const input of form.querySelectorAll(`#r-${CSS.escape(axis)}, #r-${CSS.escape(axis)}-min, #r-${CSS.escape(axis)}-max`)) {
        input.setAttribute("aria-invalid", "true");
      }
      if (span) span.textContent = msg;
      else status.textContent = msg;
    }
  };
  const set = (id, v) => { form.querySelector(`#${id}`).value = String(v); };

  file.addEventListener("change", async () => {
    showErrors({});
    const f = file.files && file.files[0];
    if (!f) return;
    try {
      const doc = JSON.parse(await f.text());
      if (!doc || typeof doc !== "object" || Array.isArray(doc)) throw new Error("not a profile object");
      base = doc;
      if (doc.name !== undefined) set("r-name", doc.name);
      if (doc.radius !== undefined) set("r-radius", doc.radius);
      for (const [axis] of AXES) {
        if (doc.limits && doc.limits[axis] !== undefined) {
          const [lo, hi] = range(doc.limits[axis]);
          set(`r-${axis}-min`, lo);
          set(`r-${axis}-max`, hi);
        }
      }
      status.textContent = `loaded ${f.name}`;
    } catch (e) {
      base = {};
      showErrors({ file: `${f.name} is not a JSON profile (${e.message})` });
    }
  });

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    status.textContent = "";
    const raw = {};
    for (const el of form.querySelectorAll("input[name]")) raw[el.name] = el.value;
    const { doc, errors } = robotDocument(raw, base);
    showErrors(errors);
    if (Object.keys(errors).length) {
      const first = form.querySelector("[aria-invalid]");
      if (first) first.focus();
      return;
    }
    const btn = form.querySelector("#robot-submit");
    btn.disabled = true;
    try {
      const robot = await api.addRobot(doc);
      status.textContent = `added robot ${robot.name}`;
      await onAdded(robot);
    } catch (e) {
      if (e instanceof ApiError && (e.status === 422 || e.status === 409)) {
        const why = typeof e.detail === "string" ? e.detail : e.message;  // no "409: " in a sentence
        showErrors(e.status === 422 ? e.fieldErrors() : { name: why });
        status.textContent = `refused by the server: ${why}`;
      } else {
        showBanner(`adding the robot failed: ${e.message}`);
      }
    } finally {
      btn.disabled = false;
    }
  });
  return form;
}

/** @param {HTMLElement} root @param {{robots: string[]}} [ctx] the app context (robot names) */
export async function renderRobots(root, ctx) {
  clear(root).append(h("h1", {}, "Robots"), h("p", { class: "muted" }, "loading…"));
  const tableBox = h("div", { id: "robots-box" });
  const load = async () => {
    const items = (await api.robots()).items || [];
    clear(tableBox).append(robotsTable(items));
    if (ctx) ctx.robots = items.map((r) => r.name);
  };
  try {
    await load();
  } catch (err) {
    clear(root).append(h("h1", {}, "Robots"), h("p", { class: "error-text", role: "alert" }, `could not load robots: ${err.message}`));
    return;
  }
  clear(root).append(h("h1", {}, "Robots"), tableBox, addForm(load));
}
