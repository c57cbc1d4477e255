"""A design typed in millimetres but labelled metres is stored with a warning the user sees."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

import service.http.api.topologies as topologies_api
from graphs.examples import paper_harness
from service.cli.main import main


def _typed_in_mm(name: str = "typed-in-mm") -> dict:
    doc = paper_harness().to_json_dict()
    segments = [{**s, "length": round(s["length"] * 1000)} for s in doc["segments"]]
    return {**doc, "name": name, "segments": segments}


def test_the_upload_answers_the_warnings(client: TestClient) -> None:
    r = client.post("/v1/topologies", json=_typed_in_mm())
    assert r.status_code == 201, r.text
    warnings = [w for w in r.json()["warnings"] if w.startswith("implausible length")]
    assert len(warnings) == 3 and any("typed in millimetres?" in w for w in warnings)
    assert client.get(f"/v1/topologies/{r.json()['id']}").json()["warnings"] == r.json()["warnings"]
    plain = client.post("/v1/topologies", json=paper_harness().to_json_dict())
    assert plain.json()["warnings"] == []


@pytest.mark.parametrize("query", ["", "?length_tol=0.01"])
def test_the_uniqueness_answer_carries_them_in_process_and_from_the_child(
    client: TestClient, monkeypatch: pytest.MonkeyPatch, query: str
) -> None:
    small = client.post("/v1/topologies", json=_typed_in_mm("small")).json()["id"]
    large = client.post("/v1/topologies", json=_typed_in_mm("large")).json()["id"]
    here = client.get(f"/v1/topologies/{small}/uniqueness{query}")
    monkeypatch.setattr(topologies_api, "CHILD_SEGMENTS", 1)  # every design is "large" now
    child = client.get(f"/v1/topologies/{large}/uniqueness{query}")
    assert here.status_code == child.status_code == 200
    assert here.json() == child.json()
    assert len(here.json()["warnings"]) == 3
    plain = client.post("/v1/topologies", json=paper_harness().to_json_dict()).json()["id"]
    assert client.get(f"/v1/topologies/{plain}/uniqueness").json()["warnings"] == []


def test_the_cli_prints_them(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "design.json"
    path.write_text(json.dumps(_typed_in_mm()))
    assert main(["topology", "show", str(path)]) == 0
    shown = capsys.readouterr().out
    assert shown.count("warning: implausible length") == 3
    assert main(["topology", "uniqueness", str(path)]) == 0
    unique = capsys.readouterr().out
    assert unique.count("warning: implausible length") == 3 and "typed in millimetres?" in unique
    assert main(["topology", "uniqueness", str(path), "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["warnings"]) == 3
