//! The mission as GPX 1.1: one `<trk>` per drone (at `--alt-m`), and the searched area as one `<wpt>` per
//! searched cell centre (GPX has no areas; the GeoJSON and KML files carry the polygons).

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use swarm_geo::{CrsError, LonLat};

use super::{Flight, deg, track_points};

type W = Writer<Vec<u8>>;

fn text_element(w: &mut W, name: &str, text: &str) {
    let _ = w.write_event(Event::Start(BytesStart::new(name)));
    let _ = w.write_event(Event::Text(BytesText::new(text)));
    let _ = w.write_event(Event::End(BytesEnd::new(name)));
}

/// A point element (`wpt`, `trkpt`) with its children in the schema's order: ele, then name.
fn point(w: &mut W, tag: &str, p: LonLat, ele: f64, name: Option<&str>) {
    let mut e = BytesStart::new(tag);
    e.push_attribute(("lat", deg(p.lat).as_str()));
    e.push_attribute(("lon", deg(p.lon).as_str()));
    let _ = w.write_event(Event::Start(e));
    text_element(w, "ele", &format!("{ele:.1}"));
    if let Some(n) = name {
        text_element(w, "name", n);
    }
    let _ = w.write_event(Event::End(BytesEnd::new(tag)));
}

/// The GPX document's bytes.
pub(super) fn mission(f: &Flight) -> Result<Vec<u8>, CrsError> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 1);
    let _ = w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)));
    let mut root = BytesStart::new("gpx");
    root.push_attribute(("version", "1.1"));
    root.push_attribute(("creator", "swarm (drone-swarm search)"));
    root.push_attribute(("xmlns", "http://www.topografix.com/GPX/1/1"));
    let _ = w.write_event(Event::Start(root));
    let _ = w.write_event(Event::Start(BytesStart::new("metadata")));
    text_element(&mut w, "name", f.name);
    let _ = w.write_event(Event::End(BytesEnd::new("metadata")));
    for &(x, y) in f.searched {
        let p = f.geo.cell_centre(x, y)?;
        point(
            &mut w,
            "wpt",
            p,
            f.vehicle.alt_m,
            Some(&format!("searched {x},{y}")),
        );
    }
    for t in f.tracks {
        let _ = w.write_event(Event::Start(BytesStart::new("trk")));
        text_element(&mut w, "name", &format!("drone {}", t.drone));
        let _ = w.write_event(Event::Start(BytesStart::new("trkseg")));
        for p in track_points(f.geo, t)? {
            point(&mut w, "trkpt", p, f.vehicle.alt_m, None);
        }
        let _ = w.write_event(Event::End(BytesEnd::new("trkseg")));
        let _ = w.write_event(Event::End(BytesEnd::new("trk")));
    }
    let _ = w.write_event(Event::End(BytesEnd::new("gpx")));
    let mut bytes = w.into_inner();
    bytes.push(b'\n');
    Ok(bytes)
}
