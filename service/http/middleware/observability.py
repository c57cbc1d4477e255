"""Request ids, structured JSON logs, Prometheus metrics — one middleware for all three.

Every response carries ``X-Request-ID`` (the caller's, if it sent a sane one,
else a new one); every request is logged as one JSON line (method, route,
status, milliseconds, tenant, request id — never a key). Metrics live in a
registry per app, so several apps in one process (tests) do not collide.
"""

from __future__ import annotations

import json
import logging
import re
import sys
import time
import uuid
from collections.abc import Callable
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Histogram
from prometheus_client.core import GaugeMetricFamily
from prometheus_client.registry import Collector

__all__ = ["JsonFormatter", "Metrics", "Observability", "configure_logging"]

_SANE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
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


class Metrics:
    """The app's Prometheus metrics."""

    def __init__(self, job_states: Callable[[], dict[str, int]], queue: Callable[[], int]) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "loom_http_requests_total",
            "HTTP requests by route and status",
            ["method", "route", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "loom_http_request_duration_seconds",
            "HTTP request latency by route",
            ["method", "route"],
            buckets=(0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30),
            registry=self.registry,
        )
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
        self.registry.register(_JobCollector(job_states, queue))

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


def _template(path: str, route_format: str | None) -> str:
    """The route template of a request, e.g. ``/v1/topologies/{topology_id}``.

    Routes of included routers know their path below the include prefix only;
    the prefix is the part of the request path before that template starts.
    """
    if route_format is None:
        return "unmatched"
    literal = route_format.split("{", 1)[0].rstrip("/") or "/"
    at = path.find(literal) if literal != "/" else 0
    return (path[:at] if at > 0 else "") + route_format


class Observability:
    """ASGI middleware: request id, access log line, request metrics."""

    def __init__(self, app: Any, *, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        incoming = dict(scope.get("headers", [])).get(b"x-request-id", b"").decode("latin-1")
        request_id = incoming if _SANE_ID.match(incoming) else uuid.uuid4().hex
        scope.setdefault("state", {})["request_id"] = request_id
        status = 500
        started = time.perf_counter()

        async def send_with_id(message: dict[str, Any]) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                headers = list(message.get("headers", []))
                headers.append((b"x-request-id", request_id.encode()))
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            seconds = time.perf_counter() - started
            route = scope.get("route")
            template = _template(scope.get("path", ""), getattr(route, "path_format", None))
            method = scope.get("method", "")
            self.metrics.requests.labels(method, template, str(status)).inc()
            self.metrics.latency.labels(method, template).observe(seconds)
            log.info(
                "request",
                extra={
                    "request_id": request_id,
                    "method": method,
                    "route": template,
                    "status": status,
                    "ms": round(seconds * 1e3, 2),
                    "tenant": scope.get("state", {}).get("tenant"),
                },
            )
