"""robot_profiles.tracking_error_m: the tracking error measured once, off the request path.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("robot_profiles") as batch:
        batch.add_column(sa.Column("tracking_error_m", sa.Float, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("robot_profiles") as batch:
        batch.drop_column("tracking_error_m")
