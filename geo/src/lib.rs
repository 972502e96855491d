//! Places on the Earth for search grids, and nothing else: no files, no I/O.
//!
//! A heatmap raster is tied to the Earth by a [`GeoRef`]: a coordinate reference system ([`Crs`],
//! WGS84 longitude/latitude or a UTM zone) and the affine transform from pixel to CRS coordinates
//! ([`Affine`]). A search area is an [`Area`] of lon/lat polygons. A [`Vehicle`] turns rounds into
//! minutes. Reading GeoTIFF, GeoJSON and KML files is `swarm-files`' job.

pub mod affine;
pub mod area;
pub mod crs;
pub mod georef;
pub mod vehicle;

pub use affine::Affine;
pub use area::{Area, Ring};
pub use crs::{Crs, CrsError};
pub use georef::{GeoRef, LonLat};
pub use vehicle::Vehicle;
