//! Search-area files: the polygons of a GeoJSON (RFC 7946) or KML 2.2 file, in WGS84 lon/lat.
//!
//! Every Polygon and MultiPolygon of the file counts (a Feature, a FeatureCollection or a bare
//! geometry; KML Placemarks anywhere in the document); other geometries are ignored.

use std::path::Path;

use quick_xml::Reader;
use quick_xml::events::Event;
use swarm_geo::LonLat;
use swarm_geo::area::{Area, Polygon, Ring};

use crate::{FileError, whole_file};

fn invalid(path: &str, message: impl std::fmt::Display) -> FileError {
    FileError::Invalid {
        path: path.to_string(),
        message: message.to_string(),
    }
}

/// Reads an area file, choosing the parser by extension: .geojson or .json, or .kml.
pub fn load(path: &Path) -> Result<Area, FileError> {
    let name = path.display().to_string();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let area = match ext.as_str() {
        "geojson" | "json" => parse_geojson(&name, &text(path)?)?,
        "kml" => parse_kml(&name, &text(path)?)?,
        _ => {
            return Err(invalid(
                &name,
                format_args!(
                    "unsupported area extension {ext:?}: supported are .geojson, .json and .kml"
                ),
            ));
        }
    };
    if area.is_empty() {
        return Err(invalid(
            &name,
            "no Polygon or MultiPolygon with three or more vertices",
        ));
    }
    Ok(area)
}

fn text(path: &Path) -> Result<String, FileError> {
    let bytes = whole_file::read(path)?;
    String::from_utf8(bytes)
        .map_err(|e| invalid(&path.display().to_string(), format_args!("not UTF-8: {e}")))
}

/// A lon/lat position, checked to be one.
fn position(path: &str, at: &str, p: &[f64]) -> Result<LonLat, FileError> {
    match p {
        [lon, lat, ..] if (-180.0..=180.0).contains(lon) && (-90.0..=90.0).contains(lat) => {
            Ok(LonLat {
                lon: *lon,
                lat: *lat,
            })
        }
        _ => Err(invalid(
            path,
            format_args!("{at}: position {p:?} is not [longitude, latitude] in degrees"),
        )),
    }
}

/// The polygons of a GeoJSON text.
pub fn parse_geojson(path: &str, text: &str) -> Result<Area, FileError> {
    let gj: geojson::GeoJson = text
        .parse()
        .map_err(|e| invalid(path, format_args!("not GeoJSON: {e}")))?;
    let mut geometries: Vec<(String, geojson::Geometry)> = Vec::new();
    match gj {
        geojson::GeoJson::Geometry(g) => geometries.push(("geometry".into(), g)),
        geojson::GeoJson::Feature(f) => {
            geometries.extend(f.geometry.map(|g| ("feature".into(), g)))
        }
        geojson::GeoJson::FeatureCollection(fc) => {
            for (i, f) in fc.features.into_iter().enumerate() {
                geometries.extend(f.geometry.map(|g| (format!("features[{i}]"), g)));
            }
        }
    }
    let mut area = Area::default();
    for (at, g) in geometries {
        collect(path, &at, g.value, &mut area)?;
    }
    Ok(area)
}

fn collect(path: &str, at: &str, value: geojson::Value, area: &mut Area) -> Result<(), FileError> {
    let ring = |r: &[Vec<f64>]| -> Result<Ring, FileError> {
        r.iter().map(|p| position(path, at, p)).collect()
    };
    let polygon = |rings: &[Vec<Vec<f64>>]| -> Result<Polygon, FileError> {
        let exterior = ring(rings.first().map(Vec::as_slice).unwrap_or_default())?;
        let holes = rings
            .iter()
            .skip(1)
            .map(|r| ring(r))
            .collect::<Result<_, _>>()?;
        Ok(Polygon { exterior, holes })
    };
    match value {
        geojson::Value::Polygon(rings) => area.polygons.push(polygon(&rings)?),
        geojson::Value::MultiPolygon(polys) => {
            for p in &polys {
                area.polygons.push(polygon(p)?);
            }
        }
        geojson::Value::GeometryCollection(gs) => {
            for g in gs {
                collect(path, at, g.value, area)?;
            }
        }
        _ => {}
    }
    Ok(())
}

