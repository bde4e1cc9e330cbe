"""Build a `ResultRecord` from what the service knows about a finished evaluation.

`build_record(source)` takes the *export source* of an evaluate job: plain JSON as the
service assembles it (`GET /api/results/records/{job_id}` and the experiment export hook):

    {"evaluate": <JobPublic of the evaluate job>,
     "evaluate_report": {"suite", "suite_checksum", "levels": [LevelSummary...], "metrics"},
     "adapt": <JobPublic of the adapt job whose policy it evaluated> | null,
     "adapt_report": {"history": [{"iteration", "time_s", "sr", ...}], "iterations", "ett_s"} | null,
     "policy_expert_kind": "velflow" (the policy is a pretrain job's expert; optional),
     "policy_baseline": "bc" | "dp" (the policy is a baseline pretrain job's model; optional),
     "git_commit": "<fallback when a job recorded no provenance>",
     "expert": {"name", "sha256", "path"} | null   (fallback likewise)}

Each job's `result.provenance` (written by the worker, `cenav.results.provenance`) gives the
machine, git commit, expert and suite version.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Mapping
from typing import Any

from cenav.errors import ConfigError
from cenav.results.record import (
    METHODS,
    CurvePoint,
    ExpertInfo,
    LevelResult,
    MachineInfo,
    ResultRecord,
    RunConfig,
    SuiteInfo,
    method_of,
    time_to_fraction,
)

__all__ = ["build_record", "record_filename"]


def _provenance(job: Mapping[str, Any] | None) -> Mapping[str, Any]:
    if job is None:
        return {}
    return (job.get("result") or {}).get("provenance") or {}


def _levels(report: Mapping[str, Any], job_id: str) -> tuple[LevelResult, ...]:
    levels = []
    for lv in report.get("levels") or []:
        if not lv.get("episodes"):
            continue  # a level without episodes has no SR (NaN in the report)
        sr, spl = lv.get("sr"), lv.get("spl")
        if not isinstance(sr, int | float) or not isinstance(spl, int | float) or not math.isfinite(sr + spl):
            raise ConfigError(f"evaluate job {job_id}: level N_o={lv.get('num_obstacles')} has no SR/SPL")
        levels.append(LevelResult(int(lv["num_obstacles"]), int(lv["episodes"]), float(sr), float(spl)))
    if not levels:
        raise ConfigError(f"evaluate job {job_id}: its report.json lists no evaluated level")
    return tuple(levels)


def _curve(report: Mapping[str, Any] | None) -> tuple[CurvePoint, ...]:
    history = (report or {}).get("history") or []
    return tuple(CurvePoint(float(h["time_s"]), int(h["iteration"]), float(h["sr"])) for h in history)


def _ett_s(adapt: Mapping[str, Any], report: Mapping[str, Any] | None) -> float | None:
    metrics = adapt.get("metrics") or {}
    for value in (metrics.get("ett_s"), (report or {}).get("ett_s")):
        if isinstance(value, int | float) and value > 0:
            return float(value)
    if isinstance(adapt.get("ett_h"), int | float) and adapt["ett_h"] > 0:
        return float(adapt["ett_h"]) * 3600.0
    return None


def _suite(report: Mapping[str, Any], prov: Mapping[str, Any], job_id: str) -> SuiteInfo:
    got = prov.get("suite") or {}
    name = got.get("name") or report.get("suite")
    checksum = got.get("checksum") or report.get("suite_checksum")
    if not name or not checksum:
        raise ConfigError(f"evaluate job {job_id}: its report names no suite and checksum")
    version = got.get("version")
    return SuiteInfo(str(name), int(version) if version is not None else None, str(checksum))


def _machine(prov: Mapping[str, Any]) -> MachineInfo | None:
    m = prov.get("machine")
    if not m:
        return None
    bf16 = m.get("native_bf16")
    return MachineInfo(int(m["cores"]), str(m["torch"]), str(m["device"]), int(m["threads"]),
                       str(m["cpu"]) if m.get("cpu") else None, None if bf16 is None else bool(bf16))


def _expert(prov: Mapping[str, Any], fallback: Mapping[str, Any] | None) -> ExpertInfo | None:
    e = prov.get("expert") or fallback
    if not e:
        return None
    return ExpertInfo(str(e["name"]), str(e["sha256"]), str(e["path"]))


def build_record(source: Mapping[str, Any], method: str | None = None,
                 exported_at: str | None = None) -> ResultRecord:
    """The record of the export source `source` (see the module docstring).

    `method` names the table row (one of `METHODS`); by default it is the adapt variant, or
    the evaluated policy's name (`method_of`). Raises ConfigError when the evaluation has
    not succeeded, the method cannot be told, or the report lacks what a record holds."""
    ev = source["evaluate"]
    if ev.get("kind") != "evaluate" or ev.get("state") != "succeeded":
        raise ConfigError(f"job {ev.get('id')} is a {ev.get('state')} {ev.get('kind')} job; "
                          "only a succeeded evaluation (or an adapt job with one) can be exported")
    ad = source.get("adapt")
    ev_spec, ad_spec = dict(ev.get("spec") or {}), dict((ad or {}).get("spec") or {})
    variant = ad_spec.get("variant") if ad is not None else None
    kind = source.get("policy_expert_kind")  # the policy is a pretrain job's expert: GE-only
    baseline = source.get("policy_baseline")  # the policy is a baseline pretrain job's model: bc | dp
    own = method_of(str(ev_spec.get("policy")), variant) or baseline or (f"ge-{kind}" if kind else None)
    if method is not None and own is not None and method != own:
        raise ConfigError(f"job {ev['id']} is an evaluation of {own}; method {method!r} would file it under "
                          "another method's row (a method is given only for a policy whose method the job "
                          "does not say)")
    partial = ev_spec.get("pairs_per_level")
    if partial is not None:
        raise ConfigError(f"job {ev['id']} evaluated only the first {partial} pair(s) of each level "
                          "(pairs_per_level); a results cell is an evaluation of the whole suite")
    if ev_spec.get("engine", "fast") != "fast":
        raise ConfigError(f"job {ev['id']} ran on engine {ev_spec['engine']!r}; the paper's tables are "
                          "evaluations on the fast engine (its report holds the MuJoCo episodes)")
    method = method or own
    if method is None:
        raise ConfigError(f"job {ev['id']}: cannot tell the method of policy {ev_spec.get('policy')!r}; "
                          f"pass --method ({' | '.join(METHODS)})")
    if method not in METHODS:
        raise ConfigError(f"--method must be one of {' | '.join(METHODS)}, got {method!r}")
    report = source.get("evaluate_report") or {}
    levels = _levels(report, ev["id"])
    ev_prov, ad_prov = _provenance(ev), _provenance(ad)
    train_prov = ad_prov if ad is not None else ev_prov
    machine = _machine(train_prov)
    curve = _curve(source.get("adapt_report")) if ad is not None else ()
    iterations = ad_spec.get("iterations") or (source.get("adapt_report") or {}).get("iterations")
    config = RunConfig(
        robot=str(ev_spec["robot"]), policy=str(ev_spec.get("policy")), variant=variant,
        seed=int(ad_spec.get("seed", ev_spec.get("seed", 0)) if ad is not None else ev_spec.get("seed", 0)),
        minutes=ad_spec.get("minutes") if ad is not None else None,
        iterations=int(iterations) if ad is not None and iterations is not None else None,
        num_envs=ad_spec.get("num_envs") if ad is not None else None,
        threads=machine.threads if machine is not None else None,
    )
    commits = [c for c in (ad_prov.get("git_commit"), ev_prov.get("git_commit")) if c]
    if not commits:
        commit = str(source.get("git_commit") or "unknown")
    elif len(set(commits)) == 1:
        commit = commits[0]
    else:
        commit = f"{commits[0]} (adapt), {commits[1]} (evaluate)"
    n = len(levels)
    return ResultRecord(
        method=method, job_id=str(ev["id"]), adapt_job_id=None if ad is None else str(ad["id"]),
        experiment_id=ev.get("parent_id"), config=config, suite=_suite(report, ev_prov, ev["id"]),
        levels=levels, msr=math.fsum(lv.sr for lv in levels) / n, mspl=math.fsum(lv.spl for lv in levels) / n,
        ett_s=_ett_s(ad, source.get("adapt_report")) if ad is not None else None,
        time_to_90_s=time_to_fraction(curve), curve=curve,
        expert=_expert(train_prov, source.get("expert")), git_commit=commit, machine=machine,
        spec={"evaluate": ev_spec, "adapt": ad_spec if ad is not None else None},
        exported_at=exported_at or dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    )


def record_filename(record: ResultRecord) -> str:
    """A file name that tells the cell: "<method>-<robot>-seed<seed>-<job id>.json"."""
    return f"{record.method}-{record.config.robot}-seed{record.config.seed}-{record.job_id}.json"
