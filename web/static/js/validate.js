// Client-side job-spec validation: the same rules as the API's JobCreate (docs/API.md,
// "Job kinds and specs"), so bad input never reaches the server unvalidated. The name lists
// (job kinds, variants, expert kinds, presets, suites, tables, policies) are not written here:
// they come from GET /api/vocabulary (cenav/vocabulary.py) and are passed in as `ctx.vocab`.

/** Fields shown in the submit form for each kind, in order. */
export const FIELDS = {
  adapt: ["robot", "variant", "expert", "minutes", "iterations", "seed", "num_envs", "threads", "validation_suite",
    "validation_every"],
  evaluate: ["robot", "policy", "suite", "seed"],
  pretrain: ["preset", "expert_kind", "baseline", "robot", "seed", "driver", "init", "steps", "lr", "lr_final", "weighting",
    "threads"],
  experiment: ["table", "robot", "minutes", "seeds", "rows", "num_envs"],
  sysid: ["name", "mujoco", "duration", "register_robot", "seed"],
};

/** A robot profile name (cenav/embodiments/ranges.py ROBOT_NAME_PATTERN). */
const PROFILE_NAME_RE = /^[a-z0-9_-]{1,64}$/;

/** A job id: letters, digits, "_" and "-". */
const JOB_ID_RE = /^[A-Za-z0-9_-]+$/;

const INT_RE = /^[+-]?\d+$/;
const NUM_RE = /^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/;

function parseInt10(raw) {
  const s = String(raw ?? "").trim();
  return INT_RE.test(s) ? Number.parseInt(s, 10) : Number.NaN;
}

function parseNum(raw) {
  const s = String(raw ?? "").trim();
  return NUM_RE.test(s) ? Number.parseFloat(s) : Number.NaN;
}

/** The most seeds an experiment takes (ExperimentSpec.seeds max_length), the largest seed. */
const MAX_SEEDS = 10;
const MAX_SEED = 2 ** 31 - 1;

/**
 * Parse an experiment's seeds field ("0,1,2"): 1..10 distinct integers in 0..2^31-1.
 * @param {string} raw  comma-separated integers; blank gives [0] (the API's default)
 * @returns {{seeds: number[] | null, error: string | null}}
 */
export function parseSeeds(raw) {
  const s = String(raw ?? "").trim();
  if (s === "") return { seeds: [0], error: null };
  const parts = s.split(",").map((p) => p.trim());
  const hint = "comma-separated integers >= 0, e.g. 0,1,2";
  const bad = parts.find((p) => !/^\d+$/.test(p) || Number(p) > MAX_SEED);
  if (bad !== undefined) return { seeds: null, error: `seeds must be ${hint} (${bad === "" ? "an empty entry" : `"${bad}"`} is not one)` };
  const seeds = parts.map((p) => Number.parseInt(p, 10));
  if (seeds.length > MAX_SEEDS) return { seeds: null, error: `seeds: at most ${MAX_SEEDS} values, got ${seeds.length}` };
  const dup = seeds.find((v, i) => seeds.indexOf(v) !== i);
  if (dup !== undefined) return { seeds: null, error: `seeds must be distinct (${dup} appears twice)` };
  return { seeds, error: null };
}

const blank = (v) => v === undefined || v === null || String(v).trim() === "";

/**
 * Validate raw form values and build the spec the API expects.
 * @param {string} kind
 * @param {Record<string, string | string[]>} raw  form values by field name (strings; `rows` of
 *   an experiment: the list of checked row labels)
 * @param {{robots?: string[], vocab?: Record<string, any>, tableRows?: string[] | null}} ctx  known
 *   robot names (GET /api/robots), the vocabulary (GET /api/vocabulary) and, for an experiment,
 *   the chosen table's row labels as the API lists them (null: not known, not checked here)
 * @returns {{spec: Record<string, any>, errors: Record<string,string>}}
 */
