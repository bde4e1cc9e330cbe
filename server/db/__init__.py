"""Job state in SQL: models, engine/session factory and the store (SQLite or PostgreSQL)."""
