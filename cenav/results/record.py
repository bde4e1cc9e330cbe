"""`ResultRecord`: one finished evaluation (and the training run behind it) as a small JSON file.

A record is what `cenav-cli results export JOB_ID --out results/...` writes and what
`cenav-cli results --from results/` reads. File format `"cenav-result"`, version 1:

    {"format": "cenav-result", "format_version": 1,
     "method": "cenav", "job_id": "...", "adapt_job_id": "..." | null, "experiment_id": ... | null,
     "config": {"robot", "policy", "variant", "seed", "minutes", "iterations", "num_envs", "threads"},
     "suite": {"name", "version", "checksum"},
     "levels": [{"num_obstacles", "episodes", "sr", "spl"}, ...], "msr", "mspl",
     "ett_s", "ett_h", "time_to_90_s", "curve": [{"time_s", "iteration", "sr"}, ...],
     "expert": {"name", "sha256", "path"} | null, "git_commit",
     "machine": {"cores", "torch", "device", "threads", ["cpu", "native_bf16"]} | null,
     "spec": {"evaluate": {...}, "adapt": {...} | null}, "exported_at": "<ISO 8601 UTC>"}

Any bad file is refused with a `ConfigError` naming the file and the field
(`results/a.json: field 'levels[2].sr': must be a number in [0, 1], got 1.4`).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NoReturn

from cenav import vocabulary
from cenav.errors import ConfigError

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "METHODS",
    "SEPARATE",
    "SUPERSEDED",
    "CurvePoint",
    "ExpertInfo",
    "LevelResult",
    "MachineInfo",
    "ResultRecord",
    "RunConfig",
    "SuiteInfo",
    "first_time_at",
    "load_records",
    "method_of",
    "time_to_fraction",
]

FORMAT = "cenav-result"
FORMAT_VERSION = 1

# what a record measured: a stage-2 variant (its refiner evaluated), or a policy evaluated
# as is: DWA, a shipped General Expert alone ("ge-<kind>", Table 1's GE-Only rows, and
# "ge-velflow-dagger", "ge-velflow-dagger-states"), the IL baselines BC and DP trained on DWA data through one robot's
# plant (Table 2)
METHODS: tuple[str, ...] = (*vocabulary.VARIANTS, "dwa", *vocabulary.SHIPPED_EXPERTS, "bc", "dp")

_POLICY_METHOD = {"dwa": "dwa", "bc": "bc", "dp": "dp",
                  **{k: f"ge-{k}" for k in vocabulary.EXPERT_KINDS},
                  **{name: name for name in vocabulary.SHIPPED_EXPERTS}}


def method_of(policy: str, variant: str | None) -> str | None:
    """The method id of an evaluation: the adapt `variant` whose refiner it ran, else the
    named `policy` ("dwa" -> "dwa", "velflow"/"ge-velflow" -> "ge-velflow", "bc" -> "bc");
    None when the policy is a checkpoint the name does not tell (then pass it explicitly)."""
    if variant is not None:
        return variant
    return _POLICY_METHOD.get(policy)


def time_to_fraction(curve: Sequence[CurvePoint], fraction: float = 0.9) -> float | None:
    """Time-to-90 % (for `fraction` = 0.9): the training wall-clock [s] of the first
    validation point whose SR is >= `fraction` x the SR of the last validation point.

    The same definition as `cenav.rl.adapt.time_to_fraction`: "final" is the last point of
    the curve, so a curve that ends at SR 0 reaches 90 % of it at its first point. None for
    an empty curve (an evaluation without training).
    """
    if not curve:
        return None
    target = fraction * curve[-1].sr
    return next(p.time_s for p in curve if p.sr >= target)


def first_time_at(curve: Sequence[CurvePoint], sr: float) -> float | None:
    """Training wall-clock [s] of the first validation point with SR >= `sr`; None if the
    curve never gets there."""
    return next((p.time_s for p in curve if p.sr >= sr), None)


@dataclass(frozen=True)
class LevelResult:
    """SR and SPL of one difficulty level of the suite.

    Attributes:
        num_obstacles: N_o of the level (100, 300, 500, 700 on the paper suite).
        episodes: episodes evaluated at this level.
        sr: success rate in [0, 1]; spl: SPL in [0, 1].
    """

    num_obstacles: int
    episodes: int
    sr: float
    spl: float


@dataclass(frozen=True)
class CurvePoint:
    """One validation point of a training run.

    Attributes:
        time_s: training wall-clock when validated [s] (the ETT clock: validation excluded).
        iteration: PPO iterations done.
        sr: validation success rate in [0, 1] (validation suite, not the final suite).
    """

    time_s: float
    iteration: int
    sr: float


@dataclass(frozen=True)
class SuiteInfo:
    """The benchmark an evaluation ran on: name, version (None: a user world), checksum."""

    name: str
    version: int | None
    checksum: str


@dataclass(frozen=True)
class ExpertInfo:
    """The stage-1 expert behind a run: shipped name or checkpoint file, and its sha256."""

    name: str
    sha256: str
    path: str


@dataclass(frozen=True)
class MachineInfo:
    """Where the job ran, as its worker saw it.

    Attributes:
        cores: CPU cores of the machine (`os.cpu_count()`).
        torch: torch version.
        device: torch device of the job ("cpu", "cuda").
        threads: torch intra-op threads of the worker (`torch.get_num_threads()`).
        cpu: the CPU's model name (None: recorded before workers named it).
        native_bf16: whether that CPU runs bf16 natively, i.e. whether training with the
            default `bf16` flags used bf16 autocast (`cenav.models.precision`; None: not
            recorded). The same 30 min bought ~3x the PPO iterations on the AMX machine
            as on an AVX2-only one in fp32 (docs/DESIGN.md §5).
    """

    cores: int
    torch: str
    device: str
    threads: int
    cpu: str | None = None
    native_bf16: bool | None = None

    def describe(self) -> str:
        """One line for a table footer: "2 cores, torch 2.13.0, cpu, 1 thread(s) per run",
        with "(CPU model, bf16|fp32)" after the cores where recorded."""
        extra = [x for x in (self.cpu, None if self.native_bf16 is None else ("bf16" if self.native_bf16 else "fp32"))
                 if x]
        cores = f"{self.cores} cores" + (f" ({', '.join(extra)})" if extra else "")
        return f"{cores}, torch {self.torch}, {self.device}, {self.threads} thread(s) per run"


@dataclass(frozen=True)
class RunConfig:
    """What was run: robot, policy and, for a trained policy, the training configuration.

    Attributes:
        robot: robot profile name.
        policy: the evaluate job's policy as submitted (a name or the adapt job id).
        variant: stage-2 variant (None: no training behind the evaluation).
        seed: the training seed (the evaluation seed without training).
        minutes: training budget [min] (None: an iterations budget or no training).
        iterations: training budget in PPO iterations, or iterations done under a minutes
            budget (None without training).
        num_envs: parallel training envs (None without training).
        threads: torch threads of the training (else evaluation) worker; None: not recorded.
    """

    robot: str
    policy: str
    variant: str | None
    seed: int
    minutes: float | None
    iterations: int | None
    num_envs: int | None
    threads: int | None


@dataclass(frozen=True)
class ResultRecord:
    """One results file (see the module docstring for the JSON layout).

    Attributes:
        method: what was measured, one of `METHODS` (the table row it fills).
        job_id: the evaluate job; adapt_job_id: the adapt job whose policy it evaluated.
        experiment_id: the experiment job that planned it, if any.
        config, suite: what ran, on which benchmark.
        levels: per-level SR / SPL; msr, mspl: their means over the levels.
        ett_s: effective training time [s] (ETT, paper §4.1; None without training);
            `ett_h` is the same in hours.
        time_to_90_s: see `time_to_fraction` (None without training).
        curve: the validation curve of the training run (empty without training).
        expert: the stage-1 expert behind the run (None: DWA or pure RL).
        git_commit: commit of the code the worker ran.
        machine: where the job ran (None: the job ran before workers recorded it).
        spec: the full job specs, {"evaluate": ..., "adapt": ... | None}.
        exported_at: ISO 8601 UTC time of the export.
    """

    method: str
    job_id: str
    adapt_job_id: str | None
    experiment_id: str | None
    config: RunConfig
    suite: SuiteInfo
    levels: tuple[LevelResult, ...]
    msr: float
    mspl: float
    ett_s: float | None
    time_to_90_s: float | None
    curve: tuple[CurvePoint, ...]
    expert: ExpertInfo | None
    git_commit: str
    machine: MachineInfo | None
    spec: Mapping[str, Any]
    exported_at: str

    @property
    def ett_h(self) -> float | None:
        """ETT in hours."""
        return None if self.ett_s is None else self.ett_s / 3600.0

    @property
    def final_val_sr(self) -> float | None:
        """SR of the last validation point (None without a curve)."""
        return self.curve[-1].sr if self.curve else None

    def level(self, num_obstacles: int) -> LevelResult | None:
        """The level with N_o = `num_obstacles`, if evaluated."""
        return next((lv for lv in self.levels if lv.num_obstacles == num_obstacles), None)

    def to_json(self) -> dict[str, Any]:
        """The record as the JSON object of the file format."""
        body = asdict(self)
        body["levels"] = [asdict(lv) for lv in self.levels]
        body["curve"] = [asdict(p) for p in self.curve]
        body["spec"] = dict(self.spec)
        return {"format": FORMAT, "format_version": FORMAT_VERSION, **body, "ett_h": self.ett_h}

    def dumps(self) -> str:
        """The file's text: indented JSON with sorted keys and a final newline."""
        return json.dumps(self.to_json(), indent=1, sort_keys=True, allow_nan=False) + "\n"

    def save(self, path: Path | str) -> Path:
        """Write the record to `path` (parent folders created); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.dumps())
        return path

    @classmethod
    def from_json(cls, data: Any, source: str = "<record>") -> ResultRecord:
        """Parse and validate a record; raises ConfigError naming `source` and the field."""
        r = _Reader(source)
        obj = r.mapping(data, "")
        if obj.get("format") != FORMAT:
            r.fail("format", f"must be {FORMAT!r}, got {obj.get('format')!r}")
        version = obj.get("format_version")
        if version != FORMAT_VERSION:
            r.fail("format_version", f"this reader knows version {FORMAT_VERSION}, got {version!r}")
        method = r.string(obj, "method")
        if method not in METHODS:
            r.fail("method", f"must be one of {vocabulary.choices(METHODS)}, got {method!r}")
        cfg = r.mapping(r.get(obj, "config"), "config")
        config = RunConfig(
            robot=r.string(cfg, "robot", "config."), policy=r.string(cfg, "policy", "config."),
            variant=r.string(cfg, "variant", "config.", optional=True),
            seed=r.integer(cfg, "seed", "config.", low=0),
            minutes=r.number(cfg, "minutes", "config.", optional=True, positive=True),
            iterations=r.integer(cfg, "iterations", "config.", optional=True, low=0),
            num_envs=r.integer(cfg, "num_envs", "config.", optional=True, low=1),
            threads=r.integer(cfg, "threads", "config.", optional=True, low=1),
        )
        if config.variant is not None and config.variant not in vocabulary.VARIANTS:
            r.fail("config.variant", f"must be one of {vocabulary.choices(vocabulary.VARIANTS)}, "
                                     f"got {config.variant!r}")
        su = r.mapping(r.get(obj, "suite"), "suite")
        suite = SuiteInfo(r.string(su, "name", "suite."), r.integer(su, "version", "suite.", optional=True, low=1),
                          r.string(su, "checksum", "suite."))
        levels = tuple(
            LevelResult(r.integer(lv, "num_obstacles", f"levels[{i}].", low=0),
                        r.integer(lv, "episodes", f"levels[{i}].", low=0),
                        r.number(lv, "sr", f"levels[{i}].", unit=True), r.number(lv, "spl", f"levels[{i}].", unit=True))
            for i, lv in enumerate(r.mapping(x, f"levels[{j}]") for j, x in enumerate(r.sequence(obj, "levels")))
        )
        if not levels:
            r.fail("levels", "must list at least one level")
        msr, mspl = r.number(obj, "msr", unit=True), r.number(obj, "mspl", unit=True)
        for name, value, per in (("msr", msr, [lv.sr for lv in levels]), ("mspl", mspl, [lv.spl for lv in levels])):
            if abs(value - sum(per) / len(per)) > 1e-6:
                r.fail(name, f"{value} is not the mean of the levels' values ({sum(per) / len(per):.6f})")
        ett_s = r.number(obj, "ett_s", optional=True, positive=True)
        if "ett_h" in obj and obj["ett_h"] is not None:
            ett_h = r.number(obj, "ett_h")
            if ett_s is None or abs(ett_h * 3600.0 - ett_s) > 1e-3 * max(1.0, ett_s):
                r.fail("ett_h", f"{ett_h} h does not match ett_s = {ett_s} s")
        curve = tuple(
            CurvePoint(r.number(p, "time_s", f"curve[{i}].", low=0.0), r.integer(p, "iteration", f"curve[{i}].", low=0),
                       r.number(p, "sr", f"curve[{i}].", unit=True))
            for i, p in enumerate(r.mapping(x, f"curve[{j}]") for j, x in enumerate(r.sequence(obj, "curve")))
        )
        if any(b.time_s < a.time_s for a, b in itertools.pairwise(curve)):
            r.fail("curve", "time_s must not decrease along the curve")
        t90 = r.number(obj, "time_to_90_s", optional=True, low=0.0)
        if (t90 is None) != (time_to_fraction(curve) is None) or (
                t90 is not None and abs(t90 - (time_to_fraction(curve) or 0.0)) > 1e-6):
            r.fail("time_to_90_s", f"{t90} does not match the curve ({time_to_fraction(curve)})")
        ex = obj.get("expert")
        expert = None
        if ex is not None:
            ex = r.mapping(ex, "expert")
            expert = ExpertInfo(r.string(ex, "name", "expert."), r.string(ex, "sha256", "expert."),
                                r.string(ex, "path", "expert."))
            if len(expert.sha256) != 64 or any(c not in "0123456789abcdef" for c in expert.sha256):
                r.fail("expert.sha256", f"must be 64 lower-case hex digits, got {expert.sha256!r}")
        ma = obj.get("machine")
        machine = None
        if ma is not None:
            ma = r.mapping(ma, "machine")
            bf16 = ma.get("native_bf16")
            if bf16 is not None and not isinstance(bf16, bool):
                r.fail("machine.native_bf16", f"must be true, false or null, got {bf16!r}")
            machine = MachineInfo(r.integer(ma, "cores", "machine.", low=1), r.string(ma, "torch", "machine."),
                                  r.string(ma, "device", "machine."), r.integer(ma, "threads", "machine.", low=1),
                                  r.string(ma, "cpu", "machine.", optional=True), bf16)
        spec = r.mapping(r.get(obj, "spec"), "spec")
        if not isinstance(spec.get("evaluate"), Mapping):
            r.fail("spec.evaluate", "must be the evaluate job's spec (an object)")
        return cls(
            method=method, job_id=r.string(obj, "job_id"),
            adapt_job_id=r.string(obj, "adapt_job_id", optional=True),
            experiment_id=r.string(obj, "experiment_id", optional=True),
            config=config, suite=suite, levels=levels, msr=msr, mspl=mspl, ett_s=ett_s,
            time_to_90_s=t90, curve=curve, expert=expert, git_commit=r.string(obj, "git_commit"),
            machine=machine, spec=dict(spec), exported_at=r.string(obj, "exported_at"),
        )

    @classmethod
    def load(cls, path: Path | str) -> ResultRecord:
        """Read and validate one results file; ConfigError names the file and the field."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from exc
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}: not a JSON file: {exc}") from exc
        return cls.from_json(data, str(path))


