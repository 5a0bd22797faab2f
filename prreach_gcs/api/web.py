"""The dashboard (the top-level ``web/`` folder) at ``/``.

Only what a browser needs is served: the page, its icon, our ``css/`` and ``js/`` and the
pinned third-party assets that ``npm ci --prefix web`` copies into ``vendor/`` (never
``node_modules`` or the build files).  Without the built assets the API still serves and the
log says what to run.
"""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["BUILD_COMMAND", "WEB_DIR", "dashboard_ready", "mount_dashboard"]

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).resolve().parents[2] / "web"  # the top-level folder, beside the package
BUILD_COMMAND = "npm ci --prefix web"
SERVED_DIRS = ("css", "js", "vendor")
SERVED_FILES = ("favicon.svg",)


def dashboard_ready(web_dir: Path) -> bool:
    """Whether ``web_dir`` holds the pages and the built vendor assets."""
    return (web_dir / "index.html").is_file() and (web_dir / "vendor" / "manifest.json").is_file()


def mount_dashboard(app: FastAPI, web_dir: Path) -> bool:
    """Serve the dashboard in ``web_dir`` at ``/``; ``False`` (logged) when it is not built."""
    if not dashboard_ready(web_dir):
        log.warning("no dashboard: %s has no built assets (run `%s`)", web_dir, BUILD_COMMAND)
        return False
    for name in SERVED_DIRS:
        app.mount(f"/{name}", StaticFiles(directory=web_dir / name), name=f"web-{name}")
    for name in ("index.html", *SERVED_FILES):
        path = web_dir / name
        route = "/" if name == "index.html" else f"/{name}"
        app.add_api_route(route, _file(path), include_in_schema=False, methods=["GET"])
    return True


def _file(path: Path) -> Callable[[], Awaitable[FileResponse]]:
    async def send() -> FileResponse:
        return FileResponse(path, headers={"Cache-Control": "no-cache"})

    return send