/// The 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The polygons of a KML text: each `<Polygon>`'s outerBoundaryIs and innerBoundaryIs rings.
pub fn parse_kml(path: &str, text: &str) -> Result<Area, FileError> {
    let mut reader = Reader::from_str(text);
    let mut stack: Vec<String> = Vec::new();
    let mut area = Area::default();
    loop {
        let at = reader.buffer_position() as usize;
        let event = reader.read_event().map_err(|e| {
            invalid(
                path,
                format_args!("line {}: not well-formed XML: {e}", line_of(text, at)),
            )
        })?;
        match event {
            Event::Start(e) => {
                let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
                if name == "Polygon" {
                    area.polygons.push(Polygon {
                        exterior: Vec::new(),
                        holes: Vec::new(),
                    });
                }
                stack.push(name);
            }
            Event::End(_) => {
                stack.pop();
            }
            Event::Text(t) if stack.last().is_some_and(|n| n == "coordinates") => {
                let inner = stack
                    .iter()
                    .rev()
                    .find(|n| *n == "outerBoundaryIs" || *n == "innerBoundaryIs");
                let (Some(poly), Some(which)) = (area.polygons.last_mut(), inner) else {
                    continue;
                };
                let raw = t
                    .unescape()
                    .map_err(|e| invalid(path, format_args!("line {}: {e}", line_of(text, at))))?;
                let ring = kml_ring(path, line_of(text, at), &raw)?;
                match which.as_str() {
                    "outerBoundaryIs" => poly.exterior = ring,
                    _ => poly.holes.push(ring),
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(area)
}

/// A KML `<coordinates>` text starting on line `first_line`: `lon,lat[,alt]` tuples separated by white
/// space; an error names the line of the bad tuple.
fn kml_ring(path: &str, first_line: usize, raw: &str) -> Result<Ring, FileError> {
    let mut ring = Ring::new();
    for (i, text_line) in raw.split('\n').enumerate() {
        let line = first_line + i;
        for tuple in text_line.split_whitespace() {
            let numbers: Result<Vec<f64>, _> = tuple.split(',').map(str::parse::<f64>).collect();
            ring.push(match numbers {
                Ok(p) => position(path, &format!("line {line}, coordinates"), &p)?,
                Err(_) => {
                    return Err(invalid(
                        path,
                        format_args!("line {line}: coordinates {tuple:?} is not lon,lat[,alt]"),
                    ));
                }
            });
        }
    }
    Ok(ring)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn printed<T: std::fmt::Debug>(r: Result<T, FileError>) -> String {
        format!("{:#}", anyhow::Error::from(r.expect_err("an error")))
    }

    const SQUARE: &str = r#"{"type":"FeatureCollection","features":[
        {"type":"Feature","properties":{},"geometry":{"type":"Point","coordinates":[8.0,48.0]}},
        {"type":"Feature","properties":{},"geometry":{"type":"Polygon","coordinates":
          [[[8.0,48.0],[8.1,48.0],[8.1,48.1],[8.0,48.1],[8.0,48.0]],
           [[8.04,48.04],[8.06,48.04],[8.06,48.06],[8.04,48.04]]]}}]}"#;

    #[test]
    fn geojson_polygons_with_holes() {
        let area = parse_geojson("a.geojson", SQUARE).expect("valid");
        assert_eq!(area.polygons.len(), 1);
        assert!(area.contains(LonLat {
            lon: 8.02,
            lat: 48.02
        }));
        assert!(
            !area.contains(LonLat {
                lon: 8.055,
                lat: 48.045
            }),
            "in the hole"
        );
        assert!(!area.contains(LonLat {
            lon: 8.2,
            lat: 48.02
        }));
    }

    #[test]
    fn bad_geojson_names_file_and_feature() {
        let bad = SQUARE.replace("[8.1,48.1]", "[481.0,8.1]");
        assert_eq!(
            printed(parse_geojson("a.geojson", &bad)),
            "a.geojson: features[1]: position [481.0, 8.1] is not [longitude, latitude] in degrees"
        );
        assert!(printed(parse_geojson("a.geojson", "{")).starts_with("a.geojson: not GeoJSON: "));
    }

    const KML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>sector A</name>
<Polygon><outerBoundaryIs><LinearRing><coordinates>
8.0,48.0,0 8.1,48.0,0 8.1,48.1,0 8.0,48.1,0 8.0,48.0,0
</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></Document></kml>"#;

    #[test]
    fn kml_polygons() {
        let area = parse_kml("a.kml", KML).expect("valid");
        assert_eq!(area.polygons.len(), 1);
        assert_eq!(area.polygons[0].exterior.len(), 5);
        assert!(area.contains(LonLat {
            lon: 8.05,
            lat: 48.05
        }));
        let bad = KML.replace("8.1,48.1,0", "8.1;48.1");
        assert_eq!(
            printed(parse_kml("a.kml", &bad)),
            "a.kml: line 4: coordinates \"8.1;48.1\" is not lon,lat[,alt]"
        );
    }

    #[test]
    fn unknown_extension_and_empty_area_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("area.shp");
        assert!(printed(load(&p)).contains("unsupported area extension \"shp\""));
        let p = dir.path().join("area.geojson");
        std::fs::write(&p, r#"{"type":"Point","coordinates":[1,2]}"#).expect("write");
        assert!(
            printed(load(&p)).ends_with("no Polygon or MultiPolygon with three or more vertices")
        );
    }
}
