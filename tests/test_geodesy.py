"""LocalFrame: exact ENU <-> WGS84, and how wrong a flat-earth shortcut would be."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.geodesy import LocalFrame

# WGS84, written out here so the expected values do not come from the code under test.
A_M = 6378137.0
F = 1 / 298.257223563
E2 = F * (2 - F)
MEAN_RADIUS_M = 6371000.0


def meridian_radius_m(lat_deg: float) -> float:
    s = math.sin(math.radians(lat_deg))
    return A_M * (1 - E2) / (1 - E2 * s * s) ** 1.5


def prime_vertical_radius_m(lat_deg: float) -> float:
    s = math.sin(math.radians(lat_deg))
    return A_M / math.sqrt(1 - E2 * s * s)


TAICHUNG = (24.1203, 120.6736, 80.0)


@settings(max_examples=100, derandomize=True, deadline=None)
@given(
    lat0=st.floats(-80, 80),
    lon0=st.floats(-180, 180),
    alt0=st.floats(-100, 5000),
    enu=st.lists(
        # Up to 6 km above home: PROJ's geocentric -> geodetic step is good to ~0.4 um at
        # 5 km and ~1.3 um at 10 km, far below the 1 cm of the files' 1e-7 degrees.
        st.tuples(st.floats(-20000, 20000), st.floats(-20000, 20000), st.floats(-500, 6000)),
        min_size=1,
        max_size=8,
    ),
)
def test_enu_to_geodetic_and_back_returns_the_same_point_within_a_micrometre(lat0, lon0, alt0, enu):
    frame = LocalFrame(lat0, lon0, alt0)
    points = np.array(enu, dtype=float)
    back = frame.to_enu(*frame.to_geodetic(points))
    assert np.max(np.abs(back - points)) < 1e-6


def test_origin_is_the_home_point_and_up_is_height_above_it():
    frame = LocalFrame(*TAICHUNG)
    lat, lon, alt = frame.to_geodetic(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 100.0]]))
    assert lat == pytest.approx([24.1203, 24.1203], abs=1e-12)
    assert lon == pytest.approx([120.6736, 120.6736], abs=1e-12)
    assert alt == pytest.approx([80.0, 180.0], abs=1e-6)
    assert frame.relative_alt_m(alt[1]) == pytest.approx(100.0, abs=1e-6)


def test_a_kilometre_north_at_the_equator_is_0_009044_degrees():
    frame = LocalFrame(0.0, 0.0, 0.0)
    lat, lon, _ = frame.to_geodetic([0.0, 1000.0, 0.0])
    # 1000 m / meridian radius at the equator a(1 - e^2) = 6335439 m.
    assert lat[0] == pytest.approx(0.0090437, abs=1e-7)
    assert lon[0] == pytest.approx(0.0, abs=1e-12)
    lat, lon, _ = frame.to_geodetic([1000.0, 0.0, 0.0])
    # 1000 m / equatorial radius a.
    assert lon[0] == pytest.approx(math.degrees(1000.0 / A_M), abs=1e-9)


def test_a_point_on_the_tangent_plane_4_km_away_is_1_26_m_above_home_level():
    frame = LocalFrame(*TAICHUNG)
    _, _, alt = frame.to_geodetic([0.0, 4000.0, 0.0])
    drop_m = 4000.0**2 / (2 * meridian_radius_m(TAICHUNG[0]))
    assert drop_m == pytest.approx(1.26, abs=0.01)
    assert frame.relative_alt_m(alt[0]) == pytest.approx(drop_m, abs=0.005)


def test_flat_earth_shortcut_is_metres_off_at_4_km():
    """The shortcut the contract forbids: lat0 + n/R, lon0 + e/(R cos lat0), h = up."""
    lat0, lon0, alt0 = TAICHUNG
    frame = LocalFrame(lat0, lon0, alt0)
    d = 4000.0
    m_radius = meridian_radius_m(lat0)
    n_radius = prime_vertical_radius_m(lat0)

    lat, _, alt = frame.to_geodetic([0.0, d, 0.0])
    flat_lat = lat0 + math.degrees(d / MEAN_RADIUS_M)
    north_error_m = math.radians(flat_lat - lat[0]) * m_radius
    # The sphere's radius is not the meridian's: to first order d (M/R - 1), -15.65 m here
    # (the meridian's curvature changing over the 4 km adds centimetres).
    assert north_error_m == pytest.approx(d * (m_radius / MEAN_RADIUS_M - 1), abs=0.15)
    assert abs(north_error_m) > 10.0
    vertical_error_m = alt[0] - alt0  # the shortcut says 0
    assert vertical_error_m == pytest.approx(1.26, abs=0.01)

    _, lon, _ = frame.to_geodetic([d, 0.0, 0.0])
    flat_lon = lon0 + math.degrees(d / (MEAN_RADIUS_M * math.cos(math.radians(lat0))))
    east_error_m = math.radians(flat_lon - lon[0]) * n_radius * math.cos(math.radians(lat0))
    # To first order d (N/R - 1), about +6.7 m.
    assert east_error_m == pytest.approx(d * (n_radius / MEAN_RADIUS_M - 1), abs=0.15)
    assert abs(east_error_m) > 5.0


def test_geodetic_to_enu_accepts_scalars_and_returns_rows():
    frame = LocalFrame(*TAICHUNG)
    enu = frame.to_enu(24.1203, 120.6736, 90.0)
    assert enu.shape == (1, 3)
    assert enu[0] == pytest.approx([0.0, 0.0, 10.0], abs=1e-6)


@pytest.mark.parametrize(
    ("origin", "message"),
    [
        ((91.0, 0.0, 0.0), "origin latitude 91.0 deg is outside [-90, 90]"),
        ((0.0, 181.0, 0.0), "origin longitude 181.0 deg is outside [-180, 180]"),
        ((0.0, 0.0, math.nan), "origin alt_amsl_m must be finite, not nan"),
    ],
)
def test_bad_origin_is_refused_with_the_reason(origin, message):
    with pytest.raises(ValueError) as excinfo:
        LocalFrame(*origin)
    assert str(excinfo.value) == message


def test_points_of_the_wrong_shape_or_nan_are_refused():
    frame = LocalFrame(*TAICHUNG)
    with pytest.raises(ValueError, match=r"shape \(n, 3\), not \(2, 2\)"):
        frame.to_geodetic(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        frame.to_geodetic([0.0, math.nan, 0.0])
    with pytest.raises(ValueError, match="one length"):
        frame.to_enu([1.0, 2.0], [1.0], [1.0, 2.0])
