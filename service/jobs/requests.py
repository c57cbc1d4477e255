"""Job requests as types: each kind's options declared once, with their defaults and limits.

A job's request is stored as JSON in its row (``jobs.request``) so a worker in another
process can run it, or run it again; these classes are that JSON with names and types.
``to_json()`` gives the stored shape (the keys and their order as they always were, so rows
written before stay readable) and ``from_json()`` reads a stored request back, taking the
default for a key that is absent. The limits (:data:`K`, :data:`MAX_HIDDEN`) are enforced
at the edges that take the values from a person: the HTTP query parameters
(:mod:`service.http.api.matches`) and the ``loom match`` arguments (:mod:`service.cli.main`)
use these declarations rather than writing the numbers again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

__all__ = [
    "BRANCHED",
    "MATCH_VIEWS",
    "MAX_HIDDEN",
    "SAMPLE_MASK_SOURCES",
    "SEGMENT_BRANCHED",
    "SURFACES",
    "VIEWS",
    "Bound",
    "Branched",
    "InstancesRequest",
    "K",
    "MatchOptions",
    "MatchRequest",
    "PrincipalPoint",
    "SampleMatchRequest",
    "SceneRequest",
    "SceneSurfaceFile",
    "SceneViewFiles",
    "Surface",
    "View",
]


@dataclass(frozen=True, slots=True)
class Bound:
    """An integer option: its default and inclusive limits."""

    default: int  # the value when none is given
    low: int  # the smallest value accepted
    high: int  # the largest value the HTTP API accepts (the CLI takes any above ``low``)


#: ``k``: alternatives to rank besides the best assignment.
K = Bound(default=3, low=0, high=50)
#: ``max_hidden``: partial views, unseen-branch nodes one observed chain may pass.
MAX_HIDDEN = Bound(default=2, low=0, high=10)

#: ``view``: ``auto`` (full view if the graph is the design as seen, else partial),
#: ``full`` or ``partial``.
View = Literal["auto", "full", "partial"]
#: ``view`` → the matcher's ``partial`` argument.
MATCH_VIEWS: dict[str, bool | None] = {"auto": None, "full": False, "partial": True}
#: The ``view`` values, in the order the CLI lists them.
VIEWS: tuple[str, ...] = tuple(MATCH_VIEWS)

#: Mask sources a sample match accepts (``None``: the station's, else by the parts sent);
#: ``model`` is the shipped cable segmenter, or the ONNX file sent as the part ``model``.
SAMPLE_MASK_SOURCES = ("given", "background", "color", "model")

#: ``branched``: ``auto`` (the instance method decides at each junction whether it is a
#: crossing of two cables or a bifurcation of a harness), ``yes`` or ``no`` (an override for
#: the whole image).
Branched = Literal["auto", "yes", "no"]
#: ``branched`` → the ``branched`` argument of ``perception.instances.segment_instances``.
SEGMENT_BRANCHED: dict[str, bool | Literal["auto"]] = {"auto": "auto", "yes": True, "no": False}
#: The ``branched`` values, in the order the CLI lists them.
BRANCHED: tuple[str, ...] = tuple(SEGMENT_BRANCHED)

#: A scene's laying surface: designed-route ribbons, the LABD cylinder, none, uploaded meshes.
Surface = Literal["ribbon", "cylinder", "none", "mesh"]
SURFACES: tuple[str, ...] = ("ribbon", "cylinder", "none", "mesh")
#: Where a scene view's principal point comes from: its pose file, or the image centre.
PrincipalPoint = Literal["file", "center"]


@dataclass(frozen=True, slots=True)
class MatchOptions:
    """How to match: the options every match kind shares (not checked against the limits
    here; the HTTP API and the CLI check them)."""

    k: int = K.default  # alternatives to rank
    view: View = "auto"  # one of :data:`VIEWS`
    max_hidden: int = MAX_HIDDEN.default  # see :data:`MAX_HIDDEN`

    @property
    def partial(self) -> bool | None:
        """The matcher's ``partial`` argument for :attr:`view`."""
        return MATCH_VIEWS[self.view]

    def to_json(self) -> dict[str, Any]:
        """The stored keys ``k``, ``view``, ``max_hidden``."""
        return {"k": self.k, "view": self.view, "max_hidden": self.max_hidden}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> MatchOptions:
        """The options of a stored request; the default for each absent key."""
        return cls(
            k=data.get("k", K.default),
            view=data.get("view", "auto"),
            max_hidden=data.get("max_hidden", MAX_HIDDEN.default),
        )


