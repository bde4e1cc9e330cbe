"""Request and response models of the REST API (docs/API.md): specs per job kind, JobPublic."""

from __future__ import annotations

import datetime as dt
import typing
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from cenav import vocabulary
from cenav.models.baselines import BASELINES
from cenav.results.paper import ROWS as PAPER_ROWS

__all__ = [
    "ADAPT_VARIANTS",
    "AdaptSpec",
    "ArtifactList",
    "ConfigPublic",
    "EvaluateSpec",
    "ExperimentSpec",
    "ExpertList",
    "ExpertPublic",
    "Health",
    "JobCreate",
    "JobList",
    "JobPublic",
    "LogLines",
    "MetricHistory",
    "PretrainSpec",
    "ResultsTable",
    "RobotList",
    "RobotPublic",
    "SysidSpec",
    "Vocabulary",
    "plain_general_expert",
]

# the request enums, derived from cenav.vocabulary (Literal[tuple] == Literal[*tuple])
ADAPT_VARIANTS = vocabulary.VARIANTS
Variant = Literal[vocabulary.VARIANTS]  # type: ignore[valid-type]
ExpertKind = Literal[vocabulary.EXPERT_KINDS]  # type: ignore[valid-type]
Preset = Literal[vocabulary.PRESETS]  # type: ignore[valid-type]
Weighting = Literal[vocabulary.WEIGHTINGS]  # type: ignore[valid-type]
SuiteName = Literal[vocabulary.SUITES]  # type: ignore[valid-type]
TableName = Literal[vocabulary.TABLES]  # type: ignore[valid-type]
BaselineName = Literal[vocabulary.BASELINE_POLICIES]  # type: ignore[valid-type]
JobState = Literal[vocabulary.JOB_STATES]  # type: ignore[valid-type]
Engine = Literal[vocabulary.ENGINES]  # type: ignore[valid-type]
MujocoRobot = Literal[vocabulary.MUJOCO_ROBOTS]  # type: ignore[valid-type]
# the name of a robot profile (cenav.embodiments.ranges.ROBOT_NAME_PATTERN, tested equal)
PROFILE_NAME_PATTERN = r"^[a-z0-9_-]{1,64}$"
Seed = Annotated[int, Field(ge=0, le=2**31 - 1, description="random seed")]
RobotName = Annotated[str, Field(min_length=1, max_length=64, description="a known robot profile name")]
NumEnvs = Annotated[int, Field(ge=1, le=4096, description="parallel training envs")]


def _is_number(annotation: Any) -> bool:
    """Whether a field takes numbers (int / float, optionally None) and nothing else."""
    args = set(typing.get_args(annotation) or (annotation,)) - {type(None)}
    return bool(args) and args <= {int, float}


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)  # NaN / Infinity: "finite number"

    @field_validator("*", mode="before")
    @classmethod
    def _json_numbers_only(cls, value: Any, info: ValidationInfo) -> Any:
        """A number field takes a JSON number, not `true` or "5" (pydantic's lax mode would)."""
        field = cls.model_fields.get(info.field_name or "")
        if field is not None and _is_number(field.annotation) and value is not None and (
            isinstance(value, bool) or not isinstance(value, int | float)
        ):
            raise ValueError(f"must be a number, got {value!r}")
        return value


def plain_general_expert(spec: dict[str, Any]) -> bool:
    """A pretrain spec that trains a plain General Expert: no Table 2 baseline, no DAgger
    round (`driver` / `init`), pairs weighted as the shipped one, so a guided adapt may wait
    for it as its expert."""
    return not (spec.get("baseline") or spec.get("driver") or spec.get("init")
                or spec.get("weighting") not in (None, "pairs"))


