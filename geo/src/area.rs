//! A search area: polygons (with holes) in longitude/latitude, and which points lie inside.
//!
//! Edges are straight lines in lon/lat, as GeoJSON (RFC 7946 section 3.1.1) and KML draw them; areas
//! crossing the antimeridian are not supported.

use crate::georef::LonLat;

/// A closed ring of lon/lat vertices (the closing vertex may be repeated or not).
pub type Ring = Vec<LonLat>;

/// One polygon: an outer ring and the holes cut out of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    /// The outer boundary.
    pub exterior: Ring,
    /// Holes.
    pub holes: Vec<Ring>,
}

/// The union of one or more polygons.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Area {
    /// The polygons.
    pub polygons: Vec<Polygon>,
}

/// Even-odd crossing test of one ring (boundary points fall either way).
fn ring_contains(ring: &[LonLat], p: LonLat) -> bool {
    let mut inside = false;
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + n - 1) % n]);
        if (a.lat > p.lat) != (b.lat > p.lat) {
            let lon = a.lon + (p.lat - a.lat) / (b.lat - a.lat) * (b.lon - a.lon);
            if p.lon < lon {
                inside = !inside;
            }
        }
    }
    inside
}

impl Polygon {
    /// Whether `p` is inside the outer ring and in no hole.
    pub fn contains(&self, p: LonLat) -> bool {
        ring_contains(&self.exterior, p) && !self.holes.iter().any(|h| ring_contains(h, p))
    }
}

impl Area {
    /// Whether `p` is inside any polygon.
    pub fn contains(&self, p: LonLat) -> bool {
        self.polygons.iter().any(|poly| poly.contains(p))
    }

    /// Whether it has no polygon with at least three vertices.
    pub fn is_empty(&self) -> bool {
        self.polygons.iter().all(|p| p.exterior.len() < 3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(pts: &[(f64, f64)]) -> Ring {
        pts.iter().map(|&(lon, lat)| LonLat { lon, lat }).collect()
    }

    #[test]
    fn holes_and_several_polygons() {
        let square = ring(&[(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0)]);
        let hole = ring(&[(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)]);
        let far = ring(&[(10.0, 10.0), (11.0, 10.0), (10.5, 11.0)]);
        let area = Area {
            polygons: vec![
                Polygon {
                    exterior: square,
                    holes: vec![hole],
                },
                Polygon {
                    exterior: far,
                    holes: vec![],
                },
            ],
        };
        let at = |lon, lat| area.contains(LonLat { lon, lat });
        assert!(at(3.0, 3.0));
        assert!(!at(1.5, 1.5), "in the hole");
        assert!(!at(5.0, 3.0));
        assert!(at(10.5, 10.2));
        assert!(!at(10.1, 10.9), "outside the triangle's slanted edge");
        assert!(!area.is_empty());
        assert!(Area::default().is_empty());
    }
}
