"""The FastAPI application: REST API (docs/API.md), SSE, and the dashboard's static files.

`create_app(settings)` migrates the database (`alembic upgrade head`), builds the store and
planner, and (when `settings.dispatch`) starts the dispatcher, which joins Ray and reconciles
jobs left running by a previous instance.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import anyio
from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi_offline import FastAPIOffline
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.middleware.trustedhost import TrustedHostMiddleware

from server.api.body_limit import BodyLimit
from server.api.errors import http_error_handler, validation_error_handler
from server.api.hub import EventHub
from server.api.routes import events, experts, health, jobs, results, robots, vocabulary
from server.api.routes import viewer as viewer_routes
from server.db.session import upgrade_schema
from server.db.store import Store
from server.dispatcher import Dispatcher
from server.embedded_ray import start_embedded_ray
from server.planning import Planner
from server.settings import Settings, get_settings
from server.tracking import TrackingErrors

__all__ = ["begin_stop", "create_app"]

_log = logging.getLogger("server.app")


def _static_dir() -> Path | None:
    """`web/static` of the installed `web` package (it sits beside `server/`)."""
    d = Path(__file__).resolve().parent.parent / "web" / "static"
    return d if (d / "index.html").exists() else None


def begin_stop(app: FastAPI) -> None:
    """End the app's open streams (`/api/events` and every job's events) because a stop has
    begun; safe from a signal handler or another thread. uvicorn stops accepting, then waits
    for open connections to close before the app's shutdown runs: an open dashboard tab held
    a Ctrl-C of `cenav-cli up` for as long as it stayed open."""
    loop = getattr(app.state, "loop", None)
    if loop is None or loop.is_closed():
        return

    def stop() -> None:
        app.state.stopping.set()
        app.state.event_hub.end_streams()

    loop.call_soon_threadsafe(stop)


def create_app(settings: Settings | None = None, viewer: Any = None) -> FastAPI:
    """The API app for `settings` (default: from the `CENAV_*` environment).

    `viewer` is the running `cenav.viz.viewer.Viewer` of the launcher (or None):
    `POST /api/viewer {"run": ID}` tells it to load that run.
    """
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        settings.jobs_dir.mkdir(parents=True, exist_ok=True)
        upgrade_schema(settings.db_url)
        store = Store(settings.db_url)
        store.register_shipped_experts()  # the General Experts of cenav/models/shipped/
        app.state.store = store
        app.state.settings = settings
        app.state.planner = Planner(store, lambda: robots.known_robots(store), settings.chain_pretrain_preset,
                                    settings.jobs_dir, lambda name: robots.robot_radius(store, name))
        app.state.dispatcher = None
        # separate thread budgets: reads (GET /api/jobs, SSE polls) never queue behind a burst of
        # submissions, and a burst of submissions (SQLite serialises writers anyway) does not
        # flood the GIL with runnable threads
        app.state.read_limiter = anyio.CapacityLimiter(settings.read_threads)
        app.state.write_limiter = anyio.CapacityLimiter(settings.write_threads)
        app.state.event_hub = EventHub(store, settings, limiter=lambda: app.state.read_limiter)
        app.state.stopping = asyncio.Event()  # set by `begin_stop`: streams end, so the stop is not held up
        app.state.loop = asyncio.get_running_loop()
        app.state.tracking = TrackingErrors(store)  # measured off the request path (server/tracking.py)
        app.state.tracking.start(robots.builtin_profiles())
        if settings.dispatch:
            # the composition root: the worker side is imported only here, and handed to the
            # dispatcher (server/ modules never import workers/)
            from workers.actor import JobActor
            from workers.context import WorkerContext

            ctx = WorkerContext(database_url=settings.db_url, tracking_uri=settings.tracking_uri,
                                experiment=settings.experiment, jobs_dir=str(settings.jobs_dir))
            dispatcher = Dispatcher(store, JobActor, (ctx,), jobs_dir=settings.jobs_dir,
                                    tracking_uri=settings.tracking_uri, max_running=settings.max_running_jobs,
                                    cancel_grace_s=settings.cancel_grace_s,
                                    poll_interval_s=settings.poll_interval_s,
                                    ray_address=settings.ray_address, ray_num_cpus=settings.ray_num_cpus)
            if not settings.ray_address:
                start_embedded_ray(settings.ray_num_cpus)  # on 127.0.0.1 only (server/embedded_ray.py)
            dispatcher.start()
            app.state.dispatcher = dispatcher
        try:
            yield
        finally:
            await app.state.event_hub.close()
            if app.state.dispatcher is not None:
                app.state.dispatcher.stop()
            app.state.tracking.close()
            store.dispose()

    # /docs serves Swagger UI from the fastapi-offline package's files, not from a CDN
    app = FastAPIOffline(title="CE-Nav service", version="0.1.0", lifespan=lifespan,
                         description="Jobs (pretrain, adapt, evaluate, experiment), robots, experts, results.")
    # only the configured Host names (loopback by default): a DNS-rebinding page gets 400
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=settings.trusted_hosts)
    app.add_middleware(BodyLimit)  # 413 over 16 MiB, before the body is parsed (server/api/body_limit.py)
    app.add_exception_handler(RequestValidationError, validation_error_handler)  # NaN-safe 422
    app.add_exception_handler(StarletteHTTPException, http_error_handler)  # 405: the true Allow
    app.state.viewer = viewer
    for module in (jobs, events, robots, experts, results, health, vocabulary, viewer_routes):
        app.include_router(module.router)
    static = _static_dir()
    if static is not None:
        from fastapi.staticfiles import StaticFiles

        app.mount("/", StaticFiles(directory=static, html=True), name="dashboard")
    return app
