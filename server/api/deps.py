"""FastAPI dependencies: the store, settings, dispatcher and the bearer-token check.

They are `async def` on purpose: FastAPI runs a plain `def` dependency in the thread pool,
one hop per dependency per request, and under load those hops queue behind the work.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request

from server.db.store import Store
from server.dispatcher import Dispatcher
from server.planning import Planner
from server.settings import Settings

__all__ = ["DispatcherDep", "PlannerDep", "SettingsDep", "StoreDep", "TokenDep"]


async def _store(request: Request) -> Store:
    return request.app.state.store


async def _settings(request: Request) -> Settings:
    return request.app.state.settings


async def _planner(request: Request) -> Planner:
    return request.app.state.planner


async def _dispatcher(request: Request) -> Dispatcher | None:
    return request.app.state.dispatcher


async def _check_token(
    request: Request, authorization: Annotated[str | None, Header(include_in_schema=False)] = None
) -> None:
    """401 unless `Authorization: Bearer <CENAV_API_TOKEN>` (when a token is configured)."""
    token = request.app.state.settings.api_token
    if not token:
        return
    given = (authorization or "").removeprefix("Bearer ").strip()
    if not authorization or not authorization.startswith("Bearer ") or not secrets.compare_digest(
        given.encode(), token.encode()
    ):
        raise HTTPException(status_code=401, detail="missing or wrong bearer token",
                            headers={"WWW-Authenticate": "Bearer"})


StoreDep = Annotated[Store, Depends(_store)]
SettingsDep = Annotated[Settings, Depends(_settings)]
PlannerDep = Annotated[Planner, Depends(_planner)]
DispatcherDep = Annotated[Dispatcher | None, Depends(_dispatcher)]
TokenDep = Depends(_check_token)
