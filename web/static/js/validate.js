// Client-side job-spec validation: the same rules as the API's JobCreate (docs/API.md,
// "Job kinds and specs"), so bad input never reaches the server unvalidated.

export const KINDS = ["adapt", "evaluate", "pretrain", "experiment"];
export const VARIANTS = ["cenav", "pure-rl", "regr-rl", "dp-rl", "lambda-0.5", "navrl"];
export const EXPERT_KINDS = ["velflow", "regression", "diffusion"];
export const PRESETS = ["quick", "paper", "tiny"];
export const SUITES = ["paper", "quick", "smoke"];
export const TABLES = ["ablation", "main", "cross"];
export const BUILTIN_POLICIES = ["dwa", "velflow", "regression"];

/** Fields shown in the submit form for each kind, in order. */
export const FIELDS = {
  adapt: ["robot", "variant", "expert", "minutes", "iterations", "seed", "num_envs"],
  evaluate: ["robot", "policy", "suite", "seed"],
  pretrain: ["preset", "expert_kind", "seed"],
  experiment: ["table", "robot", "minutes"],
};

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

const blank = (v) => v === undefined || v === null || String(v).trim() === "";

/**
 * Validate raw form values and build the spec the API expects.
 * @param {string} kind
 * @param {Record<string,string>} raw  form values by field name (strings)
 * @param {{robots?: string[]}} ctx  known robot names (GET /api/robots)
 * @returns {{spec: Record<string, any>, errors: Record<string,string>}}
 */
export function validateSpec(kind, raw, ctx = {}) {
  const errors = {};
  const spec = {};
  const robots = ctx.robots || [];
  if (!KINDS.includes(kind)) return { spec, errors: { kind: `kind must be one of ${KINDS.join(", ")}` } };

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
    oneOf("preset", PRESETS);
    const e = String(raw.expert_kind ?? "").trim();
    if (!EXPERT_KINDS.includes(e)) errors.expert_kind = `expert must be one of ${EXPERT_KINDS.join(", ")}`;
    else spec.expert = e;
    seed();
  } else if (kind === "adapt") {
    robot(robots);
    oneOf("variant", VARIANTS);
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
    if (blank(raw.num_envs)) spec.num_envs = 1024;
    else {
      const n = parseInt10(raw.num_envs);
      if (!Number.isInteger(n) || n < 1 || n > 4096) errors.num_envs = "num_envs must be an integer in 1..4096";
      else spec.num_envs = n;
    }
  } else if (kind === "evaluate") {
    robot(robots);
    const p = String(raw.policy ?? "").trim();
    if (!p) errors.policy = `policy is required (${BUILTIN_POLICIES.join(", ")} or a job id)`;
    else if (!BUILTIN_POLICIES.includes(p) && !/^[A-Za-z0-9_-]+$/.test(p)) {
      errors.policy = `policy must be one of ${BUILTIN_POLICIES.join(", ")} or a job id`;
    } else spec.policy = p;
    oneOf("suite", SUITES);
    seed();
  } else if (kind === "experiment") {
    oneOf("table", TABLES);
    const r = String(raw.robot ?? "").trim();
    if (r !== "go2") errors.robot = 'experiment robot must be "go2"';
    else spec.robot = r;
    const m = positiveMinutes(true);
    if (m !== null) spec.minutes = m;
  }
  return { spec, errors };
}
