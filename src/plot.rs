//! Small line charts as PNG (training curves in the demo report), drawn with tiny-skia.

use crate::raster::{GLYPH_PX, draw_text};
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

pub struct Series<'a> {
    pub name: &'a str,
    pub points: &'a [(f64, f64)],
    pub color: Color,
}

const WIDTH: u32 = 640;
const HEIGHT: u32 = 360;
const MARGIN: f32 = 48.0;
/// Share of the y range added above and below the data.
const Y_PADDING: f64 = 0.05;
const TITLE_SCALE: u32 = 2;
const LEGEND_ROW: i32 = GLYPH_PX as i32 + 4;
/// The first legend row's top when it sits in the margin.
const LEGEND_TOP: i32 = 4;

/// A chart of the series over a shared x and y range, with the range and names written on it.
pub fn line_chart(title: &str, x_label: &str, series: &[Series]) -> Pixmap {
    let mut pixmap = Pixmap::new(WIDTH, HEIGHT).expect("non-zero size");
    pixmap.fill(Color::from_rgba8(20, 20, 24, 255));
    let finite: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let (x0, x1) = bounds(finite.iter().map(|p| p.0));
    let (y0, y1) = bounds(finite.iter().map(|p| p.1));
    // Room above and below, so that a flat baseline at the minimum or a peak at the maximum is
    // not hidden by the frame.
    let pad = (y1 - y0) * Y_PADDING;
    let (y0, y1) = (y0 - pad, y1 + pad);
    let (w, h) = (WIDTH as f32 - 2.0 * MARGIN, HEIGHT as f32 - 2.0 * MARGIN);
    let to_px = |x: f64, y: f64| {
        (
            MARGIN + ((x - x0) / (x1 - x0)) as f32 * w,
            MARGIN + h - ((y - y0) / (y1 - y0)) as f32 * h,
        )
    };
    let legend = Legend::place(title, series);
    let mut paint = Paint::default();
    paint.set_color(Color::from_rgba8(90, 90, 100, 255));
    let frame = Rect::from_xywh(MARGIN, MARGIN, w, h).expect("positive size");
    pixmap.stroke_path(
        &PathBuilder::from_rect(frame),
        &paint,
        &Stroke::default(),
        Transform::identity(),
        None,
    );
    for (i, s) in series.iter().enumerate() {
        let mut path = PathBuilder::new();
        for (j, &(x, y)) in s
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .enumerate()
        {
            let (px, py) = to_px(x, y);
            if j == 0 {
                path.move_to(px, py)
            } else {
                path.line_to(px, py)
            }
        }
        if let Some(path) = path.finish() {
            paint.set_color(s.color);
            paint.anti_alias = true;
            pixmap.stroke_path(
                &path,
                &paint,
                &Stroke {
                    width: 1.5,
                    ..Default::default()
                },
                Transform::identity(),
                None,
            );
        }
        let (x, y) = legend.row(i);
        draw_text(&mut pixmap, x, y, s.name, 1, s.color.to_color_u8());
    }
    let white = Color::WHITE.to_color_u8();
    draw_text(&mut pixmap, MARGIN as i32, 16, title, TITLE_SCALE, white);
    draw_text(&mut pixmap, 4, MARGIN as i32, &format!("{y1:.3}"), 1, white);
    draw_text(
        &mut pixmap,
        4,
        (MARGIN + h) as i32 - GLYPH_PX as i32,
        &format!("{y0:.3}"),
        1,
        white,
    );
    let bottom = (MARGIN + h) as i32 + 8;
    draw_text(
        &mut pixmap,
        MARGIN as i32,
        bottom,
        &format!("{x0:.0}"),
        1,
        white,
    );
    draw_text(
        &mut pixmap,
        (MARGIN + w) as i32 - 40,
        bottom,
        &format!("{x1:.0}"),
        1,
        white,
    );
    draw_text(
        &mut pixmap,
        (WIDTH / 2) as i32 - 40,
        bottom + 14,
        x_label,
        1,
        white,
    );
    pixmap
}

