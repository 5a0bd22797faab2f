"""What an API instance is configured with; passed to :func:`prreach_gcs.api.create_app`."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ApiSettings"]


class ApiSettings(BaseModel):
    """Limits and options of one app; every field has a sensible default."""

    model_config = ConfigDict(frozen=True)

    max_body_bytes: int = Field(
        default=1_048_576, gt=0, description="413 above this request body size"
    )
    page_limit: int = Field(default=50, gt=0, description="list page size when no limit is given")
    stream_poll_s: float = Field(default=0.2, gt=0, description="how often the event stream looks")
    stream_ping_s: float = Field(default=15.0, gt=0, description="SSE keep-alive comment interval")
    give_way_s: float = Field(
        default=1.0, ge=0, description="longest a request waits for a hazard response to finish"
    )
    # The dashboard's static files, served at "/" when set (top-level web/ folder).
    web_dir: Path | None = None
