//! Animations as bytes: one 256-colour palette per animation (the scene's key colours exactly,
//! the rest chosen by NeuQuant from a few frames), each frame mapped to it through a 5-bit-per-
//! channel lookup table, and written as GIF (gif) or APNG (png). After the first frame only the
//! rectangle that changed is written, over the frame before, its unchanged pixels transparent:
//! long runs of one index, which LZW and deflate pack small and fast.

use super::VizError;
use color_quant::NeuQuant;
use std::borrow::Cow;
use tiny_skia::{ColorU8, Pixmap};

/// The animation formats `animate --format` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    #[default]
    Gif,
    Apng,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Gif => "gif",
            Format::Apng => "png",
        }
    }
}

const LUT_BITS: u32 = 5;
/// Pixels NeuQuant learns from: one in this many.
const SAMPLE_STRIDE: usize = 5;

/// A palette of at most 255 colours (the last index is left for transparency) and the map from
/// colours to it.
pub struct Palette {
    colors: Vec<[u8; 3]>,
    lut: Vec<u8>,
}

fn bucket(r: u8, g: u8, b: u8) -> usize {
    let s = 8 - LUT_BITS;
    ((r as usize >> s) << (2 * LUT_BITS)) | ((g as usize >> s) << LUT_BITS) | (b as usize >> s)
}

impl Palette {
    /// The `fixed` colours, then what NeuQuant learns from `samples` (opaque pixmaps).
    pub fn new(fixed: &[ColorU8], samples: &[&Pixmap]) -> Self {
        let mut colors: Vec<[u8; 3]> = Vec::with_capacity(256);
        for c in fixed {
            let rgb = [c.red(), c.green(), c.blue()];
            if !colors.contains(&rgb) && colors.len() < 255 {
                colors.push(rgb);
            }
        }
        let rgba: Vec<u8> = samples
            .iter()
            .flat_map(|p| p.data().chunks_exact(4).step_by(SAMPLE_STRIDE))
            .flatten()
            .copied()
            .collect();
        let free = 255 - colors.len();
        if free >= 4 && !rgba.is_empty() {
            let learned = NeuQuant::new(10, free, &rgba).color_map_rgb();
            for c in learned.chunks_exact(3) {
                let rgb = [c[0], c[1], c[2]];
                if !colors.contains(&rgb) {
                    colors.push(rgb);
                }
            }
        }
        if colors.is_empty() {
            colors.push([0, 0, 0]);
        }
        let half = 1 << (7 - LUT_BITS);
        let levels = 1usize << LUT_BITS;
        let mut lut = vec![0u8; levels * levels * levels];
        for (i, slot) in lut.iter_mut().enumerate() {
            let channel =
                |shift: u32| (((i >> shift) & (levels - 1)) << (8 - LUT_BITS)) as i32 + half as i32;
            let (r, g, b) = (channel(2 * LUT_BITS), channel(LUT_BITS), channel(0));
            let nearest = colors
                .iter()
                .enumerate()
                .min_by_key(|(_, c)| {
                    let d = |a: u8, b: i32| (a as i32 - b).pow(2);
                    d(c[0], r) + d(c[1], g) + d(c[2], b)
                })
                .map_or(0, |(k, _)| k);
            *slot = nearest as u8;
        }
        Self { colors, lut }
    }

    /// The palette as R, G, B bytes, the transparent index's (black) last.
    pub fn rgb(&self) -> Vec<u8> {
        self.colors
            .iter()
            .flatten()
            .chain(&[0, 0, 0])
            .copied()
            .collect()
    }

    /// The index that shows the frame before.
    pub fn transparent(&self) -> u8 {
        self.colors.len() as u8
    }

    /// Each pixel of an opaque pixmap as its palette index, into `out`.
    pub fn index(&self, pixmap: &Pixmap, out: &mut Vec<u8>) {
        out.clear();
        out.extend(
            pixmap
                .data()
                .chunks_exact(4)
                .map(|p| self.lut[bucket(p[0], p[1], p[2])]),
        );
    }
}

/// The smallest rectangle (left, top, width, height) holding every index that differs, or a
/// 1x1 one when none does (each frame still carries its delay).
fn changed_rect(previous: &[u8], current: &[u8], width: usize) -> (usize, usize, usize, usize) {
    let height = current.len() / width;
    let rows_differ =
        |y: usize| previous[y * width..(y + 1) * width] != current[y * width..(y + 1) * width];
    let Some(top) = (0..height).find(|&y| rows_differ(y)) else {
        return (0, 0, 1, 1);
    };
    let bottom = (top..height).rev().find(|&y| rows_differ(y)).unwrap_or(top);
    let (mut left, mut right) = (width, 0);
    for y in top..=bottom {
        let row = y * width;
        let (p, c) = (&previous[row..row + width], &current[row..row + width]);
        if let Some(l) = (0..left.min(width)).find(|&x| p[x] != c[x]) {
            left = l;
        }
        if let Some(r) = (right..width).rev().find(|&x| p[x] != c[x]) {
            right = r;
        }
    }
    let right = right.max(left);
    (left, top, right - left + 1, bottom - top + 1)
}