class PretrainSpec(_Spec):
    """Stage 1: generate the DWA dataset and train a general expert; with `baseline`, one
    of Table 2's imitation baselines (bc | dp) for `robot`, trained on the executed DWA
    command of that robot's own episodes (docs/DESIGN.md "Table 2's imitation baselines")."""

    preset: Preset = "quick"
    expert: ExpertKind = Field(default="velflow", description="architecture (with `baseline`: the baseline's, "
                                                              "regression for bc, diffusion for dp)")
    seed: Seed = 0
    baseline: BaselineName | None = Field(default=None, description="train this Table 2 baseline instead "
                                                                     "of a General Expert")
    robot: str = Field(default="ideal", min_length=1, max_length=64,
                       description="'ideal' (the 0.2 m agent of stage 1) or a known robot whose tuned DWA "
                                   "drives its own plant to make the dataset; a baseline needs a robot")
    dataset_pairs: int | None = Field(default=None, ge=100, le=100_000_000,
                                      description="generate until this many pairs (default: the preset's)")
    steps: int | None = Field(default=None, ge=1, le=10**7, description="training steps (default: the preset's)")
    lr: float | None = Field(default=None, gt=0, le=1.0, description="Adam learning rate (default 5e-4), "
                                                                      "cosine-decayed to lr_final of it")
    lr_final: float | None = Field(default=None, gt=0, le=1.0, description="final fraction of the learning "
                                                                            "rate (default 0.1; 1: constant)")
    weighting: Weighting | None = Field(default=None, description="what an epoch visits once: 'pairs' (every "
                                                                  "kept command, the default) or 'states' (every "
                                                                  "state, one kept command drawn)")
    driver: str | None = Field(default=None, min_length=1, max_length=64,
                               description="expert id that drives while the data is recorded, DWA labelling the "
                                           "states it visits (DAgger's relabelling); null: DWA drives")
    init: str | None = Field(default=None, min_length=1, max_length=64,
                             description="expert id whose weights training starts from; null: fresh weights")
    threads: int = Field(default=1, ge=1, le=256, description="torch threads of the run, and the Ray CPUs it "
                                                              "holds (default 1: two runs side by side on 2 cores)")

    @model_validator(mode="after")
    def _baseline_architecture(self) -> PretrainSpec:
        """A baseline fixes the architecture (BASELINES) and learns one robot's episodes."""
        if self.baseline is None:
            return self
        if self.driver is not None or self.init is not None:
            raise ValueError(f"baseline '{self.baseline}' imitates DWA's own episodes from fresh weights; "
                             "'driver' and 'init' are for General Experts")
        arch = BASELINES[self.baseline]
        if "expert" in self.model_fields_set and self.expert != arch:
            raise ValueError(f"baseline '{self.baseline}' is a {arch} model; leave 'expert' out or give '{arch}'")
        if self.robot == "ideal":
            raise ValueError(f"baseline '{self.baseline}' learns one robot's DWA episodes; give 'robot'")
        self.expert = arch  # type: ignore[assignment]
        return self


class AdaptSpec(_Spec):
    """Stage 2: adapt to one robot with PPO (guided by an expert unless pure-rl / navrl)."""

    robot: RobotName
    variant: Variant = "cenav"
    expert: str | None = Field(default=None, max_length=64, description="expert id; null chains a pretrain")
    minutes: float | None = Field(default=None, gt=0, le=1e6, description="wall-clock budget [min]")
    iterations: int | None = Field(default=None, gt=0, le=10**7, description="PPO iterations budget")
    seed: Seed = 0
    num_envs: NumEnvs = 1024  # 1024 parallel envs, docs/DESIGN.md §2
    threads: int = Field(default=1, ge=1, le=256, description="torch threads of the run, and the Ray CPUs it "
                                                              "holds (default 1: two runs side by side on 2 cores)")
    validation_suite: SuiteName | None = Field(
        default="quick", description="suite of the periodic validation, the curve behind time-to-90 % and the ETT "
                                     "ratio (quick: 40 episodes); null: none")
    validation_every: int = Field(default=50, ge=0, le=10**6, description="validate every this many PPO iterations "
                                                                          "(and at the end); 0: only at the end")

    @field_validator("validation_suite", mode="before")
    @classmethod
    def _empty_is_none(cls, value: Any) -> Any:
        """"" is no validation too, as `cenav-cli adapt --validation-suite ''` says."""
        return None if value == "" else value

    @model_validator(mode="after")
    def _one_budget(self) -> AdaptSpec:
        if (self.minutes is None) == (self.iterations is None):
            raise ValueError("exactly one of 'minutes' or 'iterations' must be given")
        return self


