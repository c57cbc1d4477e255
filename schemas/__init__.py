"""Wire contracts of Loom: pydantic v2 models, no numpy and no I/O.

Every other layer imports from here; nothing here imports from the other layers.
"""

from schemas.errors import (
    InvalidGraph,
    InvalidTopology,
    LoomError,
    NotATree,
    SolutionSpaceTooLarge,
    Unmatchable,
    UnsupportedFormat,
)
from schemas.problems import FieldProblem, ProblemDetail
from schemas.topology import HarnessTopology, TopologyNode, TopologySegment

__all__ = [
    "FieldProblem",
    "HarnessTopology",
    "InvalidGraph",
    "InvalidTopology",
    "LoomError",
    "NotATree",
    "ProblemDetail",
    "SolutionSpaceTooLarge",
    "TopologyNode",
    "TopologySegment",
    "Unmatchable",
    "UnsupportedFormat",
]
