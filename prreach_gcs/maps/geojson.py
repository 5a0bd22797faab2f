"""Polygon features from GeoJSON: reading, geometry repair, projection to the local frame.

A :class:`FeatureSet` keeps each feature's geometry, properties and a human label
(``"feature 12 (GEOID 421010001001)"``) so that every later error can name the feature at
fault.  Geometry stays in the file's lon/lat until :meth:`FeatureSet.project` maps it into
the engine's local frame (x = north, y = east, metres).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import shapely
from shapely.errors import GEOSException
from shapely.geometry import shape

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.inputs import MAX_MAP_FILE_BYTES, FileTooLargeError, read_limited
from prreach_gcs.maps.errors import MapDataError

__all__ = ["FeatureSet", "polygonal_part", "read_geojson"]

_POLYGONAL = ("Polygon", "MultiPolygon")


@dataclass(frozen=True)
class FeatureSet:
    """Polygon features of one file, in file order.

    ``repaired`` and ``dropped`` list the labels of features whose geometry was invalid and
    repaired, or had no area left after repair (or clipping) and were removed.
    """

    source: str
    geometries: np.ndarray
    properties: tuple[dict, ...]
    labels: tuple[str, ...]
    repaired: tuple[str, ...] = ()
    dropped: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.geometries)

    def column(self, name: str) -> np.ndarray:
        """The numeric property ``name`` of every feature, or an error naming the first bad one."""
        out = np.empty(len(self))
        for index, (props, label) in enumerate(zip(self.properties, self.labels, strict=True)):
            value = props.get(name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not np.isfinite(value)
            ):
                raise MapDataError(
                    f"{self.source}: {label}: field {name!r} must be a finite number, got {value!r}"
                )
            out[index] = value
        return out

    def flag(self, name: str) -> np.ndarray:
        """The boolean property ``name`` (missing counts as false)."""
        return np.array([bool(props.get(name, False)) for props in self.properties])

    def select(self, mask: np.ndarray) -> FeatureSet:
        keep = np.flatnonzero(mask)
        return replace(
            self,
            geometries=self.geometries[keep],
            properties=tuple(self.properties[i] for i in keep),
            labels=tuple(self.labels[i] for i in keep),
        )

    def project(self, frame: LocalFrame) -> FeatureSet:
        """The features in ``frame``'s local metres: x = north, y = east."""
        return replace(self, geometries=shapely.transform(self.geometries, _to_local(frame)))

    def clip(self, window: shapely.Polygon) -> FeatureSet:
        """The features cut to ``window``; features left without area are dropped silently
        (they lie outside the window, which is the point of clipping)."""
        clipped = np.array(
            [polygonal_part(g) for g in shapely.intersection(self.geometries, window)]
        )
        clipped_set = replace(self, geometries=clipped)
        return clipped_set.select(shapely.area(clipped) > 0.0)


def _to_local(frame: LocalFrame) -> Callable[[np.ndarray], np.ndarray]:
    def transform(lon_lat: np.ndarray) -> np.ndarray:
        ned = frame.to_ned(lon_lat[:, 1], lon_lat[:, 0])
        return ned[:, :2]

    return transform


def polygonal_part(geometry: shapely.Geometry) -> shapely.Geometry:
    """The polygons inside ``geometry`` (make_valid and clipping can return collections with
    stray lines and points, which carry no area and would break a polygon map)."""
    if geometry.geom_type in _POLYGONAL or geometry.is_empty:
        return geometry
    parts = [p for p in shapely.get_parts(geometry) if p.geom_type in _POLYGONAL]
    if not parts:
        return shapely.Polygon()
    return shapely.union_all(parts)


