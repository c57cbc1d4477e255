"""Request ids, structured JSON logs, Prometheus metrics — one middleware for all three.

Every response carries ``X-Request-ID`` (the caller's, if it sent a sane one,
else a new one); every request is logged as one JSON line (method, route,
status, milliseconds, tenant, request id, the query with any ``key`` scrubbed — never a
key: the viewer's links may carry one as ``?key=…``). Routes outside the API (``/docs``,
``/openapi.json``, the docs' and viewer's assets) are logged by their path template too;
only a path no route serves is ``unmatched``. Metrics live in a
registry per app, so several apps in one process (tests) do not collide.

Request counts and job states are kept per tenant; :meth:`Metrics.render` shows a
caller its own tenant's, and an admin (see :mod:`~service.http.middleware.tenants`)
the whole service's, with the match and perception durations beside them.
"""

from __future__ import annotations

import json
import logging
import re
import sys
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from typing import Any
from urllib.parse import parse_qsl, urlencode

import fastapi.routing
from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import GaugeMetricFamily, Metric
from prometheus_client.registry import Collector

from service.jobs.request_ids import bind_request_id, release_request_id

__all__ = [
    "SECRET_PARAMS",
    "JsonFormatter",
    "Metrics",
    "Observability",
    "configure_logging",
    "scrubbed_query",
]

_SANE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
#: Query parameters whose values never reach the log.
SECRET_PARAMS = frozenset({"key"})
_SCRUBBED = "[scrubbed]"
log = logging.getLogger("loom.access")


class JsonFormatter(logging.Formatter):
    """One JSON object per line: time, level, logger, message and any ``extra`` fields."""

    _STANDARD = set(vars(logging.LogRecord("", 0, "", 0, "", (), None))) | {"message"}

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "time": self.formatTime(record, "%Y-%m-%dT%H:%M:%S"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        out.update({k: v for k, v in vars(record).items() if k not in self._STANDARD})
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def configure_logging(level: str = "INFO") -> None:
    """Send Loom's logs to stderr as JSON lines (idempotent)."""
    root = logging.getLogger("loom")
    if any(isinstance(h.formatter, JsonFormatter) for h in root.handlers):
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonFormatter())
    root.addHandler(handler)
    root.setLevel(level)
    root.propagate = False


#: ``tenant → {state: count}``, or ``None → the whole service's``.
JobStates = Callable[[str | None], dict[str, int]]
#: ``tenant → jobs waiting``, or ``None → the whole service's``.
QueueLength = Callable[[str | None], int]


class Metrics:
    """The app's Prometheus metrics: request metrics by tenant, work durations, job states."""

    def __init__(self, job_states: JobStates, queue: QueueLength) -> None:
        self.job_states = job_states
        self.queue = queue
        self.by_tenant = CollectorRegistry()
        self.requests = Counter(
            "loom_http_requests_total",
            "HTTP requests by route and status",
            ["method", "route", "status", "tenant"],
            registry=self.by_tenant,
        )
        self.latency = Histogram(
            "loom_http_request_duration_seconds",
            "HTTP request latency by route",
            ["method", "route", "tenant"],
            buckets=(0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30),
            registry=self.by_tenant,
        )
        self.registry = CollectorRegistry()  # the service's own: work durations
        self.match_seconds = Histogram(
            "loom_match_duration_seconds",
            "Time to match an observed graph against a design",
            buckets=(0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10, 60),
            registry=self.registry,
        )
        self.perception_seconds = Histogram(
            "loom_perception_duration_seconds",
            "Time to turn images into an observed graph",
            buckets=(0.01, 0.05, 0.1, 0.5, 1, 5, 10, 60),
            registry=self.registry,
        )

    def render(self, tenant: str | None) -> bytes:
        """The exposition text for ``tenant``'s caller, or for an admin's (``None``)."""
        view = CollectorRegistry(auto_describe=False)
        view.register(_TenantView(self.by_tenant, tenant))
        view.register(_JobCollector(lambda: self.job_states(tenant), lambda: self.queue(tenant)))
        if tenant is None:
            view.register(_Registered(self.registry))
        return generate_latest(view)

    def observe_work(self, kind: str, seconds: float, content: dict[str, Any]) -> None:
        """Record a finished piece of work: perception and matching apart where it says.

        Work from images reports ``timings_ms.perception`` and ``timings_ms.matching``; a
        graph match is all matching.
        """
        timings = content.get("timings_ms") or {}
        if "perception" in timings:
            self.perception_seconds.observe(float(timings["perception"]) / 1000.0)
            self.match_seconds.observe(float(timings.get("matching", 0.0)) / 1000.0)
        elif kind in ("match", "sample_match"):
            self.match_seconds.observe(seconds)


