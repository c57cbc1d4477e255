"""The viewer at ``/ui/``: designs, their uniqueness drawn as a tree, and results.

Server-rendered HTML (strings with :func:`html.escape`) with a little plain JavaScript; the
stylesheet and the script are files of this package, served under ``/ui/static/`` (nothing
from another host: it works on an air-gapped plant network). With API keys on, the pages take
the session cookie of :mod:`service.http.middleware.tenants`. See ``docs/UI.md``.
"""

from __future__ import annotations

from fastapi import APIRouter

from service.http.ui import assets, designs, keys, results

__all__ = ["router"]

router = APIRouter(prefix="/ui", include_in_schema=False)
router.include_router(designs.router)
router.include_router(results.router)
router.include_router(assets.router)
router.include_router(keys.router)
