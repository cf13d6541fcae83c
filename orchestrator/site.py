"""Where and when a mission is deployed: ``[site]`` (x -> longitude/latitude, t -> UTC time) and
``[metadata]`` (who made the data, under which licence: ACDD-1.3 attributes of the NetCDF file).

The wave's model is a plane wave on a flat ocean, so the map from x to the Earth is the local
tangent plane at the site: x runs along the bearing ``heading`` (degrees clockwise from true
north) from the point (``latitude``, ``longitude``) where x = 0, and a displacement of x metres is
``x sin(heading)`` east and ``x cos(heading)`` north, turned into degrees with the WGS 84 radii of
curvature at the site (meridional M, prime vertical N).  Against the WGS 84 geodesic along the
same bearing (pyproj's ``Geod.fwd``) the position differs by about x^2 tan(latitude) / (2 N),
second order in x: at 45 deg 1 mm for x = 100 m, 9 cm at 1 km, 9 m at 10 km (at 80 deg five times
more; ``tests/test_site.py`` holds the bound).  The example missions span ~100 m; a mission that
travels tens of kilometres has left the flat plane-wave model anyway.
"""
from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np

from .values import finite_number

#: WGS 84 ellipsoid
WGS84_A = 6378137.0  #: semi-major axis [m]
WGS84_F = 1 / 298.257223563  #: flattening
WGS84_E2 = WGS84_F * (2 - WGS84_F)  #: first eccentricity squared

#: how the NetCDF file says where lon/lat come from
METHOD = ("local tangent plane at the site (WGS 84 radii of curvature): x is the distance along "
          "the bearing site.heading from (site.latitude, site.longitude)")

#: latest start a file can hold: xarray and OpenDrift decode times as numpy datetime64[ns]
LATEST = dt.datetime(2262, 4, 11, tzinfo=dt.timezone.utc)
EARLIEST = dt.datetime(1678, 1, 1, tzinfo=dt.timezone.utc)


class SiteError(ValueError):
    """One line naming the key (``site.latitude: ...``); mission.py turns it into a MissionError."""


@dataclass(frozen=True)
class Site:
    latitude: float  #: of x = 0 [degrees north]
    longitude: float  #: of x = 0 [degrees east], in [-180, 180)
    heading: float = 90.0  #: bearing of the wave's +x axis [degrees clockwise from true north]
    start: str = "1970-01-01T00:00:00+00:00"  #: UTC time of t = 0, ISO 8601

    @property
    def start_time(self) -> dt.datetime:
        return dt.datetime.fromisoformat(self.start)

    def lonlat(self, x) -> tuple[np.ndarray, np.ndarray]:
        """x [m] along the heading -> (longitude [degrees_east, -180..180), latitude [degrees_north])."""
        x = np.asarray(x, dtype=float)
        phi = math.radians(self.latitude)
        s2 = math.sin(phi) ** 2
        meridional = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
        prime = WGS84_A / math.sqrt(1 - WGS84_E2 * s2)
        bearing = math.radians(self.heading)
        lat = self.latitude + np.degrees(x * math.cos(bearing) / meridional)
        lon = self.longitude + np.degrees(x * math.sin(bearing) / (prime * math.cos(phi)))
        return (lon + 180.0) % 360.0 - 180.0, lat


SITE_KEYS = ("latitude", "longitude", "heading", "start")

#: [metadata] keys: ACDD-1.3 global attributes a user states about the data (all strings)
METADATA_KEYS = ("creator_name", "creator_email", "creator_url", "creator_type",
                 "creator_institution", "institution", "project", "program", "license",
                 "publisher_name", "publisher_email", "publisher_url", "publisher_type",
                 "publisher_institution", "contributor_name", "contributor_role",
                 "acknowledgement", "naming_authority", "id", "title", "summary", "keywords",
                 "keywords_vocabulary", "references", "comment", "platform", "instrument",
                 "metadata_link", "product_version")
_TYPES = ("person", "group", "institution", "position")


