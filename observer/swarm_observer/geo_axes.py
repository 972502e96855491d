"""The map's axes in longitude and latitude, for a geo-referenced mission (`--georef georef.json`).

The map stays drawn in cells (one square per cell, as the drones see the grid), so nothing of the mission
moves; what changes is how its axes read: the x axis is labelled in degrees of longitude where lines of equal
longitude meet the map's southern edge, the y axis in degrees of latitude where lines of equal latitude meet
its western edge, and those lines are drawn over the map (dotted). On a map in WGS84 lon/lat they are the
grid's own rows and columns; on a UTM map they tilt slightly (grid north is not true north off the zone's
central meridian), as on the incident map's graticule.
"""

from __future__ import annotations

from typing import Any

from .geo import GeoRef

#: Points sampled along an edge to find where a tick's degree value meets it.
EDGE_SAMPLES = 256
GRATICULE = {"colors": "0.25", "linewidths": 0.6, "linestyles": ":", "alpha": 0.8}


def degrees_label(value: float, step: float, positive: str, negative: str) -> str:
    """`7.985°E` / `47.86°N` with as many decimals as the tick step needs."""
    decimals = next((d for d in range(8) if abs(step * 10**d - round(step * 10**d)) < 1e-6 * 10**d), 7)
    hemisphere = positive if value >= 0 else negative
    return f"{abs(value):.{decimals}f}°{hemisphere}"


def _ticks(lo: float, hi: float) -> list[float]:
    from matplotlib.ticker import MaxNLocator

    return [t for t in MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10], min_n_ticks=3).tick_values(lo, hi) if lo <= t <= hi]


def edge_ticks(geo: GeoRef, axis: str) -> tuple[list[float], list[float], float]:
    """Where round degree values meet the map's edge: for axis "x" the longitudes along the southern edge,
    for "y" the latitudes along the western edge. Returns (positions in drawing coordinates, degree values,
    the ticks' step)."""
    import numpy as np

    n = geo.width if axis == "x" else geo.height
    pos = np.linspace(-0.5, n - 0.5, EDGE_SAMPLES)
    if axis == "x":
        deg = np.array([geo.lonlat(p, -0.5)[0] for p in pos])
    else:
        deg = np.array([geo.lonlat(-0.5, p)[1] for p in pos])
    # Longitude grows east and latitude north, so each is monotonic along its edge (a UTM map's rotation is
    # a few degrees at most).
    if deg[-1] < deg[0]:
        pos, deg = pos[::-1], deg[::-1]
    values = _ticks(float(deg.min()), float(deg.max()))
    step = values[1] - values[0] if len(values) > 1 else max(abs(float(deg[-1] - deg[0])), 1e-9)
    return [float(np.interp(v, deg, pos)) for v in values], values, step


def label_axes(ax: Any, geo: GeoRef) -> None:
    """Labels `ax` (the map, drawn in cells) in longitude and latitude and draws the graticule of its ticks."""
    import numpy as np

    xs, lons, lon_step = edge_ticks(geo, "x")
    ys, lats, lat_step = edge_ticks(geo, "y")
    ax.set_xticks(xs, [degrees_label(v, lon_step, "E", "W") for v in lons])
    ax.set_yticks(ys, [degrees_label(v, lat_step, "N", "S") for v in lats])
    ax.set_xlabel(f"longitude (WGS84; the map's cells are {geo.crs_name()} squares)")
    ax.set_ylabel("latitude (WGS84)")
    gx, gy = np.meshgrid(np.linspace(-0.5, geo.width - 0.5, 65), np.linspace(-0.5, geo.height - 0.5, 65))
    both = [[geo.lonlat(x, y) for x, y in zip(rx, ry)] for rx, ry in zip(gx, gy)]
    lon = np.array([[p[0] for p in row] for row in both])
    lat = np.array([[p[1] for p in row] for row in both])
    if len(lons) > 0:
        ax.contour(gx, gy, lon, levels=sorted(lons), zorder=1.5, **GRATICULE)
    if len(lats) > 0:
        ax.contour(gx, gy, lat, levels=sorted(lats), zorder=1.5, **GRATICULE)
