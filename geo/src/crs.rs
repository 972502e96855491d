//! The coordinate reference systems a raster may be in: WGS84 longitude/latitude, or one UTM zone on
//! WGS84. Conversions go through the `utm` crate (the USGS series of Snyder's
//! "Map Projections", millimetres inside a zone).

use std::fmt;

use serde::{Deserialize, Serialize};

/// A CRS this project reads: EPSG:4326, or EPSG:326zz (UTM zone zz north) / 327zz (south).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Crs {
    /// WGS84 geographic: x is longitude, y latitude, both in degrees.
    Wgs84,
    /// UTM on WGS84: x easting, y northing, metres (false northing 10,000 km in the south).
    Utm {
        /// Zone, 1 ..= 60.
        zone: u8,
        /// Northern hemisphere (EPSG:326zz) or southern (327zz).
        north: bool,
    },
}

/// Why a point or a code has no place in a CRS.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CrsError {
    /// The EPSG code is neither WGS84 nor a WGS84 UTM zone.
    #[error("EPSG:{0} is not WGS84 (4326) or UTM (32601..32660, 32701..32760)")]
    Unsupported(u32),
    /// A UTM coordinate that maps to no latitude/longitude (far outside its zone).
    #[error("UTM zone {zone}: easting {easting}, northing {northing} is outside the zone")]
    OutsideZone {
        /// The zone.
        zone: u8,
        /// Easting, m.
        easting: f64,
        /// Northing, m.
        northing: f64,
    },
}

impl Crs {
    /// The CRS of an EPSG code.
    pub fn from_epsg(code: u32) -> Result<Crs, CrsError> {
        match code {
            4326 => Ok(Crs::Wgs84),
            32601..=32660 => Ok(Crs::Utm {
                zone: (code - 32600) as u8,
                north: true,
            }),
            32701..=32760 => Ok(Crs::Utm {
                zone: (code - 32700) as u8,
                north: false,
            }),
            _ => Err(CrsError::Unsupported(code)),
        }
    }

    /// Its EPSG code.
    pub fn epsg(self) -> u32 {
        match self {
            Crs::Wgs84 => 4326,
            Crs::Utm { zone, north: true } => 32600 + u32::from(zone),
            Crs::Utm { zone, north: false } => 32700 + u32::from(zone),
        }
    }

    /// Whether coordinates are degrees (else metres).
    pub fn is_geographic(self) -> bool {
        self == Crs::Wgs84
    }

    /// Longitude and latitude (degrees, WGS84) of CRS coordinates.
    pub fn to_lonlat(self, x: f64, y: f64) -> Result<(f64, f64), CrsError> {
        match self {
            Crs::Wgs84 => Ok((x, y)),
            Crs::Utm { zone, north } => {
                // The crate reads the hemisphere from the latitude band letter: N and above is north.
                let band = if north { 'N' } else { 'M' };
                let outside = CrsError::OutsideZone {
                    zone,
                    easting: x,
                    northing: y,
                };
                let (lat, lon) =
                    utm::wsg84_utm_to_lat_lon(x, y, zone, band).map_err(|_| outside.clone())?;
                if lat.is_finite() && lon.is_finite() {
                    Ok((lon, lat))
                } else {
                    Err(outside)
                }
            }
        }
    }

    /// CRS coordinates of a longitude and latitude (degrees, WGS84), in this CRS's own zone.
    pub fn from_lonlat(self, lon: f64, lat: f64) -> (f64, f64) {
        match self {
            Crs::Wgs84 => (lon, lat),
            Crs::Utm { zone, north } => {
                let (northing, easting, _) = utm::to_utm_wgs84(lat, lon, zone);
                // The crate adds the southern false northing to latitudes <= 0 only; a southern zone's
                // CRS adds it to every point, a northern zone's to none.
                let northing = match (north, lat <= 0.0) {
                    (false, false) => northing + 10_000_000.0,
                    (true, true) => northing - 10_000_000.0,
                    _ => northing,
                };
                (easting, northing)
            }
        }
    }
}

impl fmt::Display for Crs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Crs::Wgs84 => write!(f, "EPSG:4326 (WGS84 lon/lat)"),
            Crs::Utm { zone, north } => write!(
                f,
                "EPSG:{} (UTM zone {zone}{})",
                self.epsg(),
                if *north { "N" } else { "S" }
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsg_codes_round_trip_and_others_are_refused() {
        for code in [4326, 32601, 32632, 32660, 32701, 32733, 32760] {
            assert_eq!(Crs::from_epsg(code).expect("supported").epsg(), code);
        }
        for code in [3857, 32600, 32661, 32700, 32761, 4258] {
            assert_eq!(Crs::from_epsg(code), Err(CrsError::Unsupported(code)));
        }
    }

    #[test]
    fn utm_matches_known_points() {
        // The origin of zone 32's grid: 9 E on the equator is easting 500 km, northing 0.
        let z32 = Crs::from_epsg(32632).expect("32N");
        let (e, n) = z32.from_lonlat(9.0, 0.0);
        assert!((e - 500_000.0).abs() < 1e-3 && n.abs() < 1e-3, "{e} {n}");
        // Feldberg (Black Forest), 8.0042 E 47.8742 N; PROJ (rasterio.warp.transform, EPSG:4326 ->
        // EPSG:32632) says E 425537.7576, N 5302798.1736.
        let (e, n) = z32.from_lonlat(8.0042, 47.8742);
        assert!(
            (e - 425_537.757_6).abs() < 1e-3 && (n - 5_302_798.173_6).abs() < 1e-3,
            "{e} {n}"
        );
        let (lon, lat) = z32.to_lonlat(e, n).expect("inside");
        assert!(
            (lon - 8.0042).abs() < 1e-7 && (lat - 47.8742).abs() < 1e-7,
            "{lon} {lat}"
        );
        // Southern zone: the false northing 10,000 km.
        let z33s = Crs::from_epsg(32733).expect("33S");
        let (e, n) = z33s.from_lonlat(15.0, -10.0);
        // PROJ: N 8894587.5087.
        assert!(
            (e - 500_000.0).abs() < 1e-3 && (n - 8_894_587.508_7).abs() < 1e-3,
            "{e} {n}"
        );
        let (lon, lat) = z33s.to_lonlat(e, n).expect("inside");
        assert!(
            (lon - 15.0).abs() < 1e-7 && (lat + 10.0).abs() < 1e-7,
            "{lon} {lat}"
        );
    }
}
