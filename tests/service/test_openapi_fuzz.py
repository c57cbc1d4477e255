"""schemathesis against our own OpenAPI document, every check on, the stateful phase
following the spec's links: no server error, no response off the spec, no invalid request
accepted, and a schema-valid request refused only with a 4xx problem naming its field.

A small, seeded budget (the large one is ``bench/fuzz.py``), on SQLite.
"""

from __future__ import annotations

import pytest

from bench.fuzz import COLUMNS, REFUSED_VALID, fuzz, fuzz_app


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory):
    with fuzz_app(tmp_path_factory.mktemp("fuzz")) as app:
        return fuzz(app, examples=4, seed=18, phases=["fuzzing", "stateful"], stateful_steps=4)


def test_every_operation_is_exercised(report) -> None:
    assert len(report.examples) >= 22, report.table()
    assert all(n > 0 for n in report.examples.values())
    assert report.phases["stateful"] > 0, report.table()  # the spec's links make a state machine


@pytest.mark.parametrize("kind", [c for c in COLUMNS if c != REFUSED_VALID])
def test_no_findings(report, kind: str) -> None:
    assert report.count(kind) == 0, report.table(details=10)
    assert not report.errors, report.table(details=10)