Finite = Annotated[float, Field(allow_inf_nan=False)]
Half = Annotated[float, Field(ge=0, le=1e4, allow_inf_nan=False)]


class UserWorld(_Spec):
    """A user's world, sent as content (docs/API.md "User worlds"): boxes in metres
    (`extent` + `boxes`, the box-file format of `cenav.world.io`) or an occupancy grid
    (`grid` rows top to bottom, 1 = occupied, + `resolution`)."""

    extent: tuple[Annotated[float, Field(gt=0, le=1e4, allow_inf_nan=False)],
                  Annotated[float, Field(gt=0, le=1e4, allow_inf_nan=False)]] | None = None
    boxes: list[tuple[Finite, Finite, Half, Half, Finite]] | None = Field(
        default=None, min_length=1, max_length=10_000, description="[cx, cy, hx, hy, yaw] per box [m, rad]")
    grid: list[list[Literal[0, 1]]] | None = Field(default=None, min_length=1, max_length=1000)
    resolution: float | None = Field(default=None, gt=0, le=10, allow_inf_nan=False, description="[m/cell]")

    @model_validator(mode="after")
    def _one_form(self) -> UserWorld:
        boxes = self.extent is not None or self.boxes is not None
        grid = self.grid is not None or self.resolution is not None
        if boxes == grid:
            raise ValueError("give either 'extent' + 'boxes' or 'grid' + 'resolution'")
        if boxes and (self.extent is None or self.boxes is None):
            raise ValueError("a box world needs both 'extent' and 'boxes'")
        if grid and (self.grid is None or self.resolution is None):
            raise ValueError("a grid world needs both 'grid' and 'resolution'")
        if self.grid is not None and (len({len(r) for r in self.grid}) != 1 or not 1 <= len(self.grid[0]) <= 1000):
            raise ValueError("'grid' rows must all have the same length, 1 to 1000 cells")
        from cenav.errors import ConfigError
        from cenav.world.io import check_world_size

        if self.grid is not None and self.resolution is not None:
            size = (len(self.grid[0]) * self.resolution, len(self.grid) * self.resolution, "the grid world")
        else:
            assert self.extent is not None
            size = (*self.extent, "the box world")
        try:
            check_world_size(*size)
        except ConfigError as exc:
            raise ValueError(str(exc)) from None
        return self


class UserPair(_Spec):
    """One start-goal pair of a user world [m]; `yaw` [rad] defaults to facing the goal."""

    start: tuple[Finite, Finite]
    goal: tuple[Finite, Finite]
    yaw: Finite | None = None


