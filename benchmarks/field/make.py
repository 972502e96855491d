"""Makes the field walkthrough's inputs (docs/field.md): a GeoTIFF of the held-out `trail-64.csv` map
placed on a made-up but plausible spot (the slopes south-east of the Feldberg, Black Forest, UTM 32N,
30 m cells), and a search-area polygon inside it as GeoJSON and KML.

Run from the repository root with a Python that has rasterio: `.venv/bin/python benchmarks/field/make.py`.
The place is invented for the walkthrough: the map is a generated trail map, not real data.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin
from rasterio.warp import transform

HERE = Path(__file__).parent
SOURCE = HERE.parent / "heldout" / "trail-64.csv"
WEST, NORTH, CELL = 424_000.0, 5_303_000.0, 30.0  # UTM 32N, metres
CRS = "EPSG:32632"


def main() -> None:
    values = np.loadtxt(SOURCE, delimiter=",", dtype=np.float32)
    height, width = values.shape
    with rasterio.open(
        HERE / "feldberg-trail-64.tif", "w", driver="GTiff", width=width, height=height, count=1,
        dtype="float32", crs=CRS, transform=from_origin(WEST, NORTH, CELL, CELL), nodata=-1.0,
    ) as dst:
        dst.write(values, 1)
    # A sector inside the raster, drawn in UTM and stored in WGS84 lon/lat (counter-clockwise).
    east, south = WEST + width * CELL, NORTH - height * CELL
    xs = [WEST + 150, east - 300, east - 120, WEST + 600, WEST + 150]
    ys = [south + 200, south + 120, NORTH - 250, NORTH - 150, south + 200]
    lons, lats = transform(CRS, "EPSG:4326", xs, ys)
    ring = [[round(lon, 7), round(lat, 7)] for lon, lat in zip(lons, lats)]
    feature = {"type": "Feature", "properties": {"name": "sector A"},
               "geometry": {"type": "Polygon", "coordinates": [ring]}}
    (HERE / "sector.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [feature]},
                                                    indent=1) + "\n")
    coords = " ".join(f"{lon},{lat},0" for lon, lat in ring)
    (HERE / "sector.kml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2">\n<Document>\n'
        "<name>sector A</name>\n<Placemark>\n<name>sector A</name>\n<Polygon>\n<outerBoundaryIs>\n"
        f"<LinearRing>\n<coordinates>\n{coords}\n</coordinates>\n</LinearRing>\n</outerBoundaryIs>\n"
        "</Polygon>\n</Placemark>\n</Document>\n</kml>\n")


if __name__ == "__main__":
    main()
