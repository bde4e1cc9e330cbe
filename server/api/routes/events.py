"""/api/events: one SSE stream of every job change (the dashboard's job table)."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from server.api.hub import CLOSED, EventHub

router = APIRouter(prefix="/api", tags=["events"])

_HEARTBEAT_S = 15.0


@router.get("/events", responses={200: {"content": {"text/event-stream": {}}}})
async def all_events(request: Request) -> StreamingResponse:
    """SSE: `event: job` with the JobPublic of every job that changed, as it changes."""
    hub: EventHub = request.app.state.event_hub
    sub = await hub.subscribe()

    async def stream():  # type: ignore[no-untyped-def]
        try:
            yield ": connected\n\n"
            while True:
                try:
                    frame = await asyncio.wait_for(sub.queue.get(), timeout=_HEARTBEAT_S)
                except TimeoutError:
                    if await request.is_disconnected():
                        return
                    yield ": keepalive\n\n"
                    continue
                if frame == CLOSED:
                    return
                yield frame
        finally:
            hub.unsubscribe(sub)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
