"""`JobActor`: one Ray actor per job; it runs the job's entry point and records the outcome.

The actor marks the job running, opens its MLflow run (or re-opens it when the job resumes
from a checkpoint), captures the job's logs to `<jobs_dir>/<id>/job.log`, calls the kind's
adapter and writes the final state. `suspend()` (the service is stopping) makes the entry
point stop at its next safe point: a resumable job keeps its checkpoint and goes back to
`queued` (its MLflow run SCHEDULED), any other job fails with the reason. The dispatcher
(server side, which receives this class by injection) notices when the actor dies instead
(killed process, lost node) and applies the same rule.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import ray

from workers.context import WorkerContext
from workers.reporter import ServiceReporter

__all__ = ["JobActor", "JobActorImpl"]



def _spent(t0: float, reopen: str | None) -> str:
    """Seconds since `t0` (this attempt's start), said as this attempt's when the job resumed
    an earlier one (`reopen`: the MLflow run it continues)."""
    return f"{time.monotonic() - t0:.1f} s" + (" of this attempt, which resumed an earlier one" if reopen else "")

class _SuspendableReporter(ServiceReporter):
    """A job's reporter whose `should_stop()` also turns true once the actor is suspended."""

    def __init__(self, suspended: threading.Event, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._suspended = suspended

    def should_stop(self) -> bool:
        return self._suspended.is_set() or super().should_stop()


class _Tee:
    """File-like that writes to the job log (line-buffered)."""

    def __init__(self, fh: Any) -> None:
        self.fh = fh

    def write(self, text: str) -> int:
        self.fh.write(text)
        self.fh.flush()
        return len(text)

    def flush(self) -> None:
        self.fh.flush()

    def isatty(self) -> bool:
        return False


@contextlib.contextmanager
def _captured_logs(path: Path):  # type: ignore[no-untyped-def]
    """Send the root logger, stdout and stderr of this worker process to `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fh = path.open("a", buffering=1, encoding="utf-8")
    handler = logging.StreamHandler(fh)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    old_out, old_err = sys.stdout, sys.stderr
    sys.stdout = sys.stderr = _Tee(fh)  # type: ignore[assignment]
    try:
        yield
    finally:
        sys.stdout, sys.stderr = old_out, old_err
        root.removeHandler(handler)
        root.setLevel(old_level)
        fh.close()


class JobActorImpl:
    """Runs one job (`run`), lets a restarted API wait for it again (`join`), and stops it
    at a checkpoint when the service stops (`suspend`)."""

    def __init__(self, ctx: WorkerContext) -> None:
        self.ctx = ctx
        self._done = threading.Event()
        self._suspended = threading.Event()
        self._state: str | None = None

    def pid(self) -> int:
        """Process id of this worker (tests kill it to simulate a crash)."""
        import os

        return os.getpid()

    def node_id(self) -> str:
        """Id of the Ray node this worker runs on."""
        return ray.get_runtime_context().get_node_id()

    def suspend(self) -> None:
        """Stop the job at its next safe point, keeping its checkpoint (the service stops)."""
        self._suspended.set()

    def join(self) -> str | None:
        """Block until `run` returned; its final state ("queued": suspended to resume)."""
        self._done.wait()
        return self._state

    def run(self, job_id: str) -> str:
        """Run job `job_id` to a final state (or back to "queued") and return that state."""
        try:
            self._state = self._run(job_id)
        finally:
            self._done.set()
        return self._state

    def _run(self, job_id: str) -> str:
        from cenav.reporting import Cancelled
        from server.db.store import Store
        from server.dispatcher import RESUMABLE_KINDS, checkpoint_path
        from workers.kinds import run_kind
        from workers.tracking import RunLogger, config_hash, git_commit

        store = Store(self.ctx.database_url)
        job = store.get_job(job_id)
        if job is None:
            return "failed"
        job_dir = self.ctx.job_dir(job_id)
        out_dir = job_dir / "out"
        out_dir.mkdir(parents=True, exist_ok=True)
        ckpt = checkpoint_path(Path(self.ctx.jobs_dir), job_id)
        log = logging.getLogger("workers.job")
        with _captured_logs(job_dir / "job.log"):
            node = self.node_id()
            log.info("job %s (%s) starting on pid %s, Ray node %s: %s", job_id, job.kind, _pid(), node, job.spec)
            reopen = job.mlflow_run_id  # set: an earlier attempt stopped; continue its run
            run = None
            try:
                tags = {"cenav.job_id": job_id, "cenav.kind": job.kind, "cenav.ray_node_id": node}
                run = _open_run(RunLogger, self.ctx, job_id, tags, reopen, log)
                store.set_run_id(job_id, run.run_id, run.experiment_id)
                if run.run_id != reopen:
                    run.params({
                        "kind": job.kind, "robot": job.spec.get("robot", ""),
                        "variant": job.spec.get("variant", ""), "seed": job.spec.get("seed", ""),
                        "config_hash": config_hash(job.spec), "git_commit": git_commit(),
                        **{f"spec.{k}": v for k, v in job.spec.items()},
                    })
            except Exception as exc:  # MLflow down: the job cannot keep its promise of a run
                log.error("MLflow unavailable at %s: %s", self.ctx.tracking_uri, exc)
                store.finish(job_id, "failed", error=f"MLflow unavailable: {exc}")
                return "failed"
            if not store.mark_running(job_id, run.run_id):
                log.info("job %s is no longer queued (cancelled?); not starting", job_id)
                run.end("KILLED")
                current = store.get_job(job_id)
                return current.state if current else "failed"
            if run.run_id == reopen and job.kind in RESUMABLE_KINDS and ckpt.is_file():
                where = _resume_where(job.kind, ckpt)
                store.add_event(job_id, "resumed", {"mlflow_run_id": run.run_id, **where})
                log.info("job %s resumes from %s in MLflow run %s (%s)", job_id, ckpt, run.run_id, where)
            reporter = _SuspendableReporter(self._suspended, job_id, store, run, out_dir)
            t0 = time.monotonic()
            entered = False
            try:
                if reporter.should_stop():
                    raise Cancelled("stopped before start")
                entered = True
                outcome = run_kind(job, store, reporter, out_dir)
            except Cancelled as exc:
                reporter.close()
                if self._suspended.is_set() and not store.cancel_requested(job_id):
                    return self._suspend_job(job_id, job.kind, store, run, ckpt, entered, time.monotonic() - t0)
                log.info("job %s cancelled: %s", job_id, exc)
                run.end("KILLED")
                store.finish(job_id, "cancelled", message=f"cancelled after {_spent(t0, reopen)} ({exc})")
                return "cancelled"
            except Exception as exc:
                from cenav.errors import ConfigError

                if isinstance(exc, ConfigError):  # the user's input: the reason, not our stack
                    log.error("job %s failed: %s", job_id, exc)
                else:
                    log.error("job %s failed:\n%s", job_id, traceback.format_exc())
                reporter.close()
                run.end("FAILED")
                store.finish(job_id, "failed", error=f"{type(exc).__name__}: {exc}")
                return "failed"
            reporter.close()
            for path in outcome.files:
                if path.exists():
                    reporter.artifact(path, "checkpoint" if path.suffix in (".pt", ".ckpt") else "file")
            final = {**outcome.metrics}
            for name, value in final.items():
                if name not in reporter.reported:  # reported ones are in MLflow at their steps already
                    run.metric(name, value, None)
            run.end("FAILED" if outcome.error else "FINISHED")
            state = "failed" if outcome.error else "succeeded"
            store.finish(job_id, state, error=outcome.error, result=outcome.result, metrics=final,
                         ett_s=outcome.ett_s, message=f"{state} in {_spent(t0, reopen)}")
            log.info("job %s %s", job_id, state)
            return state

    def _suspend_job(self, job_id: str, kind: str, store: Any, run: Any, ckpt: Path, entered: bool,
                     ran_s: float) -> str:
        """The service stopped the job: back to the queue if it can resume, else failed."""
        from server.dispatcher import RESUMABLE_KINDS

        log = logging.getLogger("workers.job")
        if not entered or (kind in RESUMABLE_KINDS and ckpt.is_file()):
            where = _resume_where(kind, ckpt) if entered else {}
            at = f" at iteration {where['iteration']}" if "iteration" in where else ""
            reason = (f"service stopped after {ran_s:.1f} s; it resumes from its checkpoint{at} on the next start"
                      if entered else "service stopped before the job started; it starts on the next start")
            run.suspend()
            store.requeue(job_id, reason)
            log.info("job %s suspended%s; back in the queue", job_id, at)
            return "queued"
        why = "an evaluation cannot resume" if kind not in RESUMABLE_KINDS else "it had written no checkpoint yet"
        run.end("KILLED")
        store.finish(job_id, "failed", error=f"the service stopped during the job after {ran_s:.1f} s; {why}; "
                                             "retry it")
        log.info("job %s stopped by the service; failed (%s)", job_id, why)
        return "failed"


def _open_run(run_logger: Any, ctx: WorkerContext, job_id: str, tags: dict[str, str], reopen: str | None,
              log: logging.Logger) -> Any:
    """Re-open the job's MLflow run `reopen` when set (falls back to a new run), else a new one."""
    if reopen:
        try:
            return run_logger(ctx.tracking_uri, ctx.experiment, job_id, tags=tags, run_id=reopen)
        except Exception as exc:
            if "RESOURCE_DOES_NOT_EXIST" not in str(exc) and "not found" not in str(exc).lower():
                raise
            log.warning("MLflow run %s of job %s is gone (%s); opening a new run", reopen, job_id, exc)
    return run_logger(ctx.tracking_uri, ctx.experiment, job_id, tags=tags)


def _resume_where(kind: str, ckpt: Path) -> dict[str, Any]:
    """Where a resumed job continues, read from its checkpoint (adapt: iteration, elapsed)."""
    if kind != "adapt":
        return {"checkpoint": str(ckpt)}
    from cenav.errors import ConfigError
    from cenav.rl.checkpoint import resume_point

    try:
        point = resume_point(ckpt)
    except ConfigError as exc:
        return {"checkpoint": str(ckpt), "unreadable": str(exc)}
    return {"checkpoint": str(ckpt), "iteration": point.iteration, "elapsed_s": round(point.elapsed_s, 3),
            "validation_points": point.validation_points}


def _pid() -> int:
    import os

    return os.getpid()


# max_concurrency > 1: `join`, `pid` and `suspend` answer while `run` works (threaded actor)
JobActor = ray.remote(max_restarts=0, max_task_retries=0, max_concurrency=4)(JobActorImpl)
