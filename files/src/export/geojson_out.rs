//! The mission as one GeoJSON FeatureCollection (RFC 7946: WGS84 lon/lat, counter-clockwise outer
//! rings): a LineString (or a Point, for a drone that never moved) per drone, and one Polygon per
//! searched row run.

use geojson::{Feature, FeatureCollection, Geometry, Value};
use serde_json::json;
use swarm_geo::{CrsError, LonLat};

use super::{Flight, run_rings, track_points};

fn pos(p: LonLat) -> Vec<f64> {
    // Rounded to 1e-7 degrees (about 1 cm): shorter files, and no false precision.
    let r = |v: f64| (v * 1e7).round() / 1e7;
    vec![r(p.lon), r(p.lat)]
}

fn feature(value: Value, props: serde_json::Value) -> Feature {
    Feature {
        geometry: Some(Geometry::new(value)),
        properties: props.as_object().cloned(),
        ..Feature::default()
    }
}

/// The FeatureCollection's bytes.
pub(super) fn mission(f: &Flight) -> Result<Vec<u8>, CrsError> {
    let mut features = Vec::new();
    for t in f.tracks {
        let pts: Vec<Vec<f64>> = track_points(f.geo, t)?.into_iter().map(pos).collect();
        let value = match pts.len() {
            1 => Value::Point(pts[0].clone()),
            _ => Value::LineString(pts),
        };
        let props = json!({"kind": "track", "drone": t.drone, "moves": t.cells.len().saturating_sub(1),
                           "alt_m": f.vehicle.alt_m});
        features.push(feature(value, props));
    }
    for ring in run_rings(f.geo, f.searched)? {
        let value = Value::Polygon(vec![ring.iter().copied().map(pos).collect()]);
        features.push(feature(value, json!({"kind": "searched"})));
    }
    let fc = FeatureCollection {
        bbox: None,
        features,
        foreign_members: Some(
            json!({"name": f.name})
                .as_object()
                .cloned()
                .unwrap_or_default(),
        ),
    };
    Ok(fc.to_string().into_bytes())
}
