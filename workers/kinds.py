"""One adapter per job kind: job spec ─► one call of the `cenav` entry point ─► an outcome.

Entry points are imported here, lazily, inside the worker process; the service never
imports the method.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cenav.reporting import Reporter
from server.db.models import Job
from server.db.store import ROBOT_PROFILES, Store
from workers.reporter import ServiceReporter

__all__ = ["JobOutcome", "run_kind"]


@dataclass
class JobOutcome:
    """What a finished entry-point call left: final metrics, result record, artifacts."""

    metrics: dict[str, float] = field(default_factory=dict)
    result: dict[str, Any] = field(default_factory=dict)
    ett_s: float | None = None
    files: list[Path] = field(default_factory=list)
    error: str | None = None  # set: the job fails with this reason but keeps its result


def _float_metrics(metrics: Any) -> dict[str, float]:
    out = {}
    for k, v in dict(metrics or {}).items():
        try:
            out[str(k)] = float(v)
        except (TypeError, ValueError):
            continue
    return out


def _jsonable(obj: Any) -> Any:
    """Best-effort JSON form of a result object (tensors and arrays become lists)."""
    for name in ("to_dict", "as_dict"):
        fn = getattr(obj, name, None)
        if callable(fn):
            obj = fn()
            break
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, str | int | float | bool) or obj is None:
        return obj
    return str(obj)


def _write_report(out_dir: Path, report: Any) -> Path:
    path = out_dir / "report.json"
    path.write_text(json.dumps(_jsonable(report), indent=2, default=str))
    return path


def _robot_arg(store: Store, job: Job, robot: str, out_dir: Path) -> str:
    """A built-in robot by name; a user profile as a YAML file written beside the job: the
    profile as it was when the job was submitted (`inputs.robot_profiles`, kept by a retry),
    so that replacing the robot later changes no job already queued; a job of an older
    release without that copy takes the stored profile."""
    document = ((job.inputs or {}).get(ROBOT_PROFILES) or {}).get(robot)
    if document is None:
        row = store.get_robot(robot)
        if row is None:
            return robot
        document = row.document
    import yaml

    path = out_dir / f"robot_{robot}.yaml"
    path.write_text(yaml.safe_dump(document))
    return str(path)


def _expert_path(store: Store, job: Job) -> str | None:
    inputs = job.inputs or {}
    if "expert_id" in inputs:
        expert = store.get_expert(inputs["expert_id"])
        if expert is None:
            raise RuntimeError(f"expert {inputs['expert_id']} no longer exists")
        return expert.path
    if "expert_from_job" in inputs:
        expert = store.expert_of_job(inputs["expert_from_job"])
        if expert is None:
            raise RuntimeError(f"pretrain job {inputs['expert_from_job']} registered no expert")
        return expert.path
    return None


def _policy_arg(store: Store, job: Job, out_dir: Path) -> str:
    """The evaluate `policy` argument: a name, the checkpoint of a succeeded pretrain/adapt
    job, or (input "checkpoint": "last") the last checkpoint a cancelled or failed adapt kept
    in its own folder, `<jobs_dir>/<id>/out/checkpoints/last.pt` (`out_dir` is this job's
    `<jobs_dir>/<id>/out`)."""
    from server.dispatcher import checkpoint_path

    inputs = job.inputs or {}
    if inputs.get("checkpoint") == "last":
        last = checkpoint_path(out_dir.parent.parent, inputs["policy_from_job"])
        if not last.is_file():
            raise RuntimeError(f"adapt job {inputs['policy_from_job']} left no checkpoint ({last})")
        return str(last.resolve())
    if "policy_from_job" in inputs:
        src = store.get_job(inputs["policy_from_job"])
        if src is None or src.state != "succeeded":
            raise RuntimeError(f"policy job {inputs['policy_from_job']} has not succeeded")
        key = "checkpoint_path" if src.kind == "adapt" else "expert_path"
        path = (src.result or {}).get(key)
        if not path:
            raise RuntimeError(f"policy job {src.id} recorded no {key}")
        return str(path)
    expert = _expert_path(store, job)
    return expert if expert is not None else str(job.spec["policy"])


class _LibraryReporter:
    """The reporter an entry point gets: everything goes to the job's `ServiceReporter`,
    but the entry point's own params are namespaced "<kind>." (`adapt.robot`, ...).

    The worker logs the job's params itself (kind, robot *name*, spec.*); an entry point
    may log the same key with another value — a user robot reaches it as a YAML path — and
    MLflow refuses to change a param. Namespacing keeps each param logged once, one value.
    """

    def __init__(self, reporter: ServiceReporter, kind: str) -> None:
        self._reporter = reporter
        self._prefix = f"{kind}."

    def progress(self, fraction: float, message: str = "") -> None:
        self._reporter.progress(fraction, message)

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        self._reporter.metric(name, value, step)

    def params(self, values: dict[str, object]) -> None:
        p = self._prefix
        self._reporter.params({k if k.startswith(p) else p + k: v for k, v in values.items()})

    def artifact(self, path: Path, kind: str = "file") -> None:
        self._reporter.artifact(path, kind)

    def should_stop(self) -> bool:
        return self._reporter.should_stop()


def _user_world_args(spec: dict[str, Any], out_dir: Path) -> dict[str, Any]:
    """EvalRequest fields of an evaluate spec with a user world: the uploaded world and
    pairs written beside the job (world.json, or world.npy + resolution; pairs.json)."""
    world = spec.get("world")
    if world is None:
        return {}
    if world.get("grid") is not None:
        import numpy as np

        world_file = out_dir / "world.npy"
        np.save(world_file, np.asarray(world["grid"], dtype=bool))
        resolution = float(world["resolution"])
    else:
        world_file = out_dir / "world.json"
        world_file.write_text(json.dumps({"extent": world["extent"], "boxes": world["boxes"]}))
        resolution = None
    pairs_file = out_dir / "pairs.json"
    pairs = [{k: v for k, v in p.items() if v is not None} for p in spec["pairs"]]
    pairs_file.write_text(json.dumps(pairs))
    return {"world": str(world_file), "resolution": resolution, "pairs": str(pairs_file)}


def run_pretrain(job: Job, store: Store, reporter: Reporter, out_dir: Path) -> JobOutcome:
    """`cenav.expert.pretrain.pretrain(PretrainConfig(preset, expert, seed, robot, baseline,
    dataset_pairs, steps, driver, init, lr, lr_final_fraction, weighting), out_dir, reporter)`
    on `spec.threads` torch threads (the Ray CPUs the job holds); a spec field left null
    keeps the config's default. A General Expert is registered (GET /api/experts);
    a Table 2 baseline (bc | dp) is not an expert: it is installed where an evaluation of
    policy "bc" | "dp" on that robot loads it (`cenav.models.baselines.baseline_expert_paths`)."""
    from cenav.expert.pretrain import PretrainConfig, pretrain

    spec = job.spec
    robot = spec.get("robot") or "ideal"
    config = PretrainConfig(
        preset=spec["preset"], expert=spec["expert"], seed=spec["seed"], baseline=spec.get("baseline"),
        robot=robot if robot == "ideal" else _robot_arg(store, job, robot, out_dir),
        dataset_pairs=spec.get("dataset_pairs"), steps=spec.get("steps"), num_threads=int(spec.get("threads") or 1),
        driver=_expert_file(store, spec.get("driver")), init=_expert_file(store, spec.get("init")),
        **{field: spec[key] for key, field in (("lr", "lr"), ("lr_final", "lr_final_fraction"),
                                               ("weighting", "weighting")) if spec.get(key) is not None},
    )
    res = pretrain(config, out_dir, reporter)
    expert_path = str(Path(res.checkpoint).resolve())
    metrics = _float_metrics(res.metrics)
    files = [Path(expert_path), _write_report(out_dir, res)]
    if config.baseline is not None:
        installed = _install_baseline(Path(expert_path), config.baseline, robot)
        reporter.progress(1.0, f"installed {config.baseline} for {robot} at {installed}")
        return JobOutcome(metrics=metrics, files=files, result={
            "expert_path": expert_path, "baseline": config.baseline, "robot": robot, "installed_path": str(installed)})
    expert = store.add_expert(spec["expert"], expert_path, job.id, metrics)
    return JobOutcome(metrics=metrics, result={"expert_path": expert_path, "expert_id": expert.id}, files=files)


def _expert_file(store: Store, expert_id: str | None) -> str | None:
    """How `cenav.expert.pretrain` names a registered expert: a shipped one by its name (its
    own id; loaded checksum-verified), a trained one by its checkpoint file; None for None."""
    from cenav.errors import ConfigError

    if expert_id is None:
        return None
    from cenav.models.shipped import find_shipped

    expert = store.get_expert(expert_id)
    if expert is None:
        raise ConfigError(f"expert {expert_id!r} is no longer registered")
    return expert.id if expert.job_id is None and find_shipped(expert.id) is not None else expert.path


def _install_baseline(checkpoint: Path, baseline: str, robot: str) -> Path:
    """Copy a trained baseline to the first place `cenav.models.baselines.baseline_expert_paths`
    looks (atomically: a concurrent evaluation reads the old file or the new one, never half
    of one). The copy it replaces stays in its own job's folder."""
    import os
    import shutil

    from cenav.models.baselines import baseline_expert_paths

    target = baseline_expert_paths(baseline, robot)[0].resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    shutil.copyfile(checkpoint, tmp)
    os.replace(tmp, target)
    return target


