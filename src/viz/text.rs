//! Anti-aliased text in DejaVu Sans (embedded; its licence is `assets/fonts/LICENSE-DejaVu.txt`),
//! rasterised by ab_glyph and blended into tiny-skia pixmaps.

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};
use std::sync::OnceLock;
use tiny_skia::{ColorU8, Paint, Pixmap, Rect, Transform};

pub(crate) static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("the embedded font parses"))
}

/// The glyphs of `text` at `size` pixels, placed from (x, baseline): (glyph, pen x).
fn layout(text: &str, size: f32, x: f32) -> Vec<(GlyphId, f32)> {
    let font = font().as_scaled(PxScale::from(size));
    let mut pen = x;
    let mut previous: Option<GlyphId> = None;
    let mut glyphs = Vec::with_capacity(text.len());
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = previous {
            pen += font.kern(p, id);
        }
        glyphs.push((id, pen));
        pen += font.h_advance(id);
        previous = Some(id);
    }
    glyphs
}

/// The width of `text` at `size` pixels.
pub fn text_width(text: &str, size: f32) -> f32 {
    let font = font().as_scaled(PxScale::from(size));
    layout(text, size, 0.0)
        .last()
        .map_or(0.0, |&(id, pen)| pen + font.h_advance(id))
}

/// The height above the baseline of capitals at `size` pixels.
pub fn ascent(size: f32) -> f32 {
    font().as_scaled(PxScale::from(size)).ascent()
}

/// Writes `text` with its baseline starting at (x, baseline), blended over what is there.
pub fn draw_text(
    pixmap: &mut Pixmap,
    x: f32,
    baseline: f32,
    text: &str,
    size: f32,
    color: ColorU8,
) {
    let font = font();
    let scale = PxScale::from(size);
    let (width, height) = (pixmap.width() as i32, pixmap.height() as i32);
    let data = pixmap.data_mut();
    for (id, pen) in layout(text, size, x) {
        let glyph = id.with_scale_and_position(scale, point(pen, baseline));
        let Some(outline) = font.outline_glyph(glyph) else {
            continue;
        };
        let bounds = outline.px_bounds();
        outline.draw(|gx, gy, coverage| {
            let px = bounds.min.x as i32 + gx as i32;
            let py = bounds.min.y as i32 + gy as i32;
            if px < 0 || py < 0 || px >= width || py >= height {
                return;
            }
            let a = (coverage.clamp(0.0, 1.0) * color.alpha() as f32) as u32;
            let i = 4 * (py as usize * width as usize + px as usize);
            let src = [color.red(), color.green(), color.blue()];
            for c in 0..3 {
                let d = data[i + c] as u32;
                data[i + c] = ((src[c] as u32 * a + d * (255 - a)) / 255) as u8;
            }
            let d = data[i + 3] as u32;
            data[i + 3] = (a + d * (255 - a) / 255) as u8;
        });
    }
}

/// [`draw_text`] on a dark translucent plate (legible over any map), `pad` pixels around it.
pub fn draw_label(
    pixmap: &mut Pixmap,
    x: f32,
    baseline: f32,
    text: &str,
    size: f32,
    color: ColorU8,
) {
    let pad = (size * 0.25).max(1.0);
    let top = baseline - ascent(size) - pad;
    let height = size * 1.25 + 2.0 * pad;
    if let Some(rect) = Rect::from_xywh(x - pad, top, text_width(text, size) + 2.0 * pad, height) {
        let mut paint = Paint::default();
        paint.set_color_rgba8(0, 0, 0, 150);
        pixmap.fill_rect(rect, &paint, Transform::identity(), None);
    }
    draw_text(pixmap, x, baseline, text, size, color);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_anti_aliased_and_measured() {
        let mut pixmap = Pixmap::new(120, 30).unwrap();
        pixmap.fill(tiny_skia::Color::BLACK);
        draw_text(
            &mut pixmap,
            2.0,
            20.0,
            "t = 9.1 s",
            16.0,
            ColorU8::from_rgba(255, 255, 255, 255),
        );
        let levels: std::collections::BTreeSet<u8> =
            pixmap.pixels().iter().map(|p| p.red()).collect();
        // Full white, black and many greys between: coverage, not an 8x8 bitmap.
        assert!(levels.contains(&255) && levels.contains(&0));
        assert!(levels.len() > 20, "{} grey levels", levels.len());
        let w = text_width("t = 9.1 s", 16.0);
        assert!((40.0..90.0).contains(&w), "{w}");
        // Nothing is drawn right of the measured width.
        let right = (2.0 + w).ceil() as u32 + 1;
        assert!((right..120).all(|x| (0..30).all(|y| pixmap.pixel(x, y).unwrap().red() == 0)));
    }
}
