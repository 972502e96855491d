"""Where a mission's cells are on the Earth: the `georef.json` that `swarm-lab launch --export` and
`swarm-train eval --export` write (a CRS, WGS84 or a UTM zone, and the raster's affine), turned into lon/lat.

`python -m swarm_observer.geo DIR/georef.json X,Y [X,Y ...]` prints each cell centre's longitude and latitude;
the observer's `--georef` draws its map axes in lon/lat with it (`geo_axes.py`).
The UTM inverse is the USGS series (Snyder, "Map Projections: A Working Manual", 1987, p. 63), the one the
Rust side's `utm` crate uses; tests/test_exports.py holds both to PROJ.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

A, F, K0 = 6_378_137.0, 1 / 298.257223563, 0.9996  # WGS84 and the UTM scale on the central meridian
E2 = F * (2 - F)
EP2 = E2 / (1 - E2)


def utm_to_lonlat(easting: float, northing: float, zone: int, north: bool) -> tuple[float, float]:
    """Longitude and latitude (degrees) of a UTM coordinate in `zone`."""
    x, y = easting - 500_000.0, northing - (0.0 if north else 10_000_000.0)
    m = y / K0
    mu = m / (A * (1 - E2 / 4 - 3 * E2**2 / 64 - 5 * E2**3 / 256))
    e1 = (1 - math.sqrt(1 - E2)) / (1 + math.sqrt(1 - E2))
    phi = (mu + (3 * e1 / 2 - 27 * e1**3 / 32) * math.sin(2 * mu) + (21 * e1**2 / 16 - 55 * e1**4 / 32)
           * math.sin(4 * mu) + 151 * e1**3 / 96 * math.sin(6 * mu) + 1097 * e1**4 / 512 * math.sin(8 * mu))
    s, c, t = math.sin(phi), math.cos(phi), math.tan(phi)
    n1 = A / math.sqrt(1 - E2 * s * s)
    t1, c1 = t * t, EP2 * c * c
    r1 = A * (1 - E2) / (1 - E2 * s * s) ** 1.5
    d = x / (n1 * K0)
    lat = phi - (n1 * t / r1) * (d**2 / 2 - (5 + 3 * t1 + 10 * c1 - 4 * c1**2 - 9 * EP2) * d**4 / 24
                                 + (61 + 90 * t1 + 298 * c1 + 45 * t1**2 - 252 * EP2 - 3 * c1**2) * d**6 / 720)
    lon = (d - (1 + 2 * t1 + c1) * d**3 / 6
           + (5 - 2 * c1 + 28 * t1 - 3 * c1**2 + 8 * EP2 + 24 * t1**2) * d**5 / 120) / c
    return math.degrees(lon) + (zone - 1) * 6 - 180 + 3, math.degrees(lat)


@dataclass(frozen=True)
class GeoRef:
    """A grid's place: `crs` is "Wgs84" or {"Utm": {"zone", "north"}}; `transform` GDAL's six coefficients."""

    crs: object
    transform: tuple[float, ...]
    width: int
    height: int

    @staticmethod
    def load(path: Path) -> GeoRef:
        """Reads a `georef.json`; a file that is not one raises `GeoRefError` naming the file and field."""
        p = Path(path)
        try:
            d = json.loads(p.read_text())
        except OSError as e:
            raise GeoRefError(f"{p}: {e.strerror}") from None
        except ValueError as e:
            raise GeoRefError(f"{p}: not JSON ({e})") from None
        return GeoRef.from_dict(d, str(p))

    @staticmethod
    def from_dict(d: object, source: str) -> GeoRef:
        """A geo-reference from its JSON form (`georef.json`, a recording's header); errors name `source`."""
        if not isinstance(d, dict):
            raise GeoRefError(f"{source}: a geo-reference is an object with crs, transform, width, height")
        for field in ("crs", "transform", "width", "height"):
            if field not in d:
                raise GeoRefError(f"{source}: field {field!r} is missing")
        crs = d["crs"]
        if crs != "Wgs84" and not (isinstance(crs, dict) and isinstance(crs.get("Utm"), dict)
                                   and {"zone", "north"} <= set(crs["Utm"])):
            raise GeoRefError(f"{source}: field 'crs' is {crs!r}, not \"Wgs84\" or {{\"Utm\": {{zone, north}}}}")
        try:
            transform = tuple(float(v) for v in d["transform"])
            width, height = int(d["width"]), int(d["height"])
        except (TypeError, ValueError) as e:
            raise GeoRefError(f"{source}: field 'transform', 'width' or 'height' is not numeric ({e})") from None
        if len(transform) != 6:
            raise GeoRefError(f"{source}: field 'transform' has {len(transform)} coefficients, GDAL's affine 6")
        return GeoRef(crs, transform, width, height)

    def to_dict(self) -> dict[str, object]:
        """The JSON form `from_dict` reads (as `georef.json`)."""
        return {"crs": self.crs, "transform": list(self.transform), "width": self.width, "height": self.height}

    def lonlat(self, x: float, y: float) -> tuple[float, float]:
        """(lon, lat) in degrees of a point in the map's drawing coordinates: cell (x, y)'s centre is at (x, y)
        (x east, y north from the southern row), its south-west corner at (x - 0.5, y - 0.5)."""
        c = self.transform
        col, row = x + 0.5, self.height - (y + 0.5)
        px, py = c[0] + col * c[1] + row * c[2], c[3] + col * c[4] + row * c[5]
        if self.crs == "Wgs84":
            return px, py
        utm = self.crs["Utm"]  # type: ignore[index]
        return utm_to_lonlat(px, py, int(utm["zone"]), bool(utm["north"]))

    def cell_lonlat(self, x: int, y: int) -> tuple[float, float]:
        """The centre of cell (x east, y north from the southern row), as (lon, lat) in degrees."""
        return self.lonlat(x, y)

    def crs_name(self) -> str:
        """"WGS84 lon/lat" or "UTM 32N": what the map's cells are squares of."""
        if self.crs == "Wgs84":
            return "WGS84 lon/lat"
        utm = self.crs["Utm"]  # type: ignore[index]
        return f"UTM {int(utm['zone'])}{'N' if utm['north'] else 'S'}"


class GeoRefError(ValueError):
    """A geo-reference that cannot be used; the message names the file (or recording) and the field."""


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print("usage: python -m swarm_observer.geo GEOREF.json X,Y [X,Y ...]", file=sys.stderr)
        return 2
    try:
        geo = GeoRef.load(Path(argv[0]))
    except GeoRefError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for cell in argv[1:]:
        try:
            x, y = (int(v) for v in cell.split(","))
        except ValueError:
            print(f"error: cell {cell!r} is not X,Y", file=sys.stderr)
            return 2
        lon, lat = geo.cell_lonlat(x, y)
        print(f"{x},{y}\t{lon:.7f}\t{lat:.7f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
