"""The store on SQLite (WAL) and on PostgreSQL when `CENAV_TEST_POSTGRES_URL` reaches one."""

from __future__ import annotations

import os
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import create_engine, event, text
from sqlalchemy.exc import IntegrityError

from server.db.models import FINAL_STATES
from server.db.session import upgrade_schema
from server.db.store import CHAINED, JobDraft, Store

PG_URL = os.environ.get("CENAV_TEST_POSTGRES_URL")


def _pg_schema_url() -> Iterator[str]:
    if not PG_URL:
        pytest.skip("no PostgreSQL: set CENAV_TEST_POSTGRES_URL=postgresql+psycopg://user:pw@127.0.0.1/db")
    schema = f"t_{uuid.uuid4().hex[:8]}"
    engine = create_engine(PG_URL)
    try:
        with engine.begin() as conn:
            conn.execute(text(f"CREATE SCHEMA {schema}"))
    except Exception as exc:
        pytest.skip(f"PostgreSQL at CENAV_TEST_POSTGRES_URL unreachable: {exc}")
    sep = "&" if "?" in PG_URL else "?"
    yield f"{PG_URL}{sep}options=-csearch_path%3D{schema}"
    with engine.begin() as conn:
        conn.execute(text(f"DROP SCHEMA {schema} CASCADE"))
    engine.dispose()


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def store(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Store]:
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'jobs.db'}"
        upgrade_schema(url)
        s = Store(url)
        yield s
        s.dispose()
        return
    gen = _pg_schema_url()
    url = next(gen)
    upgrade_schema(url)
    s = Store(url)
    yield s
    s.dispose()
    next(gen, None)


def test_sqlite_store_runs_in_wal_mode(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'w.db'}"
    upgrade_schema(url)
    with Store(url).engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"


def test_job_lifecycle_records_states_events_and_final_fields(store: Store) -> None:
    (job,) = store.create_jobs([JobDraft(kind="evaluate", spec={"robot": "go2"}, robot="go2")])
    assert store.mark_running(job.id, "run-1")
    assert store.set_progress(job.id, 0.5, "half")
    assert store.finish(job.id, "succeeded", metrics={"msr": 0.7}, result={"metrics": {"msr": 0.7}})
    assert not store.finish(job.id, "failed", error="late")  # final states are final
    done = store.get_job(job.id)
    assert done is not None and done.state == "succeeded" and done.progress == 1.0
    assert done.metrics == {"msr": 0.7} and done.error is None
    types = [(e.type, e.data.get("state")) for e in store.events_after(0, job.id)]
    assert types == [("state", "queued"), ("state", "running"), ("progress", None), ("state", "succeeded")]


def test_list_filters_paginates_newest_first_and_idempotency_key_is_unique(store: Store) -> None:
    drafts = [JobDraft(kind="adapt" if i % 2 else "evaluate", spec={"i": i}, robot="go2" if i < 3 else "spot")
              for i in range(5)]
    for d in drafts:
        store.create_jobs([d])
    items, total = store.list_jobs(kind="evaluate")
    assert total == 3 and [j.spec["i"] for j in items] == [4, 2, 0]
    items, total = store.list_jobs(robot="spot", limit=1)
    assert total == 2 and len(items) == 1
    store.create_jobs([JobDraft(kind="pretrain", spec={}, idempotency_key="k1")])
    with pytest.raises(IntegrityError):
        store.create_jobs([JobDraft(kind="pretrain", spec={}, idempotency_key="k1")])
    found = store.find_idempotent("k1")
    assert found is not None and found.kind == "pretrain"
    assert store.list_jobs()[1] == 6  # the refused duplicate wrote nothing


def test_cancel_of_an_undispatched_job_is_immediate_and_of_a_dispatched_one_is_a_flag(store: Store) -> None:
    a, b = store.create_jobs([JobDraft(kind="adapt", spec={}), JobDraft(kind="adapt", spec={})])
    assert store.request_cancel(a.id).state == "cancelled"  # type: ignore[union-attr]
    store.mark_dispatched(b.id, "actor-b")
    flagged = store.request_cancel(b.id)
    assert flagged is not None and flagged.state == "queued" and store.cancel_requested(b.id)


