"""Alembic environment: migrates the URL given by the caller (or `-x url=...`)."""

from __future__ import annotations

import logging.config

from alembic import context

from server.db.models import Base
from server.db.session import make_engine, writing

config = context.config
if config.config_file_name and config.attributes.get("configure_logger", True):
    logging.config.fileConfig(config.config_file_name, disable_existing_loggers=False)

url = context.get_x_argument(as_dictionary=True).get("url") or config.get_main_option("sqlalchemy.url")
target_metadata = Base.metadata


def run_offline() -> None:
    """Emit SQL without a connection (`alembic upgrade head --sql`)."""
    context.configure(url=url, target_metadata=target_metadata, literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    """Migrate a live database, holding SQLite's write lock from the start (`writing`): a
    migration reads the schema, then changes it, while detached workers may be writing."""
    engine = make_engine(url)
    with writing(engine).connect() as connection:
        context.configure(
            connection=connection, target_metadata=target_metadata, render_as_batch=True
        )
        with context.begin_transaction():
            context.run_migrations()
    engine.dispose()


if context.is_offline_mode():
    run_offline()
else:
    run_online()