export function validateSpec(kind, raw, ctx = {}) {
  const errors = {};
  const spec = {};
  const robots = ctx.robots || [];
  const vocab = ctx.vocab;
  if (!vocab) return { spec, errors: { kind: "the vocabulary (GET /api/vocabulary) is not loaded; reload the page" } };
  const kinds = vocab.job_kinds;
  if (!kinds.includes(kind)) return { spec, errors: { kind: `kind must be one of ${kinds.join(", ")}` } };

  const oneOf = (field, allowed, key = field) => {
    const v = String(raw[field] ?? "").trim();
    if (!allowed.includes(v)) errors[field] = `${key} must be one of ${allowed.join(", ")}`;
    else spec[key] = v;
  };
  const seed = () => {
    if (blank(raw.seed)) {
      spec.seed = 0;
      return;
    }
    const s = parseInt10(raw.seed);
    if (!Number.isInteger(s) || s < 0) errors.seed = "seed must be an integer >= 0";
    else spec.seed = s;
  };
  const robot = (allowed) => {
    const v = String(raw.robot ?? "").trim();
    if (!v) errors.robot = "robot is required";
    else if (allowed.length && !allowed.includes(v)) errors.robot = `unknown robot "${v}" (known: ${allowed.join(", ")})`;
    else spec.robot = v;
  };
  const numEnvs = () => {
    if (blank(raw.num_envs)) spec.num_envs = 1024;
    else {
      const n = parseInt10(raw.num_envs);
      if (!Number.isInteger(n) || n < 1 || n > 4096) errors.num_envs = "num_envs must be an integer in 1..4096";
      else spec.num_envs = n;
    }
  };
  const threads = () => { // torch threads of a run, and the Ray CPUs it holds
    if (blank(raw.threads)) spec.threads = 1;
    else {
      const t = parseInt10(raw.threads);
      if (!Number.isInteger(t) || t < 1 || t > 256) errors.threads = "threads must be an integer in 1..256";
      else spec.threads = t;
    }
  };
  const positiveMinutes = (required) => {
    if (blank(raw.minutes)) {
      if (required) errors.minutes = "minutes is required";
      return null;
    }
    const m = parseNum(raw.minutes);
    if (!Number.isFinite(m) || m <= 0) {
      errors.minutes = "minutes must be a number > 0";
      return null;
    }
    return m;
  };

  if (kind === "pretrain") {
    oneOf("preset", vocab.presets);
    const b = String(raw.baseline ?? "").trim();
    const r = String(raw.robot ?? "ideal").trim() || "ideal";
    if (b) {
      // a Table 2 baseline sets its own architecture (bc: regression, dp: diffusion) and
      // learns one robot's DWA episodes (PretrainSpec)
      if (!vocab.baselines.includes(b)) errors.baseline = `baseline must be one of ${vocab.baselines.join(", ")} or none`;
      else spec.baseline = b;
      if (r === "ideal") errors.robot = "a baseline learns one robot's DWA episodes: choose a robot";
      else if (robots.length && !robots.includes(r)) errors.robot = `unknown robot "${r}" (known: ${robots.join(", ")})`;
      else spec.robot = r;
    } else {
      const e = String(raw.expert_kind ?? "").trim();
      if (!vocab.expert_kinds.includes(e)) errors.expert_kind = `expert must be one of ${vocab.expert_kinds.join(", ")}`;
      else spec.expert = e;
      if (r !== "ideal" && robots.length && !robots.includes(r)) errors.robot = `unknown robot "${r}" (known: ${robots.join(", ")})`;
      else spec.robot = r;
    }
    seed();
    // a DAgger round (PretrainSpec driver / init: expert ids, checked by the API)
    for (const field of ["driver", "init"]) {
      const v = String(raw[field] ?? "").trim();
      if (!v) continue;
      if (b) errors[field] = `a baseline imitates DWA's own episodes from fresh weights: no ${field}`;
      else spec[field] = v;
    }
    if (!blank(raw.steps)) {
      const n = parseInt10(raw.steps);
      if (!Number.isInteger(n) || n < 1 || n > 1e7) errors.steps = "steps must be an integer in 1..10000000";
      else spec.steps = n;
    }
    if (!blank(raw.lr)) {
      const x = parseNum(raw.lr);
      if (!Number.isFinite(x) || x <= 0 || x > 1) errors.lr = "lr must be a number in (0, 1]";
      else spec.lr = x;
    }
    if (!blank(raw.lr_final)) {
      const x = parseNum(raw.lr_final);
      if (!Number.isFinite(x) || x <= 0 || x > 1) errors.lr_final = "final lr fraction must be a number in (0, 1] (1: constant)";
      else spec.lr_final = x;
    }
    if (!blank(raw.weighting)) {
      const w = String(raw.weighting).trim();
      if (!(vocab.weightings || []).includes(w)) errors.weighting = `weighting must be one of ${(vocab.weightings || []).join(", ")}`;
      else spec.weighting = w;
    }
    threads();
  } else if (kind === "adapt") {
    robot(robots);
    oneOf("variant", vocab.variants);
    spec.expert = blank(raw.expert) ? null : String(raw.expert).trim();
    const minutes = positiveMinutes(false);
    let iterations = null;
    if (!blank(raw.iterations)) {
      const it = parseInt10(raw.iterations);
      if (!Number.isInteger(it) || it <= 0) errors.iterations = "iterations must be an integer > 0";
      else iterations = it;
    }
    if (blank(raw.minutes) && blank(raw.iterations)) {
      errors.minutes = "give exactly one of minutes or iterations";
    } else if (!blank(raw.minutes) && !blank(raw.iterations)) {
      errors.iterations = "give exactly one of minutes or iterations, not both";
    }
    spec.minutes = minutes;
    spec.iterations = iterations;
    seed();
    numEnvs();
    threads();
    // the validation curve: a suite or none ("" in the form, null in the spec), and its period;
    // a field absent from `raw` is left to the API's default
    if (raw.validation_suite !== undefined) {
      const vs = String(raw.validation_suite).trim();
      if (vs && !vocab.suites.includes(vs)) errors.validation_suite = `validation_suite must be one of ${vocab.suites.join(", ")} or none`;
      else spec.validation_suite = vs || null;
    }
    if (!blank(raw.validation_every)) { // blank or absent: the API's default period
      const e = parseInt10(raw.validation_every);
      if (!Number.isInteger(e) || e < 0 || e > 1e6) errors.validation_every = "validation_every must be an integer in 0..1000000";
      else spec.validation_every = e;
    }
  } else if (kind === "evaluate") {
    robot(robots);
    const p = String(raw.policy ?? "").trim();
    const named = [...vocab.policies, ...vocab.variants];
    if (!p) errors.policy = `policy is required (${vocab.policies.join(", ")}, an adapt variant or a job id)`;
    else if (!named.includes(p) && (!JOB_ID_RE.test(p) || p.length > 64)) {
      errors.policy = `policy must be one of ${vocab.policies.join(", ")}, an adapt variant or a job id`;
    } else spec.policy = p;
    oneOf("suite", vocab.suites);
    seed();
  } else if (kind === "experiment") {
    oneOf("table", vocab.tables);
    const r = String(raw.robot ?? "").trim();
    if (r !== "go2") errors.robot = 'experiment robot must be "go2"';
    else spec.robot = r;
    const m = positiveMinutes(true);
    if (m !== null) spec.minutes = m;
    const { seeds, error } = parseSeeds(raw.seeds);
    if (error) errors.seeds = error;
    else spec.seeds = seeds;
    // rows: the checked labels; none checked means every row of the table (the API's null)
    const rows = (Array.isArray(raw.rows) ? raw.rows : blank(raw.rows) ? [] : [raw.rows]).map((r) => String(r).trim());
    const known = ctx.tableRows;
    const unknown = known ? rows.filter((r) => !known.includes(r)) : [];
    if (unknown.length) errors.rows = `unknown row(s) ${unknown.map((r) => `"${r}"`).join(", ")} of table ${spec.table ?? raw.table}`;
    else if (new Set(rows).size !== rows.length) errors.rows = "rows must be distinct";
    else spec.rows = rows.length ? rows : null;
    numEnvs();
  } else if (kind === "sysid") {
    const n = String(raw.name ?? "").trim();
    if (!PROFILE_NAME_RE.test(n)) errors.name = "name must be 1-64 characters of a-z, 0-9, _ or -";
    else if ((vocab.robots || []).includes(n)) errors.name = `"${n}" is a built-in robot; choose another name`;
    else spec.name = n;
    oneOf("mujoco", vocab.mujoco_robots || []);
    const d = blank(raw.duration) ? 300 : parseNum(raw.duration);
    if (!Number.isFinite(d) || d <= 0 || d > 3600) errors.duration = "duration must be a number of seconds in (0, 3600]";
    else spec.duration = d;
    spec.register_robot = String(raw.register_robot ?? "").trim() === "yes";
    seed();
  }
  return { spec, errors };
}