/// Where the series' names go: in the top margin, right-aligned beside the title, where they
/// hide no line; inside the plot's top left corner when they do not fit there.
struct Legend {
    left: i32,
    top: i32,
}

impl Legend {
    fn place(title: &str, series: &[Series]) -> Self {
        let widest = series
            .iter()
            .map(|s| s.name.chars().count())
            .max()
            .unwrap_or(0);
        let width = (widest as u32 * GLYPH_PX) as i32;
        let left = WIDTH as i32 - MARGIN as i32 - width;
        let title_end =
            MARGIN as i32 + (title.chars().count() as u32 * GLYPH_PX * TITLE_SCALE) as i32;
        let height = series.len() as i32 * LEGEND_ROW;
        if left >= title_end + GLYPH_PX as i32 && LEGEND_TOP + height <= MARGIN as i32 {
            Self {
                left,
                top: LEGEND_TOP,
            }
        } else {
            Self {
                left: MARGIN as i32 + 8,
                top: MARGIN as i32 + 8,
            }
        }
    }

    fn row(&self, i: usize) -> (i32, i32) {
        (self.left, self.top + i as i32 * LEGEND_ROW)
    }
}

/// Min and max, widened when they coincide or nothing is finite.
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chart_draws_the_series_in_its_colour() {
        let points = [(0.0, 1.0), (1.0, 0.5), (2.0, 0.25)];
        let red = Color::from_rgba8(255, 0, 0, 255);
        let chart = line_chart(
            "loss",
            "step",
            &[Series {
                name: "train",
                points: &points,
                color: red,
            }],
        );
        let reddish = chart
            .pixels()
            .iter()
            .filter(|p| p.red() > 200 && p.green() < 60)
            .count();
        assert!(reddish > 200, "{reddish} red pixels");
        // The first point is at the left of the plot area, inside the padding below its top;
        // the last at the right, as far above its bottom.
        let at = |x: u32, y: u32| chart.pixel(x, y).unwrap();
        let h = HEIGHT as f64 - 2.0 * MARGIN as f64;
        let inset = (h * Y_PADDING / (1.0 + 2.0 * Y_PADDING)).round() as u32;
        assert!(at(MARGIN as u32 + 1, MARGIN as u32 + inset).red() > 100);
        assert!(at(WIDTH - MARGIN as u32 - 2, HEIGHT - MARGIN as u32 - inset).red() > 100);
        // The frame's top edge there is not the series.
        assert!(at(MARGIN as u32 + 1, MARGIN as u32).red() < 100);
    }

    #[test]
    fn the_legend_goes_beside_the_title_when_it_fits() {
        let red = Color::from_rgba8(255, 0, 0, 255);
        let points = [(0.0, 0.0), (1.0, 1.0)];
        let names = ["recoat", "lstm-only", "constant-velocity"];
        let series: Vec<Series> = names
            .iter()
            .map(|name| Series {
                name,
                points: &points,
                color: red,
            })
            .collect();
        let beside = Legend::place("pedestrian validation mAP", &series);
        assert!(
            beside.row(2).1 + LEGEND_ROW <= MARGIN as i32,
            "in the top margin"
        );
        let widest = "constant-velocity".len() as i32;
        assert_eq!(
            beside.left + widest * GLYPH_PX as i32,
            WIDTH as i32 - MARGIN as i32,
            "right-aligned to the plot"
        );
        // A title too long to share the margin with the names puts them inside the plot.
        let inside = Legend::place("a very long chart title that fills the top margin", &series);
        assert_eq!(inside.row(0), (MARGIN as i32 + 8, MARGIN as i32 + 8));
        // So do more names than the margin holds.
        let many: Vec<Series> = (0..5)
            .map(|_| Series {
                name: "x",
                points: &points,
                color: red,
            })
            .collect();
        assert_eq!(Legend::place("loss", &many).row(0).1, MARGIN as i32 + 8);
        // The chart writes the names where the legend says: red pixels in the top margin.
        let chart = line_chart("loss", "step", &series);
        let top = &chart.pixels()[..(WIDTH * MARGIN as u32) as usize];
        assert!(top.iter().any(|p| p.red() > 200 && p.green() < 60));
    }
}
