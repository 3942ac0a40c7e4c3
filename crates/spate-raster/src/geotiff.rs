//! GeoTIFF, one band, north up (the pure-Rust `tiff` crate; no GDAL library).
//!
//! Written: a 64-bit float image (`SampleFormat` IEEE float, `BitsPerSample` 64), strips
//! uncompressed, with
//!
//! | tag | value |
//! |---|---|
//! | `ModelPixelScaleTag` (33550) | `dx, dy, 0` |
//! | `ModelTiepointTag` (33922) | `0, 0, 0, x_min, y_max, 0`: the north-west corner of pixel (0, 0) |
//! | `GeoKeyDirectoryTag` (34735) | version 1.1.0; `GTModelTypeGeoKey` = 1 (projected), `GTRasterTypeGeoKey` = 1 (`PixelIsArea`), `ProjLinearUnitsGeoKey` = 9001 (metre) |
//! | `GDAL_NODATA` (42113) | the nodata value as ASCII, e.g. `-9999` |
//!
//! Read: any single-sample integer or float image (`SamplesPerPixel` 1), converted to `f64`;
//! `ModelPixelScaleTag` and `ModelTiepointTag` are required (a rotated
//! `ModelTransformationTag` is refused); a `PixelIsPoint` raster (GeoKey 1025 = 2) has its
//! tie point at the centre of pixel (0, 0) and is shifted by half a cell, as GDAL does.

use crate::{write_atomic, Raster, RasterError, Result};
use std::io::Cursor;
use std::path::Path;
use tiff::decoder::{Decoder, DecodingResult};
use tiff::encoder::{colortype, TiffEncoder};
use tiff::tags::Tag;

/// TIFF tag numbers used here, with their names for messages.
const PIXEL_SCALE: (u16, &str) = (33550, "ModelPixelScaleTag");
const TIEPOINT: (u16, &str) = (33922, "ModelTiepointTag");
const TRANSFORMATION: (u16, &str) = (34264, "ModelTransformationTag");
const GEOKEYS: (u16, &str) = (34735, "GeoKeyDirectoryTag");
const GDAL_NODATA: (u16, &str) = (42113, "GDAL_NODATA");
const SAMPLES_PER_PIXEL: (u16, &str) = (277, "SamplesPerPixel");

fn tag(t: (u16, &str)) -> Tag {
    Tag::from_u16_exhaustive(t.0)
}

fn at(t: (u16, &str)) -> String {
    format!("tag {} ({})", t.1, t.0)
}

/// Reads a single-band GeoTIFF.
pub fn read(path: &Path) -> Result<Raster> {
    let bytes = std::fs::read(path).map_err(RasterError::io("cannot read", path))?;
    decode(&bytes, path)
}

