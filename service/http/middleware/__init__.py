"""ASGI middlewares: body limits, API keys and tenants, request ids, logs and metrics."""
