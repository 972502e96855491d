"""A geo-referenced mission's map reads longitude and latitude: the tick labels are the degrees where the
graticule meets the map's edges (checked against the geo-reference itself and, for the walkthrough's UTM raster,
against rasterio's bounds), the graticule is drawn, `--georef` of another size is refused naming the file, and a
recording keeps the geo-reference so its replay draws the same axes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest

from swarm_observer import heatmap
from swarm_observer.cli import main, replay_state
from swarm_observer.geo import GeoRef
from swarm_observer.geo_axes import degrees_label, edge_ticks
from swarm_observer.record import Recorder
from swarm_observer.render import draw, new_figure

REPO = Path(__file__).resolve().parents[2]
FIELD_TIF = REPO / "benchmarks/field/feldberg-trail-64.tif"

# The bundled 30x30 map placed in WGS84 lon/lat (cells of 0.001 by 0.0008 degrees, north-west corner at
# 8.0 E, 48.0 N) and in UTM 32N (30 m cells, as the walkthrough's raster).
WGS84 = GeoRef("Wgs84", (8.0, 0.001, 0.0, 48.0, 0.0, -0.0008), 30, 30)
UTM = GeoRef({"Utm": {"zone": 32, "north": True}}, (424_000.0, 30.0, 0.0, 5_303_000.0, 0.0, -30.0), 30, 30)


def degrees(label: str) -> float:
    """The signed value of a tick label such as `8.005°E` or `47.99°N`."""
    m = re.fullmatch(r"(\d+(?:\.\d+)?)°([NSEW])", label)
    assert m, f"tick label {label!r} is not degrees"
    return float(m[1]) * (-1 if m[2] in "SW" else 1)


def the_map(geo: GeoRef | None) -> matplotlib.axes.Axes:
    from swarm_observer.state import MissionState

    fig = new_figure()
    draw(fig, MissionState(heatmap.load(), mission=1, georef=geo))
    return fig.axes[0]


@pytest.mark.parametrize("geo", [WGS84, UTM], ids=["wgs84", "utm32n"])
def test_the_map_axes_read_lon_lat_where_the_graticule_meets_the_edges(geo: GeoRef) -> None:
    ax = the_map(geo)
    assert ax.get_xlabel().startswith("longitude") and ax.get_ylabel().startswith("latitude")
    xs = [(t, degrees(lab.get_text())) for t, lab in zip(ax.get_xticks(), ax.get_xticklabels())]
    ys = [(t, degrees(lab.get_text())) for t, lab in zip(ax.get_yticks(), ax.get_yticklabels())]
    assert len(xs) >= 3 and len(ys) >= 3, (xs, ys)
    # Each label is the longitude (latitude) at its tick on the southern (western) edge, to the label's digits.
    for x, lon in xs:
        assert -0.5 <= x <= 29.5 and geo.lonlat(x, -0.5)[0] == pytest.approx(lon, abs=1e-6)
    for y, lat in ys:
        assert -0.5 <= y <= 29.5 and geo.lonlat(-0.5, y)[1] == pytest.approx(lat, abs=1e-6)
    # East is right and north is up.
    assert [lon for _, lon in xs] == sorted(lon for _, lon in xs)
    assert [lat for _, lat in ys] == sorted(lat for _, lat in ys)
    # The graticule: the meridians and parallels of the tick labels, drawn over the map.
    from matplotlib.contour import ContourSet

    meridians, parallels = (c for c in ax.collections if isinstance(c, ContourSet))
    assert list(meridians.levels) == pytest.approx([lon for _, lon in xs])
    assert list(parallels.levels) == pytest.approx([lat for _, lat in ys])


def test_without_a_georef_the_axes_stay_in_cells() -> None:
    ax = the_map(None)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (cells, east)", "y (cells, north)")


def test_labels_carry_the_digits_their_step_needs() -> None:
    assert degrees_label(7.985, 0.005, "E", "W") == "7.985°E"
    assert degrees_label(-0.0025, 0.0025, "N", "S") == "0.0025°S"
    assert degrees_label(48.0, 0.5, "N", "S") == "48.0°N"
    assert degrees_label(12.0, 2.0, "E", "W") == "12°E"


def test_the_walkthrough_rasters_edges_agree_with_rasterio() -> None:
    """On the UTM 32N raster of docs/field.md the south-west corner's lon/lat is PROJ's (through rasterio)."""
    rasterio = pytest.importorskip("rasterio")
    from rasterio.warp import transform as warp

    with rasterio.open(FIELD_TIF) as src:
        t = src.transform
        geo = GeoRef({"Utm": {"zone": 32, "north": True}}, (t.c, t.a, t.b, t.f, t.d, t.e), src.width, src.height)
        b = src.bounds
        (lon,), (lat,) = warp(src.crs, "EPSG:4326", [b.left], [b.bottom])
    assert geo.lonlat(-0.5, -0.5) == pytest.approx((lon, lat), abs=1e-6)
    xs, lons, _ = edge_ticks(geo, "x")
    assert all(-0.5 <= x <= geo.width - 0.5 for x in xs) and len(lons) >= 3


def write_georef(path: Path, geo: GeoRef) -> Path:
    path.write_text(json.dumps(geo.to_dict()))
    return path


def test_a_georef_of_another_size_is_refused_naming_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    small = write_georef(tmp_path / "georef.json", GeoRef("Wgs84", WGS84.transform, 64, 64))
    code = main(["--connect", "tcp/127.0.0.1:9", "--text", "--georef", str(small)])
    err = capsys.readouterr().err
    assert code == 2 and f"--georef {small}: a 64x64 grid" in err and "30x30" in err, err
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps({"crs": "Wgs84", "transform": [1, 2, 3], "width": 30, "height": 30}))
    assert main(["--connect", "tcp/127.0.0.1:9", "--text", "--georef", str(broken)]) == 2
    assert "broken.json: field 'transform' has 3 coefficients" in capsys.readouterr().err


def test_a_recording_keeps_the_georef_and_its_replay_draws_lon_lat(tmp_path: Path) -> None:
    path = tmp_path / "geo.jsonl"
    rec = Recorder(path, heatmap.load(), georef=UTM)
    rec.close()
    st, _ = replay_state(path)
    assert st.georef == UTM
    fig = new_figure()
    draw(fig, st)
    assert fig.axes[0].get_xlabel().startswith("longitude")
    assert main(["replay", str(path), "--out", str(tmp_path / "geo.png")]) == 0
    assert (tmp_path / "geo.png").stat().st_size > 0
