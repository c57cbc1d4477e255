"""schemathesis against the service's own OpenAPI document, on a large budget (not a test).

Run: ``.venv/bin/python bench/fuzz.py [--examples 100] [--seconds 1800]``.

Builds the app on a fresh SQLite database, stores the paper's harness, and runs every phase
of schemathesis (examples, coverage, fuzzing, stateful through the spec's ``links``) with
``--checks all`` in process (ASGI, no sockets). Prints one row per operation: examples
generated and the distinct failures by kind — server errors (5xx), responses off the spec
(schema, status, content type, headers), and the rest (``other``: an invalid request
accepted, a deleted resource still there, …) — then the first few failures in full.
Target: 0 in every column. Schema-valid requests refused (``positive_data_acceptance``) are
listed apart: JSON Schema cannot say that an image must decode or that a design's segments
must meet, so such a refusal is a finding only when its answer is not a 4xx problem naming
the field. The test suite runs the same with a small budget
(``tests/service/test_openapi_fuzz.py``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
from collections import Counter, defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import schemathesis  # noqa: E402
from fastapi import FastAPI  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402
from schemathesis.core.file_samples import FILE_SAMPLES  # noqa: E402
from schemathesis.engine import Status, events  # noqa: E402

from graphs.examples import paper_harness  # noqa: E402
from service.http.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402

__all__ = ["FuzzReport", "fuzz", "fuzz_app"]

PHASES = ["examples", "coverage", "fuzzing", "stateful"]
SERVER_ERROR = "server errors"
OFF_SPEC = "off spec"
OTHER = "other"
REFUSED_VALID = "refused valid"
#: The column of each check's failures.
KINDS = {
    "not_a_server_error": SERVER_ERROR,
    "response_schema_conformance": OFF_SPEC,
    "status_code_conformance": OFF_SPEC,
    "content_type_conformance": OFF_SPEC,
    "response_headers_conformance": OFF_SPEC,
    "allow_header_conformance": OFF_SPEC,
    "positive_data_acceptance": REFUSED_VALID,
}
COLUMNS = (SERVER_ERROR, OFF_SPEC, OTHER, REFUSED_VALID)
#: Seconds before a request counts as hung (generous: two cores, shared).
REQUEST_TIMEOUT_S = 60


@dataclass
class FuzzReport:
    """Examples and distinct failures per operation (``METHOD /path``) and kind."""

    examples: Counter[str] = field(default_factory=Counter)
    failures: dict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    messages: dict[str, list[str]] = field(default_factory=lambda: defaultdict(list))
    errors: list[str] = field(default_factory=list)
    #: Requests per phase (``fuzzing``, ``stateful``, …).
    phases: Counter[str] = field(default_factory=Counter)
    #: Stateful steps that followed a link with the values it names (``GetTopology``, …).
    links_followed: Counter[str] = field(default_factory=Counter)

    def count(self, kind: str) -> int:
        """Distinct failures of one kind (a column) over every operation."""
        return sum(per_kind[kind] for per_kind in self.failures.values())

    @property
    def findings(self) -> int:
        """What must be 0: every failure but a schema-valid request refused with a 4xx."""
        return sum(self.count(kind) for kind in COLUMNS[:3]) + len(self.errors)

    def table(self, *, details: int = 3) -> str:
        names = sorted(set(self.examples) | set(self.failures))
        width = max((len(n) for n in names), default=9)
        head = "".join(f"  {c:>13}" for c in COLUMNS)
        lines = [
            f"{'operation':<{width}}  {'examples':>8}{head}",
            f"{'target':<{width}}  "
            f"{'≥ 100':>8}" + "".join(f"  {t:>13}" for t in ("0", "0", "0", "4xx only")),
        ]
        for name in names:
            cells = "".join(f"  {self.failures[name][c]:>13}" for c in COLUMNS)
            lines.append(f"{name:<{width}}  {self.examples[name]:>8}{cells}")
        for name in names:
            lines.extend(f"  {name}: {m}" for m in self.messages.get(name, [])[:details])
        lines.extend(f"  error: {e}" for e in self.errors)
        lines.append(f"requests by phase: {dict(self.phases)}")
        lines.append(f"links followed: {dict(self.links_followed)}")
        return "\n".join(lines)


@contextmanager
def fuzz_app(folder: Path | None = None, **overrides: object) -> Iterator[FastAPI]:
    """A running app on a fresh SQLite database, with the paper's harness stored."""
    folder = folder or Path(tempfile.mkdtemp(prefix="loom-fuzz-"))
    settings = Settings(
        database_url=f"sqlite:///{folder / 'loom.db'}",
        data_dir=folder,
        **{"workers": 1, "max_upload_mb": 1, **overrides},  # type: ignore[arg-type]
    )
    app = create_app(settings)
    logger = logging.getLogger("loom")
    level = logger.level
    logger.setLevel(logging.WARNING)  # one access line per request would drown the table
    try:
        with TestClient(app) as client:  # runs the lifespan: migrations, workers
            client.post("/v1/topologies", json=paper_harness().to_json_dict())
            # the first image job starts the worker processes (seconds): not inside a request
            # the fuzzer times, and it leaves a result with an overlay to fetch
            client.post("/v1/instances", files={"image": ("one.png", FILE_SAMPLES["png"])})
            yield app
    finally:
        logger.setLevel(level)


