"""`GET /api/jobs/{id}/events` (one job's SSE stream) and `GET /api/jobs/{id}/artifacts`
while the job changes under them."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.db.store import JobDraft


def test_a_job_that_ends_as_its_stream_opens_ends_the_stream(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    """The route read the job, and the stream took its event cursor later: a change committed
    in between was in neither, and the stream sent keepalives for ever (`cenav-cli logs -f`
    hung). Here the job ends exactly there."""
    store = client.app.state.store
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={})])
    assert store.mark_dispatched(job.id, "w1") and store.mark_running(job.id, None)
    cursor = store.last_event_id

    def the_job_ends_first() -> int:
        store.finish(job.id, "succeeded")
        return cursor()

    monkeypatch.setattr(store, "last_event_id", the_job_ends_first)
    text: list[str] = []

    def read() -> None:
        with client.stream("GET", f"/api/jobs/{job.id}/events") as resp:
            text.extend(resp.iter_text())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout=30.0)
    assert not reader.is_alive(), "the stream did not end: it missed the job's final state"
    assert '"state":"succeeded"' in "".join(text).replace(" ", "")


def test_the_artifact_list_skips_a_file_renamed_while_it_is_listed(
        client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    """A running job writes last.pt.tmp and renames it to last.pt; a file listed by the walk
    and gone by its stat was a 500."""
    store = client.app.state.store
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={})])
    folder = client.app.state.settings.jobs_dir / job.id / "checkpoints"
    folder.mkdir(parents=True)
    (folder / "last.pt.tmp").write_bytes(b"x" * 10)
    (folder.parent / "job.log").write_text("started\n")
    real_stat, seen = Path.stat, []

    def renamed_meanwhile(self: Path, *args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        if self.name == "last.pt.tmp":
            seen.append(self)
            if len(seen) == 2:  # is_file() saw it; the job's rename lands before its size is read
                os.rename(self, self.with_name("last.pt"))
        return real_stat(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Path, "stat", renamed_meanwhile)
    resp = client.get(f"/api/jobs/{job.id}/artifacts")
    assert resp.status_code == 200, resp.text
    assert [a["path"] for a in resp.json()["artifacts"]] == ["job.log"]
