"""Request and response models of the REST API (docs/API.md): specs per job kind, JobPublic."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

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
]

ADAPT_VARIANTS = ("cenav", "pure-rl", "regr-rl", "dp-rl", "lambda-0.5", "navrl")
Variant = Literal["cenav", "pure-rl", "regr-rl", "dp-rl", "lambda-0.5", "navrl"]
ExpertKind = Literal["velflow", "regression", "diffusion"]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1, description="random seed")]
RobotName = Annotated[str, Field(min_length=1, max_length=64, description="a known robot profile name")]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PretrainSpec(_Spec):
    """Stage 1: generate the DWA dataset and train a general expert."""

    preset: Literal["quick", "paper", "tiny"] = "quick"
    expert: ExpertKind = "velflow"
    seed: Seed = 0


class AdaptSpec(_Spec):
    """Stage 2: adapt to one robot with PPO (guided by an expert unless pure-rl / navrl)."""

    robot: RobotName
    variant: Variant = "cenav"
    expert: str | None = Field(default=None, max_length=64, description="expert id; null chains a pretrain")
    minutes: float | None = Field(default=None, gt=0, le=1e6, description="wall-clock budget [min]")
    iterations: int | None = Field(default=None, gt=0, le=10**7, description="PPO iterations budget")
    seed: Seed = 0
    num_envs: int = Field(default=1024, ge=1, le=4096)  # 1024 parallel envs, docs/DESIGN.md §2

    @model_validator(mode="after")
    def _one_budget(self) -> AdaptSpec:
        if (self.minutes is None) == (self.iterations is None):
            raise ValueError("exactly one of 'minutes' or 'iterations' must be given")
        return self


class EvaluateSpec(_Spec):
    """Evaluate a policy on a suite for one robot."""

    robot: RobotName
    policy: str = Field(
        default="dwa", min_length=1, max_length=64,
        description="dwa | velflow | regression | diffusion | an adapt variant | a job id",
    )
    suite: Literal["paper", "quick", "smoke"] = "paper"
    seed: Seed = 0


class ExperimentSpec(_Spec):
    """A paper table: ablation (Table 1), main (Table 2), cross (Table 3)."""

    table: Literal["ablation", "main", "cross"]
    robot: RobotName = "go2"
    minutes: float = Field(default=60.0, gt=0, le=1e6, description="adapt budget per run [min]")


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


JobCreate = Annotated[
    PretrainCreate | AdaptCreate | EvaluateCreate | ExperimentCreate, Field(discriminator="kind")
]


class JobPublic(BaseModel):
    """A job as the API shows it."""

    id: str
    kind: str
    state: Literal["queued", "running", "succeeded", "failed", "cancelled"]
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


class Limits(BaseModel):
    vx: float
    vy: float
    vyaw: float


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
    value: float | None
    paper: float | None
    job_id: str | None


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