def _continue_from(job: Job, out_dir: Path) -> None:
    """A retry of an adapt (input "resume_from_job") starts from the checkpoints that job
    left: they are copied into this job's folder, where `adapt` resumes from `last.pt` as
    after a service stop. A job that has its own checkpoint already (it was itself resumed)
    keeps it."""
    import shutil

    from server.dispatcher import checkpoint_path

    source = (job.inputs or {}).get("resume_from_job")
    own = out_dir / "checkpoints"
    if not source or (own / "last.pt").is_file():
        return
    last = checkpoint_path(out_dir.parent.parent, source)
    if not last.is_file():
        raise RuntimeError(f"adapt job {source} left no checkpoint to continue from ({last})")
    shutil.copytree(last.parent, own, dirs_exist_ok=True)
    logging.getLogger("workers.job").info("job %s continues adapt job %s from its checkpoint %s", job.id, source, last)


def run_adapt(job: Job, store: Store, reporter: Reporter, out_dir: Path) -> JobOutcome:
    """`cenav.rl.adapt.adapt(AdaptConfig(robot, variant, expert, minutes, iterations, seed, num_envs,
    validation_suite, validation_every), out_dir, reporter)` on `spec.threads` torch threads."""
    import torch

    from cenav.rl.adapt import AdaptConfig, adapt

    spec = job.spec
    torch.set_num_threads(int(spec.get("threads") or 1))  # the job's own process; Ray holds as many CPUs
    _continue_from(job, out_dir)
    cfg = AdaptConfig(robot=_robot_arg(store, job, spec["robot"], out_dir), variant=spec["variant"],
                      expert=_expert_path(store, job), minutes=float(spec["minutes"] or 0.0),
                      iterations=int(spec["iterations"] or 0), seed=spec["seed"], num_envs=spec["num_envs"],
                      # specs stored before these fields existed: AdaptConfig's defaults
                      validation_suite=spec.get("validation_suite", AdaptConfig.validation_suite) or "",
                      validation_every=int(spec.get("validation_every", AdaptConfig.validation_every)))
    res = adapt(cfg, out_dir, reporter)
    ckpt = str(Path(res.checkpoint).resolve())
    ett_s = float(res.ett_s)
    metrics = {**_float_metrics(res.metrics), "ett_h": ett_s / 3600.0}
    return JobOutcome(metrics=metrics, result={"checkpoint_path": ckpt}, ett_s=ett_s,
                      files=[Path(ckpt), _write_report(out_dir, res)])


