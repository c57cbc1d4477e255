"""ASGI middlewares: what every request passes through before and after its route.

* :mod:`~service.http.middleware.limits` — refuses bodies above ``LOOM_MAX_UPLOAD_MB`` (413)
  before they are read.
* :mod:`~service.http.middleware.tenants` — API keys and the tenant each one belongs to.
* :mod:`~service.http.middleware.observability` — request ids, JSON logs, Prometheus metrics.
"""
