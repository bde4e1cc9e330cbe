"""`python -m server.launch`: the embedded stack on one machine, on loopback by default.

Starts the MLflow tracking server (subprocess; unless `CENAV_MLFLOW_URI` names one), the
viser viewer (when `cenav.viz.viewer` is built), and the API + dashboard under uvicorn; the
API joins or starts Ray. Ctrl-C (SIGINT) or SIGTERM stops all of it.
"""

from __future__ import annotations

import logging
import sys
from typing import Any

from server.settings import Settings

__all__ = ["main", "run_stack"]

_log = logging.getLogger("cenav.launch")


def _start_viewer(settings: Settings) -> Any:
    try:
        from cenav.viz.viewer import start_viewer
    except ImportError as exc:
        _log.info("viewer not started (cenav.viz.viewer unavailable: %s)", exc)
        return None
    try:
        return start_viewer(host=settings.host, port=settings.viewer_port, runs_root=settings.jobs_dir)
    except Exception as exc:
        _log.warning("viewer not started: %s", exc)
        return None


def run_stack(settings: Settings) -> None:
    """Run MLflow, viewer, Ray and the API until interrupted, then stop each cleanly."""
    import uvicorn

    from server.app import create_app
    from server.mlflow_server import start_mlflow_server, stop_process, wait_healthy

    settings.data_dir.mkdir(parents=True, exist_ok=True)
    mlflow_proc = None
    viewer = None
    try:
        if not settings.mlflow_uri:
            _log.info("starting MLflow on %s ...", settings.tracking_uri)
            mlflow_proc = start_mlflow_server(settings.data_dir / "mlflow", settings.mlflow_port, "127.0.0.1")
            wait_healthy(settings.tracking_uri, mlflow_proc)
        viewer = _start_viewer(settings)
        host = settings.public_host or settings.host
        _log.info("CE-Nav is up:\n  dashboard  http://%s:%d/\n  API        http://%s:%d/api  (docs: /docs)"
                  "\n  MLflow     %s\n  viewer     %s\n  data       %s\nCtrl-C stops everything.",
                  host, settings.port, host, settings.port, settings.tracking_uri,
                  f"http://{host}:{settings.viewer_port}" if viewer is not None else "(not started)",
                  settings.data_dir.resolve())
        uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="warning")
    finally:
        if viewer is not None:
            try:
                viewer.stop()
            except Exception as exc:
                _log.warning("viewer stop: %s", exc)
        try:
            import ray

            if ray.is_initialized():
                ray.shutdown()
        except Exception as exc:
            _log.warning("ray shutdown: %s", exc)
        if mlflow_proc is not None:
            stop_process(mlflow_proc)
        _log.info("stopped")


def main(argv: list[str] | None = None) -> int:
    """Entry of `python -m server.launch` (settings from the CENAV_* environment)."""
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    for noisy in ("httpx", "alembic", "mlflow"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    try:
        run_stack(Settings())
    except KeyboardInterrupt:
        pass
    except RuntimeError as exc:
        _log.error("error: %s", exc)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
