"""The store: every read and write of job state goes through here (API, dispatcher, workers).

Each method is one short transaction, so the API process and the Ray worker processes can
share one SQLite file (WAL) or one PostgreSQL database.
"""

from __future__ import annotations

import threading
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Engine, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.db.models import FINAL_STATES, Expert, Job, JobEvent, RobotProfileRow, utcnow
from server.db.session import make_engine, make_session_factory, make_write_session_factory

__all__ = ["CHAINED", "RETRY_LOCK", "ROBOT_PROFILES", "JobDraft", "Store", "new_id", "retry_draft"]

# The inputs of a pretrain that the planner chained for a submission, as opposed to one a user
# submitted: when the last unfinished job that waits on it is cancelled, it is cancelled too
# (`Store.request_cancel`).
CHAINED: dict[str, Any] = {"chained": True}

# The inputs key of the user robot profiles a job runs, {name: document}, copied at submission:
# the worker builds the plant from the copy, so replacing the robot changes no job queued on it.
ROBOT_PROFILES = "robot_profiles"


def new_id(prefix: str = "j") -> str:
    """A short unique id, e.g. `j-3f9a0c1b2d4e`."""
    return f"{prefix}-{uuid.uuid4().hex[:12]}"


@dataclass(frozen=True)
class JobDraft:
    """A job to insert; `depends_on` may name ids of drafts inserted in the same call."""

    kind: str
    spec: dict[str, Any]
    id: str = ""
    robot: str | None = None
    submitted_by: str | None = None
    depends_on: tuple[str, ...] = ()
    parent_id: str | None = None
    idempotency_key: str | None = None
    retry_of: str | None = None
    inputs: dict[str, Any] | None = None


# One retry at a time: the check for a live retry and the insert of a new one run under this
# lock, whether a user asked for the retry (POST /api/jobs/{id}/retry) or the dispatcher made
# it (an experiment's evaluation after its training's retry). Both live in the API process.
RETRY_LOCK = threading.Lock()


def retry_draft(job: Job, swap: Mapping[str, str], inputs: dict[str, Any] | None = None) -> JobDraft:
    """The draft of a retry of `job`: its kind, spec, robot, submitter and parent, a new id,
    `retry_of` = `job.id`, and each dependency, each input that names one and the spec's
    `policy` when it names one (an evaluation of a training), renamed by `swap` (old id: new
    id). `inputs` replaces the job's inputs before the renaming."""
    base = dict(job.inputs or {}) if inputs is None else inputs
    renamed = {k: swap[v] if isinstance(v, str) and v in swap else v for k, v in base.items()}
    policy = (job.spec or {}).get("policy")
    spec = {**job.spec, "policy": swap[policy]} if isinstance(policy, str) and policy in swap else job.spec
    return JobDraft(kind=job.kind, spec=spec, id=new_id(), robot=job.robot, submitted_by=job.submitted_by,
                    depends_on=tuple(swap.get(d, d) for d in job.depends_on or []), parent_id=job.parent_id,
                    retry_of=job.id, inputs=renamed)


