"""`JobActor`: one Ray actor per job; it runs the job's entry point and records the outcome.

The actor marks the job running, opens its MLflow run, captures the job's logs to
`<jobs_dir>/<id>/job.log`, calls the kind's adapter and writes the final state. The
dispatcher (server side) notices when the actor dies instead (killed process, lost node)
and fails the job with the reason.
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

__all__ = ["RESOURCES", "JobActor", "actor_name"]

# Ray resource requests per job kind (an experiment only waits on its children)
RESOURCES: dict[str, dict[str, float]] = {
    "pretrain": {"num_cpus": 1},
    "adapt": {"num_cpus": 1},
    "evaluate": {"num_cpus": 1},
    "experiment": {"num_cpus": 0},
}
NAMESPACE = "cenav"


def actor_name(job_id: str) -> str:
    """Ray actor name of a job (namespace `cenav`), used to find it again after a restart."""
    return f"cenav-job-{job_id}"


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
    """Runs one job (`run`), and lets a restarted API wait for it again (`join`)."""

    def __init__(self, ctx: WorkerContext) -> None:
        self.ctx = ctx
        self._done = threading.Event()
        self._state: str | None = None

    def pid(self) -> int:
        """Process id of this worker (tests kill it to simulate a crash)."""
        import os

        return os.getpid()

    def join(self) -> str | None:
        """Block until `run` returned; its final state."""
        self._done.wait()
        return self._state

    def run(self, job_id: str) -> str:
        """Run job `job_id` to a final state and return that state."""
        try:
            self._state = self._run(job_id)
        finally:
            self._done.set()
        return self._state

    def _run(self, job_id: str) -> str:
        from cenav.reporting import Cancelled
        from server.db.store import Store
        from workers.kinds import run_kind
        from workers.reporter import ServiceReporter
        from workers.tracking import RunLogger, config_hash, git_commit

        store = Store(self.ctx.database_url)
        job = store.get_job(job_id)
        if job is None:
            return "failed"
        job_dir = self.ctx.job_dir(job_id)
        out_dir = job_dir / "out"
        out_dir.mkdir(parents=True, exist_ok=True)
        log = logging.getLogger("workers.job")
        with _captured_logs(job_dir / "job.log"):
            log.info("job %s (%s) starting on pid %s: %s", job_id, job.kind, _pid(), job.spec)
            run = None
            try:
                run = RunLogger(self.ctx.tracking_uri, self.ctx.experiment, job_id,
                                tags={"cenav.job_id": job_id, "cenav.kind": job.kind})
                store.set_run_id(job_id, run.run_id, run.experiment_id)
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
            reporter = ServiceReporter(job_id, store, run, out_dir)
            t0 = time.monotonic()
            try:
                if reporter.should_stop():
                    raise Cancelled("cancelled before start")
                outcome = run_kind(job, store, reporter, out_dir)
            except Cancelled as exc:
                log.info("job %s cancelled: %s", job_id, exc)
                reporter.close()
                run.end("KILLED")
                store.finish(job_id, "cancelled", message=f"cancelled after {time.monotonic() - t0:.1f} s")
                return "cancelled"
            except Exception as exc:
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
                run.metric(name, value, None)
            run.end("FAILED" if outcome.error else "FINISHED")
            state = "failed" if outcome.error else "succeeded"
            store.finish(job_id, state, error=outcome.error, result=outcome.result, metrics=final,
                         ett_s=outcome.ett_s, message=f"{state} in {time.monotonic() - t0:.1f} s")
            log.info("job %s %s", job_id, state)
            return state


def _pid() -> int:
    import os

    return os.getpid()


# max_concurrency > 1: `join` and `pid` answer while `run` works (threaded actor)
JobActor = ray.remote(max_restarts=0, max_task_retries=0, max_concurrency=4)(JobActorImpl)
