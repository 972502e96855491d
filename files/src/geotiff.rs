//! Single-band GeoTIFF heatmaps: the pixels (any integer or float sample type) and their place on the
//! Earth, from ModelTiepoint + ModelPixelScale or ModelTransformation, in WGS84 or a UTM zone.
//!
//! No-data pixels (the GDAL_NODATA tag's value, or NaN) become zero likelihood.

use std::io::Cursor;

use coordinator_free::heatmap::RawHeatmap;
use swarm_geo::{Affine, Crs, GeoRef};
use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult};
use tiff::tags::Tag;

use crate::FileError;

const MODEL_PIXEL_SCALE: u16 = 33550;
const MODEL_TIEPOINT: u16 = 33922;
const MODEL_TRANSFORMATION: u16 = 34264;
const GEO_KEY_DIRECTORY: u16 = 34735;
const GDAL_NODATA: u16 = 42113;

const GT_MODEL_TYPE: u16 = 1024;
const GT_RASTER_TYPE: u16 = 1025;
const GEOGRAPHIC_TYPE: u16 = 2048;
const PROJECTED_CS_TYPE: u16 = 3072;

/// `RasterPixelIsPoint`: the tiepoint names a pixel's centre, not its corner.
const PIXEL_IS_POINT: u16 = 2;

fn invalid(path: &str, message: impl std::fmt::Display) -> FileError {
    FileError::Invalid {
        path: path.to_string(),
        message: message.to_string(),
    }
}

/// Reads a GeoTIFF's single band as a heatmap (first row = northern edge) and its geo-reference.
pub fn parse(path: &str, bytes: &[u8]) -> Result<(RawHeatmap, GeoRef), FileError> {
    let tiff_err = |e: tiff::TiffError| invalid(path, format_args!("cannot decode TIFF: {e}"));
    let mut d = Decoder::new(Cursor::new(bytes)).map_err(tiff_err)?;
    let (w, h) = d.dimensions().map_err(tiff_err)?;
    match d.colortype().map_err(tiff_err)? {
        ColorType::Gray(_) => {}
        other => {
            return Err(invalid(
                path,
                format_args!("color type {other:?}: expected a single band (SamplesPerPixel 1)"),
            ));
        }
    }
    let keys = geo_keys(path, &mut d)?;
    let crs = crs_of(path, &keys)?;
    let transform = transform_of(path, &mut d, key(&keys, GT_RASTER_TYPE))?;
    let nodata = nodata_of(path, &mut d)?;
    let values = samples(d.read_image().map_err(tiff_err)?)
        .into_iter()
        .map(|v| {
            if v.is_nan() || Some(v) == nodata {
                0.0
            } else {
                v
            }
        })
        .collect();
    let (width, height) = (w as usize, h as usize);
    let geo = GeoRef {
        crs,
        transform,
        width,
        height,
    };
    Ok((
        RawHeatmap {
            width,
            height,
            values,
        },
        geo,
    ))
}

/// Every sample as f64.
fn samples(image: DecodingResult) -> Vec<f64> {
    fn all<T: Copy + Into<f64>>(v: Vec<T>) -> Vec<f64> {
        v.into_iter().map(Into::into).collect()
    }
    match image {
        DecodingResult::U8(v) => all(v),
        DecodingResult::U16(v) => all(v),
        DecodingResult::U32(v) => all(v),
        DecodingResult::U64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::I8(v) => all(v),
        DecodingResult::I16(v) => all(v),
        DecodingResult::I32(v) => all(v),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::F32(v) => all(v),
        DecodingResult::F64(v) => v,
    }
}