def test_a_cancel_and_a_table_fill_of_the_same_instant_end_a_queued_experiment_once(store: Store) -> None:
    # The filler (the dispatcher's `finish(..., "succeeded")`) is held between its read of
    # the job and its write while a cancel arrives. On SQLite the filler's transaction holds
    # the write lock from BEGIN IMMEDIATE, on PostgreSQL the row lock of SELECT ... FOR UPDATE,
    # so the cancel waits for it, then finds the job final. Before, SQLite's driver began the
    # transaction only at the UPDATE: the cancel went through in the gap and the fill then
    # overwrote it, the job ending twice (cancelled, then succeeded).
    (job,) = store.create_jobs([JobDraft(kind="experiment", spec={})])
    held, cancel_done = threading.Event(), threading.Event()

    @event.listens_for(store.engine, "after_cursor_execute")
    def _hold(conn, cursor, statement, *_):  # type: ignore[no-untyped-def]
        if threading.current_thread().name == "filler" and statement.lstrip().upper().startswith("SELECT") \
                and not held.is_set():
            held.set()
            cancel_done.wait(timeout=1.5)  # a cancel that is not blocked finishes well within this

    filled: list[bool] = []
    filler = threading.Thread(target=lambda: filled.append(store.finish(job.id, "succeeded")), name="filler")
    filler.start()
    assert held.wait(timeout=10)
    flagged: dict[str, str] = {}
    store.request_cancel(job.id, flagged)
    cancel_done.set()
    filler.join(timeout=30)
    event.remove(store.engine, "after_cursor_execute", _hold)
    finals = [e.data["state"] for e in store.state_history(job.id) if e.data.get("state") in FINAL_STATES]
    assert finals == ["succeeded"] and filled == [True] and flagged == {}
    assert store.get_job(job.id).state == "succeeded"  # type: ignore[union-attr]


def test_cancelling_an_experiment_cancels_its_unfinished_runs_and_keeps_finished_ones(store: Store) -> None:
    drafts = [JobDraft(kind="adapt", spec={}, id="j-run", parent_id="j-exp"),
              JobDraft(kind="evaluate", spec={}, id="j-eval", parent_id="j-exp", depends_on=("j-run",)),
              JobDraft(kind="evaluate", spec={}, id="j-done", parent_id="j-exp"),
              JobDraft(kind="experiment", spec={}, id="j-exp", depends_on=("j-run", "j-eval", "j-done")),
              JobDraft(kind="adapt", spec={}, id="j-other")]
    store.create_jobs(drafts)
    store.mark_dispatched("j-run", "actor-a")  # a worker has it: it gets the flag and stops itself
    store.finish("j-done", "succeeded")
    assert store.request_cancel("j-exp").state == "cancelled"  # type: ignore[union-attr]
    assert store.get_job("j-eval").state == "cancelled"  # type: ignore[union-attr]
    run = store.get_job("j-run")
    assert run is not None and run.state == "queued" and store.cancel_requested("j-run")
    assert store.get_job("j-done").state == "succeeded" and not store.cancel_requested("j-done")  # type: ignore[union-attr]
    assert store.get_job("j-other").state == "queued" and not store.cancel_requested("j-other")  # type: ignore[union-attr]


def test_cancelling_an_experiment_cancels_its_chained_pretrains_unless_another_job_waits_on_one(
    store: Store,
) -> None:
    drafts = [JobDraft(kind="pretrain", spec={}, id="j-bc", parent_id="j-exp"),
              JobDraft(kind="pretrain", spec={}, id="j-dp", parent_id="j-exp"),
              JobDraft(kind="evaluate", spec={}, id="j-eval-bc", parent_id="j-exp", depends_on=("j-bc",)),
              JobDraft(kind="evaluate", spec={}, id="j-eval-dp", parent_id="j-exp", depends_on=("j-dp",)),
              JobDraft(kind="experiment", spec={}, id="j-exp", depends_on=("j-eval-bc", "j-eval-dp")),
              JobDraft(kind="evaluate", spec={}, id="j-reuses-dp", depends_on=("j-dp",))]  # another submission's
    store.create_jobs(drafts)
    store.mark_dispatched("j-bc", "actor-bc")
    store.mark_running("j-bc", None)
    store.mark_dispatched("j-dp", "actor-dp")
    store.mark_running("j-dp", None)
    assert store.request_cancel("j-exp").state == "cancelled"  # type: ignore[union-attr]
    assert store.cancel_requested("j-bc")  # running: flagged, its worker stops itself
    assert not store.cancel_requested("j-dp")  # j-reuses-dp still waits on it
    assert store.get_job("j-dp").state == "running"  # type: ignore[union-attr]
    assert [store.get_job(j).state for j in ("j-eval-bc", "j-eval-dp")] == ["cancelled", "cancelled"]  # type: ignore[union-attr]


