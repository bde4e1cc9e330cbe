"""/api/health and /api/config."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from fastapi import APIRouter
from sqlalchemy import text

from server.api.deps import DispatcherDep, SettingsDep, StoreDep
from server.api.public import mlflow_public_url
from server.mlflow_client import ping
from server.schemas import ConfigPublic, Health

router = APIRouter(prefix="/api", tags=["health"])


def package_version() -> str:
    """Installed version of the `cenav` distribution."""
    try:
        return version("cenav")
    except PackageNotFoundError:
        return "0+unknown"


@router.get("/health", response_model=Health)
def health(store: StoreDep, settings: SettingsDep, dispatcher: DispatcherDep) -> Health:
    """Liveness of the database, Ray and MLflow."""
    try:
        with store.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        db = "ok"
    except Exception as exc:
        db = f"error: {type(exc).__name__}"
    ray_state = "off"
    if dispatcher is not None:
        import ray

        ray_state = "ok" if ray.is_initialized() else "down"
    mlflow = "ok" if ping(settings.tracking_uri, timeout=0.5) else "unreachable"
    status = "ok" if db == "ok" else "degraded"
    return Health(status=status, db=db, ray=ray_state, mlflow=mlflow, version=package_version())


@router.get("/config", response_model=ConfigPublic)
def config(settings: SettingsDep) -> ConfigPublic:
    """URLs the dashboard links to."""
    host = settings.public_host or settings.host
    return ConfigPublic(mlflow_url=mlflow_public_url(settings),
                        viewer_url=f"http://{host}:{settings.viewer_port}", version=package_version())
