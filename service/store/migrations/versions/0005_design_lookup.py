"""Designs carry their part number (indexed with the name) and each version its content hash.

``topologies.part_number`` and the per-tenant indexes on name and part number serve
``GET /v1/topologies?name=…&part_number=…``; ``topology_versions.content_hash`` makes an upload
of an already stored design answer that version (versions stored before stay null: a repeat
upload of one of them is stored once more, and from then on answers that new version).

Revision ID: 0005
Revises: 0004
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("topologies") as batch:
        batch.add_column(sa.Column("part_number", sa.String(256), nullable=True))
    op.create_index("ix_topologies_tenant_name", "topologies", ["tenant", "name"])
    op.create_index("ix_topologies_tenant_part_number", "topologies", ["tenant", "part_number"])
    with op.batch_alter_table("topology_versions") as batch:
        batch.add_column(sa.Column("content_hash", sa.String(64), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("topology_versions") as batch:
        batch.drop_column("content_hash")
    op.drop_index("ix_topologies_tenant_part_number", table_name="topologies")
    op.drop_index("ix_topologies_tenant_name", table_name="topologies")
    with op.batch_alter_table("topologies") as batch:
        batch.drop_column("part_number")
