"""`python -m server.launch`: the embedded stack on one machine, on loopback by default.

Starts the MLflow tracking server (subprocess; unless `CENAV_MLFLOW_URI` names one), the
viser viewer (when `cenav.viz.viewer` is built) and the embedded Ray node (unless
`CENAV_RAY_ADDRESS` names a cluster) while MLflow boots, then, once MLflow is healthy, the
API + dashboard under uvicorn. Ctrl-C (SIGINT) or SIGTERM stops all of it.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from typing import IO, Any

from server.api.public import mlflow_public_url
from server.settings import Settings

__all__ = ["DataDirInUse", "PortInUse", "StackInUse", "check_data_dir_free", "check_ports", "hold_data_dir", "main", "run_stack"]

_log = logging.getLogger("cenav.launch")

_CONNECTION_GRACE_S = 5  # [s] open HTTP connections get this long to finish once a stop begins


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


def _announce_when_up(server: Any, settings: Settings, viewer_up: bool) -> None:
    """Print the URLs once uvicorn listens (after Ray started and the schema migrated)."""
    while not server.started:
        if server.should_exit:
            return
        time.sleep(0.2)
    host = settings.public_host or settings.host
    _log.info("CE-Nav is up:\n  dashboard  http://%s:%d/\n  API        http://%s:%d/api  (docs: /docs)"
              "\n  MLflow UI  %s\n  viewer     %s\n  data       %s\nCtrl-C stops everything.",
              host, settings.port, host, settings.port, mlflow_public_url(settings),
              f"http://{host}:{settings.viewer_port}" if viewer_up else "(not started)",
              settings.data_dir.resolve())


class StackInUse(RuntimeError):
    """Something this stack needs is held by another (`cenav-cli up` exits 2, one line)."""


class PortInUse(StackInUse):
    """A port the stack needs is taken (another `cenav-cli up`, most likely)."""


class DataDirInUse(StackInUse):
    """Another stack runs on this data folder."""


LOCK_NAME = "up.lock"  # in the data folder: held (flock) by the stack that runs on it


def hold_data_dir(settings: Settings) -> IO[str]:
    """Take the data folder for this stack: an exclusive `flock` on `<data_dir>/up.lock`,
    held until the process ends (the kernel drops it even on `kill -9`), which records the
    holder's pid. Raises `DataDirInUse` naming that pid when another stack holds it.

    Two stacks on one folder share its database and job folders: the second one's
    dispatcher took the first one's running adapt for a lost job, and a second worker
    resumed it from the checkpoint the first worker was still writing."""
    import fcntl

    settings.data_dir.mkdir(parents=True, exist_ok=True)
    path = settings.data_dir / LOCK_NAME
    fh = path.open("a+", encoding="utf-8")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "unknown"
        fh.close()
        raise _in_use(settings, holder) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    return fh


def _in_use(settings: Settings, holder: str) -> DataDirInUse:
    return DataDirInUse(f"data folder {settings.data_dir.resolve()} is in use by another `cenav-cli up` "
                        f"(pid {holder}); stop it, or set CENAV_DATA_DIR to another folder")


def check_data_dir_free(settings: Settings) -> None:
    """Raise `DataDirInUse` when another stack holds `<data_dir>/up.lock`, writing nothing:
    the lock file, if there is one, is opened read-only and probed with a shared `flock`
    that is dropped at once. A second `up` on the same folder and the same ports used to
    report the port, as the ports are checked before `hold_data_dir` writes anything."""
    import fcntl

    path = settings.data_dir / LOCK_NAME
    try:
        fh = path.open("r", encoding="utf-8")
    except OSError:
        return  # no lock file (or no folder): nobody holds it; `hold_data_dir` decides
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            raise _in_use(settings, fh.read().strip() or "unknown") from None


def check_ports(settings: Settings) -> None:
    """Raise `PortInUse` naming the first of the API, MLflow and viewer ports that cannot be
    bound, before anything starts (a second `up` on the same ports used to start MLflow,
    move the viewer and start Ray before the API's bind failed)."""
    import socket

    wanted = [("CENAV_PORT", settings.host, settings.port)]
    if not settings.mlflow_uri:
        wanted.append(("CENAV_MLFLOW_PORT", "127.0.0.1", settings.mlflow_port))
    wanted.append(("CENAV_VIEWER_PORT", settings.host, settings.viewer_port))
    for name, host, port in wanted:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds: TIME_WAIT is free
            try:
                s.bind((host, port))
            except OSError as exc:
                raise PortInUse(f"port {port} on {host} ({name}) is in use ({exc.strerror}): is another "
                                f"`cenav-cli up` running? Stop it, or set {name} to a free port") from None


def run_stack(settings: Settings) -> None:
    """Run MLflow, viewer, Ray and the API until interrupted, then stop each cleanly."""
    import uvicorn

    from server.app import begin_stop, create_app
    from server.mlflow_server import start_mlflow_server, stop_process, wait_healthy

    check_data_dir_free(settings)
    check_ports(settings)
    lock = hold_data_dir(settings)  # noqa: F841 (held open until this process ends)
    mlflow_proc = None
    viewer = None
    try:
        if not settings.mlflow_uri:
            _log.info("starting MLflow on %s, the viewer, Ray and the API ...", settings.tracking_uri)
            mlflow_proc = start_mlflow_server(settings.data_dir / "mlflow", settings.mlflow_port, "127.0.0.1")
        # the viewer and Ray start while MLflow boots in its own process (each takes seconds);
        # the API, whose dispatcher sends jobs that log to MLflow, starts once it is healthy
        viewer = _start_viewer(settings)
        if settings.dispatch and not settings.ray_address:
            from server.embedded_ray import start_embedded_ray

            start_embedded_ray(settings.ray_num_cpus)  # the API's start-up finds it running
        if mlflow_proc is not None:
            wait_healthy(settings.tracking_uri, mlflow_proc)
        app = create_app(settings, viewer=viewer)

        class StoppingServer(uvicorn.Server):
            """uvicorn that ends the app's streams as soon as a stop signal comes."""

            def handle_exit(self, sig: int, frame: Any) -> None:
                super().handle_exit(sig, frame)
                begin_stop(app)

        # a connection that outlives the streams' end (a slow download) is cut after the grace
        server = StoppingServer(uvicorn.Config(app, host=settings.host, port=settings.port, log_level="warning",
                                               timeout_graceful_shutdown=_CONNECTION_GRACE_S))
        threading.Thread(target=_announce_when_up, args=(server, settings, viewer is not None),
                         name="cenav-announce", daemon=True).start()
        server.run()  # returns after SIGINT / SIGTERM (uvicorn re-raises SIGINT as KeyboardInterrupt)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean-up short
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
    from pydantic import ValidationError

    try:
        settings = Settings()
    except ValidationError as exc:  # e.g. CENAV_PORT=70000: one line per field, no traceback
        for err in exc.errors():
            field = "CENAV_" + "_".join(str(x) for x in err["loc"]).upper()
            _log.error("error: %s=%s: %s", field, err.get("input"), err["msg"])
        return 2
    if settings.data_dir.exists() and not settings.data_dir.is_dir():
        _log.error("error: data folder %s is a file, not a folder (CENAV_DATA_DIR / --data-dir)", settings.data_dir)
        return 2
    try:
        run_stack(settings)
    except KeyboardInterrupt:
        pass
    except StackInUse as exc:
        _log.error("error: %s", exc)
        return 2
    except RuntimeError as exc:
        _log.error("error: %s", exc)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