/// The GeoKey directory: (key id, value) for the keys stored inline (all this reader needs).
fn geo_keys(path: &str, d: &mut Decoder<Cursor<&[u8]>>) -> Result<Vec<(u16, u16)>, FileError> {
    let dir = d
        .find_tag(Tag::from_u16_exhaustive(GEO_KEY_DIRECTORY))
        .map_err(|e| invalid(path, format_args!("GeoKeyDirectoryTag: {e}")))?
        .ok_or_else(|| {
            invalid(
                path,
                "no GeoKeyDirectoryTag (34735): a plain TIFF has no place on the Earth (write a GeoTIFF, e.g. with gdal_translate -a_srs EPSG:32632 -a_ullr ...)",
            )
        })?
        .into_u16_vec()
        .map_err(|e| invalid(path, format_args!("GeoKeyDirectoryTag: {e}")))?;
    let count = usize::from(*dir.get(3).unwrap_or(&0));
    if dir.len() < 4 + 4 * count {
        return Err(invalid(
            path,
            format_args!(
                "GeoKeyDirectoryTag: {count} keys announced, {} values present",
                dir.len()
            ),
        ));
    }
    Ok(dir[4..4 + 4 * count]
        .chunks_exact(4)
        .filter(|k| k[1] == 0)
        .map(|k| (k[0], k[3]))
        .collect())
}

fn key(keys: &[(u16, u16)], id: u16) -> Option<u16> {
    keys.iter().find(|k| k.0 == id).map(|k| k.1)
}

/// The CRS the keys name: a geographic WGS84 model, or a projected WGS84 UTM zone.
fn crs_of(path: &str, keys: &[(u16, u16)]) -> Result<Crs, FileError> {
    let (name, code) = match key(keys, GT_MODEL_TYPE) {
        Some(1) => ("ProjectedCSTypeGeoKey", key(keys, PROJECTED_CS_TYPE)),
        Some(2) => ("GeographicTypeGeoKey", key(keys, GEOGRAPHIC_TYPE)),
        Some(t) => {
            return Err(invalid(
                path,
                format_args!(
                    "GeoKey GTModelTypeGeoKey {t} is neither projected (1) nor geographic (2)"
                ),
            ));
        }
        None => return Err(invalid(path, "GeoKey GTModelTypeGeoKey is missing")),
    };
    let code = code.ok_or_else(|| invalid(path, format_args!("GeoKey {name} is missing")))?;
    Crs::from_epsg(u32::from(code)).map_err(|_| {
        invalid(
            path,
            format_args!(
                "GeoKey {name} {code} is not WGS84 (4326) or UTM (32601..32660, 32701..32760)"
            ),
        )
    })
}

/// The pixel-corner affine from ModelTransformation, or from ModelTiepoint + ModelPixelScale.
fn transform_of(
    path: &str,
    d: &mut Decoder<Cursor<&[u8]>>,
    raster_type: Option<u16>,
) -> Result<Affine, FileError> {
    let doubles = |d: &mut Decoder<Cursor<&[u8]>>, tag: u16, name: &str| {
        d.find_tag(Tag::from_u16_exhaustive(tag))
            .and_then(|v| v.map(|v| v.into_f64_vec()).transpose())
            .map_err(|e| invalid(path, format_args!("{name}: {e}")))
    };
    let affine = if let Some(m) = doubles(d, MODEL_TRANSFORMATION, "ModelTransformationTag")? {
        if m.len() != 16 {
            return Err(invalid(
                path,
                format_args!("ModelTransformationTag has {} values, expected 16", m.len()),
            ));
        }
        Affine([m[3], m[0], m[1], m[7], m[4], m[5]])
    } else {
        let tie = doubles(d, MODEL_TIEPOINT, "ModelTiepointTag")?;
        let scale = doubles(d, MODEL_PIXEL_SCALE, "ModelPixelScaleTag")?;
        match (tie, scale) {
            (Some(t), Some(s)) if t.len() >= 6 && s.len() >= 2 => {
                Affine::north_up(t[3] - t[0] * s[0], t[4] + t[1] * s[1], s[0], s[1])
            }
            (Some(t), Some(s)) => {
                return Err(invalid(
                    path,
                    format_args!(
                        "ModelTiepointTag has {} values (need 6) or ModelPixelScaleTag {} (need 2)",
                        t.len(),
                        s.len()
                    ),
                ));
            }
            _ => {
                return Err(invalid(
                    path,
                    "neither ModelTransformationTag nor ModelTiepointTag + ModelPixelScaleTag: the raster is not geo-referenced",
                ));
            }
        }
    };
    // PixelIsPoint rasters tie pixel centres: move the origin back half a pixel to the corner.
    let affine = match raster_type {
        Some(PIXEL_IS_POINT) => {
            let (x0, y0) = affine.apply(-0.5, -0.5);
            let c = affine.0;
            Affine([x0, c[1], c[2], y0, c[4], c[5]])
        }
        _ => affine,
    };
    if !affine.is_usable() {
        return Err(invalid(
            path,
            format_args!(
                "the pixel-to-map transform {:?} maps pixels to no area",
                affine.0
            ),
        ));
    }
    Ok(affine)
}

