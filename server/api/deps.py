"""FastAPI dependencies: the store, settings, dispatcher and the bearer-token check.

They are `async def` on purpose: FastAPI runs a plain `def` dependency in the thread pool,
one hop per dependency per request, and under load those hops queue behind the work.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.db.store import Store
from server.dispatcher import Dispatcher
from server.planning import Planner
from server.settings import Settings
from server.tracking import TrackingErrors

__all__ = ["DispatcherDep", "PlannerDep", "SettingsDep", "StoreDep", "TokenDep", "TrackingDep"]


async def _store(request: Request) -> Store:
    return request.app.state.store


async def _settings(request: Request) -> Settings:
    return request.app.state.settings


async def _planner(request: Request) -> Planner:
    return request.app.state.planner


async def _dispatcher(request: Request) -> Dispatcher | None:
    return request.app.state.dispatcher


async def _tracking(request: Request) -> TrackingErrors:
    return request.app.state.tracking


# Declared in the OpenAPI document (Swagger's "Authorize", schemathesis' auth checks); the
# check itself is below, so a server without a token accepts requests without one.
_bearer = HTTPBearer(auto_error=False, scheme_name="bearer",
                     description="`CENAV_API_TOKEN` of the server; needed by every POST when it is set")


async def _check_token(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None
) -> None:
    """401 unless `Authorization: Bearer <CENAV_API_TOKEN>` (when a token is configured)."""
    token = request.app.state.settings.api_token
    if not token:
        return
    given = credentials.credentials if credentials is not None else ""
    if not given or not secrets.compare_digest(given.encode(), token.encode()):
        raise HTTPException(status_code=401, detail="missing or wrong bearer token",
                            headers={"WWW-Authenticate": "Bearer"})


StoreDep = Annotated[Store, Depends(_store)]
SettingsDep = Annotated[Settings, Depends(_settings)]
PlannerDep = Annotated[Planner, Depends(_planner)]
DispatcherDep = Annotated[Dispatcher | None, Depends(_dispatcher)]
TrackingDep = Annotated[TrackingErrors, Depends(_tracking)]
TokenDep = Depends(_check_token)
