"""Service settings: one `pydantic_settings.BaseSettings`, environment variables `CENAV_*`.

The embedded default binds loopback only; docker-compose sets the same fields through the
environment (`CENAV_DATABASE_URL`, `RAY_ADDRESS`, `CENAV_MLFLOW_URI`, ...).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "get_settings"]


class Settings(BaseSettings):
    """Where the service listens, stores its state and finds Ray and MLflow."""

    model_config = SettingsConfigDict(env_prefix="CENAV_", extra="ignore")

    host: str = "127.0.0.1"  # bind address; loopback only by default (issue 6)
    port: int = Field(default=8765, ge=0, le=65535)  # API + dashboard port (0: any free port)
    mlflow_port: int = Field(default=8766, ge=0, le=65535)  # embedded MLflow tracking server port
    viewer_port: int = Field(default=8767, ge=0, le=65535)  # viser viewer port
    public_host: str | None = None  # host name put into URLs handed to browsers (default: host)
    data_dir: Path = Path(".cenav")  # jobs' logs, outputs, SQLite files, MLflow store
    database_url: str | None = None  # default: sqlite:///<data_dir>/cenav.db (WAL)
    ray_address: str | None = Field(
        default=None, validation_alias=AliasChoices("RAY_ADDRESS", "CENAV_RAY_ADDRESS")
    )  # join a Ray cluster; None starts an embedded `ray.init()`
    ray_num_cpus: int | None = None  # CPUs of the embedded Ray instance (None: all)
    mlflow_uri: str | None = None  # tracking server URL; None: http://127.0.0.1:<mlflow_port>
    experiment: str = "cenav"  # MLflow experiment (one per study)
    api_token: str | None = None  # when set, every POST needs `Authorization: Bearer <token>`
    # Host header names the API answers (any port); anything else gets 400, so a page on
    # another site cannot reach the API through DNS rebinding. `public_host` is added.
    # Environment: CENAV_ALLOWED_HOSTS='["127.0.0.1", "cenav.lab"]' (a JSON list).
    allowed_hosts: list[str] = ["127.0.0.1", "localhost", "[::1]"]
    max_running_jobs: int = 0  # jobs dispatched to Ray at once; 0: the cluster's CPU count
    cancel_grace_s: float = 5.0  # [s] after a cancel, the worker is killed if still running
    poll_interval_s: float = 0.2  # [s] dispatcher loop period
    chain_pretrain_preset: str = "quick"  # preset of a pretrain chained by an adapt/evaluate
    read_threads: int = 8  # worker threads for database reads of the API (GET routes, SSE)
    write_threads: int = 2  # worker threads for submissions (writes serialise in SQLite)
    dispatch: bool = True  # run the dispatcher (off: the API only records jobs)
    results_dir: Path = Path("results")  # results files the dashboard's file tables read (GET /api/results/files)

    @property
    def db_url(self) -> str:
        """The SQLAlchemy URL in use (SQLite in `data_dir` unless `database_url` is set)."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'cenav.db').resolve()}"

    @property
    def trusted_hosts(self) -> list[str]:
        """`allowed_hosts` plus `public_host` (lower case, IPv6 literals in brackets)."""
        names = [*self.allowed_hosts, *([self.public_host] if self.public_host else [])]
        out = []
        for name in names:
            name = name.strip().lower()
            if ":" in name and not name.startswith("["):
                name = f"[{name}]"  # a bare IPv6 literal: the Host header brackets it
            if name and name not in out:
                out.append(name)
        return out

    @property
    def tracking_uri(self) -> str:
        """MLflow tracking URI the workers log to over HTTP."""
        return self.mlflow_uri or f"http://127.0.0.1:{self.mlflow_port}"

    @property
    def jobs_dir(self) -> Path:
        """Folder holding one sub-folder per job (log file, outputs)."""
        return (self.data_dir / "jobs").resolve()


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Settings read once from the environment."""
    return Settings()
