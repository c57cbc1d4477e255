"""Jobs: the worker pool, inline execution of synchronous requests, and the work of each kind."""
