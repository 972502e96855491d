"""Draws a field export (docs/field.md): the heatmap raster in lon/lat, the search-area polygon, the searched
cells and each drone's track, from `swarm-lab launch --export DIR` (or `swarm-train eval --export DIR`).

    .venv/bin/python benchmarks/field/render.py RASTER.tif AREA.geojson EXPORT_DIR OUT.png

Needs the observer's `test` extra (rasterio, shapely) and matplotlib.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import rasterio  # noqa: E402
from rasterio.warp import transform  # noqa: E402


def main(raster: Path, area: Path, export: Path, out: Path) -> None:
    with rasterio.open(raster) as src:
        values = src.read(1, masked=True)
        rows, cols = np.mgrid[0 : src.height + 1, 0 : src.width + 1]
        xs, ys = rasterio.transform.xy(src.transform, rows.ravel(), cols.ravel(), offset="ul")
        lons, lats = transform(src.crs, "EPSG:4326", xs, ys)
        crs = src.crs.to_string()
    lon = np.asarray(lons).reshape(rows.shape)
    lat = np.asarray(lats).reshape(rows.shape)
    fig, ax = plt.subplots(figsize=(8, 7.2), dpi=110)
    mesh = ax.pcolormesh(lon, lat, values, cmap="YlOrRd", shading="flat", alpha=0.85)
    fig.colorbar(mesh, ax=ax, shrink=0.8, label="likelihood (raster value)")
    fc = json.loads((export / "mission.geojson").read_text())
    for f in fc["features"]:
        if f["properties"]["kind"] == "searched":
            ring = np.asarray(f["geometry"]["coordinates"][0])
            ax.fill(ring[:, 0], ring[:, 1], color="#1f77b4", alpha=0.18, linewidth=0)
    colors = plt.get_cmap("tab10")
    for f in fc["features"]:
        if f["properties"]["kind"] != "track":
            continue
        d = f["properties"]["drone"]
        pts = np.atleast_2d(np.asarray(f["geometry"]["coordinates"]))
        ax.plot(pts[:, 0], pts[:, 1], "-", color=colors(d % 10), linewidth=1.6, label=f"drone {d}")
        ax.plot(pts[0, 0], pts[0, 1], "o", color="black", markersize=5)
    for feat in json.loads(area.read_text())["features"]:
        ring = np.asarray(feat["geometry"]["coordinates"][0])
        ax.plot(ring[:, 0], ring[:, 1], "--", color="black", linewidth=1.4)
    ax.plot([], [], "--", color="black", label="search area (--area)")
    ax.fill([], [], color="#1f77b4", alpha=0.18, label="searched cells")
    ax.set_xlabel("longitude (degrees E, WGS84)")
    ax.set_ylabel("latitude (degrees N, WGS84)")
    ax.set_aspect(1 / np.cos(np.radians(lat.mean())))
    ax.set_title(f"{fc.get('name', export.name)}\nraster {raster.name} ({crs}), tracks from {export.name}/",
                 fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    ax.ticklabel_format(useOffset=False)
    fig.tight_layout()
    fig.savefig(out)


if __name__ == "__main__":
    if len(sys.argv) != 5:
        print(__doc__, file=sys.stderr)
        raise SystemExit(2)
    main(*(Path(a) for a in sys.argv[1:]))
