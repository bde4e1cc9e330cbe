"""Turn one validated submission into the jobs to insert (chained pretrains, experiment DAGs).

A submission is refused (HTTP 422 naming the field) before anything is written when a robot
is unknown, an expert id does not exist, a policy cannot be resolved, or the entry point of a
job kind is not built yet.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cenav import vocabulary
from cenav.errors import ConfigError
from cenav.models.baselines import baseline_checkpoint
from server.db.models import FINAL_STATES
from server.db.store import CHAINED, ROBOT_PROFILES, JobDraft, Store, new_id
from server.dispatcher import checkpoint_path
from server.experiments import covered_cells, expand_experiment
from server.schemas import (
    AdaptSpec,
    EvaluateSpec,
    ExperimentSpec,
    PretrainSpec,
    SysidSpec,
    plain_general_expert,
)

__all__ = ["ENTRY_POINTS", "EXPERT_OF_VARIANT", "Planner", "RefusedError", "kind_unavailable"]

# job kind -> (module, function) of the `cenav` entry point its worker calls
ENTRY_POINTS: dict[str, tuple[str, str]] = {
    "pretrain": ("cenav.expert.pretrain", "pretrain"),
    "adapt": ("cenav.rl.adapt", "adapt"),
    "evaluate": ("cenav.eval.runner", "run_evaluation"),
    "sysid": ("cenav.embodiments.sysid_runner", "run_sysid"),
}
# stage-2 variant -> the stage-1 expert that guides it (None: unguided RL), paper §ablation
EXPERT_OF_VARIANT: Mapping[str, str | None] = vocabulary.VARIANT_EXPERT
EXPERT_POLICIES = vocabulary.EXPERT_KINDS


class RefusedError(Exception):
    """A submission that cannot run; `loc` is the offending field below `body.spec`."""

    def __init__(self, loc: tuple[str, ...], msg: str) -> None:
        super().__init__(msg)
        self.loc = loc
        self.msg = msg


def kind_unavailable(kind: str) -> str | None:
    """Why job `kind` cannot run here (its entry-point module is missing), or None."""
    if kind == "experiment":
        return None
    module, _ = ENTRY_POINTS[kind]
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError) as exc:
        return f"job kind '{kind}' is not available: {exc}"
    if not found:
        return f"job kind '{kind}' is not available: {module} is not built yet"
    return None


@dataclass
class Plan:
    """Drafts to insert, the submitted job last."""

    drafts: list[JobDraft] = field(default_factory=list)

    @property
    def main(self) -> JobDraft:
        return self.drafts[-1]


class Planner:
    """Resolve references (robots, experts, policies) and expand chains and experiments."""

    def __init__(self, store: Store, known_robots: Callable[[], set[str]], chain_preset: str,
                 jobs_dir: Path | None = None, robot_radius: Callable[[str], float | None] | None = None) -> None:
        self.store = store
        self.known_robots = known_robots
        self.chain_preset = chain_preset
        self.jobs_dir = jobs_dir  # where a stopped adapt's last checkpoint lies (None: not looked for)
        self.robot_radius = robot_radius  # [m] of a known robot (None: user-world pairs not checked here)

    def plan(self, kind: str, spec: Any, submitted_by: str | None, idempotency_key: str | None,
             reuse: Mapping[tuple[str, int], tuple[str | None, str | None]] | None = None) -> Plan:
        """The jobs for one submission; raises `RefusedError` when it cannot run. `reuse`
        (an experiment's retry): cells whose (adapt, evaluate) jobs, succeeded or still
        running, it takes as they are, and cells of a training only (evaluate None), which
        it takes with a new evaluation of it (`server.experiments.reusable_cells`)."""
        plan = Plan()
        self._require(kind, ("kind",))
        if kind == "pretrain":
            main = self._pretrain(spec, submitted_by)
        elif kind == "adapt":
            main = self._adapt(plan, spec, submitted_by)
        elif kind == "evaluate":
            main = self._evaluate(plan, spec, submitted_by)
        elif kind == "sysid":
            main = self._sysid(spec, submitted_by)
        else:
            main = self._experiment(plan, spec, submitted_by, reuse or {})
        plan.drafts.append(_with(main, idempotency_key=idempotency_key))
        # a copy of each user robot's profile in its jobs' inputs (`ROBOT_PROFILES`): the plant
        # a job runs is the robot as it was at submission; a built-in robot has no row
        robots = {d.robot for d in plan.drafts if d.robot is not None and d.kind != "experiment"}
        rows = {r: row for r in robots if (row := self.store.get_robot(r)) is not None}
        plan.drafts[:] = [_with(d, inputs={**(d.inputs or {}), ROBOT_PROFILES: {d.robot: rows[d.robot].document}})
                          if d.robot in rows and d.kind != "experiment" else d for d in plan.drafts]
        return plan

    # ---- per kind ---------------------------------------------------------------------
    def _require(self, kind: str, loc: tuple[str, ...]) -> None:
        reason = kind_unavailable(kind)
        if reason is not None:
            raise RefusedError(loc, reason)

    def _check_robot(self, robot: str) -> None:
        known = self.known_robots()
        if robot not in known:
            raise RefusedError(("robot",), f"unknown robot '{robot}'; known: {', '.join(sorted(known)) or 'none'}")

    def _pretrain(self, spec: PretrainSpec, submitted_by: str | None) -> JobDraft:
        if spec.robot != "ideal":
            self._check_robot(spec.robot)
        for name, expert_id in (("driver", spec.driver), ("init", spec.init)):
            if expert_id is None:
                continue
            expert = self.store.get_expert(expert_id)
            if expert is None:
                raise RefusedError((name,), f"unknown expert '{expert_id}'")
            if not Path(expert.path).is_file():  # e.g. an expert no longer shipped, or a removed run
                raise RefusedError((name,), f"expert '{expert_id}': its file {expert.path} is gone")
            if name == "init" and expert.kind != spec.expert:
                raise RefusedError((name,), f"expert '{expert_id}' is a {expert.kind} expert; "
                                             f"this job trains {spec.expert}")
        return JobDraft(kind="pretrain", spec=spec.model_dump(), id=new_id(), submitted_by=submitted_by,
                        robot=None if spec.robot == "ideal" else spec.robot)

    def _expert_source(self, plan: Plan, expert_kind: str, seed: int, submitted_by: str | None) -> tuple[
        dict[str, Any], str | None
    ]:
        """Inputs naming the shipped General Expert of `expert_kind` (trained once, reused on
        every robot: paper §3.2), else the newest one a plain pretrain trained
        (`plain_general_expert`: not a DAgger round, a baseline or a reweighted run), else a
        pretrain job to wait for."""
        existing = (self.store.shipped_expert(expert_kind)
                    or self.store.latest_expert(expert_kind, where=plain_general_expert))
        if existing is not None:
            return {"expert_id": existing.id}, None
        for d in plan.drafts:  # one chained pretrain per expert kind within a submission
            if d.kind == "pretrain" and d.spec["expert"] == expert_kind and plain_general_expert(d.spec):
                return {"expert_from_job": d.id}, d.id
        for job in self.store.jobs_in_states(["queued", "running"]):
            if job.kind == "pretrain" and job.spec.get("expert") == expert_kind and plain_general_expert(job.spec):
                return {"expert_from_job": job.id}, job.id
        self._require("pretrain", ("expert",))
        spec = PretrainSpec(preset=self.chain_preset, expert=expert_kind, seed=seed)  # type: ignore[arg-type]
        draft = JobDraft(kind="pretrain", spec=spec.model_dump(), id=new_id(), submitted_by=submitted_by,
                         inputs=dict(CHAINED))
        plan.drafts.append(draft)
        return {"expert_from_job": draft.id}, draft.id

    def _baseline_source(self, plan: Plan, baseline: str, robot: str, seed: int, submitted_by: str | None) -> tuple[
        dict[str, Any], str | None
    ]:
        """Inputs of an evaluation of Table 2 baseline `baseline` (bc | dp) on `robot`: none
        when its checkpoint is installed (the worker loads it by name,
        `cenav.models.baselines.baseline_expert_paths`), else the queued or running baseline
        pretrain job of that robot to wait for, else a chained one (`chain_preset`)."""
        if baseline_checkpoint(baseline, robot) is not None:
            return {}, None
        pending = [d for d in plan.drafts if d.kind == "pretrain"]
        pending += [j for j in self.store.jobs_in_states(["queued", "running"]) if j.kind == "pretrain"]
        for job in pending:
            if job.spec.get("baseline") == baseline and job.spec.get("robot") == robot:
                return {"policy_from_job": job.id}, job.id
        self._require("pretrain", ("policy",))
        spec = PretrainSpec(preset=self.chain_preset, baseline=baseline, robot=robot, seed=seed)  # type: ignore[arg-type]
        draft = JobDraft(kind="pretrain", spec=spec.model_dump(), id=new_id(), robot=robot, submitted_by=submitted_by,
                         inputs=dict(CHAINED))
        plan.drafts.append(draft)
        return {"policy_from_job": draft.id}, draft.id

    def _adapt(self, plan: Plan, spec: AdaptSpec, submitted_by: str | None) -> JobDraft:
        self._check_robot(spec.robot)
        inputs: dict[str, Any] = {}
        deps: list[str] = []
        expert_kind = EXPERT_OF_VARIANT[spec.variant]
        if spec.expert is not None:
            expert = self.store.get_expert(spec.expert)
            if expert is None:
                raise RefusedError(("expert",), f"unknown expert '{spec.expert}' (see GET /api/experts)")
            if expert_kind is None:
                raise RefusedError(("expert",), f"variant '{spec.variant}' is trained without an expert; "
                                                "leave 'expert' out")
            if expert.kind != expert_kind:  # the worker refused it only after queueing and dispatch
                raise RefusedError(("expert",), f"variant '{spec.variant}' needs a {expert_kind} expert; "
                                                f"'{spec.expert}' is a {expert.kind} expert")
            inputs = {"expert_id": expert.id}
        elif expert_kind is not None:
            inputs, dep = self._expert_source(plan, expert_kind, spec.seed, submitted_by)
            deps += [dep] if dep else []
        return JobDraft(kind="adapt", spec=spec.model_dump(), id=new_id(), robot=spec.robot,
                        submitted_by=submitted_by, depends_on=tuple(deps), inputs=inputs)

    def _check_user_pairs(self, spec: EvaluateSpec) -> None:
        """Refuse a user world's pairs whose start or goal lies outside the world or inside
        an obstacle for the robot's disc (`cenav.eval.user_suite.check_placement`), naming
        them, whichever robot it is (a robot added through the API included). Whether each
        pair has a collision-free path is the worker's check: its shortest paths can take
        minutes for thousands of pairs."""
        radius = None if self.robot_radius is None or spec.world is None else self.robot_radius(spec.robot)
        if radius is None or spec.pairs is None:
            return
        from cenav.errors import ConfigError
        from cenav.eval.user_suite import check_placement
        from cenav.world.io import world_from_document

        world = world_from_document(spec.world.model_dump())
        try:
            check_placement(world, [p.start for p in spec.pairs], [p.goal for p in spec.pairs], radius)
        except ConfigError as exc:
            raise RefusedError(("pairs",), str(exc)) from None

    def _evaluate(self, plan: Plan, spec: EvaluateSpec, submitted_by: str | None) -> JobDraft:
        self._check_robot(spec.robot)
        self._check_user_pairs(spec)
        inputs: dict[str, Any] = {}
        deps: list[str] = []
        policy = spec.policy
        if policy == "dwa" or policy in vocabulary.SHIPPED_EXPERTS:
            pass  # built by name in the worker (cenav.eval.policies.NAMED_POLICIES)
        elif policy in vocabulary.BASELINE_POLICIES:
            inputs, dep = self._baseline_source(plan, policy, spec.robot, spec.seed, submitted_by)
            deps += [dep] if dep else []
        elif policy in EXPERT_POLICIES:
            inputs, dep = self._expert_source(plan, policy, spec.seed, submitted_by)
            deps += [dep] if dep else []
        elif policy in EXPERT_OF_VARIANT:
            jobs, _ = self.store.list_jobs(kind="adapt", robot=spec.robot, state="succeeded", limit=200)
            match = [j for j in jobs if j.spec.get("variant") == policy]
            if not match:
                raise RefusedError(("policy",), f"no succeeded '{policy}' adapt job for robot "
                                           f"'{spec.robot}'; submit one or pass its job id")
            inputs = {"policy_from_job": match[0].id}
        else:
            job = self.store.get_job(policy)
            if job is None or job.kind not in ("adapt", "pretrain"):
                raise RefusedError(("policy",), f"policy '{policy}' is neither "
                                           f"{'|'.join(vocabulary.POLICIES)}, an adapt variant, "
                                           "nor an adapt/pretrain job id")
            inputs = {"policy_from_job": job.id}
            if job.state in FINAL_STATES and job.state != "succeeded":
                # a cancelled or failed adapt keeps its last checkpoint: that refiner is evaluated
                if job.kind != "adapt":
                    raise RefusedError(("policy",), f"job '{policy}' ended {job.state}; it has no policy")
                last = None if self.jobs_dir is None else checkpoint_path(self.jobs_dir, job.id)
                if last is None or not last.is_file():
                    raise RefusedError(("policy",), f"job '{policy}' ended {job.state} and left no "
                                                    "checkpoint; it has no policy")
                inputs["checkpoint"] = "last"
            deps += [] if job.state in FINAL_STATES else [job.id]
        return JobDraft(kind="evaluate", spec=spec.model_dump(), id=new_id(), robot=spec.robot,
                        submitted_by=submitted_by, depends_on=tuple(deps), inputs=inputs)

    def _sysid(self, spec: SysidSpec, submitted_by: str | None) -> JobDraft:
        """A sysid job; the robot it is filed under: the MuJoCo robot, or `like` for a CSV."""
        if spec.like is not None:
            known = self.known_robots()
            if spec.like not in known:
                raise RefusedError(("like",), f"unknown robot '{spec.like}'; known: {', '.join(sorted(known))}")
        return JobDraft(kind="sysid", spec=spec.model_dump(), id=new_id(), robot=spec.mujoco or spec.like,
                        submitted_by=submitted_by)

    def _experiment(self, plan: Plan, spec: ExperimentSpec, submitted_by: str | None,
                    reuse: Mapping[tuple[str, int], tuple[str | None, str | None]]) -> JobDraft:
        """The experiment job and its children, one adapt + evaluate (or one evaluate) per
        (row, seed); a cell that a results file of `spec.results_dir` holds is not planned:
        its layout entry names the file (`covered_by`) and the table takes its values. A cell
        of `reuse` is not planned either: the experiment waits on (and its table reads) the
        jobs named there, which stay children of the experiment they were planned for (a
        cancel reaches them through `depends_on`); where `reuse` names a training only, a new
        evaluation of it is planned, a child of this experiment."""
        self._check_robot(spec.robot)
        try:
            covered = covered_cells(spec)  # below the service's working directory
        except ConfigError as exc:
            raise RefusedError(("results_dir",), str(exc)) from exc
        parent_id = new_id()
        children: list[str] = []
        layout: list[dict[str, Any]] = []
        first = len(plan.drafts)
        for row in expand_experiment(spec):  # plain specs; the jobs are planned here
            cover = covered.get((row.method, row.seed))
            if cover is not None:
                layout.append({"method": row.method, "seed": row.seed, "adapt_job": None, "eval_job": None,
                               "covered_by": cover.to_json()})
                continue
            if (row.method, row.seed) in reuse:
                adapt_id, eval_id = reuse[(row.method, row.seed)]
                if eval_id is None:  # a training to take, with a new evaluation of it
                    eval_id = self._child_evaluate(plan, row.evaluate, parent_id, submitted_by, policy_job=adapt_id)
                children += [j for j in (adapt_id, eval_id) if j is not None]
                layout.append({"method": row.method, "seed": row.seed, "adapt_job": adapt_id, "eval_job": eval_id})
                continue
            adapt_id = None
            if row.adapt is not None:
                adapt_id = self._child_adapt(plan, row.adapt, parent_id, submitted_by)
                children.append(adapt_id)
            eval_id = self._child_evaluate(plan, row.evaluate, parent_id, submitted_by, policy_job=adapt_id)
            children.append(eval_id)
            layout.append({"method": row.method, "seed": row.seed, "adapt_job": adapt_id, "eval_job": eval_id})
        # the pretrains chained for its rows (experts, BC/DP baselines) are its work too: its
        # children, so that cancelling it cancels them (`Store.request_cancel`)
        plan.drafts[first:] = [_with(d, parent_id=parent_id) if d.kind == "pretrain" and d.parent_id is None else d
                               for d in plan.drafts[first:]]
        return JobDraft(kind="experiment", spec=spec.model_dump(), id=parent_id, robot=spec.robot,
                        submitted_by=submitted_by, depends_on=tuple(children),
                        inputs={"layout": layout})

    def _child_adapt(self, plan: Plan, spec: AdaptSpec, parent_id: str, submitted_by: str | None) -> str:
        """Plan one adapt child of an experiment; returns its id."""
        self._require("adapt", ("table",))
        d = _with(self._adapt(plan, spec, submitted_by), parent_id=parent_id)
        plan.drafts.append(d)
        return d.id

    def _child_evaluate(self, plan: Plan, spec: EvaluateSpec, parent_id: str, submitted_by: str | None,
                       policy_job: str | None = None) -> str:
        """Plan one evaluate child (of a policy job planned in this call when `policy_job`)."""
        self._require("evaluate", ("table",))
        if policy_job is not None:
            self._check_robot(spec.robot)
            d = JobDraft(kind="evaluate", spec=spec.model_copy(update={"policy": policy_job}).model_dump(),
                         id=new_id(), robot=spec.robot, submitted_by=submitted_by,
                         depends_on=(policy_job,), inputs={"policy_from_job": policy_job},
                         parent_id=parent_id)
        else:
            d = _with(self._evaluate(plan, spec, submitted_by), parent_id=parent_id)
        plan.drafts.append(d)
        return d.id


def _with(d: JobDraft, **changes: Any) -> JobDraft:
    from dataclasses import replace

    return replace(d, **changes)