SUPERSEDED = "SUPERSEDED.md"  # a folder holding this file keeps records of an earlier release
SEPARATE = "SEPARATE.md"  # a folder holding this file keeps a separate measurement (another machine)


def load_records(folder: Path | str) -> list[tuple[Path, ResultRecord]]:
    """Every `*.json` record below `folder` (recursively, sorted by path), validated, except
    those in a sub-folder marked superseded (`SUPERSEDED.md`) or separate (`SEPARATE.md`: a
    measurement that must not share cells with the rest, e.g. the same table on another
    machine); read that folder itself with `--from` to see them.

    Raises ConfigError when `folder` is not a directory, a file is malformed (naming the
    file and field), or two files hold the same evaluate job."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"--from {folder}: not a directory")
    out: list[tuple[Path, ResultRecord]] = []
    seen: dict[str, Path] = {}
    marked = {m.parent for marker in (SUPERSEDED, SEPARATE) for m in folder.rglob(marker) if m.parent != folder}
    for path in sorted(folder.rglob("*.json")):
        if marked.intersection(path.parents):  # below a folder marked superseded
            continue
        data_text = path.read_text(errors="replace")
        if f'"{FORMAT}"' not in data_text:  # other JSON below results/ (e.g. DWA tuning logs)
            continue
        rec = ResultRecord.load(path)
        if rec.job_id in seen:
            raise ConfigError(f"{path}: job {rec.job_id} is already in {seen[rec.job_id]}; keep one file per job")
        seen[rec.job_id] = path
        out.append((path, rec))
    return out


class _Reader:
    """Typed field access for `from_json`; every failure names the source and field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, name: str, msg: str) -> NoReturn:
        where = f"field '{name}'" if name else "the file"
        raise ConfigError(f"{self.source}: {where}: {msg}")

    def get(self, obj: Mapping[str, Any], name: str, prefix: str = "") -> Any:
        if name not in obj:
            self.fail(prefix + name, "missing")
        return obj[name]

    def mapping(self, value: Any, name: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            self.fail(name, f"must be a JSON object, got {type(value).__name__}")
        return value

    def sequence(self, obj: Mapping[str, Any], name: str) -> list[Any]:
        value = self.get(obj, name)
        if not isinstance(value, list):
            self.fail(name, f"must be a JSON list, got {type(value).__name__}")
        return value

    def string(self, obj: Mapping[str, Any], name: str, prefix: str = "", optional: bool = False) -> Any:
        value = obj.get(name) if optional else self.get(obj, name, prefix)
        if value is None and optional:
            return None
        if not isinstance(value, str) or not value:
            self.fail(prefix + name, f"must be a non-empty string, got {value!r}")
        return value

    def number(self, obj: Mapping[str, Any], name: str, prefix: str = "", optional: bool = False,
               unit: bool = False, positive: bool = False, low: float | None = None) -> Any:
        value = obj.get(name) if optional else self.get(obj, name, prefix)
        if value is None and optional:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            self.fail(prefix + name, f"must be a finite number, got {value!r}")
        if unit and not 0.0 <= value <= 1.0:
            self.fail(prefix + name, f"must be a number in [0, 1], got {value!r}")
        if positive and value <= 0:
            self.fail(prefix + name, f"must be > 0, got {value!r}")
        if low is not None and value < low:
            self.fail(prefix + name, f"must be >= {low}, got {value!r}")
        return float(value)

    def integer(self, obj: Mapping[str, Any], name: str, prefix: str = "", optional: bool = False,
                low: int | None = None) -> Any:
        value = obj.get(name) if optional else self.get(obj, name, prefix)
        if value is None and optional:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(prefix + name, f"must be an integer, got {value!r}")
        if low is not None and value < low:
            self.fail(prefix + name, f"must be >= {low}, got {value!r}")
        return value
