"""The HTTP service: the FastAPI app, its dependencies, problem bodies, routes and middlewares.

* :mod:`~service.http.app` — ``create_app(settings)``: routers under ``/v1``, the store
  migrated and the workers started on start-up.
* :mod:`~service.http.deps` — ``Annotated`` dependencies (session, settings, pool, tenant).
* :mod:`~service.http.problems` — every error as ``application/problem+json``, in one place.
* :mod:`~service.http.api` — one router per resource; routes parse, call and answer.
* :mod:`~service.http.middleware` — body limits, API keys and tenants, logs and metrics.
"""
