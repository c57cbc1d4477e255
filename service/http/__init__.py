"""The HTTP service: the FastAPI app, its dependencies, problem bodies, routes and middlewares."""
