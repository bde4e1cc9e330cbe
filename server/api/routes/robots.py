"""/api/robots: built-in and user-added robot profiles (tracking error measured once each)."""

from __future__ import annotations

import logging
import threading
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException
from fastapi.responses import JSONResponse

from server.api.deps import StoreDep, TokenDep
from server.db.store import Store
from server.schemas import RobotList, RobotPublic

router = APIRouter(prefix="/api/robots", tags=["robots"])
_log = logging.getLogger("server.robots")

# Table tab:controller_details, tracking error [m]
PAPER_TRACKING_ERROR_M = {"go2": 0.52, "spot": 0.97, "magicdog": 0.28, "h1": 1.56, "hummingbird": 0.20}
_tracking_cache: dict[str, float | None] = {}
_tracking_lock = threading.Lock()


def builtin_profiles() -> dict[str, Any]:
    """`cenav.embodiments.builtin_profiles()`, or {} when the embodiments are not built."""
    try:
        from cenav.embodiments.profiles import builtin_profiles as builtins
    except ImportError as exc:
        _log.warning("robot profiles unavailable: %s", exc)
        return {}
    return builtins()


def known_robots(store: Store) -> set[str]:
    """Names a job may use: built-in profiles plus profiles added through the API."""
    return set(builtin_profiles()) | {r.name for r in store.list_robots()}


def _tracking_error_m(key: str, profile: Any) -> float | None:
    with _tracking_lock:
        if key not in _tracking_cache:
            try:
                from cenav.embodiments.tracking import tracking_error

                _tracking_cache[key] = float(tracking_error(profile).error_m)
            except Exception as exc:
                _log.warning("tracking error of %s failed: %s", key, exc)
                _tracking_cache[key] = None
        return _tracking_cache[key]


def _public(profile: Any, builtin: bool, key: str) -> RobotPublic:
    lim = profile.limits
    return RobotPublic(
        name=profile.name, limits={"vx": lim.vx, "vy": lim.vy, "vyaw": lim.vyaw},  # type: ignore[arg-type]
        radius=profile.radius, tracking_error_m=_tracking_error_m(key, profile),
        paper_tracking_error_m=PAPER_TRACKING_ERROR_M.get(profile.name), builtin=builtin,
    )


@router.get("", response_model=RobotList)
def list_robots(store: StoreDep) -> RobotList:
    """Built-in profiles (Table tab:controller_details order) then user-added ones."""
    from cenav.embodiments.profiles import load_profile

    items = [_public(p, True, f"builtin:{n}") for n, p in builtin_profiles().items()]
    for row in store.list_robots():
        items.append(_public(load_profile(row.document), False, f"user:{row.name}:{hash(str(row.document))}"))
    return RobotList(items=items)


@router.post("", response_model=RobotPublic, status_code=201, dependencies=[TokenDep],
             responses={409: {"description": "name of a built-in robot"},
                        401: {"description": "missing or wrong token"}})
def add_robot(document: Annotated[dict[str, Any], Body()], store: StoreDep) -> RobotPublic | JSONResponse:
    """Add a robot from a profile document (the YAML profile schema); 422 names a bad field."""
    from cenav.embodiments.profiles import load_profile
    from cenav.errors import ConfigError

    try:
        profile = load_profile(document)
    except ConfigError as exc:
        return JSONResponse(status_code=422, content={"detail": [
            {"loc": ["body"], "msg": str(exc), "type": "value_error"}]})
    if profile.name in builtin_profiles():
        raise HTTPException(status_code=409, detail=f"robot '{profile.name}' is built in")
    store.add_robot(profile.name, document)
    return _public(profile, False, f"user:{profile.name}:{hash(str(document))}")
