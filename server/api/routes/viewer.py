"""/viewer?run=ID: the dashboard's "open in viewer" link.

viser serves its own page on its own port and cannot read the browser's query string on the
server side, so the dashboard links here instead: the API tells the launcher's viewer (the
in-process handle in `app.state.viewer`) to load that run's rollouts, then redirects the
browser to the viewer's URL.
"""

from __future__ import annotations

from typing import Annotated

import anyio
from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import RedirectResponse

from server.api.deps import SettingsDep
from server.settings import Settings

router = APIRouter(tags=["viewer"])


def viewer_url(settings: Settings) -> str:
    """The viewer's address as a browser on this machine reaches it."""
    return f"http://{settings.public_host or settings.host}:{settings.viewer_port}"


@router.get("/viewer", include_in_schema=False)
async def open_in_viewer(
    request: Request,
    settings: SettingsDep,
    run: Annotated[str | None, Query(min_length=1, max_length=200, pattern=r"^[\w.\-/]+$")] = None,
) -> RedirectResponse:
    """Load `run` (a job id or run folder) into the viewer, then 303 to the viewer's page."""
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is None:
        raise HTTPException(status_code=503, detail="the viewer is not running (`cenav-cli up` starts it)")
    if run is not None:
        shown = await anyio.to_thread.run_sync(viewer.open_run, run)
        if shown is None:
            raise HTTPException(status_code=404, detail=f"no rollouts for run '{run}' (an evaluate job "
                                                        "writes them when it succeeds)")
    return RedirectResponse(viewer_url(settings), status_code=303)
