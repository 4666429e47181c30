"""uam_fc.gcs.geo: PX4's azimuthal equidistant projection about home.

Checked: zero case; PX4's own known values (test_geo.cpp: one degree at the equator is
R pi / 180 along n and e); sign conventions (north -> +n, east -> +e, above home -> -d);
an independent reference (haversine great-circle distance and initial bearing equal the
projected range and azimuth, the defining property of the projection); round trips below
1e-6 m over a few km for several homes (both hemispheres, next to the antimeridian);
input rejection."""

from __future__ import annotations

import math

import pytest

from uam_fc.gcs.geo import EARTH_RADIUS_M, GeoHome, global_from_ned, ned_from_global

ONE_DEG_M = EARTH_RADIUS_M * math.pi / 180.0  # 111194.93 m
HOMES = [
    GeoHome(47.3566094, 8.5190237, 488.0),  # PX4 test_geo.cpp reference
    GeoHome(-33.0, 18.0, 12.5),
    GeoHome(0.0, 0.0, 0.0),
    GeoHome(64.1, 179.995, -3.0),  # next to the antimeridian
]


def haversine(lat0, lon0, lat1, lon1):
    """Great-circle distance (m) and initial bearing (rad) on the same sphere."""
    p0, p1 = math.radians(lat0), math.radians(lat1)
    dp, dl = p1 - p0, math.radians(lon1 - lon0)
    a = math.sin(dp / 2) ** 2 + math.cos(p0) * math.cos(p1) * math.sin(dl / 2) ** 2
    dist = 2.0 * EARTH_RADIUS_M * math.atan2(math.sqrt(a), math.sqrt(1.0 - a))
    bearing = math.atan2(
        math.sin(dl) * math.cos(p1), math.cos(p0) * math.sin(p1) - math.sin(p0) * math.cos(p1) * math.cos(dl)
    )
    return dist, bearing


def test_zero_case():
    home = HOMES[0]
    # exact: n has cos(lat0) sin(lat0) - sin(lat0) cos(lat0) * 1 (the same products), e has
    # sin(0), d is alt - alt; the inverse returns home itself for c = 0
    assert ned_from_global(home, home.lat_deg, home.lon_deg, home.alt_m) == (0.0, 0.0, 0.0)
    assert global_from_ned(home, 0.0, 0.0, 0.0) == (home.lat_deg, home.lon_deg, home.alt_m)


def test_px4_known_values():
    equator = GeoHome(0.0, 0.0, 0.0)
    n, e, d = ned_from_global(equator, 1.0, 0.0, 0.0)
    assert n == pytest.approx(ONE_DEG_M, abs=1e-6) and e == pytest.approx(0.0, abs=1e-9)
    n, e, d = ned_from_global(equator, 0.0, 1.0, 0.0)
    assert n == pytest.approx(0.0, abs=1e-9) and e == pytest.approx(ONE_DEG_M, abs=1e-6)
    lat, lon, _ = global_from_ned(equator, ONE_DEG_M, 0.0, 0.0)
    assert lat == pytest.approx(1.0, abs=1e-12) and lon == pytest.approx(0.0, abs=1e-12)
    lat, lon, _ = global_from_ned(equator, 0.0, ONE_DEG_M, 0.0)
    assert lat == pytest.approx(0.0, abs=1e-12) and lon == pytest.approx(1.0, abs=1e-12)
    # along a meridian the projection is exact arc length: 1e-4 deg north of Zurich
    home = HOMES[0]
    n, e, _ = ned_from_global(home, home.lat_deg + 1e-4, home.lon_deg, home.alt_m)
    assert n == pytest.approx(EARTH_RADIUS_M * math.radians(1e-4), abs=1e-9)
    assert e == pytest.approx(0.0, abs=1e-9)


def test_signs_and_altitude():
    home = HOMES[0]
    n, e, d = ned_from_global(home, home.lat_deg + 0.001, home.lon_deg + 0.001, home.alt_m + 10.0)
    assert n > 100.0 and e > 60.0 and d == pytest.approx(-10.0)
    n, e, d = ned_from_global(home, home.lat_deg - 0.001, home.lon_deg - 0.001, home.alt_m - 2.0)
    assert n < -100.0 and e < -60.0 and d == pytest.approx(2.0)
    assert global_from_ned(home, 0.0, 0.0, -25.0)[2] == pytest.approx(home.alt_m + 25.0)


@pytest.mark.parametrize("home", HOMES)
def test_matches_great_circle_range_and_bearing(home):
    for dlat, dlon in [(0.01, 0.0), (0.0, 0.02), (-0.013, 0.007), (0.02, -0.03), (-0.004, -0.001)]:
        lat, lon = home.lat_deg + dlat, home.lon_deg + dlon
        n, e, _ = ned_from_global(home, lat, lon, home.alt_m)
        dist, bearing = haversine(home.lat_deg, home.lon_deg, lat, lon)
        assert math.hypot(n, e) == pytest.approx(dist, rel=1e-9, abs=1e-6)
        assert math.remainder(math.atan2(e, n) - bearing, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("home", HOMES)
def test_round_trip_below_a_micrometre(home):
    worst = 0.0
    for n in (-4000.0, -1234.5, -0.3, 0.0, 7.25, 2500.0, 5000.0):
        for e in (-5000.0, -88.8, 0.0, 0.01, 1500.0, 4321.0):
            d = -37.5
            lat, lon, alt = global_from_ned(home, n, e, d)
            assert -180.0 <= lon < 180.0
            n2, e2, d2 = ned_from_global(home, lat, lon, alt)
            worst = max(worst, math.dist((n, e, d), (n2, e2, d2)))
    assert worst < 1e-6


def test_antimeridian_wraps_longitude():
    home = HOMES[3]
    lat, lon, _ = global_from_ned(home, 0.0, 2000.0, 0.0)  # east across 180 deg
    assert -180.0 < lon < -179.9
    n, e, _ = ned_from_global(home, lat, lon, home.alt_m)
    assert e == pytest.approx(2000.0, abs=1e-6) and n == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(lat_deg=91.0, lon_deg=0.0, alt_m=0.0), "lat_deg"),
        (dict(lat_deg=0.0, lon_deg=-180.5, alt_m=0.0), "lon_deg"),
        (dict(lat_deg=float("nan"), lon_deg=0.0, alt_m=0.0), "lat_deg"),
        (dict(lat_deg=0.0, lon_deg=0.0, alt_m=float("inf")), "alt_m"),
    ],
)
def test_home_rejects_bad_values(kwargs, field):
    with pytest.raises(ValueError, match=field):
        GeoHome(**kwargs)