class _JobCollector(Collector):
    """Job states and queue length, read from the store at scrape time."""

    def __init__(self, job_states: Callable[[], dict[str, int]], queue: Callable[[], int]) -> None:
        self.job_states = job_states
        self.queue = queue

    def collect(self) -> Any:
        states = GaugeMetricFamily("loom_jobs", "Jobs by state", labels=["state"])
        try:
            counts = self.job_states()
            waiting = self.queue()
        except Exception:  # the store is down: report nothing rather than fail the scrape
            return
        for state in ("processing", "completed", "aborted", "failed"):
            states.add_metric([state], counts.get(state, 0))
        yield states
        queue = GaugeMetricFamily("loom_job_queue_length", "Jobs waiting for a worker")
        queue.add_metric([], waiting)
        yield queue


class _Registered(Collector):
    """Another registry's metrics, as they are."""

    def __init__(self, registry: CollectorRegistry) -> None:
        self.registry = registry

    def collect(self) -> Iterable[Metric]:
        return self.registry.collect()


class _TenantView(Collector):
    """Per-tenant metrics without their ``tenant`` label: one tenant's samples, or
    (``tenant=None``) every tenant's added up."""

    def __init__(self, registry: CollectorRegistry, tenant: str | None) -> None:
        self.registry = registry
        self.tenant = tenant

    def collect(self) -> Iterator[Metric]:
        for family in self.registry.collect():
            merged: dict[tuple[str, tuple[tuple[str, str], ...]], float] = {}
            for sample in family.samples:
                labels = dict(sample.labels)
                if self.tenant is not None and labels.get("tenant") != self.tenant:
                    continue
                labels.pop("tenant", None)
                key = (sample.name, tuple(labels.items()))
                if key not in merged:
                    merged[key] = sample.value
                elif sample.name.endswith("_created"):  # when the first series began
                    merged[key] = min(merged[key], sample.value)
                else:
                    merged[key] += sample.value
            out = Metric(family.name, family.documentation, family.type)
            for (name, pairs), value in merged.items():
                out.add_sample(name, dict(pairs), value)
            yield out


def scrubbed_query(query_string: bytes) -> str:
    """The query for the log, each secret parameter's value replaced (``key=[scrubbed]``)."""
    pairs = parse_qsl(query_string.decode("latin-1"), keep_blank_values=True)
    return urlencode([(k, _SCRUBBED if k.lower() in SECRET_PARAMS else v) for k, v in pairs])


#: ``(pattern, template)`` of every route of an app, in routing order.
RouteTable = list[tuple[re.Pattern[str], str]]


def route_table(app: Any) -> RouteTable:
    """Every route's full path template (included routers flattened, mounts as
    ``/docs-assets/{path}``), so a request is logged by the route that serves it, even one
    answered before routing (a 401, the viewer's key redirect)."""
    routes = list(getattr(app, "routes", ()))
    flatten = getattr(fastapi.routing, "iter_route_contexts", None)
    if flatten is not None:  # FastAPI keeps included routers nested: walk them
        routes = list(flatten(routes))
    table: RouteTable = []
    for route in routes:
        template = getattr(route, "path_format", None)
        pattern = getattr(route, "path_regex", None)
        if isinstance(template, str) and isinstance(pattern, re.Pattern):
            table.append((pattern, template))
    return table


def _template(path: str, root: str, table: RouteTable) -> str:
    """The route template of a request path (as it came, before routing rewrote the scope's
    root path), e.g. ``/v1/topologies/{topology_id}``; a path no route serves is
    ``unmatched`` (so a scan of random paths cannot grow the metrics)."""
    if root and path.startswith(root):
        path = path[len(root) :] or "/"
    for pattern, template in table:
        if pattern.match(path):
            return template
    return "unmatched"


class Observability:
    """ASGI middleware: request id, access log line, request metrics."""

    def __init__(self, app: Any, *, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics
        self._routes: RouteTable | None = None  # the app's, read on the first request

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        incoming = dict(scope.get("headers", [])).get(b"x-request-id", b"").decode("latin-1")
        request_id = incoming if _SANE_ID.match(incoming) else uuid.uuid4().hex
        scope.setdefault("state", {})["request_id"] = request_id
        status = 500
        started = time.perf_counter()
        path, root = scope.get("path", ""), scope.get("root_path", "")

        async def send_with_id(message: dict[str, Any]) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                headers = list(message.get("headers", []))
                headers.append((b"x-request-id", request_id.encode()))
                message = {**message, "headers": headers}
            await send(message)

        bound = bind_request_id(request_id)  # recorded on the jobs this request makes
        try:
            await self.app(scope, receive, send_with_id)
        finally:
            release_request_id(bound)
            seconds = time.perf_counter() - started
            if self._routes is None:
                self._routes = route_table(scope.get("app"))
            template = _template(path, root, self._routes)
            method = scope.get("method", "")
            tenant = scope.get("state", {}).get("tenant") or ""
            self.metrics.requests.labels(method, template, str(status), tenant).inc()
            self.metrics.latency.labels(method, template, tenant).observe(seconds)
            extra = {
                "request_id": request_id,
                "method": method,
                "route": template,
                "status": status,
                "ms": round(seconds * 1e3, 2),
                "tenant": scope.get("state", {}).get("tenant"),
            }
            query = scope.get("query_string", b"")
            if query:
                extra["query"] = scrubbed_query(query)
            log.info("request", extra=extra)
