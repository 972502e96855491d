"""The field exports and the GeoTIFF reader against third-party tools (issue 18): GPX and KML validated by lxml
against the official GPX 1.1 and KML 2.2 schemas (tests/schemas/), GPX parsed by gpxpy, GeoJSON by shapely
with every coordinate inside the input raster's bounds, QGroundControl plans checked against the documented
.plan structure, and GeoTIFFs written by GDAL (rasterio) read back by `swarm-train` with the same size and
bounds. Needs the release binaries (scripts/test.sh builds them) and the `test` extra."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gpxpy
import numpy as np
import pytest
import rasterio
from lxml import etree
from rasterio.transform import from_origin
from rasterio.warp import transform_bounds
from shapely.geometry import Point, box, shape

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("CARGO_TARGET_DIR") or REPO / "target") / "release"
FIELD = REPO / "benchmarks" / "field"
TIF, AREA = FIELD / "feldberg-trail-64.tif", FIELD / "sector.geojson"
SCHEMAS = Path(__file__).parent / "schemas"
ENV = {**os.environ, "RUST_LOG": "warn"}

pytestmark = pytest.mark.skipif(not (BIN / "swarm-train").exists(), reason="release binaries not built")


def run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    p = subprocess.run([str(a) for a in args], capture_output=True, text=True, env=ENV, timeout=300)
    assert p.returncode == 0, p.stderr
    return p


@pytest.fixture(scope="module")
def eval_export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("eval-export")
    run(BIN / "swarm-train", "eval", "--heatmap", TIF, "--area", AREA, "--episodes", "2", "--quiet",
        "--alt-m", "80", "--export", out)
    return out


@pytest.fixture(scope="module")
def launch_export(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("launch-export")
    p = run(BIN / "swarm-lab", "launch", "--agents", "3", "--heatmap", TIF, "--area", FIELD / "sector.kml",
            "--tick-ms", "50", "--timeout-s", "120", "--json", "--export", out)
    return out, json.loads(p.stdout)


def lonlat_bounds() -> tuple[float, float, float, float]:
    with rasterio.open(TIF) as src:
        return transform_bounds(src.crs, "EPSG:4326", *src.bounds, densify_pts=21)


def kml_schema() -> etree.XMLSchema:
    class Local(etree.Resolver):
        """ogckml22.xsd imports xAL from docs.oasis-open.org: serve the local copy (no network)."""

        def resolve(self, url, pubid, context):  # noqa: ANN001, ANN201
            if url.endswith("xAL.xsd"):
                return self.resolve_filename(str(SCHEMAS / "xAL.xsd"), context)
            return None

    parser = etree.XMLParser()
    parser.resolvers.add(Local())
    return etree.XMLSchema(etree.parse(str(SCHEMAS / "ogckml22.xsd"), parser))


def each_export(eval_export: Path, launch_export: tuple[Path, dict]) -> list[Path]:
    return [eval_export, launch_export[0]]


def test_gpx_is_valid_gpx_1_1_inside_the_raster(eval_export: Path, launch_export: tuple[Path, dict]) -> None:
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "gpx.xsd")))
    west, south, east, north = lonlat_bounds()
    for d in each_export(eval_export, launch_export):
        doc = etree.parse(str(d / "mission.gpx"))
        assert schema.validate(doc), schema.error_log
        gpx = gpxpy.parse((d / "mission.gpx").read_text())
        assert gpx.version == "1.1"
        points = [p for t in gpx.tracks for s in t.segments for p in s.points] + gpx.waypoints
        assert len(gpx.tracks) >= 3 and len(points) > len(gpx.tracks)
        for p in points:
            assert west <= p.longitude <= east and south <= p.latitude <= north, (p.longitude, p.latitude)
    assert {p.elevation for t in gpxpy.parse((eval_export / "mission.gpx").read_text()).tracks
            for s in t.segments for p in s.points} == {80.0}


def test_kml_is_valid_kml_2_2(eval_export: Path, launch_export: tuple[Path, dict]) -> None:
    schema = kml_schema()
    for d in each_export(eval_export, launch_export):
        doc = etree.parse(str(d / "mission.kml"))
        assert schema.validate(doc), schema.error_log
        ns = {"k": "http://www.opengis.net/kml/2.2"}
        assert len(doc.findall(".//k:LineString", ns)) + len(doc.findall(".//k:Point", ns)) >= 3
        assert doc.findall(".//k:Polygon", ns)


def test_geojson_is_valid_and_inside_the_raster(eval_export: Path, launch_export: tuple[Path, dict]) -> None:
    bounds = box(*lonlat_bounds())
    for d in each_export(eval_export, launch_export):
        fc = json.loads((d / "mission.geojson").read_text())
        assert fc["type"] == "FeatureCollection"
        kinds = [f["properties"]["kind"] for f in fc["features"]]
        assert kinds.count("track") >= 3 and "searched" in kinds
        for f in fc["features"]:
            g = shape(f["geometry"])
            assert g.is_valid, f
            assert bounds.covers(g), (f["properties"], g.bounds, bounds.bounds)
            if g.geom_type == "Polygon":
                assert g.exterior.is_ccw, "RFC 7946: outer rings are counter-clockwise"


def test_plans_follow_qgroundcontrol_structure(eval_export: Path, launch_export: tuple[Path, dict]) -> None:
    west, south, east, north = lonlat_bounds()
    for d in each_export(eval_export, launch_export):
        plans = sorted(d.glob("drone-*.plan"))
        assert len(plans) >= 3
        for path in plans:
            plan = json.loads(path.read_text())
            assert (plan["fileType"], plan["version"], plan["groundStation"]) == ("Plan", 1, "QGroundControl")
            assert {"version", "circles", "polygons"} <= plan["geoFence"].keys()
            assert {"version", "points"} <= plan["rallyPoints"].keys()
            m = plan["mission"]
            assert m["version"] == 2 and len(m["plannedHomePosition"]) == 3
            items = m["items"]
            assert [i["command"] for i in items][0] == 22 and items[-1]["command"] == 20
            assert all(i["command"] == 16 for i in items[1:-1])
            for i, item in enumerate(items):
                assert item["type"] == "SimpleItem" and item["doJumpId"] == i + 1 and len(item["params"]) == 7
                assert item["frame"] == 3 and item["autoContinue"] is True
            for item in items[:-1]:
                lat, lon, alt = item["params"][4:7]
                assert west <= lon <= east and south <= lat <= north
                assert alt == item["Altitude"]


def test_launch_reports_minutes_and_lists_the_files(launch_export: tuple[Path, dict]) -> None:
    out, summary = launch_export
    assert summary["success"], summary
    assert summary["cell_m"] == 30.0
    assert summary["minutes_to_target"] == pytest.approx(summary["rounds_to_target"] * 30 * 2 ** 0.5 / 10 / 60)
    assert sorted(Path(p).name for p in summary["exported"]) == sorted(p.name for p in out.iterdir())
    assert all(len(d["path"]) > 1 for d in summary["drones"])


def write_tif(path: Path, crs: str, transform: rasterio.Affine, width: int, height: int) -> None:
    values = np.arange(width * height, dtype=np.float32).reshape(height, width) + 1
    with rasterio.open(path, "w", driver="GTiff", width=width, height=height, count=1, dtype="float32",
                       crs=crs, transform=transform) as dst:
        dst.write(values, 1)


@pytest.mark.parametrize("crs,transform", [
    ("EPSG:4326", from_origin(8.0, 48.0, 0.0005, 0.0004)),
    ("EPSG:32632", from_origin(424_000.0, 5_303_000.0, 25.0, 25.0)),
    ("EPSG:32733", from_origin(500_000.0, 8_900_000.0, 40.0, 40.0)),
])
def test_gdal_geotiffs_read_back_with_the_same_size_and_bounds(tmp_path: Path, crs: str,
                                                              transform: rasterio.Affine) -> None:
    tif = tmp_path / "gdal.tif"
    write_tif(tif, crs, transform, 23, 17)
    out = tmp_path / "eval.json"
    run(BIN / "swarm-train", "eval", "--heatmap", tif, "--episodes", "1", "--quiet", "--json", out)
    summary = json.loads(out.read_text())
    geo = summary["georef"]
    assert summary["grid"] == [23, 17] and (geo["width"], geo["height"]) == (23, 17)
    with rasterio.open(tif) as src:
        utm = geo["crs"]["Utm"] if isinstance(geo["crs"], dict) else None
        ours_epsg = 4326 if utm is None else (32600 if utm["north"] else 32700) + utm["zone"]
        assert src.crs.to_epsg() == ours_epsg
        c = geo["transform"]
        ours = (c[0], c[3] + 17 * c[5], c[0] + 23 * c[1], c[3])
        assert ours == pytest.approx(tuple(src.bounds), abs=1e-9)


def test_our_cell_centres_match_proj(tmp_path: Path) -> None:
    """The UTM maths (the `utm` crate) against PROJ, through rasterio: a track's lon/lat vs. the raster's."""
    from rasterio.warp import transform as warp

    d = tmp_path / "exp"
    run(BIN / "swarm-train", "eval", "--heatmap", TIF, "--episodes", "1", "--quiet", "--export", d)
    geo = json.loads((d / "georef.json").read_text())
    c, h = geo["transform"], geo["height"]
    # The plan's take-off point: the spawn cell's centre, at full precision (GeoJSON rounds to 1e-7 degrees).
    lat, lon = json.loads((d / "drone-0.plan").read_text())["mission"]["items"][0]["params"][4:6]
    xs, ys = warp("EPSG:4326", "EPSG:32632", [lon], [lat])
    col, row = (xs[0] - c[0]) / c[1], (ys[0] - c[3]) / c[5]
    # A cell centre: .5 in pixel units, to 1e-3 of a 30 m cell (3 cm; the utm crate's inverse series is
    # about 4 mm off PROJ here).
    assert col % 1 == pytest.approx(0.5, abs=1e-3) and row % 1 == pytest.approx(0.5, abs=1e-3)
    assert 0 <= col < geo["width"] and 0 <= row < h


def test_the_observer_places_cells_where_the_exports_do(eval_export: Path) -> None:
    """swarm_observer.geo (for printing and plotting cells in lon/lat) agrees with the Rust exports."""
    from swarm_observer.geo import GeoRef

    geo = GeoRef.load(eval_export / "georef.json")
    fc = json.loads((eval_export / "mission.geojson").read_text())
    track = next(f for f in fc["features"] if f["properties"]["kind"] == "track")
    first = track["geometry"]["coordinates"][0]
    plan = json.loads((eval_export / "drone-0.plan").read_text())
    lat, lon = plan["mission"]["items"][0]["params"][4:6]
    assert first == pytest.approx([lon, lat], abs=1e-7)
    # Drone 0's spawn cell, found by scanning: the observer's centre of some cell is the plan's take-off.
    best = min(((x, y) for x in range(geo.width) for y in range(geo.height)),
               key=lambda c: math.dist(geo.cell_lonlat(*c), (lon, lat)))
    # Within 1e-7 degrees (1 cm): the two implementations of the same series differ by millimetres.
    assert geo.cell_lonlat(*best) == pytest.approx((lon, lat), abs=1e-7)
    p = subprocess.run([sys.executable, "-m", "swarm_observer.geo", str(eval_export / "georef.json"),
                        f"{best[0]},{best[1]}"], capture_output=True, text=True, check=True)
    cell, plon, plat = p.stdout.split()
    assert cell == f"{best[0]},{best[1]}"
    assert (float(plon), float(plat)) == pytest.approx((lon, lat), abs=2e-7)


def test_the_flown_grid_is_the_masked_raster_and_the_observer_reads_it(eval_export: Path,
                                                                      launch_export: tuple[Path, dict]) -> None:
    """`heatmap.csv` is the grid the drones flew: the raster's cells, zero where a cell's centre lies
    outside the area (shapely decides, from the same polygon file), so the observer given it
    (`--heatmap heatmap.csv --georef georef.json`) counts the found share over the drones' own map."""
    from swarm_observer import heatmap
    from swarm_observer.geo import GeoRef

    area = shape(json.loads(AREA.read_text())["features"][0]["geometry"])
    with rasterio.open(TIF) as src:
        raster = src.read(1)
    for d in each_export(eval_export, launch_export):
        hm, geo = heatmap.load(d / "heatmap.csv"), GeoRef.load(d / "georef.json")
        assert (hm.width, hm.height) == (geo.width, geo.height) == (raster.shape[1], raster.shape[0])
        inside = outside = 0
        for y in range(hm.height):
            for x in range(hm.width):
                w = hm.weights[y * hm.width + x]
                if area.contains(Point(*geo.cell_lonlat(x, y))):
                    inside += 1
                    # Row 0 of the raster is its northern edge; the grid's y grows north.
                    assert (w > 0) == (raster[hm.height - 1 - y, x] > 0), (x, y)
                else:
                    outside += 1
                    assert w == 0, f"cell {x},{y} lies outside the area but weighs {w}"
        assert inside > 0 and outside > 0, (inside, outside)