def run_evaluate(job: Job, store: Store, reporter: Reporter, out_dir: Path) -> JobOutcome:
    """`cenav.eval.runner.run_evaluation(EvalRequest(robot, policy, suite, seed, engine,
    pairs_per_level), out_dir, reporter)`; engine "mujoco" names the MuJoCo robot as is."""
    from cenav.eval.runner import EvalRequest, run_evaluation

    spec = job.spec
    engine = spec.get("engine", "fast")  # specs stored before engines existed: fast
    robot = spec["robot"] if engine == "mujoco" else _robot_arg(store, job, spec["robot"], out_dir)
    req = EvalRequest(robot=robot, policy=_policy_arg(store, job, out_dir), suite=spec.get("suite") or "paper", seed=spec["seed"],
                      engine=engine, pairs_per_level=spec.get("pairs_per_level"), **_user_world_args(spec, out_dir))
    report = run_evaluation(req, out_dir, reporter)
    metrics = _float_metrics(report.metrics)
    return JobOutcome(metrics=metrics, result={"metrics": metrics},
                      files=[_write_report(out_dir, report)])


def run_sysid(job: Job, store: Store, reporter: Reporter, out_dir: Path) -> JobOutcome:
    """`cenav.embodiments.sysid_runner.run_sysid(SysidRequest(name, mujoco | csv + like, duration,
    trials, source_trials, seed), out_dir, reporter)`; an uploaded CSV is written beside the job
    (`uploaded_log.csv`). With `register_robot`, the identified profile is added as a robot the way
    POST /api/robots adds one (validated by `load_profile`, stored with `Store.add_robot`),
    with the tracking error this job measured."""
    from cenav.embodiments.sysid_runner import SysidRequest, run_sysid

    spec = job.spec
    csv_path = None
    if spec.get("csv") is not None:
        csv_path = out_dir / "uploaded_log.csv"
        csv_path.write_text(spec["csv"])
    like = None if spec.get("like") is None else _robot_arg(store, job, spec["like"], out_dir)
    req = SysidRequest(name=spec["name"], mujoco=spec.get("mujoco"), csv=None if csv_path is None else str(csv_path),
                       like=like, duration=float(spec["duration"]), trials=int(spec["trials"]),
                       source_trials=int(spec["source_trials"]), seed=int(spec["seed"]))
    report = run_sysid(req, out_dir, reporter)
    result: dict[str, Any] = {**report.to_json(), "profile_path": str(report.profile_path.resolve())}
    error = None
    if spec.get("register_robot"):
        from cenav.errors import ConfigError

        try:
            result["registered"] = _register_robot(store, report.profile_path, report.tracking_error_m)
            reporter.progress(1.0, f"registered robot '{result['registered']}'")
        except ConfigError as exc:  # the profile stays an artifact; the job fails with why
            error = f"the identified profile was not registered as a robot: {exc}"
    return JobOutcome(metrics=report.metrics(), result=result, error=error)


