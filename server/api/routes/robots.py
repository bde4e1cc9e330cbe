"""/api/robots: built-in and user-added robot profiles.

A profile is validated completely (types, physical ranges, a safe name: cenav's
`load_profile`, the same check as the CLI) before it is stored. Its tracking error is
measured once, in the background (server/tracking.py), and stored with it; `GET` only
reads, so it shows null until the measurement is done.
"""

from __future__ import annotations

import logging
import re
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Body, HTTPException, Request
from fastapi.responses import JSONResponse

from cenav.embodiments.ranges import ROBOT_NAME_PATTERN, profile_json_schema
from server.api.deps import StoreDep, TokenDep, TrackingDep
from server.db.store import Store
from server.schemas import RobotList, RobotPublic

router = APIRouter(prefix="/api/robots", tags=["robots"])
_log = logging.getLogger("server.robots")

# Table tab:controller_details, tracking error [m]
PAPER_TRACKING_ERROR_M = {"go2": 0.52, "spot": 0.97, "magicdog": 0.28, "h1": 1.56, "hummingbird": 0.20}
_FIELD = re.compile(r"profile field '([^']+)'")


def builtin_profiles() -> dict[str, Any]:
    """`cenav.embodiments.builtin_profiles()`, or {} when the embodiments are not built."""
    try:
        from cenav.embodiments.profiles import builtin_profiles as builtins
    except ImportError as exc:
        _log.warning("robot profiles unavailable: %s", exc)
        return {}
    return builtins()


def _safe_name(name: str) -> bool:
    return re.fullmatch(ROBOT_NAME_PATTERN, name) is not None


def known_robots(store: Store) -> set[str]:
    """Names a job may use: built-in profiles plus valid profiles added through the API."""
    return set(builtin_profiles()) | {r.name for r in store.list_robots() if _safe_name(r.name)}


def robot_radius(store: Store, name: str) -> float | None:
    """Radius [m] of a built-in robot or one added through the API; None if unknown."""
    builtin = builtin_profiles().get(name)
    if builtin is not None:
        return float(builtin.radius)
    row = store.get_robot(name) if _safe_name(name) else None
    if row is None:
        return None
    from cenav.embodiments.profiles import load_profile
    from cenav.errors import ConfigError

    try:
        return float(load_profile(row.document).radius)
    except ConfigError:
        return None


def _public(profile: Any, builtin: bool, tracking_error_m: float | None) -> RobotPublic:
    return RobotPublic(
        name=profile.name, limits=profile.limits.to_document(),  # type: ignore[arg-type]
        radius=profile.radius, tracking_error_m=tracking_error_m,
        paper_tracking_error_m=PAPER_TRACKING_ERROR_M.get(profile.name), builtin=builtin,
    )


def _refused(message: str) -> JSONResponse:
    """422 whose `loc` is the profile field the message names (["body", "controller", ...])."""
    match = _FIELD.search(message)
    loc = ["body", *match.group(1).split(".")] if match else ["body"]
    return JSONResponse(status_code=422, content={"detail": [{"loc": loc, "msg": message, "type": "value_error"}]})


@router.get("", response_model=RobotList)
def list_robots(store: StoreDep, tracking: TrackingDep) -> RobotList:
    """Built-in profiles (Table tab:controller_details order) then user-added ones."""
    from cenav.embodiments.profiles import load_profile
    from cenav.errors import ConfigError

    items = [_public(p, True, tracking.builtin(n)) for n, p in builtin_profiles().items()]
    for row in store.list_robots():
        try:
            profile = load_profile(row.document)
        except ConfigError as exc:  # stored by an older version that checked less
            _log.warning("stored robot %r is not a valid profile any more: %s", row.name[:80], exc)
            continue
        items.append(_public(profile, False, row.tracking_error_m))
    return RobotList(items=items)


@router.post("", response_model=RobotPublic, status_code=201, dependencies=[TokenDep],
             responses={200: {"model": RobotPublic, "description": "replaced the user robot of that name"},
                        409: {"description": "name of a built-in robot"},
                        401: {"description": "missing or wrong token"}},
             openapi_extra={"requestBody": {"required": True, "content": {
                 "application/json": {"schema": profile_json_schema()}}}})
async def add_robot(request: Request, document: Annotated[dict[str, Any], Body()], store: StoreDep,
                    tracking: TrackingDep) -> RobotPublic | JSONResponse:
    """Add (201) or replace (200) a user robot from a profile document (the YAML profile
    schema).

    422 names a bad field: unknown, missing, of the wrong type, or outside its physical
    range (cenav/embodiments/ranges.py); the name must match `^[a-z0-9_-]{1,64}$`. The
    tracking error is measured afterwards in the background (null until then).
    """
    from cenav.embodiments.profiles import load_profile
    from cenav.errors import ConfigError

    try:
        profile = load_profile(document)
    except ConfigError as exc:
        return _refused(str(exc))
    if profile.name in builtin_profiles():
        raise HTTPException(status_code=409, detail=f"robot '{profile.name}' is built in")
    replaced = await anyio.to_thread.run_sync(store.add_robot, profile.name, document,
                                              limiter=request.app.state.write_limiter)
    tracking.measure_user(profile.name, document)
    public = _public(profile, False, None)
    if replaced:
        return JSONResponse(status_code=200, content=public.model_dump(mode="json"))
    return public
