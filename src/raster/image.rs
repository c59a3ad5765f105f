//! Image helpers around rasters: RGB buffers to and from Pixmaps, PNG files and 8x8 text.

use super::RasterError;
use super::view::{RASTER_BYTES, RASTER_SIZE};
use font8x8::UnicodeFonts;
use std::path::Path;
use tiny_skia::{ColorU8, IntSize, Pixmap};

/// Copies an opaque pixmap of raster size into an RGB buffer (row-major, HWC).
pub fn copy_rgb(pixmap: &Pixmap, rgb: &mut [u8]) -> Result<(), RasterError> {
    if pixmap.width() != RASTER_SIZE || pixmap.height() != RASTER_SIZE {
        return Err(RasterError::PixmapSize {
            width: pixmap.width(),
            height: pixmap.height(),
        });
    }
    if rgb.len() != RASTER_BYTES {
        return Err(RasterError::BufferSize {
            expected: RASTER_BYTES,
            actual: rgb.len(),
        });
    }
    // Every layer is opaque, so the premultiplied colour is the colour.
    for (out, rgba) in rgb.chunks_exact_mut(12).zip(pixmap.data().chunks_exact(16)) {
        // Four pixels at a time: the compiler turns this into a shuffle.
        for i in 0..4 {
            out[3 * i..3 * i + 3].copy_from_slice(&rgba[4 * i..4 * i + 3]);
        }
    }
    Ok(())
}

/// An RGB raster ([`RASTER_BYTES`] long) as an opaque pixmap.
pub fn rgb_to_pixmap(rgb: &[u8]) -> Result<Pixmap, RasterError> {
    if rgb.len() != RASTER_BYTES {
        return Err(RasterError::BufferSize {
            expected: RASTER_BYTES,
            actual: rgb.len(),
        });
    }
    opaque_pixmap(rgb, RASTER_SIZE, RASTER_SIZE).ok_or(RasterError::PixmapSize {
        width: RASTER_SIZE,
        height: RASTER_SIZE,
    })
}

/// Packed RGB pixels of a `width` x `height` image as an opaque pixmap; `None` if the sizes do
/// not fit.
pub fn opaque_pixmap(rgb: &[u8], width: u32, height: u32) -> Option<Pixmap> {
    let rgba = rgb
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    Pixmap::from_vec(rgba, IntSize::from_wh(width, height)?)
}

/// An RGB raster as PNG bytes.
pub fn to_png(rgb: &[u8]) -> Result<Vec<u8>, RasterError> {
    encode_png(&rgb_to_pixmap(rgb)?)
}

/// Writes an RGB raster as a PNG file.
pub fn save_png(rgb: &[u8], path: &Path) -> Result<(), RasterError> {
    save_pixmap_png(&rgb_to_pixmap(rgb)?, path)
}

pub fn encode_png(pixmap: &Pixmap) -> Result<Vec<u8>, RasterError> {
    pixmap
        .encode_png()
        .map_err(|e| RasterError::Png(e.to_string()))
}

/// Writes any pixmap (a raster with drawings on top, a contact sheet) as a PNG file.
pub fn save_pixmap_png(pixmap: &Pixmap, path: &Path) -> Result<(), RasterError> {
    let bytes = encode_png(pixmap)?;
    std::fs::write(path, bytes).map_err(|source| RasterError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Pixels of one glyph side at scale 1.
pub const GLYPH_PX: u32 = 8;

/// Writes `text` with its top-left corner at (x, y), each glyph `8 * scale` pixels square, in an
/// opaque colour; what falls outside the pixmap is clipped and unknown characters show as `?`.
pub fn draw_text(pixmap: &mut Pixmap, x: i32, y: i32, text: &str, scale: u32, color: ColorU8) {
    let (width, height) = (pixmap.width() as i64, pixmap.height() as i64);
    let pixel = ColorU8::from_rgba(color.red(), color.green(), color.blue(), 255).premultiply();
    let scale = scale.max(1) as i64;
    let pixels = pixmap.pixels_mut();
    for (i, c) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS
            .get(c)
            .or_else(|| font8x8::BASIC_FONTS.get('?'))
            .unwrap_or([0; 8]);
        let left = x as i64 + i as i64 * GLYPH_PX as i64 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in (0..8).filter(|col| bits & (1 << col) != 0) {
                for dy in 0..scale {
                    let py = y as i64 + row as i64 * scale + dy;
                    for dx in 0..scale {
                        let px = left + col as i64 * scale + dx;
                        if (0..width).contains(&px) && (0..height).contains(&py) {
                            pixels[(py * width + px) as usize] = pixel;
                        }
                    }
                }
            }
        }
    }
}
