"""Route planning on top of the engine's hazard maps and the mission model: lower-risk
variants of a mission that keep its fixed points (:func:`suggest_route`)."""

from prreach_gcs.planning.anchors import Gap, is_movable, mission_gaps
from prreach_gcs.planning.route import HazardField, RouteError, lowest_risk_route, route_cost
from prreach_gcs.planning.suggest import Candidate, Suggestion, SuggestSettings, suggest_route

__all__ = [
    "Candidate",
    "Gap",
    "HazardField",
    "RouteError",
    "SuggestSettings",
    "Suggestion",
    "is_movable",
    "lowest_risk_route",
    "mission_gaps",
    "route_cost",
    "suggest_route",
]
