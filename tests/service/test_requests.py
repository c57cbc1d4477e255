"""Typed job requests keep the stored JSON shape, so rows written before still run."""

from __future__ import annotations

from service.jobs.requests import (
    BRANCHED,
    MATCH_VIEWS,
    MAX_HIDDEN,
    SEGMENT_BRANCHED,
    VIEWS,
    InstancesRequest,
    K,
    MatchOptions,
    MatchRequest,
    SampleMatchRequest,
    SceneRequest,
    SceneSurfaceFile,
    SceneViewFiles,
)


def test_match_request_is_stored_as_before_and_reads_back() -> None:
    graph = {"nodes": [], "segments": []}
    request = MatchRequest(graph=graph, options=MatchOptions(k=5, view="partial", max_hidden=1))
    stored = request.to_json()
    assert stored == {"graph": graph, "k": 5, "view": "partial", "max_hidden": 1}
    assert list(stored) == ["graph", "k", "view", "max_hidden"]
    assert MatchRequest.from_json(stored) == request
    assert request.options.partial is True


def test_absent_keys_take_the_defaults() -> None:
    options = MatchRequest.from_json({"graph": {}}).options
    assert (options.k, options.view, options.max_hidden) == (K.default, "auto", MAX_HIDDEN.default)
    assert (K.default, MAX_HIDDEN.default) == (3, 2)
    assert options.partial is None
    assert SampleMatchRequest.from_json({}) == SampleMatchRequest()


def test_sample_match_request_has_a_calibration_only_with_a_station() -> None:
    plain = SampleMatchRequest(mask_source="color")
    assert plain.to_json() == {"k": 3, "view": "auto", "max_hidden": 2, "mask_source": "color"}
    station = SampleMatchRequest(mask_source=None, calibration={"fx": 1.0})
    stored = station.to_json()
    assert list(stored) == ["k", "view", "max_hidden", "mask_source", "calibration"]
    assert SampleMatchRequest.from_json(stored) == station


def test_scene_and_instances_requests_are_stored_as_before() -> None:
    scene = SceneRequest(
        views=(SceneViewFiles(name="a", image="view0/image", pose="view0/pose", mask=None),),
        surfaces=(SceneSurfaceFile(name="m.obj", file="mesh0"),),
        surface="mesh",
        principal_point="file",
    )
    assert scene.to_json() == {
        "views": [{"name": "a", "image": "view0/image", "pose": "view0/pose", "mask": None}],
        "surfaces": [{"name": "m.obj", "file": "mesh0"}],
        "surface": "mesh",
        "principal_point": "file",
        "routes": None,
    }
    assert SceneRequest.from_json(scene.to_json()) == scene
    assert InstancesRequest(branched=False).to_json() == {"branched": False}


def test_instances_requests_default_to_auto_and_read_old_rows() -> None:
    assert InstancesRequest().to_json() == {"branched": "auto"}
    for stored in ({"branched": True}, {"branched": False}, {"branched": "auto"}):
        assert InstancesRequest.from_json(stored).to_json() == stored
    assert InstancesRequest.from_json({}) == InstancesRequest(branched="auto")
    assert {SEGMENT_BRANCHED[name] for name in BRANCHED} == {"auto", True, False}


def test_a_scene_request_without_options_takes_the_defaults() -> None:
    read = SceneRequest.from_json({"views": [{"name": "a", "image": "i", "pose": "p"}]})
    assert read.views == (SceneViewFiles(name="a", image="i", pose="p", mask=None),)
    assert (read.surfaces, read.surface, read.principal_point, read.routes) == (
        (),
        "ribbon",
        "file",
        None,
    )


def test_views_are_the_matcher_views() -> None:
    assert VIEWS == ("auto", "full", "partial")
    assert [MATCH_VIEWS[v] for v in VIEWS] == [None, False, True]