class Store:
    """Job, event, robot-profile and expert persistence over one SQLAlchemy engine."""

    def __init__(self, url: str | None = None, engine: Engine | None = None) -> None:
        if engine is None:
            if url is None:
                raise ValueError("Store needs a url or an engine")
            engine = make_engine(url)
        self.engine = engine
        self.session = make_session_factory(engine)  # reads
        self.writing = make_write_session_factory(engine)  # read-check-writes: one at a time on SQLite

    def dispose(self) -> None:
        """Close the pooled connections."""
        self.engine.dispose()

    # ---- jobs -------------------------------------------------------------------------
    def create_jobs(self, drafts: Sequence[JobDraft]) -> list[Job]:
        """Insert `drafts` in one transaction (all or nothing); returns them in order.

        Raises `IntegrityError` when an idempotency key is already taken.
        """
        rows: dict[int, Job] = {}
        parents = {d.parent_id for d in drafts if d.parent_id}
        # a parent row goes in before the children that reference it (foreign key)
        order = sorted(range(len(drafts)), key=lambda i: drafts[i].id not in parents)
        with self.writing.begin() as s:
            for i in order:
                d = drafts[i]
                job = Job(
                    id=d.id or new_id(),
                    kind=d.kind,
                    state="queued",
                    spec=d.spec,
                    robot=d.robot,
                    progress=0.0,
                    message="queued",
                    submitted_by=d.submitted_by,
                    created_at=utcnow(),
                    depends_on=list(d.depends_on),
                    inputs=dict(d.inputs or {}),
                    parent_id=d.parent_id,
                    artifacts=[],
                    metrics={},
                    idempotency_key=d.idempotency_key,
                    retry_of=d.retry_of,
                )
                s.add(job)
                s.flush()
                s.add(JobEvent(job_id=job.id, type="state", data={"state": "queued"}, created_at=utcnow()))
                rows[i] = job
        return [rows[i] for i in range(len(drafts))]

    def get_job(self, job_id: str) -> Job | None:
        """The job with `job_id`, or None."""
        with self.session() as s:
            return s.get(Job, job_id)

    def get_jobs(self, ids: Sequence[str]) -> list[Job]:
        """Jobs with these ids (any order; missing ids are skipped)."""
        if not ids:
            return []
        with self.session() as s:
            return list(s.scalars(select(Job).where(Job.id.in_(list(ids)))))

    def find_idempotent(self, key: str) -> Job | None:
        """The job submitted earlier with Idempotency-Key `key`, or None."""
        with self.session() as s:
            return s.scalars(select(Job).where(Job.idempotency_key == key)).first()

    @staticmethod
    def _retry_chains(s: Session, ids: Sequence[str]) -> list[tuple[str, Job]]:
        """(id of `ids` it descends from, job) for every job of the retry chains of `ids`
        (their retries, theirs, ..., every branch): level by level, each level oldest first;
        one query per level, for all of `ids` at once."""
        members: list[tuple[str, Job]] = []
        root_of = {i: i for i in ids}  # chain member -> the id of `ids` it descends from
        while root_of:
            retries = list(s.scalars(select(Job).where(Job.retry_of.in_(list(root_of))).order_by(Job.created_at)))
            members += [(root_of[j.retry_of], j) for j in retries]  # type: ignore[index]
            root_of = {j.id: root_of[j.retry_of] for j in retries}  # type: ignore[index]
        return members

    def live_retry(self, job_id: str) -> Job | None:
        """The queued or running retry of `job_id`, or of a retry of it (and so on down the
        chain), if one is: at most one continuation of a job runs at a time, since two
        would train the same run twice, side by side."""
        with self.session() as s:
            live = [j for _, j in self._retry_chains(s, [job_id]) if j.state in ("queued", "running")]
        return live[-1] if live else None

    def newest_retry(self, job_id: str) -> Job | None:
        """The newest job of `job_id`'s retry chain (its retry, that one's retry, ...), in
        any state; None when it was never retried."""
        with self.session() as s:
            chain = self._retry_chains(s, [job_id])
        return chain[-1][1] if chain else None

    def replacements(self, ids: Sequence[str]) -> dict[str, Job]:
        """For each of `ids` whose retry chain (every branch of it) holds a queued or running
        job, the newest such job; else for one whose chain holds a succeeded job, the newest
        such job. Ids without either are left out."""
        live: dict[str, Job] = {}
        done: dict[str, Job] = {}
        with self.session() as s:
            for root, j in self._retry_chains(s, ids):  # oldest first: a later one of the same kind wins
                if j.state in ("queued", "running"):
                    live[root] = j
                elif j.state == "succeeded":
                    done[root] = j
        return {**done, **live}

    def list_jobs(
        self,
        kind: str | None = None,
        robot: str | None = None,
        state: str | None = None,
        limit: int = 50,
        offset: int = 0,
        parent_id: str | None = None,
    ) -> tuple[list[Job], int]:
        """Jobs matching the filters, newest first, and the total count that match."""
        conds = []
        if kind:
            conds.append(Job.kind == kind)
        if robot:
            conds.append(Job.robot == robot)
        if state:
            conds.append(Job.state == state)
        if parent_id:
            conds.append(Job.parent_id == parent_id)
        with self.session() as s:
            total = s.scalar(select(func.count()).select_from(Job).where(*conds)) or 0
            q = select(Job).where(*conds).order_by(Job.created_at.desc(), Job.id.desc())
            items = list(s.scalars(q.limit(limit).offset(offset)))
        return items, int(total)

    def jobs_in_states(self, states: Sequence[str]) -> list[Job]:
        """All jobs whose state is one of `states`, oldest first (dispatcher scan)."""
        with self.session() as s:
            q = select(Job).where(Job.state.in_(list(states))).order_by(Job.created_at, Job.id)
            return list(s.scalars(q))

    def _update(self, job_id: str, where_states: Sequence[str] | None, event: dict[str, Any] | None,
                **values: Any) -> bool:
        """UPDATE one job (only while its state is in `where_states`), plus an event row."""
        with self.writing.begin() as s:
            q = update(Job).where(Job.id == job_id)
            if where_states is not None:
                q = q.where(Job.state.in_(list(where_states)))
            n = s.execute(q.values(**values)).rowcount
            if n and event is not None:
                s.add(JobEvent(job_id=job_id, type=event.pop("type"), data=event, created_at=utcnow()))
        return bool(n)

    def mark_dispatched(self, job_id: str, worker: str) -> bool:
        """Record that the job was handed to Ray (it stays queued until the worker starts)."""
        return self._update(job_id, ["queued"], None, dispatched_at=utcnow(), worker=worker)

    def clear_dispatched(self, job_id: str) -> bool:
        """Forget a dispatch (the worker never started), so the job is dispatched again."""
        return self._update(job_id, ["queued"], None, dispatched_at=None, worker=None)

    def requeue(self, job_id: str, reason: str) -> bool:
        """running (or dispatched) → queued again, to resume from its checkpoint when dispatched."""
        return self._update(
            job_id, ["running", "queued"], {"type": "state", "state": "queued", "reason": reason},
            state="queued", dispatched_at=None, worker=None, message=reason[:500],
        )

    def mark_running(self, job_id: str, mlflow_run_id: str | None) -> bool:
        """queued → running (the worker started the entry point). `started_at` is the first
        start: a job resumed after a restart keeps it (it used to become the resume's time)."""
        return self._update(
            job_id, ["queued"], {"type": "state", "state": "running"},
            state="running", started_at=func.coalesce(Job.started_at, utcnow()), message="running",
            mlflow_run_id=mlflow_run_id,
        )

    def set_progress(self, job_id: str, fraction: float, message: str,
                     states: Sequence[str] = ("running",)) -> bool:
        """Progress in [0, 1] of a job in one of `states`: a running job's, or (states
        ("queued",)) a queued experiment's, which the server fills and no worker runs."""
        fraction = min(max(float(fraction), 0.0), 1.0)
        return self._update(
            job_id, list(states), {"type": "progress", "progress": fraction, "message": message},
            progress=fraction, message=message[:500],
        )

    def set_metrics(self, job_id: str, metrics: dict[str, float]) -> None:
        """Merge latest scalar metrics into the job row (no event: progress carries them)."""
        with self.writing.begin() as s:
            job = s.get(Job, job_id)
            if job is not None:
                job.metrics = {**(job.metrics or {}), **metrics}

    def add_artifact(self, job_id: str, path: str, kind: str) -> None:
        """Remember an artifact the worker kept (relative to the job's output folder); a path
        already listed is listed once, with the newest kind."""
        with self.writing.begin() as s:
            job = s.get(Job, job_id)
            if job is not None:
                others = [a for a in (job.artifacts or []) if a.get("path") != path]
                job.artifacts = [*others, {"path": path, "kind": kind}]

    def set_run_id(self, job_id: str, run_id: str, experiment_id: str) -> None:
        """Attach the MLflow run (and its experiment) to the job."""
        self._update(job_id, None, None, mlflow_run_id=run_id, mlflow_experiment_id=experiment_id)

    def set_dependencies(self, job_id: str, depends_on: Sequence[str], inputs: dict[str, Any]) -> Job | None:
        """Point a non-final job at other dependencies (an experiment at a child's retry);
        None when the job is final or gone."""
        with self.writing.begin() as s:
            job = s.get(Job, job_id, with_for_update=True)
            if job is None or job.state in FINAL_STATES:
                return None
            job.depends_on = list(depends_on)
            job.inputs = dict(inputs)
        return job

    def finish(
        self,
        job_id: str,
        state: str,
        error: str | None = None,
        message: str | None = None,
        result: dict[str, Any] | None = None,
        metrics: dict[str, float] | None = None,
        ett_s: float | None = None,
    ) -> bool:
        """Move a non-final job to a final `state`; False if it was already final."""
        if state not in FINAL_STATES:
            raise ValueError(f"not a final state: {state}")
        values: dict[str, Any] = {"state": state, "finished_at": utcnow(), "error": error,
                                  "message": message or state}
        if state == "succeeded":
            values["progress"] = 1.0
        if result is not None:
            values["result"] = result
        if ett_s is not None:
            values["ett_s"] = ett_s
        with self.writing.begin() as s:
            job = s.get(Job, job_id, with_for_update=True)
            if job is None or job.state in FINAL_STATES:
                return False
            for k, v in values.items():
                setattr(job, k, v)
            if metrics:
                job.metrics = {**(job.metrics or {}), **metrics}
            s.add(JobEvent(job_id=job_id, type="state", created_at=utcnow(),
                           data={"state": state, "error": error}))
        return True

    def request_cancel(self, job_id: str, flagged: dict[str, str] | None = None) -> Job | None:
        """Flag a cancel; a queued job that no worker has started is cancelled at once.
        `flagged`, when given, receives each job whose cancel flag this call set, with its
        state afterwards ("cancelled" for one cancelled at once).

        The cancel reaches the job's unfinished children too (an experiment's runs and the
        pretrains chained for them), and theirs: cancelling an experiment stops the work it
        queued, not only its own wait. It also reaches the unfinished pretrains the planner
        chained (`CHAINED`) for a job it cancels: an evaluation of BC waits on its baseline's
        training, which nobody asked for on its own. A child or chained pretrain that an
        unfinished job outside the cancel still depends on (a pretrain another submission
        reuses) is left running."""
        with self.writing.begin() as s:
            job = s.get(Job, job_id, with_for_update=True)
            if job is None or job.state in FINAL_STATES:
                return job
            tree, pending = [job], [job]
            seen = {job.id}
            while pending:
                current = pending.pop()
                # a job has one parent, so this walk meets each child once; a chained pretrain
                # can be a dependency of several jobs in the tree, hence `seen`
                children = list(s.scalars(select(Job).where(Job.parent_id == current.id,
                                                            Job.state.not_in(FINAL_STATES)).with_for_update()))
                deps = list(s.scalars(select(Job).where(Job.id.in_(list(current.depends_on or ())),
                                                        Job.state.not_in(FINAL_STATES)).with_for_update()))
                if current.kind == "experiment":  # its cells' jobs, also those taken from an earlier run
                    children += deps
                chained = [j for j in deps if (j.inputs or {}).get("chained")]
                new = list({j.id: j for j in [*children, *chained] if j.id not in seen}.values())
                seen |= {j.id for j in new}
                tree += new
                pending += new
            # who still needs a job of the tree: an unfinished job outside it, not itself cancelled
            needed = {dep for other in s.scalars(select(Job).where(Job.state.not_in(FINAL_STATES),
                                                                   Job.cancel_requested_at.is_(None)))
                      if other.id not in seen for dep in other.depends_on or ()}
            for current in tree:
                if current is job or current.id not in needed:
                    if self._flag_cancel(s, current) and flagged is not None:
                        flagged[current.id] = current.state
        return self.get_job(job_id)

    @staticmethod
    def _flag_cancel(s: Session, job: Job) -> bool:
        """Set `job`'s cancel flag (once), cancel it at once when no worker has it yet, and
        record the state event; inside the caller's transaction `s`. True when the flag was
        not set before."""
        first, before = job.cancel_requested_at is None, job.state
        if first:
            job.cancel_requested_at = utcnow()
        if job.state == "queued" and job.dispatched_at is None:
            job.state, job.finished_at, job.message = "cancelled", utcnow(), "cancelled before start"
        if first or job.state != before:  # a repeated cancel that changes nothing is not in the history
            s.add(JobEvent(job_id=job.id, type="state", created_at=utcnow(),
                           data={"state": job.state, "cancel_requested": True}))
        return first

    def cancel_requested(self, job_id: str) -> bool:
        """True once a cancel was asked for (workers poll this)."""
        with self.session() as s:
            return s.scalar(select(Job.cancel_requested_at).where(Job.id == job_id)) is not None

    # ---- events -----------------------------------------------------------------------
    def add_event(self, job_id: str, type_: str, data: dict[str, Any]) -> None:
        """Append an event row (e.g. a log line)."""
        with self.writing.begin() as s:
            s.add(JobEvent(job_id=job_id, type=type_, data=data, created_at=utcnow()))

    def last_event_id(self) -> int:
        """Id of the newest event (0 when none): SSE streams start after it."""
        with self.session() as s:
            return int(s.scalar(select(func.max(JobEvent.id))) or 0)

    def events_after(self, cursor: int, job_id: str | None = None, limit: int = 500) -> list[JobEvent]:
        """Events with id > cursor (of one job when `job_id`), oldest first."""
        with self.session() as s:
            q = select(JobEvent).where(JobEvent.id > cursor)
            if job_id is not None:
                q = q.where(JobEvent.job_id == job_id)
            return list(s.scalars(q.order_by(JobEvent.id).limit(limit)))

    def state_history(self, job_id: str, limit: int = 1000) -> list[JobEvent]:
        """The job's state changes and resumes ("state" and "resumed" events), oldest first:
        a suspension, a requeue after a lost worker and a cancel request appear, which the
        job row's three timestamps cannot show."""
        with self.session() as s:
            q = select(JobEvent).where(JobEvent.job_id == job_id, JobEvent.type.in_(["state", "resumed"]))
            return list(s.scalars(q.order_by(JobEvent.id).limit(limit)))

    # ---- robots -----------------------------------------------------------------------
    def add_robot(self, name: str, document: dict[str, Any]) -> bool:
        """Store (or replace) a validated user robot profile document; its tracking error
        is unknown (None) until `set_robot_tracking_error`. True when it replaced one."""
        try:
            with self.writing.begin() as s:
                row = s.get(RobotProfileRow, name)
                if row is None:
                    s.add(RobotProfileRow(name=name, document=document, created_at=utcnow()))
                    return False
                row.document = document
                row.tracking_error_m = None
                return True
        except IntegrityError:  # added by a concurrent request between the read and the insert
            with self.writing.begin() as s:
                row = s.get(RobotProfileRow, name)
                assert row is not None
                row.document = document
                row.tracking_error_m = None
            return True

    def set_robot_tracking_error(self, name: str, document: dict[str, Any], error_m: float) -> bool:
        """Record the tracking error measured for `document`; False (nothing written) when
        the profile was removed or replaced by another document meanwhile."""
        with self.writing.begin() as s:
            row = s.get(RobotProfileRow, name)
            if row is None or row.document != document:
                return False
            row.tracking_error_m = float(error_m)
        return True

    def list_robots(self) -> list[RobotProfileRow]:
        """User-added robot profiles, by name."""
        with self.session() as s:
            return list(s.scalars(select(RobotProfileRow).order_by(RobotProfileRow.name)))

    def get_robot(self, name: str) -> RobotProfileRow | None:
        """A user-added profile by name, or None."""
        with self.session() as s:
            return s.get(RobotProfileRow, name)

    # ---- experts ----------------------------------------------------------------------
    def add_expert(self, kind: str, path: str, job_id: str | None, metrics: dict[str, Any]) -> Expert:
        """Register a trained stage-1 model."""
        with self.writing.begin() as s:
            row = Expert(id=new_id("e"), kind=kind, path=path, job_id=job_id, metrics=metrics,
                         created_at=utcnow())
            s.add(row)
        return row

    def register_shipped_experts(self) -> list[Expert]:
        """Upsert one row per shipped General Expert (id = its name, e.g. "ge-velflow", no
        job), so jobs name it like a trained one; rows of experts no longer shipped stay."""
        from cenav.models.shipped import shipped_experts

        rows = []
        with self.writing.begin() as s:
            for e in shipped_experts():  # a handful
                metrics = {k: e.info[k] for k in ("heldout_loss", "loss_name", "sha256") if k in e.info}
                row = s.get(Expert, e.name)
                if row is None:
                    row = Expert(id=e.name, kind=e.kind, path=str(e.path), job_id=None, metrics=metrics,
                                 created_at=utcnow())
                    s.add(row)
                else:
                    row.kind, row.path, row.metrics = e.kind, str(e.path), metrics
                rows.append(row)
        return rows

    def shipped_expert(self, kind: str) -> Expert | None:
        """The shipped General Expert of `kind` ("ge-<kind>"), if registered."""
        with self.session() as s:
            return s.get(Expert, f"ge-{kind}")

    def list_experts(self) -> list[Expert]:
        """Trained experts, newest first."""
        with self.session() as s:
            return list(s.scalars(select(Expert).order_by(Expert.created_at.desc())))

    def get_expert(self, expert_id: str) -> Expert | None:
        """An expert by id, or None."""
        with self.session() as s:
            return s.get(Expert, expert_id)

    def latest_expert(self, kind: str, where: Callable[[dict[str, Any]], bool] | None = None) -> Expert | None:
        """The newest trained expert of `kind` (velflow | regression | diffusion) whose
        pretrain job's spec passes `where` (all when None), or None. Shipped rows (no job)
        are not trained ones: the shipped expert of a kind is `shipped_expert`, and another
        shipped one of that kind (ge-velflow-dagger, ge-velflow-dagger-states) is used only when
        named."""
        with self.session() as s:
            q = (select(Expert, Job.spec).join(Job, Expert.job_id == Job.id).where(Expert.kind == kind)
                 .order_by(Expert.created_at.desc()))
            for expert, spec in s.execute(q):
                if where is None or where(spec or {}):
                    return expert
            return None

    def expert_of_job(self, job_id: str) -> Expert | None:
        """The expert a pretrain job produced, or None."""
        with self.session() as s:
            return s.scalars(select(Expert).where(Expert.job_id == job_id)).first()


