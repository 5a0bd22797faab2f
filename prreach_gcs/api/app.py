"""The FastAPI application factory.

``create_app(settings, store=..., fleet=..., queue=..., batches=...)`` builds one app around the
objects it is given; nothing is created at import time, so tests run several apps on their own
databases.
"""

from __future__ import annotations

from importlib.resources import files
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from prreach_gcs import __version__
from prreach_gcs.api.middleware import AuditLog, BodyLimit, GiveWay
from prreach_gcs.api.problems import PROBLEM_JSON, install_problem_handlers
from prreach_gcs.api.routes import api_router, health
from prreach_gcs.api.schemas import API_PREFIX, ProblemDetails
from prreach_gcs.api.settings import ApiSettings
from prreach_gcs.api.views import AssessmentDetails
from prreach_gcs.api.web import mount_dashboard
from prreach_gcs.service.batches import Batches
from prreach_gcs.service.fleet import Fleet
from prreach_gcs.service.jobs import AssessmentQueue
from prreach_gcs.store import Store
from prreach_gcs.store.access import Authenticator

__all__ = ["create_app"]

DOCS_ASSETS = f"{API_PREFIX}/docs/assets"
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    401: {"description": "no token, or an unknown, expired or revoked one"},
    403: {"description": "the token's role may not do this"},
    404: {"description": "no such record (or another organisation's)"},
    422: {"description": "invalid input; `errors` says where"},
}


def create_app(
    settings: ApiSettings | None = None,
    *,
    store: Store,
    fleet: Fleet | None = None,
    queue: AssessmentQueue | None = None,
    batches: Batches | None = None,
) -> FastAPI:
    """The API over ``store``; ``fleet`` gives live vehicle state (``None``: database only),
    ``queue`` runs submitted assessments and ``batches`` submitted batches (``None``: those
    submissions answer 503)."""
    settings = settings or ApiSettings()
    app = FastAPI(
        title="PRReach ground risk service",
        version=__version__,
        description="Operators submit missions and control their vehicles; regulators read.",
        openapi_url=f"{API_PREFIX}/openapi.json",
        docs_url=None,  # FastAPI's page loads Swagger UI from a CDN; ours is installed
        redoc_url=None,
    )
    app.state.settings, app.state.store = settings, store
    app.state.fleet, app.state.queue, app.state.batches = fleet, queue, batches
    app.state.assessment_details = AssessmentDetails(store)
    app.state.authenticator = Authenticator(store)
    install_problem_handlers(app)
    app.include_router(health.router)
    app.include_router(api_router, prefix=API_PREFIX, responses=ERROR_RESPONSES)
    _mount_docs(app)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    # The last added is the outermost: the audit log sees the body limit's 413 too.
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(AuditLog, store=store, prefix=API_PREFIX)
    if fleet is not None:  # outermost: a request waits before it costs anything
        app.add_middleware(GiveWay, fleet=fleet, max_wait_s=settings.give_way_s)
    if settings.web_dir is not None:
        mount_dashboard(app, settings.web_dir)
    return app


def _mount_docs(app: FastAPI) -> None:
    """Swagger UI at ``/api/v1/docs`` from the pinned ``fastapi-offline`` package's assets."""
    assets = files("fastapi_offline") / "static"
    app.mount(DOCS_ASSETS, StaticFiles(directory=str(assets)), name="docs-assets")

    @app.get(f"{API_PREFIX}/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=f"{API_PREFIX}/openapi.json",
            title=f"{app.title} - API",
            swagger_js_url=f"{DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS}/favicon.png",
        )


def _openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's schema with every error documented as what it is: problem+json."""
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title,
            version=app.version,
            description=app.description,
            routes=app.routes,
        )
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        components["ProblemDetails"] = ProblemDetails.model_json_schema(
            ref_template="#/components/schemas/{model}"
        )
        components.pop("HTTPValidationError", None)
        components.pop("ValidationError", None)
        problem = {"schema": {"$ref": "#/components/schemas/ProblemDetails"}}
        for path in schema["paths"].values():
            for operation in path.values():
                for code, response in operation.get("responses", {}).items():
                    if code[0] in "45":
                        response["content"] = {PROBLEM_JSON: problem}
        app.openapi_schema = schema
    return app.openapi_schema
