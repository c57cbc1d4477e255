"""Camera stations with versions; jobs and results record the station version used.

Revision ID: 0002
Revises: 0001
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from service.store.db import UTCDateTime

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "stations",
        sa.Column("id", sa.String(36), primary_key=True),
        sa.Column("tenant", sa.String(100), nullable=False),
        sa.Column("name", sa.String(500), nullable=False),
        sa.Column("latest_version", sa.Integer(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("deleted_at", UTCDateTime(), nullable=True),
    )
    op.create_index("ix_stations_tenant", "stations", ["tenant"])
    op.create_table(
        "station_versions",
        sa.Column("station_id", sa.String(36), sa.ForeignKey("stations.id"), primary_key=True),
        sa.Column("version", sa.Integer(), primary_key=True),
        sa.Column("calibration", sa.JSON(), nullable=False),
        sa.Column("mask_source", sa.String(20), nullable=False),
        sa.Column("background_png", sa.LargeBinary(), nullable=True),
        sa.Column("created_at", UTCDateTime(), nullable=False),
    )
    for table in ("jobs", "results"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("station_id", sa.String(36), nullable=True))
            batch.add_column(sa.Column("station_version", sa.Integer(), nullable=True))


def downgrade() -> None:
    for table in ("jobs", "results"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("station_version")
            batch.drop_column("station_id")
    op.drop_table("station_versions")
    op.drop_table("stations")
