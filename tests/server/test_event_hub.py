"""The shared SSE hub: concurrent watchers each get every change exactly once, from one poll task."""

from __future__ import annotations

import asyncio
import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from server.api.hub import EventHub
from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from server.settings import Settings


def test_concurrent_watchers_each_receive_every_new_job_once(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    store.create_jobs([JobDraft(kind="evaluate", spec={})])  # before subscribing: not replayed
    hub = EventHub(store, Settings(data_dir=tmp_path), poll_s=0.05)

    async def scenario() -> tuple[list[list[str]], int]:
        subs = await asyncio.gather(*(hub.subscribe() for _ in range(5)))  # the race that once started 5 polls
        polls = sum(1 for t in asyncio.all_tasks() if t.get_name() == "cenav-event-hub")
        created = await asyncio.to_thread(store.create_jobs, [JobDraft(kind="evaluate", spec={}) for _ in range(7)])
        want = {j.id for j in created}
        got: list[list[str]] = []
        for sub in subs:
            ids: list[str] = []
            while set(ids) != want and len(ids) < 20:
                chunk = await asyncio.wait_for(sub.queue.get(), timeout=5.0)
                ids += [json.loads(line[6:])["id"] for line in chunk.splitlines() if line.startswith("data: ")]
            got.append(ids)
        await hub.close()
        return got, polls

    # a thread of its own: a session's Playwright (tests/web) keeps an event loop running in
    # the main thread, where asyncio.run refuses to start another
    with ThreadPoolExecutor(1) as pool:
        got, polls = pool.submit(asyncio.run, scenario()).result()
    assert polls == 1
    for ids in got:
        assert len(ids) == 7 and len(set(ids)) == 7
    store.dispose()


def test_an_event_frame_leaves_out_a_long_spec_value(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    hub = EventHub(store, Settings(data_dir=tmp_path), poll_s=0.05)
    world = {"extent": [10.0, 10.0], "boxes": [[1.0, 1.0, 0.2, 0.2, 0.0]] * 1000}

    async def scenario() -> dict:
        sub = await hub.subscribe()
        await asyncio.to_thread(store.create_jobs, [JobDraft(kind="evaluate", spec={"robot": "go2", "world": world})])
        chunk = await asyncio.wait_for(sub.queue.get(), timeout=5.0)
        await hub.close()
        (line,) = [line for line in chunk.splitlines() if line.startswith("data: ")]
        return json.loads(line[6:])

    with ThreadPoolExecutor(1) as pool:
        job = pool.submit(asyncio.run, scenario()).result()
    assert job["spec"] == {"robot": "go2", "world": {"elided_bytes": len(json.dumps(world))}}
    store.dispose()
