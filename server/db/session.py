"""Engine and session factory: SQLite in WAL mode by default, PostgreSQL by URL."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

from cenav.json_safe import map_non_finite

__all__ = ["make_engine", "make_session_factory", "make_write_session_factory", "postgres_json", "upgrade_schema",
           "writing"]

_SQLITE_BUSY_TIMEOUT_MS = 30_000  # API and worker processes write the same file
_WRITES = "cenav_writes"  # execution option of the engine behind writing sessions


def make_engine(url: str) -> Engine:
    """An engine for `url`; SQLite gets WAL journaling and a busy timeout on every connection.

    On SQLite the engine, not the driver, begins each transaction. Python's sqlite3 module
    issues BEGIN only before the first INSERT/UPDATE/DELETE, so a transaction's reads ran
    outside it. Two transactions could then read the same "queued", and the later write won:
    an experiment's cancel overwritten by its table fill of the same instant. A transaction
    of a writing session (`make_write_session_factory`) begins with BEGIN IMMEDIATE. It takes
    the database's one write lock before its first read, so what it read still holds when it
    writes (PostgreSQL gets the same from `SELECT ... FOR UPDATE`). Reading sessions begin a
    deferred transaction, which in WAL mode never waits for a writer.
    """
    if url.startswith("sqlite"):
        path = url.split("///", 1)[-1]
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30})

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn, _record) -> None:  # type: ignore[no-untyped-def]
            dbapi_conn.isolation_level = None  # the driver begins nothing: `_sqlite_begin` does
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.execute(f"PRAGMA busy_timeout={_SQLITE_BUSY_TIMEOUT_MS}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.close()

        @event.listens_for(engine, "begin")
        def _sqlite_begin(conn) -> None:  # type: ignore[no-untyped-def]
            options = conn.get_execution_options()
            if options.get("isolation_level") == "AUTOCOMMIT":  # VACUUM, PRAGMA foreign_keys=OFF
                return
            conn.exec_driver_sql("BEGIN IMMEDIATE" if options.get(_WRITES) else "BEGIN")

        return engine
    return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20, json_serializer=postgres_json)


_INF = "__cenav_infinity__"  # stands for +inf between the walk and the text; never stored


def postgres_json(value: Any) -> str:
    """JSON text of `value` that PostgreSQL's json type accepts. Python writes an infinite
    float as `Infinity` and NaN as `NaN`, which PostgreSQL refuses (a 500 when a robot
    profile had the accepted `.inf` acceleration limit): ±inf is written as ±1e999, which
    Python's json reads back as ±inf, and NaN as null."""
    try:
        return json.dumps(value, allow_nan=False)
    except ValueError:  # a non-finite float somewhere: the slow path
        pass

    finite = map_non_finite(value, lambda x: None if math.isnan(x) else (_INF if x > 0 else f"-{_INF}"))
    return json.dumps(finite).replace(f'"{_INF}"', "1e999").replace(f'"-{_INF}"', "-1e999")


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions that keep loaded attributes after commit (objects are handed to the API layer)."""
    return sessionmaker(engine, expire_on_commit=False)


def writing(engine: Engine) -> Engine:
    """`engine` for read-check-write transactions: on SQLite each begins with the write lock
    (BEGIN IMMEDIATE, see `make_engine`); elsewhere it is `engine` as it is."""
    return engine.execution_options(**{_WRITES: True})


def make_write_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions of `writing(engine)`: the store's transactions that write."""
    return sessionmaker(writing(engine), expire_on_commit=False)


def upgrade_schema(url: str) -> None:
    """Run the Alembic migrations shipped in `server/migrations` up to `head` on `url`."""
    from alembic import command
    from alembic.config import Config

    here = Path(__file__).resolve().parent.parent
    cfg = Config(str(here / "alembic.ini"))
    cfg.set_main_option("script_location", str(here / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    cfg.attributes["configure_logger"] = False
    command.upgrade(cfg, "head")
