"""One shared tail of the job-event table for every `/api/events` watcher.

Without it each SSE watcher polls the database and serialises every changed job itself, so
50 watchers cost 50 x the queries and 50 x the JSON. The hub runs one poll task while
anyone listens, serialises each changed job once, and fans the ready SSE frame out to the
subscribers' queues (one chunk per poll). A subscriber that falls `max_backlog` chunks behind is dropped (its
stream ends; the dashboard reconnects and reloads).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import Callable

import anyio

from server.api.public import job_public
from server.db.store import Store
from server.settings import Settings

__all__ = ["EventHub", "Subscription"]

_log = logging.getLogger("server.events")

CLOSED = ""  # frame that ends a subscriber's stream


class Subscription:
    """A watcher's queue of ready SSE frames (`CLOSED` ends it)."""

    def __init__(self, max_backlog: int) -> None:
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=max_backlog + 1)
        self.max_backlog = max_backlog

    def offer(self, frame: str) -> bool:
        """Queue `frame`; False (and `CLOSED` queued) once the backlog is full."""
        if self.queue.qsize() >= self.max_backlog:
            with contextlib.suppress(asyncio.QueueFull):
                self.queue.put_nowait(CLOSED)
            return False
        self.queue.put_nowait(frame)
        return True


class EventHub:
    """Poll `job_events` every `poll_s` while subscribed; broadcast `event: job` frames."""

    def __init__(self, store: Store, settings: Settings, poll_s: float = 0.5, max_backlog: int = 500,
                 limiter: Callable[[], anyio.CapacityLimiter] | None = None) -> None:
        self.store = store
        self.settings = settings
        self.poll_s = poll_s
        self.max_backlog = max_backlog
        self._limiter = limiter
        self._subs: set[Subscription] = set()
        self._task: asyncio.Task[None] | None = None
        self._ready = asyncio.Event()  # set once the poll task has its start cursor

    @property
    def subscribers(self) -> int:
        """Watchers connected now."""
        return len(self._subs)

    async def subscribe(self) -> Subscription:
        """A new subscription; it receives the changes recorded after this call."""
        sub = Subscription(self.max_backlog)
        self._subs.add(sub)
        if self._task is None or self._task.done():  # no await before this: one poll task only
            self._ready = asyncio.Event()
            self._task = asyncio.create_task(self._poll(), name="cenav-event-hub")
        await self._ready.wait()
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        """Forget `sub` (the poll task ends with the last subscriber)."""
        self._subs.discard(sub)

    def end_streams(self) -> None:
        """End every subscriber's stream (`CLOSED`); on the event loop's thread. The server
        calls it when a stop begins: uvicorn waits for open connections to close before the
        app's shutdown, so a dashboard tab's stream would hold the stop up."""
        for sub in list(self._subs):
            with contextlib.suppress(asyncio.QueueFull):
                sub.queue.put_nowait(CLOSED)
        self._subs.clear()

    async def close(self) -> None:
        """End every stream and the poll task (app shutdown)."""
        self.end_streams()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._task

    async def _run(self, fn, *args):  # type: ignore[no-untyped-def]
        limiter = self._limiter() if self._limiter is not None else None
        return await anyio.to_thread.run_sync(fn, *args, limiter=limiter)

    def _frames(self, cursor: int) -> tuple[int, list[str]]:
        """(new cursor, one frame per changed job, in order of first change) — in a thread."""
        events = self.store.events_after(cursor, None)
        if not events:
            return cursor, []
        ids = list(dict.fromkeys(e.job_id for e in events))
        jobs = {j.id: j for j in self.store.get_jobs(ids)}
        frames = [f"event: job\ndata: {json.dumps(job_public(jobs[i], self.settings, brief=True).model_dump(mode='json'))}\n\n"
                  for i in ids if i in jobs]
        return events[-1].id, frames

    async def _poll(self) -> None:
        try:
            cursor = await self._run(self.store.last_event_id)
        finally:
            self._ready.set()
        while self._subs:
            try:
                cursor, frames = await self._run(self._frames, cursor)
            except Exception:  # a transient database error must not end every stream
                _log.exception("event hub poll failed")
                frames = []
            if frames:
                chunk = "".join(frames)  # one write per watcher per poll, not one per changed job
                for sub in list(self._subs):
                    if not sub.offer(chunk):
                        _log.warning("SSE watcher dropped: more than %d chunks behind", self.max_backlog)
                        self._subs.discard(sub)
            if not frames:
                await asyncio.sleep(self.poll_s)