def fuzz(
    app: FastAPI,
    *,
    examples: int,
    seconds: int | None = None,
    seed: int | None = None,
    phases: list[str] | None = None,
    stateful_steps: int | None = None,
    path_regex: str | None = None,
) -> FuzzReport:
    """Run schemathesis's phases with every check against ``app``; tally per operation."""
    config = schemathesis.Config(seed=seed, max_time=seconds)
    project = config.projects.override
    project.checks.update(included_check_names=["all"])
    project.phases.update(phases=phases or PHASES)
    project.generation.update(max_examples=examples, deterministic=seed is not None)
    project.update(request_timeout=REQUEST_TIMEOUT_S)
    if stateful_steps is not None:
        project.phases.stateful.max_steps = stateful_steps
    schema = schemathesis.openapi.from_asgi("/openapi.json", app, config=config)
    if path_regex is not None:
        schema = schema.include(path_regex=path_regex)
    report = FuzzReport()
    seen: set[tuple[str, str, str]] = set()
    for event in schemathesis.engine.from_schema(schema).execute():
        if isinstance(event, events.NonFatalError | events.FatalError):
            report.errors.append(str(getattr(event, "info", None) or event))
        if not isinstance(event, events.ScenarioFinished):
            continue
        recorder = event.recorder
        for node in recorder.cases.values():
            report.examples[_label(node.value)] += 1
            report.phases[event.phase.value] += 1
            if node.transition is not None and node.is_transition_applied:
                report.links_followed[node.transition.id] += 1
        for case_id, checks in recorder.checks.items():
            case = recorder.cases[case_id].value
            for check in checks:
                if check.status != Status.FAILURE or check.failure_info is None:
                    continue
                failure = check.failure_info.failure
                key = (_label(case), check.name, failure.title)
                if key in seen:
                    continue
                seen.add(key)
                interaction = recorder.interactions.get(case_id)
                response = interaction.response if interaction else None
                kind = KINDS.get(check.name, OTHER)
                if kind == REFUSED_VALID and not _names_a_field(response):
                    kind = OTHER
                report.failures[key[0]][kind] += 1
                answer = (
                    f"{response.status_code} {response.content[:300]!r}" if response else "none"
                )
                meta = case.meta.phase.data if case.meta else None
                how = getattr(meta, "description", None)
                report.messages[key[0]].append(
                    f"{check.name}: {failure.title} ({how}); sent {case.media_type} "
                    f"query={case.query!r} body={str(case.body)[:300]!r}; answer {answer}"
                )
    return report


def _names_a_field(response: schemathesis.Response | None) -> bool:
    """A 4xx problem+json body that says which field it refuses."""
    if response is None or not 400 <= response.status_code < 500:
        return False
    try:
        body = json.loads(response.content)
    except ValueError:
        return False
    return isinstance(body, dict) and bool(body.get("field") or body.get("errors"))


def _label(case: schemathesis.Case) -> str:
    return f"{case.operation.method.upper()} {case.operation.path}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=100, help="examples per operation")
    parser.add_argument("--seconds", type=int, default=1800, help="stop after this long")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--phases", default=",".join(PHASES))
    parser.add_argument("--paths", default=None, help="only paths matching this regex")
    args = parser.parse_args()
    with fuzz_app() as app:
        report = fuzz(
            app,
            examples=args.examples,
            seconds=args.seconds,
            seed=args.seed,
            phases=args.phases.split(","),
            path_regex=args.paths,
        )
    print(report.table())
    return 1 if report.findings else 0


if __name__ == "__main__":
    raise SystemExit(main())
