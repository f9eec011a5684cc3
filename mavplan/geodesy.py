"""The local ENU frame at the scenario origin, and exact conversion to and from WGS84.

The local frame is **ENU** metres with its origin at the scenario's ``origin`` (the home /
launch point): x east, y north, z up along the ellipsoid normal at the origin. The conversion
is the topocentric frame of PROJ on the WGS84 ellipsoid (geodetic -> geocentric ECEF ->
rotation into the origin's tangent plane), not a flat-earth approximation: 4 km from the
origin a spherical shortcut is off by metres horizontally and by ~1.26 m vertically (the
curvature drop d^2 / 2R), which is more than a mission's acceptance radius.

Heights. The origin's altitude above mean sea level is used as the *ellipsoidal* height of
the topocentric origin, and heights come back the same way (``alt_amsl_m`` of a point is the
origin's AMSL altitude plus the point's ellipsoidal height above the origin's). That skips the
geoid (EGM96/EGM2008 grids are not available offline), and it is fine: the geoid undulation
N changes by centimetres over a few kilometres, so for every point of a mission the error in
its AMSL altitude is N(point) - N(origin), centimetres, and its height *relative to home*
(what the ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` items carry) is unaffected by the constant part
of N entirely.
"""

from __future__ import annotations

import math

import numpy as np
import pyproj


def _as_points(enu_m: np.ndarray) -> np.ndarray:
    points = np.asarray(enu_m, dtype=float)
    if points.ndim == 1:
        points = points.reshape(1, -1)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"ENU points must have shape (n, 3), not {np.shape(enu_m)}")
    if not np.all(np.isfinite(points)):
        raise ValueError("ENU points must be finite (found NaN or inf)")
    return points


class LocalFrame:
    """ENU metres at a WGS84 origin <-> geodetic latitude, longitude, altitude AMSL.

    One pyproj ``Transformer`` (a PROJ pipeline ``cart`` -> ``topocentric`` on WGS84) is built
    once per frame and used for both directions.

    Args:
        lat_deg: origin latitude, degrees, in [-90, 90].
        lon_deg: origin longitude, degrees, in [-180, 180].
        alt_amsl_m: origin altitude above mean sea level, metres (used as the ellipsoidal
            height of the topocentric origin; see the module docstring for why that is fine).

    Raises:
        ValueError: a non-finite or out-of-range origin.

    >>> frame = LocalFrame(24.1203, 120.6736, 80.0)
    >>> lat, lon, alt = frame.to_geodetic([[0.0, 0.0, 10.0]])
    >>> round(float(lat[0]), 7), round(float(lon[0]), 7), round(float(alt[0]), 6)
    (24.1203, 120.6736, 90.0)
    """

    def __init__(self, lat_deg: float, lon_deg: float, alt_amsl_m: float):
        for name, value in (("lat_deg", lat_deg), ("lon_deg", lon_deg), ("alt_amsl_m", alt_amsl_m)):
            if not math.isfinite(value):
                raise ValueError(f"origin {name} must be finite, not {value!r}")
        if not -90.0 <= lat_deg <= 90.0:
            raise ValueError(f"origin latitude {lat_deg} deg is outside [-90, 90]")
        if not -180.0 <= lon_deg <= 180.0:
            raise ValueError(f"origin longitude {lon_deg} deg is outside [-180, 180]")
        self.lat_deg = float(lat_deg)
        self.lon_deg = float(lon_deg)
        self.alt_amsl_m = float(alt_amsl_m)
        # repr() keeps every digit of the origin, so the pipeline is exactly this origin.
        self._transformer = pyproj.Transformer.from_pipeline(
            "+proj=pipeline"
            " +step +proj=cart +ellps=WGS84"
            " +step +proj=topocentric +ellps=WGS84"
            f" +lat_0={self.lat_deg!r} +lon_0={self.lon_deg!r} +h_0={self.alt_amsl_m!r}"
        )

    def __repr__(self) -> str:
        return f"LocalFrame(lat_deg={self.lat_deg!r}, lon_deg={self.lon_deg!r}, alt_amsl_m={self.alt_amsl_m!r})"

    def to_geodetic(self, enu_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ENU metres -> (latitude deg, longitude deg, altitude AMSL m), each shape (n,).

        Args:
            enu_m: points, shape (n, 3) (or one point, shape (3,)), metres east/north/up.

        Returns:
            ``(lat_deg, lon_deg, alt_amsl_m)`` arrays. The altitude is the point's true height
            (not its ENU z: a point 4 km away on the z = 0 plane is ~1.26 m above the origin's
            ellipsoid level, because the earth curves away under the tangent plane).

        Raises:
            ValueError: wrong shape or non-finite values.
        """
        points = _as_points(enu_m)
        lon, lat, h = self._transformer.transform(
            points[:, 0],
            points[:, 1],
            points[:, 2],
            direction=pyproj.enums.TransformDirection.INVERSE,
        )
        return (
            np.asarray(lat, dtype=float),
            np.asarray(lon, dtype=float),
            np.asarray(h, dtype=float),
        )

    def to_enu(self, lat_deg, lon_deg, alt_amsl_m) -> np.ndarray:
        """(latitude deg, longitude deg, altitude AMSL m) -> ENU metres, shape (n, 3).

        Args:
            lat_deg: latitudes, degrees (scalar or shape (n,)).
            lon_deg: longitudes, degrees.
            alt_amsl_m: altitudes above mean sea level, metres.

        Returns:
            ENU points, shape (n, 3), metres.

        Raises:
            ValueError: non-finite values or arrays of different lengths.
        """
        lat = np.atleast_1d(np.asarray(lat_deg, dtype=float))
        lon = np.atleast_1d(np.asarray(lon_deg, dtype=float))
        alt = np.atleast_1d(np.asarray(alt_amsl_m, dtype=float))
        if not lat.shape == lon.shape == alt.shape or lat.ndim != 1:
            raise ValueError(
                f"lat, lon and alt must be 1-D and of one length, not {lat.shape}, {lon.shape}, {alt.shape}"
            )
        if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon)) and np.all(np.isfinite(alt))):
            raise ValueError("geodetic coordinates must be finite (found NaN or inf)")
        e, n, u = self._transformer.transform(lon, lat, alt)
        return np.column_stack([np.asarray(e, float), np.asarray(n, float), np.asarray(u, float)])

    def relative_alt_m(self, alt_amsl_m):
        """Height above home (the origin), metres, of altitudes AMSL.

        >>> LocalFrame(0.0, 0.0, 80.0).relative_alt_m(130.5)
        50.5
        """
        if np.ndim(alt_amsl_m) == 0:
            return float(alt_amsl_m) - self.alt_amsl_m
        return np.asarray(alt_amsl_m, dtype=float) - self.alt_amsl_m
