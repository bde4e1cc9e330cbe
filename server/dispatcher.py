"""The dispatcher: hands queued jobs whose dependencies are met to Ray, and watches them.

One background thread in the API process. It dispatches at most `max_running_jobs` jobs
(default: the cluster's CPUs), fails a job whose dependency failed, kills a worker that does
not honour a cancel within `cancel_grace_s`, and fails a job whose actor died (killed process,
lost node) with the reason. `reconcile()` runs at start: a job the database says is running
that Ray no longer runs is marked failed ("worker lost"), never left running.
"""

from __future__ import annotations

import datetime as dt
import logging
import threading
from dataclasses import dataclass
from typing import Any

from server.db.models import FINAL_STATES, Job, utcnow
from server.db.store import Store
from workers.context import WorkerContext

__all__ = ["Dispatcher"]

_log = logging.getLogger("server.dispatcher")

_MIN_TICK_GAP_S = 0.2  # [s] shortest time between two ticks (a tick reads every active job)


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


class Dispatcher:
    """Queue → Ray actors → final states, with death detection and cancel enforcement."""

    def __init__(self, store: Store, ctx: WorkerContext, max_running: int = 0,
                 cancel_grace_s: float = 5.0, poll_interval_s: float = 0.2,
                 ray_address: str | None = None, ray_num_cpus: int | None = None) -> None:
        self.store = store
        self.ctx = ctx
        self.max_running = max_running
        self.cancel_grace_s = cancel_grace_s
        self.poll_interval_s = poll_interval_s
        self.ray_address = ray_address
        self.ray_num_cpus = ray_num_cpus
        self._tracked: dict[str, _Tracked] = {}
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
        if self.max_running <= 0:
            self.max_running = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.reconcile()
        self._thread = threading.Thread(target=self._loop, name="cenav-dispatcher", daemon=True)
        self._thread.start()

    def stop(self, kill_running: bool = False) -> None:
        """Stop the thread; with `kill_running`, kill the actors it still watches."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        if kill_running:

            for job_id, t in list(self._tracked.items()):
                self._kill(t)
                self.store.finish(job_id, "cancelled", message="service stopped")
            self._tracked.clear()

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

    # ---- one pass ---------------------------------------------------------------------
    def reconcile(self) -> list[str]:
        """Re-attach to jobs Ray still runs; fail the running ones it lost. Returns failed ids."""
        import ray

        from workers.actor import NAMESPACE, actor_name

        lost = []
        for job in self.store.jobs_in_states(["queued", "running"]):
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
                self.store.finish(job.id, "failed", error="worker lost: the job was running but Ray "
                                  "no longer runs it (API or cluster restarted); retry it")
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
                job = self.store.get_job(job_id)
                if job is not None and job.cancel_requested_at is not None:
                    self.store.finish(job_id, "cancelled", message="cancelled (worker stopped)")
                else:
                    reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                    self.store.finish(job_id, "failed", error=f"worker lost: {type(exc).__name__}: {reason}")
                    _log.warning("job %s: worker died: %s", job_id, reason)
            except Exception as exc:
                self.store.finish(job_id, "failed", error=f"worker error: {type(exc).__name__}: {exc}")
            job = self.store.get_job(job_id)
            if job is not None and job.state not in FINAL_STATES:
                self.store.finish(job_id, "failed", error="worker returned without a final state")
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
            if not started or (now - asked).total_seconds() >= self.cancel_grace_s:
                self._kill(self._tracked.pop(job.id))
                msg = "cancelled (worker stopped after the grace period)" if started else "cancelled before start"
                self.store.finish(job.id, "cancelled", message=msg)

    def _dispatch(self, active: list[Job]) -> None:
        from workers.actor import NAMESPACE, RESOURCES, JobActor, actor_name

        busy = sum(1 for t in self._tracked.values() if t.kind != "experiment")
        waiting = [j for j in active if j.state == "queued" and j.dispatched_at is None
                   and j.id not in self._tracked]
        dep_ids = {d for j in waiting for d in j.depends_on}
        deps = {j.id: j for j in self.store.get_jobs(sorted(dep_ids))}
        for job in waiting:
            states = [deps[d].state if d in deps else "missing" for d in job.depends_on]
            if job.kind == "experiment":
                if not all(s in FINAL_STATES or s == "missing" for s in states):
                    continue
            else:
                bad = [(d, s) for d, s in zip(job.depends_on, states, strict=True)
                       if s in ("failed", "cancelled", "missing")]
                if bad:
                    d, s = bad[0]
                    why = deps[d].error if d in deps and deps[d].error else s
                    self.store.finish(job.id, "failed", error=f"dependency {d} {s}: {why}")
                    continue
                if any(s != "succeeded" for s in states):
                    continue
                if busy >= self.max_running:
                    continue
                busy += 1
            name = actor_name(job.id)
            actor = JobActor.options(name=name, namespace=NAMESPACE, lifetime="detached",
                                     **RESOURCES[job.kind]).remote(self.ctx)
            self.store.mark_dispatched(job.id, name)
            self._tracked[job.id] = _Tracked(actor, actor.run.remote(job.id), job.kind)
            _log.info("dispatched job %s (%s)", job.id, job.kind)

    def running_count(self) -> int:
        """Jobs currently handed to Ray."""
        return len(self._tracked)


