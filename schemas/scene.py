"""The scene route network of many views ([CVF-DLO]_ §III-B, §III-C) and its identification.

A *scene* is what a pose-aware camera saw of a cabin from several viewpoints. Its network is
made from the images only: each view's skeleton paths projected onto the cable-laying
surfaces (*path3Ds*, fitted with cubic B-splines), merged across overlapping views, with the
End Pairs of every view carried to the merged paths; the route search of [CVF-DLO]_
Algorithm 1 over the whole scene gives the *candidate routes*. The design (``DesignedRoute``)
is used only afterwards, to say which candidate is which designed cable and where it leaves its
design.

Units are metres, in the world frame of the camera poses. The equation numbers in the
class docstrings (Eq. 7 the pairing cost C_P, Eq. 9 the B-spline) are those of [CVF-DLO]_.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "BSpline",
    "CableIdentification",
    "CandidateRoute",
    "DesignedRoute",
    "DeviationProfile",
    "Excursion",
    "Path3D",
    "Point3",
    "SceneEnd",
    "SceneEndPair",
    "SceneNetwork",
    "SceneResult",
    "ViewReport",
]

_STRICT = ConfigDict(extra="forbid", populate_by_name=True, frozen=True)

#: A point ``[x, y, z]`` in metres.
Point3 = Annotated[
    list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=3, max_length=3)
]


class DesignedRoute(BaseModel):
    """One designed cable: its centreline and its terminals (LABD ``W0x_y.json``)."""

    model_config = _STRICT

    id: str = Field(min_length=1)
    polyline: list[Point3] = Field(min_length=2, description="Centreline, metres, world frame")
    terminals: list[Point3] = Field(
        default_factory=list, max_length=2, description="The cable's two ends (connectors)"
    )


class BSpline(BaseModel):
    """A clamped (quasi-uniform) B-spline ``C(u) = Σ P_i N_{i,k}(u)`` (Eq. 9)."""

    model_config = _STRICT

    degree: int = Field(ge=1)
    knots: list[float]
    control_points: list[Point3]


class SceneEnd(BaseModel):
    """An end of a (merged) path3D."""

    model_config = _STRICT

    id: str
    path: str
    side: Literal[0, 1]
    position: Point3
    free: bool = Field(description="No End Pair: a route may start or stop here")
    views: list[str] = Field(description="Views whose path ends were carried to this end")


class SceneEndPair(BaseModel):
    """An End Pair between two scene ends, from the views that paired them."""

    model_config = _STRICT

    a: str
    b: str
    cost: float = Field(description="Least pairing cost C_P (Eq. 7) over the views")
    views: list[str]


class Path3D(BaseModel):
    """A path3D: a cable stretch seen in one or more views, on the laying surfaces."""

    model_config = _STRICT

    id: str
    views: list[str] = Field(description="Views whose paths were merged into this one")
    length: float = Field(ge=0, description="Metres, along the fitted curve")
    polyline: list[Point3] = Field(description="The B-spline sampled every ~5 mm")
    spline: BSpline
    ends: list[str] = Field(min_length=2, max_length=2)


class CandidateRoute(BaseModel):
    """A route of Algorithm 1 over the scene: free end → paths and End Pairs → free end."""

    model_config = _STRICT

    id: str
    ends: list[str] = Field(min_length=2, max_length=2)
    paths: list[str] = Field(description="Path3D ids in walking order (one may repeat)")
    reversed: list[bool] = Field(description="Whether each path is walked from end 1 to end 0")
    length: float = Field(ge=0)
    polyline: list[Point3]


class ViewReport(BaseModel):
    """What became of one view: its paths, how many rays hit a surface, or why it failed."""

    model_config = _STRICT

    name: str
    paths: int = Field(ge=0, description="Skeleton paths in the image")
    path3ds: int = Field(ge=0, description="Path3Ds made from them")
    hit_fraction: float = Field(ge=0, le=1, description="Path pixels whose ray met a surface")
    problem: str | None = Field(default=None, description="Why the view was left out, if it was")


class SceneNetwork(BaseModel):
    """The scene route network: path3Ds, their ends, End Pairs and every candidate route."""

    model_config = _STRICT

    views: list[ViewReport]
    surface: str = Field(description="ribbon, cylinder, plane, mesh file name, or none")
    path3ds: list[Path3D]
    ends: list[SceneEnd]
    end_pairs: list[SceneEndPair]
    routes: list[CandidateRoute]
    truncated: bool = Field(
        default=False, description="The route search hit its limit: a greedy subset is shown"
    )


class Excursion(BaseModel):
    """A stretch of a designed cable where the route is farther than the tolerance."""

    model_config = _STRICT

    start: float = Field(ge=0, description="Arc length along the design, metres")
    stop: float = Field(ge=0)
    max_distance: float = Field(ge=0, description="Metres")


class DeviationProfile(BaseModel):
    """Distance from the designed centreline to the route, along the design."""

    model_config = _STRICT

    s: list[float] = Field(description="Arc length along the designed centreline, metres")
    distance: list[float] = Field(description="Distance to the nearest route point, metres")
    tolerance: float = Field(description="Where the profile counts as leaving the design")
    excursions: list[Excursion]


class CableIdentification(BaseModel):
    """Which candidate route a designed cable is, and how far it is from its design."""

    model_config = _STRICT

    cable: str
    route: str | None = Field(description="Candidate route id; null when none was assigned")
    identified: bool = Field(
        description="The route lies within the tolerance of at least `coverage_required` of "
        "the designed centreline, and no other cable has it"
    )
    coverage: float = Field(ge=0, le=1, description="Fraction of the design within tolerance")
    terminal_distance: list[float] = Field(
        default_factory=list, description="Route ends to the designed terminals, metres"
    )
    error_median: float | None = Field(description="Route → design distance, metres (Fig. 8)")
    error_p90: float | None
    deviation: DeviationProfile | None


class SceneResult(BaseModel):
    """What ``POST /v1/scenes`` answers: the network, and the identification when designed."""

    model_config = _STRICT

    network: SceneNetwork
    identification: list[CableIdentification] | None = None
    cables_designed: int = 0
    cables_identified: int = 0
