"""The REST API (``/api/v1``): FastAPI routers over ``service/`` and ``store/``.

It never imports ``engine/`` or ``link/``: live vehicles come through
:class:`prreach_gcs.service.fleet.Fleet`, assessments through the service's worker queue.
"""

from prreach_gcs.api.app import create_app
from prreach_gcs.api.settings import ApiSettings

__all__ = ["ApiSettings", "create_app"]