/// Decodes the bytes of a GeoTIFF; `path` is only used in messages.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Raster> {
    let bad = |loc: String, msg: String| RasterError::malformed(path, loc, msg);
    let tiff_err = |what: &str, e: tiff::TiffError| {
        bad(
            what.to_string(),
            format!("not a readable TIFF ({e}); expected a complete single-band GeoTIFF (truncated or damaged file?)"),
        )
    };
    let mut dec = Decoder::new(Cursor::new(bytes)).map_err(|e| tiff_err("header", e))?;
    let (ncols, nrows) = dec.dimensions().map_err(|e| tiff_err("image size", e))?;
    let samples = dec
        .find_tag(tag(SAMPLES_PER_PIXEL))
        .map_err(|e| tiff_err(&at(SAMPLES_PER_PIXEL), e))?
        .map(|v| v.into_u32())
        .transpose()
        .map_err(|e| tiff_err(&at(SAMPLES_PER_PIXEL), e))?
        .unwrap_or(1);
    if samples != 1 {
        return Err(bad(
            at(SAMPLES_PER_PIXEL),
            format!("is {samples}; expected 1 (a single-band raster)"),
        ));
    }
    let f64s = |dec: &mut Decoder<Cursor<&[u8]>>, t: (u16, &str)| -> Result<Option<Vec<f64>>> {
        match dec.find_tag(tag(t)).map_err(|e| tiff_err(&at(t), e))? {
            None => Ok(None),
            Some(v) => v
                .into_f64_vec()
                .map(Some)
                .map_err(|e| bad(at(t), format!("is not a list of numbers ({e})"))),
        }
    };
    let scale = f64s(&mut dec, PIXEL_SCALE)?;
    let tie = f64s(&mut dec, TIEPOINT)?;
    let transform = f64s(&mut dec, TRANSFORMATION)?;
    let (dx, dy, x_tie, y_tie, ti, tj) = match (scale, tie, transform) {
        (Some(s), Some(t), _) => {
            if s.len() < 2 {
                return Err(bad(
                    at(PIXEL_SCALE),
                    format!("has {} values; expected 3 (dx, dy, dz)", s.len()),
                ));
            }
            if t.len() < 6 {
                return Err(bad(
                    at(TIEPOINT),
                    format!("has {} values; expected 6 (i, j, k, x, y, z)", t.len()),
                ));
            }
            if t.len() > 6 {
                return Err(bad(
                    at(TIEPOINT),
                    format!(
                        "has {} tie points; only one (a north-up grid) is supported",
                        t.len() / 6
                    ),
                ));
            }
            (s[0], s[1], t[3], t[4], t[0], t[1])
        }
        (_, _, Some(m)) if m.len() == 16 => {
            if m[1] != 0.0 || m[4] != 0.0 {
                return Err(bad(
                    at(TRANSFORMATION),
                    "has rotation terms; only north-up rasters are supported (warp it with gdalwarp first)".into(),
                ));
            }
            (m[0], -m[5], m[3], m[7], 0.0, 0.0)
        }
        (None, _, _) => {
            return Err(bad(
                at(PIXEL_SCALE),
                "is missing; expected the cell size (a GeoTIFF, not a plain TIFF)".into(),
            ))
        }
        (_, None, _) => {
            return Err(bad(
                at(TIEPOINT),
                "is missing; expected the map position of pixel (0, 0)".into(),
            ))
        }
    };
    if !(dx.is_finite() && dx > 0.0 && dy.is_finite() && dy > 0.0) {
        return Err(bad(
            at(PIXEL_SCALE),
            format!("gives a cell size {dx} × {dy}; expected both finite and > 0"),
        ));
    }
    if !(x_tie.is_finite() && y_tie.is_finite()) {
        return Err(bad(at(TIEPOINT), "has a non-finite coordinate".into()));
    }
    let mut x_min = x_tie - ti * dx;
    let mut y_max = y_tie + tj * dy;
    if let Some(keys) = dec
        .find_tag(tag(GEOKEYS))
        .map_err(|e| tiff_err(&at(GEOKEYS), e))?
    {
        let keys = keys
            .into_u32_vec()
            .map_err(|e| bad(at(GEOKEYS), format!("is not a list of shorts ({e})")))?;
        // header (4 shorts) then entries of 4: key, location, count, value
        let n = keys.get(3).copied().unwrap_or(0) as usize;
        for k in 0..n {
            let e = keys.get(4 + 4 * k..8 + 4 * k).ok_or_else(|| {
                bad(
                    at(GEOKEYS),
                    format!(
                        "declares {n} keys but holds {}",
                        keys.len().saturating_sub(4) / 4
                    ),
                )
            })?;
            if e[0] == 1025 && e[1] == 0 && e[3] == 2 {
                // PixelIsPoint: the tie point is the centre of pixel (0, 0)
                x_min -= 0.5 * dx;
                y_max += 0.5 * dy;
            }
        }
    }
    let nodata = match dec
        .find_tag(tag(GDAL_NODATA))
        .map_err(|e| tiff_err(&at(GDAL_NODATA), e))?
    {
        None => None,
        Some(v) => {
            let s = v
                .into_string()
                .map_err(|e| bad(at(GDAL_NODATA), format!("is not text ({e})")))?;
            let s = s.trim_matches(char::from(0)).trim();
            match s.parse::<f64>() {
                Ok(v) if v.is_nan() => None, // NaN cells are no data anyway
                Ok(v) => Some(v),
                Err(_) => return Err(bad(at(GDAL_NODATA), format!("is `{s}`; expected a number"))),
            }
        }
    };
    let data = dec.read_image().map_err(|e| tiff_err("image data", e))?;
    let values: Vec<f64> = match data {
        DecodingResult::U8(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::I8(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::F32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F64(v) => v,
    };
    let (ncols, nrows) = (ncols as usize, nrows as usize);
    if values.len() != ncols * nrows {
        return Err(bad(
            "image data".into(),
            format!(
                "holds {} values; the image size {ncols} × {nrows} needs {}",
                values.len(),
                ncols * nrows
            ),
        ));
    }
    Ok(Raster {
        x_min,
        y_min: y_max - nrows as f64 * dy,
        dx,
        dy,
        ncols,
        nrows,
        nodata,
        values,
    })
}

/// Encodes `r` as a GeoTIFF (64-bit floats; NaN cells written as the nodata value when the
/// raster has one).
pub fn encode(r: &Raster, path: &Path) -> Result<Vec<u8>> {
    r.check(path)?;
    let enc_err = |e: tiff::TiffError| RasterError::Invalid {
        path: path.to_path_buf(),
        message: format!("TIFF encoder: {e}"),
    };
    let w = u32::try_from(r.ncols).map_err(|_| RasterError::Invalid {
        path: path.to_path_buf(),
        message: format!("{} columns do not fit a TIFF", r.ncols),
    })?;
    let h = u32::try_from(r.nrows).map_err(|_| RasterError::Invalid {
        path: path.to_path_buf(),
        message: format!("{} rows do not fit a TIFF", r.nrows),
    })?;
    let values: Vec<f64> = match r.nodata {
        Some(nd) => r
            .values
            .iter()
            .map(|v| if v.is_nan() { nd } else { *v })
            .collect(),
        None => r.values.clone(),
    };
    let mut out = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut out).map_err(enc_err)?;
        let mut img = enc
            .new_image::<colortype::Gray64Float>(w, h)
            .map_err(enc_err)?;
        let d = img.encoder();
        d.write_tag(tag(PIXEL_SCALE), &[r.dx, r.dy, 0.0][..])
            .map_err(enc_err)?;
        d.write_tag(tag(TIEPOINT), &[0.0, 0.0, 0.0, r.x_min, r.y_max(), 0.0][..])
            .map_err(enc_err)?;
        let keys: [u16; 16] = [
            1, 1, 0, 3, // version 1.1.0, 3 keys
            1024, 0, 1, 1, // GTModelTypeGeoKey = projected
            1025, 0, 1, 1, // GTRasterTypeGeoKey = PixelIsArea
            3076, 0, 1, 9001, // ProjLinearUnitsGeoKey = metre
        ];
        d.write_tag(tag(GEOKEYS), &keys[..]).map_err(enc_err)?;
        if let Some(nd) = r.nodata {
            d.write_tag(tag(GDAL_NODATA), format!("{nd:?}").as_str())
                .map_err(enc_err)?;
        }
        img.write_data(&values).map_err(enc_err)?;
    }
    Ok(out.into_inner())
}