class EvaluateSpec(_Spec):
    """Evaluate a policy on a suite for one robot, or on the user's `world` with `pairs`;
    with `engine` "mujoco" on the MuJoCo robot `robot` (a suite only)."""

    robot: RobotName
    policy: str = Field(
        default="dwa", min_length=1, max_length=64,
        description=f"{vocabulary.choices(vocabulary.POLICIES)} | an adapt variant | a job id",
    )
    suite: SuiteName | None = Field(default=None, description="the benchmark suite (default paper); none "
                                                             "with a user `world`")
    seed: Seed = 0
    world: UserWorld | None = Field(default=None, description="a user world instead of the suite")
    pairs: list[UserPair] | None = Field(default=None, min_length=1, max_length=1000,
                                         description="the start-goal pairs of `world`")
    engine: Engine = Field(default="fast", description="fast: the robot's reduced-order plant; mujoco: "
                                                       f"MuJoCo physics ({vocabulary.choices(vocabulary.MUJOCO_ROBOTS)})")
    pairs_per_level: int | None = Field(default=None, ge=1, le=1000,
                                        description="evaluate only the first N pairs of each suite level")

    @model_validator(mode="after")
    def _world_with_pairs(self) -> EvaluateSpec:
        if (self.world is None) != (self.pairs is None):
            raise ValueError("'world' and 'pairs' go together: give both or neither")
        if self.world is not None and self.suite is not None:
            raise ValueError(f"give either 'suite' or 'world' (with 'pairs'), not both; got suite "
                             f"'{self.suite}' with a world")
        if self.world is None and self.suite is None:  # the stored spec names the suite it ran
            self.suite = "paper"
        if self.world is not None and (self.engine != "fast" or self.pairs_per_level is not None):
            raise ValueError("a user 'world' runs on engine 'fast' with all its 'pairs' (no 'pairs_per_level')")
        if self.engine == "mujoco" and self.robot not in vocabulary.MUJOCO_ROBOTS:
            raise ValueError(f"engine 'mujoco' needs a MuJoCo robot ({vocabulary.choices(vocabulary.MUJOCO_ROBOTS)}), "
                             f"got '{self.robot}'")
        return self


class SysidSpec(_Spec):
    """Identify a fast plant (a robot profile `name`) from a command/odometry log: recorded
    from the MuJoCo robot `mujoco` for `duration` s, or the user's CSV log sent as `csv`
    text (limits and radius from the robot `like`); `register_robot` adds the profile as robot `name`."""

    name: str = Field(pattern=PROFILE_NAME_PATTERN, description="name of the identified profile")
    mujoco: MujocoRobot | None = Field(default=None, description="record the log from this MuJoCo robot")
    duration: float = Field(default=300.0, gt=0, le=3600, description="with `mujoco`: seconds of commands [s]")
    csv: str | None = Field(default=None, min_length=1, max_length=20_000_000,
                            description="a CSV log's text: timestamp, cmd_vx, cmd_vy, cmd_vyaw, x, y, yaw")
    like: str | None = Field(default=None, min_length=1, max_length=64,
                             description="with `csv`: the known robot whose limits and radius the log's robot has")
    register_robot: Annotated[bool, Field(strict=True)] = Field(
        default=False, description="add the identified profile as a robot (as POST /api/robots does)")
    trials: int = Field(default=256, ge=1, le=4096, description="tracking-protocol trials of the identified plant")
    source_trials: int = Field(default=8, ge=1, le=256, description="tracking-protocol trials of the MuJoCo robot")
    seed: Seed = 0

    @model_validator(mode="after")
    def _one_source(self) -> SysidSpec:
        if (self.mujoco is None) == (self.csv is None):
            raise ValueError("give exactly one log source: 'mujoco' or 'csv'")
        if (self.csv is None) != (self.like is None):
            raise ValueError("'csv' and 'like' go together: the CSV's robot limits and radius come from 'like'")
        if self.name in vocabulary.ROBOTS:
            raise ValueError(f"'name' {self.name!r} is a built-in robot; choose another name")
        return self


