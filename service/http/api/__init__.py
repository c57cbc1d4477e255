"""One router per resource, mounted under ``/v1`` by :func:`service.http.app.create_app`."""