/// The rectangle of `current`, with `transparent` where it equals `previous` (if given).
fn crop(
    previous: Option<&[u8]>,
    current: &[u8],
    width: usize,
    rect: (usize, usize, usize, usize),
    transparent: u8,
) -> Vec<u8> {
    let (left, top, w, h) = rect;
    let mut out = Vec::with_capacity(w * h);
    for y in top..top + h {
        let row = y * width + left..y * width + left + w;
        match previous {
            None => out.extend_from_slice(&current[row]),
            Some(previous) => out.extend(
                current[row.clone()]
                    .iter()
                    .zip(&previous[row])
                    .map(|(&c, &p)| if c == p { transparent } else { c }),
            ),
        }
    }
    out
}

/// What frame `i` writes: all of the first frame, then the rectangle that changed with its
/// unchanged pixels transparent.
fn frame_part(
    i: usize,
    previous: &[u8],
    current: &[u8],
    width: usize,
    transparent: u8,
) -> ((usize, usize, usize, usize), Vec<u8>) {
    if i == 0 {
        let rect = (0, 0, width, current.len() / width);
        (rect, crop(None, current, width, rect, transparent))
    } else {
        let rect = changed_rect(previous, current, width);
        (
            rect,
            crop(Some(previous), current, width, rect, transparent),
        )
    }
}

/// Encodes `frames` frames of `width` x `height`, `delay_cs` hundredths of a second each, looping;
/// `frame(i, out)` writes frame i's palette indices into `out`.
pub fn encode(
    format: Format,
    width: u32,
    height: u32,
    frames: usize,
    delay_cs: u16,
    palette: &Palette,
    mut frame: impl FnMut(usize, &mut Vec<u8>),
) -> Result<Vec<u8>, VizError> {
    let encode_error = |e: &dyn std::fmt::Display| VizError::Encode(e.to_string());
    let mut bytes = Vec::new();
    let (mut previous, mut current) = (Vec::new(), Vec::new());
    let w = width as usize;
    let transparent = palette.transparent();
    match format {
        Format::Gif => {
            let (gw, gh) = (
                u16::try_from(width).map_err(|e| encode_error(&e))?,
                u16::try_from(height).map_err(|e| encode_error(&e))?,
            );
            let mut encoder = gif::Encoder::new(&mut bytes, gw, gh, &palette.rgb())
                .map_err(|e| encode_error(&e))?;
            encoder
                .set_repeat(gif::Repeat::Infinite)
                .map_err(|e| encode_error(&e))?;
            for i in 0..frames {
                frame(i, &mut current);
                let (rect, part) = frame_part(i, &previous, &current, w, transparent);
                let gif_frame = gif::Frame {
                    left: rect.0 as u16,
                    top: rect.1 as u16,
                    width: rect.2 as u16,
                    height: rect.3 as u16,
                    delay: delay_cs,
                    dispose: gif::DisposalMethod::Keep,
                    transparent: (i > 0).then_some(transparent),
                    buffer: Cow::Owned(part),
                    ..gif::Frame::default()
                };
                encoder
                    .write_frame(&gif_frame)
                    .map_err(|e| encode_error(&e))?;
                std::mem::swap(&mut previous, &mut current);
            }
        }
        Format::Apng => {
            let mut encoder = png::Encoder::new(&mut bytes, width, height);
            encoder.set_color(png::ColorType::Indexed);
            encoder.set_depth(png::BitDepth::Eight);
            encoder.set_palette(palette.rgb());
            let mut alpha = vec![255u8; transparent as usize + 1];
            alpha[transparent as usize] = 0;
            encoder.set_trns(alpha);
            encoder.set_compression(png::Compression::Fast);
            encoder
                .set_animated(frames.max(1) as u32, 0)
                .map_err(|e| encode_error(&e))?;
            encoder
                .set_frame_delay(delay_cs, 100)
                .map_err(|e| encode_error(&e))?;
            let mut writer = encoder.write_header().map_err(|e| encode_error(&e))?;
            for i in 0..frames {
                frame(i, &mut current);
                let (rect, part) = frame_part(i, &previous, &current, w, transparent);
                let apng = |r: Result<(), png::EncodingError>| r.map_err(|e| encode_error(&e));
                // Each is checked against the other's current value: move to the corner first.
                apng(writer.reset_frame_position())?;
                apng(writer.set_frame_dimension(rect.2 as u32, rect.3 as u32))?;
                apng(writer.set_frame_position(rect.0 as u32, rect.1 as u32))?;
                apng(writer.set_dispose_op(png::DisposeOp::None))?;
                apng(writer.set_blend_op(png::BlendOp::Over))?;
                apng(writer.write_image_data(&part))?;
                std::mem::swap(&mut previous, &mut current);
            }
            writer.finish().map_err(|e| encode_error(&e))?;
        }
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_colours_map_to_themselves() {
        let red = ColorU8::from_rgba(252, 60, 92, 255);
        let mut pixmap = Pixmap::new(4, 4).unwrap();
        pixmap.fill(tiny_skia::Color::from_rgba8(252, 60, 92, 255));
        let palette = Palette::new(&[red], &[&pixmap]);
        let mut indices = Vec::new();
        palette.index(&pixmap, &mut indices);
        assert!(
            indices
                .iter()
                .all(|&i| palette.colors[i as usize] == [252, 60, 92])
        );
    }

    #[test]
    fn only_the_changed_rectangle_is_kept() {
        let previous = vec![0u8; 20];
        let mut current = previous.clone();
        current[5 + 2] = 1; // (2, 1)
        current[15 + 3] = 1; // (3, 3)
        assert_eq!(changed_rect(&previous, &current, 5), (2, 1, 2, 3));
        assert_eq!(changed_rect(&previous, &previous, 5), (0, 0, 1, 1));
    }
}