def test_cancelling_the_last_job_that_waits_on_a_chained_pretrain_cancels_the_pretrain(store: Store) -> None:
    drafts = [JobDraft(kind="pretrain", spec={}, id="j-bc", inputs=dict(CHAINED)),  # chained for the evals
              JobDraft(kind="pretrain", spec={}, id="j-mine"),  # submitted by the user
              JobDraft(kind="evaluate", spec={}, id="j-a", depends_on=("j-bc", "j-mine")),
              JobDraft(kind="evaluate", spec={}, id="j-b", depends_on=("j-bc",))]
    store.create_jobs(drafts)
    store.mark_dispatched("j-bc", "actor-bc")
    store.mark_running("j-bc", None)
    store.request_cancel("j-a")
    assert not store.cancel_requested("j-bc")  # j-b still waits on it
    assert not store.cancel_requested("j-mine")
    store.request_cancel("j-b")
    assert store.cancel_requested("j-bc")  # nobody waits on it now: its worker stops itself
    assert store.get_job("j-bc").state == "running"  # type: ignore[union-attr]
    assert store.get_job("j-mine").state == "queued" and not store.cancel_requested("j-mine")  # type: ignore[union-attr]


def test_an_experiment_parent_and_its_children_insert_together(store: Store) -> None:
    child = JobDraft(kind="evaluate", spec={}, id="j-child", parent_id="j-parent")
    parent = JobDraft(kind="experiment", spec={}, id="j-parent", depends_on=("j-child",))
    rows = store.create_jobs([child, parent])
    assert [r.id for r in rows] == ["j-child", "j-parent"]
    assert store.list_jobs(parent_id="j-parent")[1] == 1


def test_a_resumed_job_keeps_the_time_it_first_started(store: Store) -> None:
    """A requeue (the service stopped) and the resume's `running` left `started_at` at the
    resume, so the job page's duration left out the time before the restart."""
    import time

    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={}, id="j-resumed")])
    assert store.mark_dispatched(job.id, "w1") and store.mark_running(job.id, None)
    first = store.get_job(job.id).started_at  # type: ignore[union-attr]
    assert first is not None
    time.sleep(0.01)
    assert store.requeue(job.id, "service stopped: resumes from its checkpoint")
    assert store.mark_dispatched(job.id, "w2") and store.mark_running(job.id, None)
    again = store.get_job(job.id)
    assert again is not None and again.state == "running" and again.started_at == first


def test_a_repeated_cancel_of_a_running_job_is_one_entry_in_its_history(store: Store) -> None:
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={})])
    assert store.mark_dispatched(job.id, "w1") and store.mark_running(job.id, None)
    for _ in range(3):
        assert store.request_cancel(job.id).state == "running"  # type: ignore[union-attr]
    asked = [e for e in store.events_after(0, job.id) if e.type == "state" and e.data.get("cancel_requested")]
    assert len(asked) == 1