@dataclass(frozen=True, slots=True)
class MatchRequest:
    """A ``match`` job: an observed graph (Loom JSON) to match against the job's design."""

    KIND: ClassVar[str] = "match"

    graph: dict[str, Any]  # the observed graph, as validated and dumped by alias
    options: MatchOptions = field(default_factory=MatchOptions)

    def to_json(self) -> dict[str, Any]:
        """``{"graph", "k", "view", "max_hidden"}``."""
        return {"graph": self.graph, **self.options.to_json()}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> MatchRequest:
        """A stored ``match`` request."""
        return cls(graph=data["graph"], options=MatchOptions.from_json(data))


@dataclass(frozen=True, slots=True)
class SampleMatchRequest:
    """A ``sample_match`` job: its uploads are the job's files (a stereo sample or an image)."""

    KIND: ClassVar[str] = "sample_match"

    options: MatchOptions = field(default_factory=MatchOptions)
    mask_source: str | None = None  # one of :data:`SAMPLE_MASK_SOURCES`; None: by the parts
    calibration: dict[str, Any] | None = None  # the station's, when a station was named

    def to_json(self) -> dict[str, Any]:
        """``{"k", "view", "max_hidden", "mask_source"}``, and ``calibration`` with a station."""
        out = {**self.options.to_json(), "mask_source": self.mask_source}
        if self.calibration is not None:
            out["calibration"] = self.calibration
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SampleMatchRequest:
        """A stored ``sample_match`` request."""
        return cls(
            options=MatchOptions.from_json(data),
            mask_source=data.get("mask_source"),
            calibration=data.get("calibration"),
        )


@dataclass(frozen=True, slots=True)
class InstancesRequest:
    """An ``instances`` job (run only inside its request: its images are not kept)."""

    KIND: ClassVar[str] = "instances"

    #: ``segment_instances``'s ``branched`` (a value of :data:`SEGMENT_BRANCHED`): stored as
    #: it always was, ``true``/``false``, or ``"auto"``
    branched: bool | Literal["auto"] = "auto"

    def to_json(self) -> dict[str, Any]:
        """``{"branched"}``."""
        return {"branched": self.branched}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> InstancesRequest:
        """A stored ``instances`` request; rows from before ``auto`` hold ``true``/``false``."""
        return cls(branched=data.get("branched", "auto"))


@dataclass(frozen=True, slots=True)
class SceneViewFiles:
    """Which stored files are one scene view's photo, pose and (optional) mask."""

    name: str  # the view's name (its image's file stem, made unique)
    image: str  # the job file of its photo
    pose: str  # the job file of its HoloLens/Unity pose
    mask: str | None  # the job file of its mask; None: the colour rule


@dataclass(frozen=True, slots=True)
class SceneSurfaceFile:
    """An uploaded laying-surface mesh: its file name (the format) and its job file."""

    name: str
    file: str


@dataclass(frozen=True, slots=True)
class SceneRequest:
    """A ``scene`` job: the manifest of its uploaded files and the options."""

    KIND: ClassVar[str] = "scene"

    views: tuple[SceneViewFiles, ...]
    surfaces: tuple[SceneSurfaceFile, ...]
    surface: str  # one of :data:`SURFACES`
    principal_point: str  # ``file`` or ``center`` (:data:`PrincipalPoint`)
    routes: Any = None  # the designed routes as sent (JSON), checked by the scene kind

    def to_json(self) -> dict[str, Any]:
        """``{"views": [{"name", "image", "pose", "mask"}], "surfaces": [{"name", "file"}],
        "surface", "principal_point", "routes"}``."""
        return {
            "views": [
                {"name": v.name, "image": v.image, "pose": v.pose, "mask": v.mask}
                for v in self.views
            ],
            "surfaces": [{"name": s.name, "file": s.file} for s in self.surfaces],
            "surface": self.surface,
            "principal_point": self.principal_point,
            "routes": self.routes,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SceneRequest:
        """A stored ``scene`` request; the default for each absent key (``ribbon``, ``file``)."""
        return cls(
            views=tuple(
                SceneViewFiles(v["name"], v["image"], v["pose"], v.get("mask"))
                for v in data.get("views", [])
            ),
            surfaces=tuple(
                SceneSurfaceFile(s["name"], s["file"]) for s in data.get("surfaces", [])
            ),
            surface=data.get("surface", "ribbon"),
            principal_point=data.get("principal_point", "file"),
            routes=data.get("routes"),
        )