class ExperimentSpec(_Spec):
    """A paper table: ablation (Table 1), main (Table 2), cross (Table 3); each of its `rows`
    (default: all) once per seed in `seeds`. With `results_dir`, a (row, seed) that a results
    file below `<results_dir>/` already holds is not run again (`server.experiments`)."""

    table: TableName
    robot: RobotName = "go2"
    minutes: float = Field(default=60.0, gt=0, le=1e6, description="adapt budget per run [min]")
    results_dir: str | None = Field(
        default=None, min_length=1, max_length=255,
        description="write a results file per finished row into this folder (relative to the "
                    "service's working directory, no '..'), under <table>/; cells a file below it "
                    "already holds are not run again")
    seeds: list[Annotated[int, Field(strict=True, ge=0, le=2**31 - 1)]] = Field(
        default_factory=lambda: [0], min_length=1, max_length=10,
        description="distinct seeds, one run of every row per seed (training seed of adapt rows, "
                    "plant-noise seed of evaluation-only rows)")
    rows: list[str] | None = Field(default=None, min_length=1, max_length=16,
                                   description="the table's row labels to run (default: all)")
    num_envs: NumEnvs = 1024  # of each adapt child, as AdaptSpec.num_envs

    @field_validator("robot")
    @classmethod
    def _robot_of_table(cls, value: str, info: ValidationInfo) -> str:
        """The paper's rows and values of Tables 1 and 2 are Go2's, and Table 3's rows name
        their own robots: another robot would fill a table that is not its own."""
        table = info.data.get("table")
        if table is None or value == "go2":
            return value
        if table == "cross":
            raise ValueError(f"table 'cross' runs each row on the robot it names; leave robot out (got {value!r})")
        raise ValueError(f"table {table!r} is the paper's Go2 table (its rows and paper values are Go2's); "
                         f"robot must be 'go2', got {value!r}; for another robot submit adapt and evaluate jobs")

    @field_validator("results_dir")
    @classmethod
    def _relative_folder(cls, value: str | None) -> str | None:
        if value is not None and (value.startswith("/") or "\x00" in value or ".." in value.split("/")):
            raise ValueError("must be a relative folder without '..'")
        return value

    @field_validator("seeds")
    @classmethod
    def _distinct_seeds(cls, value: list[int]) -> list[int]:
        if len(set(value)) != len(value):
            raise ValueError(f"seeds must be distinct, got {value}")
        return value

    @field_validator("rows")
    @classmethod
    def _rows_of_table(cls, value: list[str] | None, info: ValidationInfo) -> list[str] | None:
        table = info.data.get("table")
        if value is None or table is None:  # a bad table is reported on its own field
            return value
        labels = [r.label for r in PAPER_ROWS[table]]
        unknown = [v for v in value if v not in labels]
        if unknown:
            raise ValueError(f"unknown row(s) {', '.join(map(repr, unknown))} of table {table!r}; "
                             f"valid: {', '.join(map(repr, labels))}")
        if len(set(value)) != len(value):
            raise ValueError(f"rows must be distinct, got {value}")
        return value


class _Create(BaseModel):
    model_config = ConfigDict(extra="forbid")
    submitted_by: str | None = Field(default=None, max_length=128)


class PretrainCreate(_Create):
    kind: Literal["pretrain"]
    spec: PretrainSpec = Field(default_factory=PretrainSpec)


class AdaptCreate(_Create):
    kind: Literal["adapt"]
    spec: AdaptSpec


class EvaluateCreate(_Create):
    kind: Literal["evaluate"]
    spec: EvaluateSpec


class ExperimentCreate(_Create):
    kind: Literal["experiment"]
    spec: ExperimentSpec


class SysidCreate(_Create):
    kind: Literal["sysid"]
    spec: SysidSpec


JobCreate = Annotated[
    PretrainCreate | AdaptCreate | EvaluateCreate | ExperimentCreate | SysidCreate, Field(discriminator="kind")
]


class JobPublic(BaseModel):
    """A job as the API shows it."""

    id: str
    kind: str
    state: JobState
    spec: dict[str, Any]
    progress: float
    message: str
    error: str | None
    submitted_by: str | None
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    mlflow_run_id: str | None
    mlflow_url: str | None
    parent_id: str | None
    depends_on: list[str]
    artifacts: list[dict[str, Any]]
    metrics: dict[str, Any]
    ett_h: float | None
    result: dict[str, Any] | None = None
    retry_of: str | None = None


class JobList(BaseModel):
    items: list[JobPublic]
    total: int


class LogLines(BaseModel):
    lines: list[str]


