"""The work of each job kind: ``(design document, request, files) → (content, overlay PNG)``."""
