"""One router per resource, mounted under ``/v1`` by :func:`service.http.app.create_app`.

Routes only parse the request, call the work and answer; what a job route does between
(checks, building the job, inline or queued) is :mod:`service.jobs.submit`.

* :mod:`~service.http.api.topologies` — designs: upload, list, fetch, version, delete,
  uniqueness.
* :mod:`~service.http.api.matches` — match an observed graph or a station's sample (200/202).
* :mod:`~service.http.api.instances` — one image → DLO instance routes (200, with overlay).
* :mod:`~service.http.api.scenes` — posed views → the scene route network (a job, 202).
* :mod:`~service.http.api.stations` — camera stations (calibration, background), versioned.
* :mod:`~service.http.api.jobs` and :mod:`~service.http.api.results` — polling, traceability.
* :mod:`~service.http.api.health` and :mod:`~service.http.api.metrics` — probes, Prometheus.
* :mod:`~service.http.api.common` — problem responses, body reading, public row views.
"""