/// GDAL's no-data value (an ASCII number), if the file has one.
fn nodata_of(path: &str, d: &mut Decoder<Cursor<&[u8]>>) -> Result<Option<f64>, FileError> {
    let Some(v) = d
        .find_tag(Tag::from_u16_exhaustive(GDAL_NODATA))
        .map_err(|e| invalid(path, format_args!("GDAL_NODATA: {e}")))?
    else {
        return Ok(None);
    };
    let text = v
        .into_string()
        .map_err(|e| invalid(path, format_args!("GDAL_NODATA: {e}")))?;
    let text = text.trim_matches(|c: char| c == '\0' || c.is_whitespace());
    match text.parse::<f64>() {
        Ok(v) => Ok(Some(v)),
        Err(_) if text.eq_ignore_ascii_case("nan") => Ok(None),
        Err(_) => Err(invalid(
            path,
            format_args!("GDAL_NODATA {text:?} is not a number"),
        )),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use tiff::encoder::{TiffEncoder, colortype};

    /// How a test GeoTIFF is geo-referenced.
    pub(crate) enum Georef {
        /// ModelTiepoint + ModelPixelScale: top-left corner and pixel size.
        Tiepoint { x0: f64, y0: f64, dx: f64, dy: f64 },
        /// ModelTransformation, a 4x4 row-major matrix.
        Matrix([f64; 16]),
        /// None at all.
        Plain,
    }

    /// A tiny single-band float GeoTIFF, written by the `tiff` crate as GDAL would lay it out.
    pub(crate) fn geotiff(
        w: u32,
        h: u32,
        values: &[f32],
        geo: Georef,
        keys: &[(u16, u16)],
        nodata: Option<&str>,
    ) -> Vec<u8> {
        let mut buf = Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut buf).expect("encoder");
        let mut img = enc
            .new_image::<colortype::Gray32Float>(w, h)
            .expect("image");
        let dir = img.encoder();
        match geo {
            Georef::Tiepoint { x0, y0, dx, dy } => {
                dir.write_tag(
                    Tag::Unknown(MODEL_TIEPOINT),
                    &[0.0, 0.0, 0.0, x0, y0, 0.0][..],
                )
                .expect("tag");
                dir.write_tag(Tag::Unknown(MODEL_PIXEL_SCALE), &[dx, dy, 0.0][..])
                    .expect("tag");
            }
            Georef::Matrix(m) => dir
                .write_tag(Tag::Unknown(MODEL_TRANSFORMATION), &m[..])
                .expect("tag"),
            Georef::Plain => {}
        }
        if !keys.is_empty() {
            let mut dirv: Vec<u16> = vec![1, 1, 0, keys.len() as u16];
            for &(k, v) in keys {
                dirv.extend([k, 0, 1, v]);
            }
            dir.write_tag(Tag::Unknown(GEO_KEY_DIRECTORY), &dirv[..])
                .expect("tag");
        }
        if let Some(n) = nodata {
            dir.write_tag(Tag::Unknown(GDAL_NODATA), n).expect("tag");
        }
        img.write_data(values).expect("data");
        buf.into_inner()
    }

    pub(crate) const UTM32N: [(u16, u16); 3] = [
        (GT_MODEL_TYPE, 1),
        (GT_RASTER_TYPE, 1),
        (PROJECTED_CS_TYPE, 32632),
    ];

    fn printed<T: std::fmt::Debug>(r: Result<T, FileError>) -> String {
        format!("{:#}", anyhow::Error::from(r.expect_err("an error")))
    }

    #[test]
    fn utm_tiepoint_raster_reads_size_bounds_and_nodata() {
        let values = [1.0, 2.0, 3.0, -9999.0, 5.0, f32::NAN];
        let tie = Georef::Tiepoint {
            x0: 424_000.0,
            y0: 5_303_000.0,
            dx: 30.0,
            dy: 30.0,
        };
        let bytes = geotiff(3, 2, &values, tie, &UTM32N, Some("-9999"));
        let (raw, geo) = parse("t.tif", &bytes).expect("a GeoTIFF");
        assert_eq!((raw.width, raw.height), (3, 2));
        assert_eq!(
            raw.values,
            vec![1.0, 2.0, 3.0, 0.0, 5.0, 0.0],
            "no-data and NaN weigh nothing"
        );
        assert_eq!(
            geo.crs,
            Crs::Utm {
                zone: 32,
                north: true
            }
        );
        assert_eq!(
            geo.crs_bounds(),
            (424_000.0, 5_302_940.0, 424_090.0, 5_303_000.0)
        );
        assert_eq!(geo.cell_size_m(), (30.0, 30.0));
    }

    #[test]
    fn wgs84_transformation_and_pixel_is_point() {
        let m = [
            0.001, 0.0, 0.0, 8.0, 0.0, -0.001, 0.0, 48.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let keys = [
            (GT_MODEL_TYPE, 2),
            (GT_RASTER_TYPE, PIXEL_IS_POINT),
            (GEOGRAPHIC_TYPE, 4326),
        ];
        let (_, geo) = parse(
            "w.tif",
            &geotiff(2, 2, &[1.0; 4], Georef::Matrix(m), &keys, None),
        )
        .expect("ok");
        assert_eq!(geo.crs, Crs::Wgs84);
        // The tiepoint names the first pixel's centre: the corner is half a pixel west and north.
        let (w, s, e, n) = geo.crs_bounds();
        assert!(
            (w - 7.9995).abs() < 1e-12 && (n - 48.0005).abs() < 1e-12,
            "{w} {n}"
        );
        assert!(
            (e - 8.0015).abs() < 1e-12 && (s - 47.9985).abs() < 1e-12,
            "{e} {s}"
        );
    }

    #[test]
    fn errors_name_the_file_and_the_field() {
        let tie = || Georef::Tiepoint {
            x0: 0.0,
            y0: 0.0,
            dx: 1.0,
            dy: 1.0,
        };
        let mercator = [(GT_MODEL_TYPE, 1), (PROJECTED_CS_TYPE, 3857)];
        assert_eq!(
            printed(parse(
                "area.tif",
                &geotiff(1, 1, &[1.0], tie(), &mercator, None)
            )),
            "area.tif: GeoKey ProjectedCSTypeGeoKey 3857 is not WGS84 (4326) or UTM (32601..32660, 32701..32760)"
        );
        let plain = printed(parse("p.tif", &geotiff(1, 1, &[1.0], tie(), &[], None)));
        assert!(
            plain.starts_with("p.tif: no GeoKeyDirectoryTag (34735)"),
            "{plain}"
        );
        let unplaced = printed(parse(
            "u.tif",
            &geotiff(1, 1, &[1.0], Georef::Plain, &UTM32N, None),
        ));
        assert!(
            unplaced.contains("neither ModelTransformationTag nor ModelTiepointTag"),
            "{unplaced}"
        );
        assert!(printed(parse("j.tif", b"II*\0junk")).starts_with("j.tif: cannot decode TIFF: "));
    }
}
