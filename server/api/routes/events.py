"""/api/events: one SSE stream of every job change (the dashboard's job table)."""

from __future__ import annotations

import asyncio
import json

import anyio
from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from server.api.deps import SettingsDep, StoreDep
from server.api.public import job_public

router = APIRouter(prefix="/api", tags=["events"])

_POLL_S = 0.5
_HEARTBEAT_S = 15.0


@router.get("/events", responses={200: {"content": {"text/event-stream": {}}}})
async def all_events(request: Request, store: StoreDep, settings: SettingsDep) -> StreamingResponse:
    """SSE: `event: job` with the JobPublic of every job that changed, as it changes."""

    async def stream():  # type: ignore[no-untyped-def]
        cursor = await anyio.to_thread.run_sync(store.last_event_id)
        loop = asyncio.get_running_loop()
        last_beat = loop.time()
        yield ": connected\n\n"
        while not await request.is_disconnected():
            events = await anyio.to_thread.run_sync(store.events_after, cursor, None)
            if events:
                cursor = events[-1].id
                ids = list(dict.fromkeys(e.job_id for e in events))
                jobs = await anyio.to_thread.run_sync(store.get_jobs, ids)
                for job in sorted(jobs, key=lambda j: ids.index(j.id)):
                    data = json.dumps(job_public(job, settings).model_dump(mode="json"))
                    yield f"event: job\ndata: {data}\n\n"
                continue
            if loop.time() - last_beat > _HEARTBEAT_S:
                last_beat = loop.time()
                yield ": keepalive\n\n"
            await asyncio.sleep(_POLL_S)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
