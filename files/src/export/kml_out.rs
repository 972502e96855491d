//! The mission as KML 2.2: a Folder of tracks (one LineString Placemark per drone, at `--alt-m` above
//! ground) and a Folder with the searched area (one Placemark, a MultiGeometry of row-run Polygons).

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use swarm_geo::{CrsError, LonLat};

use super::{Flight, deg, run_rings, track_points};

type W = Writer<Vec<u8>>;

fn start(w: &mut W, name: &str) {
    let _ = w.write_event(Event::Start(BytesStart::new(name)));
}

fn end(w: &mut W, name: &str) {
    let _ = w.write_event(Event::End(BytesEnd::new(name)));
}

fn text_element(w: &mut W, name: &str, text: &str) {
    start(w, name);
    let _ = w.write_event(Event::Text(BytesText::new(text)));
    end(w, name);
}

fn coordinates(w: &mut W, pts: &[LonLat], alt: f64) {
    let text: Vec<String> = pts
        .iter()
        .map(|p| format!("{},{},{alt:.1}", deg(p.lon), deg(p.lat)))
        .collect();
    text_element(w, "coordinates", &text.join(" "));
}

/// The KML document's bytes.
pub(super) fn mission(f: &Flight) -> Result<Vec<u8>, CrsError> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 1);
    let _ = w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)));
    let mut root = BytesStart::new("kml");
    root.push_attribute(("xmlns", "http://www.opengis.net/kml/2.2"));
    let _ = w.write_event(Event::Start(root));
    start(&mut w, "Document");
    text_element(&mut w, "name", f.name);
    start(&mut w, "Folder");
    text_element(&mut w, "name", "tracks");
    for t in f.tracks {
        start(&mut w, "Placemark");
        text_element(&mut w, "name", &format!("drone {}", t.drone));
        let pts = track_points(f.geo, t)?;
        match pts.len() {
            1 => start(&mut w, "Point"),
            _ => start(&mut w, "LineString"),
        }
        text_element(&mut w, "altitudeMode", "relativeToGround");
        coordinates(&mut w, &pts, f.vehicle.alt_m);
        end(
            &mut w,
            if pts.len() == 1 {
                "Point"
            } else {
                "LineString"
            },
        );
        end(&mut w, "Placemark");
    }
    end(&mut w, "Folder");
    let rings = run_rings(f.geo, f.searched)?;
    start(&mut w, "Folder");
    text_element(&mut w, "name", "searched area");
    if !rings.is_empty() {
        start(&mut w, "Placemark");
        text_element(
            &mut w,
            "name",
            &format!("searched ({} cells)", f.searched.len()),
        );
        start(&mut w, "MultiGeometry");
        for ring in &rings {
            start(&mut w, "Polygon");
            text_element(&mut w, "tessellate", "1");
            start(&mut w, "outerBoundaryIs");
            start(&mut w, "LinearRing");
            coordinates(&mut w, ring, 0.0);
            end(&mut w, "LinearRing");
            end(&mut w, "outerBoundaryIs");
            end(&mut w, "Polygon");
        }
        end(&mut w, "MultiGeometry");
        end(&mut w, "Placemark");
    }
    end(&mut w, "Folder");
    end(&mut w, "Document");
    end(&mut w, "kml");
    let mut bytes = w.into_inner();
    bytes.push(b'\n');
    Ok(bytes)
}
