"""Global (WGS-84 latitude/longitude, altitude AMSL) <-> local NED about a home position.

PX4's map projection (``MapProjection::project`` / ``reproject`` in ``src/lib/geo/geo.cpp``,
formerly ``map_projection_project/reproject``): an azimuthal equidistant projection on a
sphere of radius :data:`EARTH_RADIUS_M` (PX4's ``CONSTANTS_RADIUS_OF_EARTH``) centred on home.
The distance of a point from home along the sphere equals ``hypot(n, e)``; the direction is
its true bearing. Altitude is independent of the projection: ``d = home.alt_m - alt_amsl_m``.

Deviation from PX4: all arithmetic in double precision (PX4 rounds the local coordinates to
float32, i.e. to ~1 mm at 10 km), so a round trip is exact to ~1e-9 m over kilometres; the
longitude returned by :func:`global_from_ned` is wrapped into [-180, 180).

Pure functions, no state. Angles in degrees at this edge (MAVLink convention), metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EARTH_RADIUS_M", "GeoHome", "ned_from_global", "global_from_ned"]

EARTH_RADIUS_M = 6371000.0  # PX4 CONSTANTS_RADIUS_OF_EARTH


@dataclass(frozen=True, slots=True)
class GeoHome:
    """The home position, origin of the local NED frame: latitude and longitude (deg, WGS-84)
    and altitude AMSL (m). Raises ``ValueError`` naming the field on a non-finite or
    out-of-range value (|lat| <= 90, |lon| <= 180)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        for name, value, limit in (
            ("lat_deg", self.lat_deg, 90.0),
            ("lon_deg", self.lon_deg, 180.0),
            ("alt_m", self.alt_m, math.inf),
        ):
            v = float(value)
            if not math.isfinite(v) or abs(v) > limit:
                allowed = "finite" if limit == math.inf else f"finite, within [-{limit:g}, {limit:g}]"
                raise ValueError(f"GeoHome.{name} must be {allowed}, got {value!r}")


def ned_from_global(home: GeoHome, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
    """NED position ``(n, e, d)`` (m) of a global position relative to ``home``.

    ``lat_deg``/``lon_deg`` in degrees, ``alt_amsl_m`` metres above mean sea level (positive up);
    ``d = home.alt_m - alt_amsl_m``. Azimuthal equidistant projection (PX4 ``project``).
    """
    lat0 = math.radians(home.lat_deg)
    lon0 = math.radians(home.lon_deg)
    lat = math.radians(lat_deg)
    dlon = math.radians(lon_deg) - lon0
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    cos_dlon = math.cos(dlon)
    arg = min(1.0, max(-1.0, sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_dlon))
    c = math.acos(arg)
    k = c / math.sin(c) if c > 0.0 else 1.0
    n = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_dlon) * EARTH_RADIUS_M
    e = k * cos_lat * math.sin(dlon) * EARTH_RADIUS_M
    return n, e, float(home.alt_m) - float(alt_amsl_m)


def global_from_ned(home: GeoHome, n: float, e: float, d: float) -> tuple[float, float, float]:
    """Global position ``(lat_deg, lon_deg, alt_amsl_m)`` of the NED point ``(n, e, d)`` (m)
    relative to ``home``: the inverse of :func:`ned_from_global` (PX4 ``reproject``)."""
    lat0 = math.radians(home.lat_deg)
    lon0 = math.radians(home.lon_deg)
    x = float(n) / EARTH_RADIUS_M
    y = float(e) / EARTH_RADIUS_M
    c = math.hypot(x, y)
    alt = float(home.alt_m) - float(d)
    if c == 0.0:
        return float(home.lat_deg), float(home.lon_deg), alt
    sin_c, cos_c = math.sin(c), math.cos(c)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    arg = min(1.0, max(-1.0, cos_c * sin_lat0 + x * sin_c * cos_lat0 / c))
    lat = math.asin(arg)
    lon = lon0 + math.atan2(y * sin_c, c * cos_lat0 * cos_c - x * sin_lat0 * sin_c)
    lon_deg = (math.degrees(lon) + 180.0) % 360.0 - 180.0
    return math.degrees(lat), lon_deg, alt