def _number(key: str, value) -> float:
    return finite_number(f"site.{key}", value, SiteError)


def _start(value) -> str:
    """ISO 8601 text or a TOML date-time -> the canonical ISO text in UTC."""
    if isinstance(value, dt.datetime):
        when = value
    elif isinstance(value, str):
        try:
            text = value.strip()  # Python 3.10 reads no "Z"
            when = dt.datetime.fromisoformat(text[:-1] + "+00:00" if text[-1:] in "Zz" and text
                                             else text)
        except ValueError:
            raise SiteError(f"site.start: not an ISO 8601 date-time (e.g. "
                            f"\"2024-06-01T12:00:00Z\"), got {value!r}") from None
    elif isinstance(value, dt.date):
        when = dt.datetime(value.year, value.month, value.day)
    else:
        raise SiteError(f"site.start: expected an ISO 8601 date-time, got {value!r}")
    if when.tzinfo is None:  # a time without offset is UTC (documented)
        when = when.replace(tzinfo=dt.timezone.utc)
    when = when.astimezone(dt.timezone.utc)
    if not EARLIEST <= when < LATEST:
        raise SiteError(f"site.start: must lie in [1678-01-01, 2262-04-11) UTC (numpy "
                        f"datetime64[ns], which xarray and OpenDrift decode to), got {value!r}")
    return when.isoformat()


def parse_site(table) -> Site:
    """Validate ``[site]``; every value range-checked, one line per error."""
    if not isinstance(table, dict):
        raise SiteError(f"site: expected a table [site], got {table!r}")
    for key in table:
        if key not in SITE_KEYS:
            raise SiteError(f"site.{key}: unknown key (known: {', '.join(SITE_KEYS)})")
    for key in ("latitude", "longitude"):
        if key not in table:
            raise SiteError(f"site.{key}: missing (the {key} of x = 0, in degrees)")
    lat = _number("latitude", table["latitude"])
    if not -90.0 < lat < 90.0:
        raise SiteError(f"site.latitude: must lie in (-90, 90) degrees north (a pole has no "
                        f"east for the tangent plane), got {lat!r}")
    lon = _number("longitude", table["longitude"])
    if not -180.0 <= lon <= 360.0:
        raise SiteError(f"site.longitude: must lie in [-180, 360] degrees east, got {lon!r}")
    heading = _number("heading", table.get("heading", 90.0))
    if not 0.0 <= heading < 360.0:
        raise SiteError(f"site.heading: must lie in [0, 360) degrees clockwise from north, "
                        f"got {heading!r}")
    start = _start(table.get("start", Site.start))
    return Site(lat, (lon + 180.0) % 360.0 - 180.0, heading, start)


def parse_metadata(table) -> tuple[tuple[str, str], ...]:
    """Validate ``[metadata]``: known ACDD keys, string values."""
    if not isinstance(table, dict):
        raise SiteError(f"metadata: expected a table [metadata], got {table!r}")
    out = []
    for key, value in table.items():
        if key not in METADATA_KEYS:
            raise SiteError(f"metadata.{key}: unknown key (known: {', '.join(METADATA_KEYS)})")
        if not isinstance(value, str) or not value.strip():
            raise SiteError(f"metadata.{key}: expected a non-empty string, got {value!r}")
        if key.endswith("_type") and value not in _TYPES:
            raise SiteError(f"metadata.{key}: expected one of {list(_TYPES)}, got {value!r}")
        if key.endswith("_email") and "@" not in value:
            raise SiteError(f"metadata.{key}: not an e-mail address, got {value!r}")
        if (key.endswith("_url") or key == "metadata_link") and \
                not value.startswith(("http://", "https://")):
            raise SiteError(f"metadata.{key}: expected an http(s):// address, got {value!r}")
        if key == "id" and any(c.isspace() for c in value):
            raise SiteError(f"metadata.id: must contain no blanks, got {value!r}")
        out.append((key, value))
    return tuple(out)
