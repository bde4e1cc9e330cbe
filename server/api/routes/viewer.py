"""The dashboard's "open in viewer": `POST /api/viewer {"run": ID}`, and `GET /viewer`.

viser serves its own page on its own port and cannot read the browser's query string on the
server side, so the dashboard asks the API instead: `POST /api/viewer` (bearer token when one
is configured, like every other state change) tells the launcher's viewer (the in-process
handle in `app.state.viewer`) to load that run's rollouts and answers the viewer's URL, which
the dashboard then opens. `GET /viewer` only redirects to the viewer; it changes nothing.
"""

from __future__ import annotations

from typing import Annotated

import anyio
from fastapi import APIRouter, Body, HTTPException, Query, Request
from fastapi.responses import RedirectResponse
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import SettingsDep, TokenDep
from server.settings import Settings

router = APIRouter(tags=["viewer"])

_RUN = Field(min_length=1, max_length=200, pattern=r"^[\w.\-/]+$",
             description="a job id, or a run folder below the jobs folder")


class ViewerOpen(BaseModel):
    """Which run the viewer should show."""

    model_config = ConfigDict(extra="forbid")
    run: Annotated[str, _RUN]


class ViewerOpened(BaseModel):
    """The run the viewer now shows and where a browser finds the viewer."""

    run: str
    url: str


def viewer_url(settings: Settings) -> str:
    """The viewer's address as a browser on this machine reaches it."""
    return f"http://{settings.public_host or settings.host}:{settings.viewer_port}"


def _viewer(request: Request):  # type: ignore[no-untyped-def]
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is None:
        raise HTTPException(status_code=503, detail="the viewer is not running (`cenav-cli up` starts it)")
    return viewer


@router.post("/api/viewer", response_model=ViewerOpened, dependencies=[TokenDep],
             responses={401: {"description": "missing or wrong token"},
                        404: {"description": "no rollouts for that run"},
                        503: {"description": "the viewer is not running"}})
async def open_in_viewer(request: Request, settings: SettingsDep,
                         body: Annotated[ViewerOpen, Body()]) -> ViewerOpened:
    """Load `run` (a job id or run folder) into the viewer; answers the viewer's URL."""
    viewer = _viewer(request)
    shown = await anyio.to_thread.run_sync(viewer.open_run, body.run)
    if shown is None:
        raise HTTPException(status_code=404, detail=f"no rollouts for run '{body.run}' (an evaluate job "
                                                    "writes them when it succeeds)")
    return ViewerOpened(run=shown, url=viewer_url(settings))


@router.get("/viewer", include_in_schema=False)
async def go_to_viewer(
    request: Request,
    settings: SettingsDep,
    run: Annotated[str | None, Query(max_length=200)] = None,
) -> RedirectResponse:
    """303 to the viewer's page. Loading a run changes the viewer's state: that is
    `POST /api/viewer`, so a link on another site cannot do it."""
    _viewer(request)
    if run is not None:
        raise HTTPException(status_code=400, detail="loading a run is POST /api/viewer {\"run\": ID} "
                                                    "(with the bearer token when one is set)")
    return RedirectResponse(viewer_url(settings), status_code=303)
