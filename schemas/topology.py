"""The harness design a customer uploads (``HarnessTopology``).

The minimal document is accepted exactly as written::

    {"name": "paper-fig2", "units": "m",
     "nodes": [{"id": "n0"}, {"id": "n1"}],
     "segments": [{"id": "s0", "from": "n0", "to": "n1", "length": 0.345}],
     "root": "n0"}

This module checks shape and types only (unknown fields, finite positive
lengths, the bounds of :mod:`schemas.bounds` on names, ids and features); the
structural rules that need the graph (dangling references, one component, a
leaf root, cycles, a total length that overflows) live in :mod:`graphs.topology`.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from schemas.bounds import Features, Identifier, Label, Name
from schemas.scene import DesignedRoute

__all__ = ["LENGTH_UNITS", "HarnessTopology", "TopologyNode", "TopologySegment"]

#: Length units a design may be written in, and their size in metres.
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "mm": 1e-3}

_STRICT = ConfigDict(extra="forbid", populate_by_name=True, frozen=True, strict=True)


class TopologyNode(BaseModel):
    """A node of the harness: a leaf (connector end), a branch point or an inliner."""

    model_config = _STRICT

    id: Identifier
    label: Label | None = Field(default=None, description="Human name, e.g. the KBL `Id` text")
    connector: Label | None = Field(default=None, description="Connector housed at this node")


class TopologySegment(BaseModel):
    """A wire bundle between two nodes; ``length`` is ``null`` when unknown."""

    model_config = _STRICT

    id: Identifier
    from_: Identifier = Field(alias="from")
    to: Identifier
    length: float | None = Field(
        gt=0, allow_inf_nan=False, description="In `units`; null = unknown"
    )
    length_tolerance: float | None = Field(
        default=None,
        ge=0,
        allow_inf_nan=False,
        description="In `units`: the built length may lie anywhere within `length` ± this "
        "(absolute, symmetric; KBL/VEC tolerances are read as the larger of their two limits); "
        "null = the service's LOOM_LENGTH_TOLERANCE_REL × `length`",
    )
    diameter: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    color: Label | None = None
    labels: list[Label] = Field(default_factory=list)
    features: Features = Field(default_factory=dict)


class HarnessTopology(BaseModel):
    """A harness design: its nodes, segments and (optionally) the root leaf."""

    model_config = _STRICT

    name: Name
    part_number: Name | None = Field(
        default=None,
        description="The harness's part number (KBL `Harness/Part_number`, VEC `PartNumber`); "
        "designs can be looked up by it",
    )
    units: Literal["m", "mm"] = "m"
    nodes: list[TopologyNode]
    segments: list[TopologySegment] = Field(json_schema_extra={"minItems": 1})
    root: Identifier | None = Field(
        default=None, description="A leaf node id; default: first leaf id"
    )
    routes: list[DesignedRoute] = Field(
        default_factory=list,
        description="Designed cable routes (centrelines, metres, world frame) for scenes",
    )

    def in_metres(self) -> HarnessTopology:
        """Return the same design with lengths, tolerances and diameters in metres."""
        if self.units == "m":
            return self
        scale = LENGTH_UNITS[self.units]
        segments = [
            s.model_copy(
                update={
                    "length": None if s.length is None else s.length * scale,
                    "length_tolerance": (
                        None if s.length_tolerance is None else s.length_tolerance * scale
                    ),
                    "diameter": None if s.diameter is None else s.diameter * scale,
                }
            )
            for s in self.segments
        ]
        return self.model_copy(update={"units": "m", "segments": segments})

    def to_json_dict(self) -> dict[str, Any]:
        """The wire form (``from`` spelt as on the wire, unset optionals left out)."""
        return self.model_dump(by_alias=True, exclude_defaults=True) | {
            "name": self.name,
            "units": self.units,
        }
