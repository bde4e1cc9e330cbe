"""The dispatcher: hands queued jobs whose dependencies are met to Ray, and watches them.

One background thread in the API process. It dispatches at most `max_running_jobs` jobs
(default: the cluster's CPUs), fails a job whose dependency failed, kills a worker that does
not honour a cancel within `cancel_grace_s`, and handles a job whose actor died (killed
process, lost node); a running adapt gets long enough to end its PPO iteration and save it
(`cancel_grace`). An experiment needs no worker: once its children are final the
dispatcher fills its table itself (`server.experiments.fill_table`).

The worker is injected: `actor_class` is a Ray actor class (the service passes
`workers.actor.JobActor`; server/ never imports workers/) built as
`actor_class.options(...).remote(*actor_args)`, with the methods
    run(job_id) -> str     final state, or "queued" when it stopped at a checkpoint to resume
    join() -> str | None   waits for `run` (a restarted API re-attaches with it)
    suspend() -> None      stop at the next safe point, keeping a checkpoint (service stop)

Jobs survive a stop:
- `stop()` asks every running worker to suspend and waits up to `shutdown_grace_s`. A
  resumable job (adapt or pretrain with `<jobs_dir>/<id>/out/checkpoints/last.pt`) goes back
  to `queued` and resumes from that checkpoint, in the same MLflow run, on the next start.
- A job that cannot resume (evaluate, or no checkpoint yet) is failed with the reason, and
  its MLflow run is ended (FAILED; KILLED when it was cancelled).
- The same rule holds when a worker dies (`kill -9`, lost node) and, in `reconcile()` at
  start, for a job the database says is running that Ray no longer runs. A job whose worker
  died `MAX_WORKER_DEATHS` times is failed instead of resumed again (no crash loop).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from server.db.models import FINAL_STATES, Job, utcnow
from server.db.store import RETRY_LOCK, Store, retry_draft

__all__ = [
    "MAX_WORKER_DEATHS",
    "NAMESPACE",
    "RESOURCES",
    "RESUMABLE_KINDS",
    "Dispatcher",
    "actor_name",
    "checkpoint_path",
    "job_resources",
    "note_in_job_log",
]

_log = logging.getLogger("server.dispatcher")

_MIN_TICK_GAP_S = 0.2  # [s] shortest time between two ticks (a tick reads every active job)

NAMESPACE = "cenav"  # Ray namespace of the job actors
# Ray resource requests of a job's actor, per kind (experiments run no actor)
RESOURCES: dict[str, dict[str, float]] = {
    "pretrain": {"num_cpus": 1},
    "adapt": {"num_cpus": 1},
    "evaluate": {"num_cpus": 1},  # engine "mujoco" starts 2 processes (cenav.eval.mujoco_runner)
    "sysid": {"num_cpus": 1},
}
# kinds whose entry point resumes from `out/checkpoints/last.pt` (cenav.rl.adapt, cenav.expert.pretrain)
RESUMABLE_KINDS = ("adapt", "pretrain")


def job_resources(job: Job) -> dict[str, float]:
    """The Ray resources of `job`'s actor: `RESOURCES[kind]`, an adapt or pretrain job's CPUs
    being its `spec.threads` (its torch threads, default 1: a job holds the CPUs it computes
    on, so two jobs on 2 cores do not oversubscribe them)."""
    res = dict(RESOURCES[job.kind])
    if job.kind in ("adapt", "pretrain"):
        res["num_cpus"] = float(job.spec.get("threads") or 1)
    return res
MAX_WORKER_DEATHS = 3  # a job whose worker died this often (one API lifetime) is not resumed again


def actor_name(job_id: str) -> str:
    """Ray actor name of a job (namespace `cenav`), used to find it again after a restart."""
    return f"cenav-job-{job_id}"


MAX_CANCEL_GRACE_S = 300.0  # [s] a worker still running this long after a cancel is killed


def cancel_grace(job: Job, base_s: float) -> float:
    """Seconds a running `job` has to honour a cancel before its worker is killed.

    An adapt polls for a cancel before every env step and minibatch step, abandons the
    iteration it is in and saves `last.pt` (`TrainingRun.train_iteration`); killed before
    that it would keep only its last periodic checkpoint (every 10 iterations), or none.
    Its grace stays a whole iteration's worth, a generous bound on the time between two
    polls plus the save: 1.5 x its last iteration's collect + update time
    (the job's latest `time/collect_s`, `time/update_s` metrics) + 2 s, at least `base_s`
    and at most `MAX_CANCEL_GRACE_S`; any other job gets `base_s`.
    """
    if job.kind != "adapt":
        return base_s
    m = job.metrics or {}
    iteration_s = float(m.get("time/collect_s", 0.0)) + float(m.get("time/update_s", 0.0))
    return min(MAX_CANCEL_GRACE_S, max(base_s, 1.5 * iteration_s + 2.0))


def checkpoint_path(jobs_dir: Path, job_id: str) -> Path:
    """Where a resumable job's entry point keeps its last checkpoint."""
    return Path(jobs_dir) / job_id / "out" / "checkpoints" / "last.pt"


def note_in_job_log(jobs_dir: Path, job_id: str, text: str, level: str = "WARNING",
                    source: str = "server.dispatcher") -> None:
    """Append one line, `<UTC time> <level> <source>: <text>`, to the job's log
    (`<jobs_dir>/<id>/job.log`, the file `cenav-cli logs` and the job page show): what the
    dispatcher decided about a job (killed after a cancel, worker lost, requeued, failed on a
    dependency; an experiment's progress and its table, which no worker logs), and a cancel
    the API received (`source` "server.api"), is read where the worker's own lines are, not
    only in the job's message."""
    path = Path(jobs_dir) / job_id / "job.log"
    stamp = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S,%f")[:-3]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("a", encoding="utf-8") as fh:  # O_APPEND: whole lines beside a live worker's
            fh.write(f"{stamp} {level} {source}: {text}\n")
    except OSError as exc:
        _log.warning("job %s: could not write to its log: %s", job_id, exc)


@dataclass
class _Tracked:
    actor: Any
    ref: Any
    kind: str


def _aware(t: dt.datetime | None) -> dt.datetime | None:
    """SQLite hands back naive datetimes; they are UTC."""
    if t is not None and t.tzinfo is None:
        return t.replace(tzinfo=dt.UTC)
    return t


def _set_run_status(tracking_uri: str, run_id: str | None, status: str) -> None:
    """Set an MLflow run's status over REST (`runs/update`); an end time unless SCHEDULED."""
    if not run_id:
        return
    import httpx

    body: dict[str, Any] = {"run_id": run_id, "status": status}
    if status in ("FINISHED", "FAILED", "KILLED"):
        body["end_time"] = int(time.time() * 1000)
    try:
        httpx.post(f"{tracking_uri.rstrip('/')}/api/2.0/mlflow/runs/update", json=body,
                   timeout=5.0).raise_for_status()
    except httpx.HTTPError as exc:
        _log.warning("could not set MLflow run %s to %s: %s", run_id, status, exc)


class Dispatcher:
    """Queue → Ray actors → final states, with death detection, cancels and resumable stops."""

    def __init__(self, store: Store, actor_class: Any, actor_args: tuple[Any, ...] = (), *,
                 jobs_dir: Path | str, tracking_uri: str, max_running: int = 0,
                 cancel_grace_s: float = 5.0, poll_interval_s: float = 0.2,
                 ray_address: str | None = None, ray_num_cpus: int | None = None,
                 shutdown_grace_s: float = 30.0) -> None:
        self.store = store
        self.actor_class = actor_class
        self.actor_args = actor_args
        self.jobs_dir = Path(jobs_dir)
        self.tracking_uri = tracking_uri
        self.max_running = max_running
        self._cluster_cpus = float("inf")  # the Ray cluster's CPUs, known once started
        self.cancel_grace_s = cancel_grace_s
        self.poll_interval_s = poll_interval_s
        self.ray_address = ray_address
        self.ray_num_cpus = ray_num_cpus
        self.shutdown_grace_s = shutdown_grace_s
        self._tracked: dict[str, _Tracked] = {}
        self._deaths: dict[str, int] = {}  # job id -> worker deaths seen (a crash loop must end)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake = threading.Event()

    # ---- lifecycle --------------------------------------------------------------------
    def start(self) -> None:
        """Join (or start) Ray, reconcile, and start the dispatch thread."""
        import ray

        if not ray.is_initialized():
            ray.init(address=self.ray_address, num_cpus=None if self.ray_address else self.ray_num_cpus,
                     include_dashboard=False, namespace="cenav", log_to_driver=False)
        self._cluster_cpus = float(ray.cluster_resources().get("CPU", 1))
        if self.max_running <= 0:
            self.max_running = max(1, int(self._cluster_cpus))
        self.reconcile()
        self._thread = threading.Thread(target=self._loop, name="cenav-dispatcher", daemon=True)
        self._thread.start()

    def stop(self, kill_running: bool = False, suspend: bool = True) -> None:
        """Stop the thread; with `suspend` (default) running jobs checkpoint and go back to
        the queue (or fail when they cannot resume); `kill_running` kills what is left."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        if suspend and self._tracked:
            self._suspend_all()
        if kill_running:
            for job_id, t in list(self._tracked.items()):
                self._kill(t)
                job = self.store.get_job(job_id)
                if self.store.finish(job_id, "cancelled", message="service stopped") and job is not None:
                    _set_run_status(self.tracking_uri, job.mlflow_run_id, "KILLED")
            self._tracked.clear()

    def _suspend_all(self) -> None:
        """Ask every tracked worker to checkpoint and stop; wait; treat stragglers as lost."""
        import ray

        for job_id, t in self._tracked.items():
            try:
                t.actor.suspend.remote()
            except Exception as exc:  # actor already gone: collected below
                _log.info("job %s: suspend not delivered: %s", job_id, exc)
        refs = [t.ref for t in self._tracked.values()]
        _log.info("service stopping: waiting up to %.0f s for %d job(s) to checkpoint",
                  self.shutdown_grace_s, len(refs))
        ray.wait(refs, num_returns=len(refs), timeout=self.shutdown_grace_s)
        self._collect()
        for job_id in list(self._tracked):
            self._kill(self._tracked.pop(job_id))
            self._lost(job_id, f"the service stopped and the worker did not stop within "
                               f"{self.shutdown_grace_s:.0f} s")

    def wake(self) -> None:
        """Run a tick soon (after a submission or cancel)."""
        self._wake.set()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception:
                _log.exception("dispatcher tick failed")
            self._wake.wait(self.poll_interval_s)
            self._stop.wait(_MIN_TICK_GAP_S)  # a burst of wake()s (submissions) coalesces into one tick
            self._wake.clear()

    # ---- lost workers -----------------------------------------------------------------
    def _lost(self, job_id: str, reason: str, died: bool = False) -> str | None:
        """A job's worker is gone: requeue it to resume from its checkpoint, or end it.

        `died`: the worker process died (counted: after `MAX_WORKER_DEATHS` the job fails).
        Returns the job's new state (None when it was already final)."""
        job = self.store.get_job(job_id)
        if job is None or job.state in FINAL_STATES:
            return None
        if job.cancel_requested_at is not None:
            # the log line first: whoever sees the new state finds the line (MLflow is slow)
            note_in_job_log(self.jobs_dir, job_id, f"cancelled: {reason}")
            _set_run_status(self.tracking_uri, job.mlflow_run_id, "KILLED")
            self.store.finish(job_id, "cancelled", message=f"cancelled ({reason})")
            return "cancelled"
        deaths = self._deaths[job_id] = self._deaths.get(job_id, 0) + int(died)
        if deaths >= MAX_WORKER_DEATHS:
            error = f"worker lost: {reason}; its worker died {deaths} times, so it is not resumed again; retry it"
            note_in_job_log(self.jobs_dir, job_id, f"failed: {error}")
            self.store.finish(job_id, "failed", error=error)
            _set_run_status(self.tracking_uri, job.mlflow_run_id, "FAILED")
            return "failed"
        if job.kind in RESUMABLE_KINDS and checkpoint_path(self.jobs_dir, job_id).is_file():
            self.store.requeue(job_id, f"{reason}; it resumes from its checkpoint")
            _set_run_status(self.tracking_uri, job.mlflow_run_id, "SCHEDULED")
            _log.warning("job %s: %s; requeued to resume from its checkpoint", job_id, reason)
            note_in_job_log(self.jobs_dir, job_id, f"{reason}; queued again to resume from its checkpoint")
            return "queued"
        why = ("an evaluation cannot resume" if job.kind not in RESUMABLE_KINDS
               else "it had written no checkpoint to resume from")
        note_in_job_log(self.jobs_dir, job_id, f"failed: worker lost: {reason}; {why}; retry it")
        self.store.finish(job_id, "failed", error=f"worker lost: {reason}; {why}; retry it")
        _set_run_status(self.tracking_uri, job.mlflow_run_id, "FAILED")
        _log.warning("job %s: %s; failed (%s)", job_id, reason, why)
        return "failed"

    # ---- one pass ---------------------------------------------------------------------
    def reconcile(self) -> list[str]:
        """Re-attach to jobs Ray still runs; requeue (resumable) or fail the running ones it
        lost. Returns the ids of the lost jobs."""
        import ray

        lost = []
        for job in self.store.jobs_in_states(["queued", "running"]):
            if job.kind == "experiment":
                if job.state == "running" or job.dispatched_at is not None:  # ran on a worker before
                    self.store.requeue(job.id, "queued: the server fills experiment tables")
                continue
            if job.id in self._tracked or (job.state == "queued" and job.dispatched_at is None):
                continue
            try:
                actor = ray.get_actor(actor_name(job.id), namespace=NAMESPACE)
            except ValueError:
                actor = None
            if actor is not None:
                self._tracked[job.id] = _Tracked(actor, actor.join.remote(), job.kind)
                _log.info("reattached to job %s", job.id)
            elif job.state == "running":
                self._lost(job.id, "the job was running but Ray no longer runs it (API or cluster restarted)")
                lost.append(job.id)
            else:
                self.store.clear_dispatched(job.id)
        return lost

    def tick(self) -> None:
        """One pass: collect finished actors, enforce cancels, dispatch ready jobs."""
        self._collect()
        active = self.store.jobs_in_states(["queued", "running"])
        self._enforce_cancels(active)
        self._dispatch(active)

    def _collect(self) -> None:
        import ray

        if not self._tracked:
            return
        refs = {t.ref: job_id for job_id, t in self._tracked.items()}
        ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=0)
        for ref in ready:
            job_id = refs[ref]
            tracked = self._tracked.pop(job_id)
            try:
                ray.get(ref)
            except ray.exceptions.RayActorError as exc:
                reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                self._lost(job_id, f"the worker died ({type(exc).__name__}: {reason})", died=True)
            except Exception as exc:
                job = self.store.get_job(job_id)
                error = f"worker error: {type(exc).__name__}: {exc}"
                if self.store.finish(job_id, "failed", error=error) and job is not None:
                    _set_run_status(self.tracking_uri, job.mlflow_run_id, "FAILED")
                    note_in_job_log(self.jobs_dir, job_id, f"failed: {error}")
            job = self.store.get_job(job_id)
            if job is not None and job.state == "running":
                self.store.finish(job_id, "failed", error="worker returned without a final state")
                _set_run_status(self.tracking_uri, job.mlflow_run_id, "FAILED")
                note_in_job_log(self.jobs_dir, job_id, "failed: the worker returned without a final state")
            self._kill(tracked)

    def _kill(self, tracked: _Tracked) -> None:
        import ray

        try:
            ray.kill(tracked.actor, no_restart=True)
        except Exception:  # already gone
            pass

    def _enforce_cancels(self, active: list[Job]) -> None:
        now = utcnow()
        for job in active:
            asked = _aware(job.cancel_requested_at)
            if asked is None or job.id not in self._tracked:
                continue
            started = job.state == "running"
            grace = cancel_grace(job, self.cancel_grace_s)
            if not started or (now - asked).total_seconds() >= grace:
                self._kill(self._tracked.pop(job.id))
                if started:
                    kept = (" its last checkpoint is kept" if checkpoint_path(self.jobs_dir, job.id).is_file()
                            else " it had written no checkpoint")
                    msg = (f"cancelled: the worker did not stop within {grace:.0f} s of the cancel, so it "
                           f"was killed;{kept}")
                else:
                    msg = "cancelled before start"
                # the run is ended before the job turns final: "cancelled" implies a closed run
                _set_run_status(self.tracking_uri, job.mlflow_run_id, "KILLED")
                if self.store.finish(job.id, "cancelled", message=msg):
                    note_in_job_log(self.jobs_dir, job.id, msg)

    def _follow_retries(self, job: Job, deps: dict[str, Job]) -> Job:
        """Experiment `job`, waiting on the retry of each child that failed or was cancelled
        and has a retry that did not (queued, running or succeeded: `Store.replacements`):
        its table then reads the retry, not the child it replaces. An evaluation whose
        training has such a retry is retried too, waiting on it (`_retry_evaluations`).
        `deps` gains the retries."""
        from server.experiments import relink_layout

        ended = [d for d in job.depends_on if d in deps and deps[d].state in ("failed", "cancelled")]
        swap = self.store.replacements(ended) if ended else {}
        made, theirs = self._retry_evaluations(job, deps, swap)
        swap.update({**theirs, **made})
        if not swap:
            return job
        ids = {d: n.id for d, n in swap.items()}
        layout = relink_layout((job.inputs or {}).get("layout", []), ids)
        updated = self.store.set_dependencies(job.id, [ids.get(d, d) for d in job.depends_on],
                                              {**(job.inputs or {}), "layout": layout})
        if updated is None:  # it ended meanwhile (a cancel): the evaluations made here are not wanted
            for n in made.values():
                self.store.request_cancel(n.id)
            return job
        deps.update({n.id: n for n in swap.values()})
        for d, n in swap.items():
            why = f"its training is retried as {n.depends_on[0]}" if d in made else f"{deps[d].state}"
            note_in_job_log(self.jobs_dir, job.id, f"child {d} ({why}) is replaced by its retry {n.id} "
                            f"({n.state}): the table reads the retry", "INFO")
        return updated

    def _retry_evaluations(self, job: Job, deps: dict[str, Job],
                           swap: dict[str, Job]) -> tuple[dict[str, Job], dict[str, Job]]:
        """Of experiment `job`'s cells, those whose evaluation failed (it could not start:
        its training failed or was cancelled) and has no retry, while the training has one
        that did not fail (in `swap`, or already in the layout since an earlier tick): each
        such evaluation is retried now, waiting on that training (a user who retries a
        training means the cell to be measured). An evaluation a user cancelled stays so.
        Returns ({evaluation id: the retry made here}, {evaluation id: a user's retry of it
        found meanwhile})."""
        from server.experiments import takeable

        todo: list[tuple[Job, str, str]] = []  # (evaluation, the training it waited on, the one to wait on)
        for e in (job.inputs or {}).get("layout", []):
            ev = deps.get(e.get("eval_job") or "")
            if ev is None or ev.state != "failed" or ev.id in swap or not e.get("adapt_job"):
                continue
            src = (ev.inputs or {}).get("policy_from_job")
            if src not in (ev.depends_on or []):
                continue
            now = swap.get(src) or swap.get(e["adapt_job"]) or deps.get(e["adapt_job"])
            if takeable(now) and now.id != src:
                todo.append((ev, src, now.id))
        if not todo:
            return {}, {}
        with RETRY_LOCK:  # against a user's retry of the same evaluation meanwhile
            theirs = self.store.replacements([ev.id for ev, _, _ in todo])
            drafts = [retry_draft(ev, {src: now}) for ev, src, now in todo if ev.id not in theirs]
            rows = self.store.create_jobs(drafts) if drafts else []
        for row in rows:
            note_in_job_log(self.jobs_dir, row.id, f"retry of {row.retry_of} for experiment {job.id}, whose "
                            f"training is retried as {row.depends_on[0]}", "INFO")
        return {row.retry_of: row for row in rows if row.retry_of is not None}, theirs

    def _fill_experiment(self, job: Job) -> None:
        """All children of experiment `job` are final: write its table and finish it."""
        from server.experiments import export_results, fill_table

        layout = (job.inputs or {}).get("layout", [])
        children = {j.id: j for j in self.store.get_jobs(job.depends_on)}
        table = fill_table(job.spec["table"], layout, children)
        out_dir = self.jobs_dir / job.id / "out"
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "table.json").write_text(json.dumps(table, indent=2))
        self.store.add_artifact(job.id, "table.json", "file")
        failed = sorted(d for d in job.depends_on if d not in children or children[d].state != "succeeded")
        error = f"child jobs did not succeed: {', '.join(failed)}" if failed else None
        state = "failed" if failed else "succeeded"
        result: dict[str, Any] = {"table": table}
        exported = export_results(self.store, self.jobs_dir, job, self.tracking_uri)  # spec.results_dir
        if exported is not None:
            result["results"] = exported
        message = "table partly filled" if failed else "table filled"
        self.store.set_progress(job.id, 1.0, message, states=("queued",))  # every run ended, failed or not
        if not self.store.finish(job.id, state, error=error, result=result, message=message):
            # a cancel ended it first (the store lets one of the two through, not both)
            note_in_job_log(self.jobs_dir, job.id, f"{message} after the experiment ended: it stays "
                            f"{getattr(self.store.get_job(job.id), 'state', 'gone')}", "WARNING")
            return
        written = f"; results files: {', '.join(exported['files'])}" if exported and exported.get("files") else ""
        note_in_job_log(self.jobs_dir, job.id, f"{message} ({state}){f': {error}' if error else ''}{written}",
                        "WARNING" if failed else "INFO")
        _log.info("experiment %s %s (%s)", job.id, state, message)

    def _dispatch(self, active: list[Job]) -> None:
        busy = len(self._tracked)
        waiting = [j for j in active if j.state == "queued" and j.dispatched_at is None
                   and j.id not in self._tracked]
        dep_ids = {d for j in waiting for d in j.depends_on}
        deps = {j.id: j for j in self.store.get_jobs(sorted(dep_ids))}
        for job in waiting:
            if job.kind == "experiment":
                try:
                    job = self._follow_retries(job, deps)
                except Exception:  # one experiment must not stall the queue; it is tried again next tick
                    _log.exception("experiment %s: following its children's retries failed", job.id)
                    continue
            states = [deps[d].state if d in deps else "missing" for d in job.depends_on]
            if job.kind == "experiment":
                if all(s in FINAL_STATES or s == "missing" for s in states):
                    try:
                        self._fill_experiment(job)
                    except Exception as exc:  # one bad table must not stall the queue
                        _log.exception("experiment %s: filling its table failed", job.id)
                        self.store.finish(job.id, "failed", error=f"table not filled: {type(exc).__name__}: {exc}")
                    continue
                ended, running = sum(s in FINAL_STATES for s in states), states.count("running")
                message = f"{ended} of {len(states)} runs ended, {running} running"
                # progress: the mean of its runs' (an ended run counts 1)
                fraction = sum(1.0 if s in FINAL_STATES else float(deps[d].progress or 0.0) if d in deps else 0.0
                               for d, s in zip(job.depends_on, states, strict=True)) / len(states)
                if message != job.message or abs(fraction - float(job.progress or 0.0)) >= 0.01:
                    # once per change of a percent or of the message: each write is an event
                    self.store.set_progress(job.id, fraction, message, states=("queued",))
                if message != job.message:
                    note_in_job_log(self.jobs_dir, job.id, message, "INFO")
                continue
            bad = [(d, s) for d, s in zip(job.depends_on, states, strict=True)
                   if s in ("failed", "cancelled", "missing")]
            if bad:
                d, s = bad[0]
                why = deps[d].error if d in deps and deps[d].error else s
                if self.store.finish(job.id, "failed", error=f"dependency {d} {s}: {why}"):
                    note_in_job_log(self.jobs_dir, job.id, f"failed before it started: dependency {d} {s}: {why}")
                continue
            if any(s != "succeeded" for s in states) or busy >= self.max_running:
                continue
            resources = job_resources(job)
            if resources["num_cpus"] > self._cluster_cpus:  # Ray would keep it pending forever
                self.store.finish(job.id, "failed", error=(
                    f"the job asks for {resources['num_cpus']:g} CPUs (spec.threads); the Ray cluster has "
                    f"{self._cluster_cpus:g}"))
                continue
            busy += 1
            name = actor_name(job.id)
            actor = self.actor_class.options(name=name, namespace=NAMESPACE, lifetime="detached",
                                             **resources).remote(*self.actor_args)
            self.store.mark_dispatched(job.id, name)
            self._tracked[job.id] = _Tracked(actor, actor.run.remote(job.id), job.kind)
            _log.info("dispatched job %s (%s)", job.id, job.kind)

    def running_count(self) -> int:
        """Jobs currently handed to Ray."""
        return len(self._tracked)
