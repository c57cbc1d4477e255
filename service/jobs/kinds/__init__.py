"""The work of each job kind: ``(design document, request, files) → (content, overlay PNG)``.

The same function runs inside a request and in a worker, from what the job stored.

* :mod:`~service.jobs.kinds.match` — an observed graph against a design.
* :mod:`~service.jobs.kinds.sample_match` — a stereo sample or one image against a design.
* :mod:`~service.jobs.kinds.scene` — posed views → scene route network and identification.
* :mod:`~service.jobs.kinds.instances` — one image → DLO instances (only inside its request).
"""