def read_geojson(
    path: str | Path,
    *,
    id_field: str | None = None,
    on_invalid: str = "repair",
) -> FeatureSet:
    """Read the Polygon / MultiPolygon features of a GeoJSON FeatureCollection (lon/lat).

    Parameters
    ----------
    path
        The file.
    id_field
        A property that identifies a feature in messages (e.g. ``"GEOID"``); the feature's
        ``id`` member is used when present, else only its index.
    on_invalid
        ``"repair"``: invalid geometry is repaired with ``shapely.make_valid`` (keeping its
        polygonal part); features with no area left are dropped; both are listed in the result
        and in a warning.  ``"raise"``: invalid geometry raises :class:`MapDataError`.

    Raises
    ------
    MapDataError
        The file is unreadable or not a FeatureCollection, a feature has no polygon geometry
        (names the feature and field), or geometry is invalid and ``on_invalid="raise"``.
    """
    if on_invalid not in ("repair", "raise"):
        raise ValueError(f"on_invalid must be 'repair' or 'raise', not {on_invalid!r}")
    source = str(path)
    features = _feature_list(source)
    geometries, properties, labels = [], [], []
    for index, feature in enumerate(features):
        label = _label(index, feature, id_field)
        geometries.append(_polygon_of(source, label, feature))
        properties.append(feature.get("properties") or {})
        labels.append(label)
    feature_set = FeatureSet(
        source, np.array(geometries, dtype=object), tuple(properties), tuple(labels)
    )
    return _repair(feature_set, on_invalid)


def _feature_list(source: str) -> list:
    try:
        document = json.loads(read_limited(source, MAX_MAP_FILE_BYTES))
    except FileTooLargeError as error:
        raise MapDataError(str(error)) from None
    except OSError as error:
        raise MapDataError(f"{source}: cannot read the file ({error.strerror})") from error
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise MapDataError(f"{source}: not valid GeoJSON text ({error})") from error
    if not isinstance(document, dict) or document.get("type") != "FeatureCollection":
        raise MapDataError(f"{source}: field 'type' must be 'FeatureCollection'")
    features = document.get("features")
    if not isinstance(features, list) or not features:
        raise MapDataError(f"{source}: field 'features' must be a non-empty list")
    return features


def _label(index: int, feature: object, id_field: str | None) -> str:
    if not isinstance(feature, dict):
        return f"feature {index}"
    ident = feature.get("id")
    if id_field is not None and isinstance(feature.get("properties"), dict):
        ident = feature["properties"].get(id_field, ident)
        if ident is not None:
            return f"feature {index} ({id_field} {ident})"
    return f"feature {index}" if ident is None else f"feature {index} (id {ident})"


def _polygon_of(source: str, label: str, feature: object) -> shapely.Geometry:
    if not isinstance(feature, dict) or not isinstance(feature.get("geometry"), dict):
        raise MapDataError(f"{source}: {label}: field 'geometry' must be a GeoJSON geometry object")
    geometry = feature["geometry"]
    if geometry.get("type") not in _POLYGONAL:
        raise MapDataError(
            f"{source}: {label}: field 'geometry.type' must be Polygon or MultiPolygon, "
            f"got {geometry.get('type')!r}"
        )
    try:
        return shape(geometry)
    except (ValueError, TypeError, IndexError, AttributeError, GEOSException) as error:
        raise MapDataError(
            f"{source}: {label}: field 'geometry.coordinates' is malformed ({error})"
        ) from error


def _repair(features: FeatureSet, on_invalid: str) -> FeatureSet:
    invalid = np.flatnonzero(~shapely.is_valid(features.geometries))
    if invalid.size and on_invalid == "raise":
        reasons = "; ".join(
            f"{features.labels[i]}: {shapely.is_valid_reason(features.geometries[i])}"
            for i in invalid[:5]
        )
        raise MapDataError(f"{features.source}: {invalid.size} invalid geometries ({reasons})")
    geometries = features.geometries.copy()
    geometries[invalid] = [polygonal_part(g) for g in shapely.make_valid(geometries[invalid])]
    empty = shapely.area(geometries) <= 0.0
    repaired = tuple(features.labels[i] for i in invalid if not empty[i])
    dropped = tuple(label for label, gone in zip(features.labels, empty, strict=True) if gone)
    if repaired or dropped:
        warnings.warn(
            f"{features.source}: repaired {len(repaired)} invalid geometries "
            f"({', '.join(repaired[:5]) or 'none'}); dropped {len(dropped)} without area "
            f"({', '.join(dropped[:5]) or 'none'})",
            stacklevel=3,
        )
    result = replace(features, geometries=geometries, repaired=repaired, dropped=dropped)
    return result.select(~empty)
