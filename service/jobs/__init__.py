"""Jobs: every piece of requested work is a job, run in its request or by a worker.

* :mod:`~service.jobs.requests` — each kind's request as a type (``MatchRequest``,
  ``SampleMatchRequest``, ``SceneRequest``, ``InstancesRequest``) and the options' defaults
  and limits (``K``, ``MAX_HIDDEN``), declared once for HTTP, CLI and workers.
* :mod:`~service.jobs.submit` — what the job routes do: check now, build the ``JobSpec``,
  run inline or queue.
* :mod:`~service.jobs.inline` — small work inside its request, under a lease like any job.
* :mod:`~service.jobs.pool` — worker threads: claim, renew the lease, store the result;
  ``WORKS`` maps a kind to its work.
* :mod:`~service.jobs.kinds` — the work of each kind.
"""