def _register_robot(store: Store, profile_file: Path, tracking_error_m: float) -> str:
    """Add the profile file as a user robot (replacing one of the same name), as
    POST /api/robots does: validated by `load_profile` (ConfigError naming the field), a
    built-in name refused, stored by `Store.add_robot`; its tracking error is the one this
    job measured. Returns the robot's name."""
    import yaml

    from cenav.embodiments.profiles import builtin_profiles, load_profile
    from cenav.errors import ConfigError

    document = yaml.safe_load(profile_file.read_text())
    profile = load_profile(document)  # the API's validation
    if profile.name in builtin_profiles():
        raise ConfigError(f"robot '{profile.name}' is built in")
    store.add_robot(profile.name, document)
    store.set_robot_tracking_error(profile.name, document, tracking_error_m)
    return profile.name


# experiments run no worker: the dispatcher (server side) fills their tables
RUNNERS = {"pretrain": run_pretrain, "adapt": run_adapt, "evaluate": run_evaluate, "sysid": run_sysid}


def run_kind(job: Job, store: Store, reporter: ServiceReporter, out_dir: Path) -> JobOutcome:
    """Dispatch on `job.kind`; the entry point logs its params under "<kind>."; the result
    gains `provenance` (machine, git commit, expert, suite: `cenav.results.provenance`)."""
    outcome = RUNNERS[job.kind](job, store, _LibraryReporter(reporter, job.kind), out_dir)
    outcome.result = {**outcome.result, "provenance": _provenance(job, store, out_dir)}
    return outcome


def _provenance(job: Job, store: Store, out_dir: Path) -> dict[str, Any]:
    """What the results export records about where `job` ran; never fails the job."""
    import logging

    from cenav.results.provenance import job_provenance

    try:
        if job.kind == "adapt":
            expert = _expert_path(store, job) or job.spec.get("expert")
        elif job.kind == "evaluate":
            src = store.get_job((job.inputs or {}).get("policy_from_job", ""))
            expert = None if src is not None and src.kind == "adapt" else _policy_arg(store, job, out_dir)
        else:
            expert = None
        # the worker passes no device: the entry points' default ("cpu") ran unless the spec names one
        suite = None if job.spec.get("world") else job.spec.get("suite")  # a user world is no built-in suite
        return job_provenance(job.kind, str(job.spec.get("device") or "cpu"), expert, suite,
                              robot=job.spec.get("robot"))
    except Exception as exc:  # provenance is a record, not part of the job's work
        logging.getLogger("workers.kinds").warning("job %s: provenance not recorded: %s", job.id, exc)
        return {"error": f"{type(exc).__name__}: {exc}"}