/// Writes `r` as a GeoTIFF, atomically.
pub fn write(path: &Path, r: &Raster) -> Result<()> {
    let bytes = encode(r, path)?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_values_georeference_and_nodata() {
        let mut r = Raster::filled(350_000.5, 6_100_000.25, 2.0, 3.0, 5, 4, Some(-9999.0), 0.0);
        for (k, v) in r.values.iter_mut().enumerate() {
            *v = 0.1 * k as f64 - 1.0 / 3.0;
        }
        r.values[7] = -9999.0;
        let p = Path::new("m.tif");
        let back = decode(&encode(&r, p).unwrap(), p).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.get(2, 1), None);
    }

    #[test]
    fn truncated_and_plain_tiffs_are_refused_with_the_tag() {
        let r = Raster::filled(0.0, 0.0, 1.0, 1.0, 30, 20, None, 1.5);
        let p = Path::new("dem.tif");
        let bytes = encode(&r, p).unwrap();
        let e = decode(&bytes[..bytes.len() / 2], p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("dem.tif: ") && e.contains("truncated"), "{e}");
        let e = decode(&bytes[..5], p).unwrap_err().to_string();
        assert!(
            e.contains("header") && e.contains("not a readable TIFF"),
            "{e}"
        );
        // a plain TIFF without georeference
        let mut plain = Cursor::new(Vec::new());
        TiffEncoder::new(&mut plain)
            .unwrap()
            .write_image::<colortype::Gray32Float>(2, 2, &[1.0, 2.0, 3.0, 4.0])
            .unwrap();
        let e = decode(plain.get_ref(), p).unwrap_err().to_string();
        assert!(
            e.contains("tag ModelPixelScaleTag (33550)") && e.contains("missing"),
            "{e}"
        );
    }
}
