"""How long a running job has to honour a cancel (`server.dispatcher.cancel_grace`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from server.dispatcher import MAX_CANCEL_GRACE_S, cancel_grace


@pytest.fixture
def store(tmp_path: Path) -> Store:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    return Store(url)


def _job(store: Store, kind: str, metrics: dict[str, float] | None = None):  # type: ignore[no-untyped-def]
    (job,) = store.create_jobs([JobDraft(kind=kind, spec={})])
    if metrics:
        store.set_metrics(job.id, metrics)
    return store.get_job(job.id)


def test_an_adapt_gets_one_and_a_half_iterations_and_other_jobs_the_base_grace(store: Store) -> None:
    # 1024 envs on one thread: ~9 s of collection + ~11 s of update per iteration
    slow = _job(store, "adapt", {"time/collect_s": 9.0, "time/update_s": 11.0})
    assert cancel_grace(slow, 5.0) == pytest.approx(1.5 * 20.0 + 2.0)
    assert cancel_grace(_job(store, "adapt", {"time/collect_s": 0.2, "time/update_s": 0.3}), 5.0) == 5.0
    assert cancel_grace(_job(store, "adapt"), 5.0) == 5.0  # no iteration measured yet
    assert cancel_grace(_job(store, "evaluate", {"time/collect_s": 9.0, "time/update_s": 11.0}), 5.0) == 5.0
    stuck = _job(store, "adapt", {"time/collect_s": 1e4, "time/update_s": 1e4})
    assert cancel_grace(stuck, 5.0) == MAX_CANCEL_GRACE_S
