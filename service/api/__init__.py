"""One router per resource, mounted under ``/v1`` by :func:`service.app.create_app`."""