class HistoryEntry(BaseModel):
    """One change of a job: `state` (queued, running, ...; "resumed" when a worker continued
    it from a checkpoint) at `at`, and why, where the change says (a requeue's reason, a
    failure's error, a cancel request, the iteration resumed at)."""

    state: str
    at: dt.datetime
    detail: str | None = None

    @field_validator("at")
    @classmethod
    def _utc(cls, at: dt.datetime) -> dt.datetime:
        """The database's naive times are UTC: say so (`...Z`, as in JobPublic)."""
        return at.replace(tzinfo=dt.UTC) if at.tzinfo is None else at


class JobHistory(BaseModel):
    items: list[HistoryEntry]


class MetricPoint(BaseModel):
    step: int
    value: float
    timestamp: int


class MetricHistory(BaseModel):
    metrics: dict[str, list[MetricPoint]]


class ArtifactInfo(BaseModel):
    path: str
    size: int


class ArtifactList(BaseModel):
    artifacts: list[ArtifactInfo]


# One axis of a robot's command limits, as in its profile file: a number s for the range
# (-s, s), or [min, max] (min <= 0 <= max; [0, 0] / 0 for an axis the robot lacks).
AxisLimit = float | tuple[float, float]


class Limits(BaseModel):
    vx: AxisLimit = Field(description="[m/s] s for (-s, s), or [min, max]")
    vy: AxisLimit = Field(description="[m/s] s for (-s, s), or [min, max]; 0 if the robot cannot strafe")
    vyaw: AxisLimit = Field(description="[rad/s] s for (-s, s), or [min, max]")


class RobotPublic(BaseModel):
    name: str
    limits: Limits
    radius: float
    tracking_error_m: float | None
    paper_tracking_error_m: float | None
    builtin: bool


class RobotList(BaseModel):
    items: list[RobotPublic]


class ExpertPublic(BaseModel):
    id: str
    kind: str
    job_id: str | None
    path: str
    created_at: dt.datetime
    metrics: dict[str, Any]


class ExpertList(BaseModel):
    items: list[ExpertPublic]


class Cell(BaseModel):
    value: float | None = Field(description="mean over the seeds measured so far; null: none yet")
    paper: float | None
    job_id: str | None = Field(description="the first seed's job (see job_ids for all)")
    state: JobState | None = Field(default=None, description="state of the jobs behind the cell (the least "
                                                             "advanced one); null: no job")
    n: int = Field(default=0, description="seeds behind `value`")
    std: float | None = Field(default=None, description="sample std over those seeds; null for n < 2")
    job_ids: list[str] = Field(default_factory=list, description="the job behind each seed")
    files: list[str] = Field(default_factory=list, description="results files that cover seeds of this cell")


class ResultRow(BaseModel):
    method: str
    cells: dict[str, Cell]


class ResultsTable(BaseModel):
    table: str
    columns: list[str]
    rows: list[ResultRow]
    experiment_id: str | None = None


class Health(BaseModel):
    status: str
    db: str
    ray: str
    mlflow: str
    version: str


class ConfigPublic(BaseModel):
    mlflow_url: str
    viewer_url: str | None
    version: str


class Vocabulary(BaseModel):
    """The shared names (cenav.vocabulary): what the dashboard offers and validates against."""

    job_kinds: list[str]
    job_states: list[str]
    final_states: list[str]
    variants: list[str]
    variant_experts: dict[str, str | None]
    expert_kinds: list[str]
    presets: list[str]
    weightings: list[str] = Field(description="pretrain `weighting`: what one training epoch visits once")
    suites: list[str]
    tables: list[str]
    robots: list[str] = Field(description="built-in robot profiles (GET /api/robots lists user ones too)")
    mujoco_robots: list[str] = Field(description="robots simulated in MuJoCo (evaluate engine 'mujoco', sysid)")
    engines: list[str] = Field(description="evaluation engines")
    policies: list[str] = Field(description="evaluate policies named without a job id (besides variants)")
    baselines: list[str] = Field(description="Table 2 imitation baselines (pretrain `baseline`, evaluate `policy`)")