def test_a_robot_added_by_two_requests_at_once_is_stored_once_with_the_later_document(
    store: Store, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Both requests read "no such robot", then both inserted: the second insert's
    IntegrityError was a 500 of POST /api/robots."""
    from sqlalchemy.orm import Session

    from server.db.models import RobotProfileRow

    assert store.add_robot("twin", {"name": "twin", "radius": 0.3}) is False  # the other request
    real_get, stale = Session.get, []

    def read_before_the_other_commit(self: Session, entity: object, ident: object, **kw: object) -> object:
        if entity is RobotProfileRow and not stale:
            stale.append(ident)
            return None
        return real_get(self, entity, ident, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(Session, "get", read_before_the_other_commit)
    assert store.add_robot("twin", {"name": "twin", "radius": 0.4}) is True
    assert stale == ["twin"]
    assert [(r.name, r.document["radius"]) for r in store.list_robots()] == [("twin", 0.4)]


def test_a_profile_with_an_infinite_acceleration_limit_is_stored_and_read_back(store: Store) -> None:
    """`.inf` is an accepted acceleration limit (cenav/embodiments/ranges.py); PostgreSQL's
    json type refused Python's `Infinity`, a 500 of POST /api/robots there."""
    doc = {"name": "inf-bot", "radius": 0.3, "controller": {"accel_limit": {"vx": float("inf"), "vy": -float("inf")}}}
    store.add_robot("inf-bot", doc)
    (row,) = store.list_robots()
    assert row.document["controller"]["accel_limit"] == {"vx": float("inf"), "vy": -float("inf")}


def test_the_postgres_json_text_is_strict_json_and_reads_back_as_python_wrote_it() -> None:
    import json

    from server.db.session import postgres_json

    value = {"a": [1.5, float("inf"), {"b": -float("inf")}], "c": float("nan"), "d": "Infinity"}
    text = postgres_json(value)
    assert "Infinity" not in text.replace('"Infinity"', "") and "NaN" not in text
    assert json.loads(text) == {"a": [1.5, float("inf"), {"b": -float("inf")}], "c": None, "d": "Infinity"}
    assert postgres_json({"x": [1, 2.5]}) == json.dumps({"x": [1, 2.5]})


def test_a_replacement_is_the_live_or_else_the_succeeded_retry_on_any_branch_of_the_chain(store: Store) -> None:
    (x,) = store.create_jobs([JobDraft(kind="evaluate", spec={})])
    assert store.finish(x.id, "failed", error="lost")
    (r1,) = store.create_jobs([JobDraft(kind="evaluate", spec={}, retry_of=x.id)])
    assert store.finish(r1.id, "failed", error="lost")
    (r2,) = store.create_jobs([JobDraft(kind="evaluate", spec={}, retry_of=x.id)])  # a second branch
    assert store.finish(r2.id, "succeeded")
    (r1a,) = store.create_jobs([JobDraft(kind="evaluate", spec={}, retry_of=r1.id)])  # newest, deepest
    assert store.finish(r1a.id, "failed", error="lost")
    (y,) = store.create_jobs([JobDraft(kind="evaluate", spec={})])  # never retried
    assert {k: v.id for k, v in store.replacements([x.id, y.id]).items()} == {x.id: r2.id}
    (r1b,) = store.create_jobs([JobDraft(kind="evaluate", spec={}, retry_of=r1.id)])  # queued: it wins
    assert {k: v.id for k, v in store.replacements([x.id]).items()} == {x.id: r1b.id}


def test_a_migration_waits_for_a_writer_instead_of_failing(tmp_path: Path) -> None:
    from alembic import command
    from alembic.config import Config

    url = f"sqlite:///{tmp_path / 'old.db'}"
    here = Path(__file__).resolve().parents[2] / "server"
    cfg = Config(str(here / "alembic.ini"))
    cfg.set_main_option("script_location", str(here / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url)
    cfg.attributes["configure_logger"] = False
    command.upgrade(cfg, "0001")  # a database of an older release
    holder = create_engine(url)
    locked, release = threading.Event(), threading.Event()

    def hold() -> None:  # a worker's write, 1 s long, under way when the service starts
        raw = holder.raw_connection()
        raw.isolation_level = None  # type: ignore[attr-defined]
        cur = raw.cursor()
        cur.execute("BEGIN IMMEDIATE")
        cur.execute("INSERT INTO robot_profiles (name, document, created_at) VALUES ('w', '{}', '2026-12-21')")
        locked.set()
        release.wait(timeout=1.0)
        cur.execute("COMMIT")
        raw.close()

    t = threading.Thread(target=hold)
    t.start()
    assert locked.wait(timeout=10)
    upgrade_schema(url)  # before: "database is locked" at once, the migration's read turned write
    release.set()
    t.join()
    with create_engine(url).connect() as conn:
        assert conn.execute(text("SELECT version_num FROM alembic_version")).scalar() == "0002"
        assert conn.execute(text("SELECT name FROM robot_profiles")).scalar() == "w"
