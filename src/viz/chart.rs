//! Line charts as pixmaps (training curves and validation mAP in the demo's report), drawn with
//! plotters: axes with ticks and labels, a grid, a legend, anti-aliased text in the embedded
//! DejaVu Sans.

use super::VizError;
use super::text::FONT_BYTES;
use crate::raster::opaque_pixmap;
use plotters::prelude::*;
use plotters::style::{Color as _, FontStyle, register_font};
use tiny_skia::{Color, Pixmap};

pub struct Series<'a> {
    pub name: &'a str,
    pub points: &'a [(f64, f64)],
    pub color: Color,
}

const WIDTH: u32 = 800;
const HEIGHT: u32 = 450;
/// Share of the y range added above and below the data.
const Y_PADDING: f64 = 0.05;
const FONT: &str = "sans-serif";
const BACKGROUND: RGBColor = RGBColor(20, 20, 24);
const FOREGROUND: RGBColor = RGBColor(230, 230, 235);
const GRID: RGBColor = RGBColor(52, 52, 62);
const FINE_GRID: RGBColor = RGBColor(32, 32, 38);
const AXIS: RGBColor = RGBColor(150, 150, 160);

/// Registers the embedded DejaVu Sans as plotters' "sans-serif", once per process. plotters is
/// built with its `ab_glyph` backend, which knows no system fonts: every plotters chart in the
/// process needs this first, criterion's benchmark reports included (`benches/lib.rs`).
pub fn register_sans_serif() -> Result<(), VizError> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    ok.then_some(())
        .ok_or_else(|| VizError::Chart("the embedded font does not load".into()))
}

fn rgb(c: Color) -> RGBColor {
    let c = c.to_color_u8();
    RGBColor(c.red(), c.green(), c.blue())
}

/// A chart of the series over a shared x and y range (non-finite points left out).
pub fn line_chart(title: &str, x_label: &str, series: &[Series]) -> Result<Pixmap, VizError> {
    register_sans_serif()?;
    let chart_error = |e: &dyn std::fmt::Display| VizError::Chart(e.to_string());
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).copied())
        .collect();
    let (x0, x1) = bounds(all.iter().map(|p| p.0));
    let (y0, y1) = bounds(all.iter().map(|p| p.1));
    let pad = (y1 - y0) * Y_PADDING;
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut buffer = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&BACKGROUND).map_err(|e| chart_error(&e))?;
        let text = |size: u32| (FONT, size).into_font().color(&FOREGROUND);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, text(22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| chart_error(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .x_labels(8)
            .y_labels(6)
            .y_label_formatter(&|v| format!("{v:.3}"))
            .x_label_formatter(&|v| format!("{v}"))
            .label_style(text(14))
            .axis_desc_style(text(15))
            .bold_line_style(GRID.stroke_width(1))
            .light_line_style(FINE_GRID.stroke_width(1))
            .max_light_lines(2)
            .axis_style(AXIS.stroke_width(1))
            .draw()
            .map_err(|e| chart_error(&e))?;
        for s in series {
            let color = rgb(s.color);
            let points = s.points.iter().filter(finite).copied();
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(|e| chart_error(&e))?
                .label(s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(BACKGROUND.mix(0.85))
            .border_style(AXIS)
            .label_font(text(14))
            .draw()
            .map_err(|e| chart_error(&e))?;
        root.present().map_err(|e| chart_error(&e))?;
    }
    opaque_pixmap(&buffer, WIDTH, HEIGHT).ok_or(VizError::FrameSize {
        width: WIDTH,
        height: HEIGHT,
    })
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
    fn chart_draws_the_series_axes_and_legend() {
        let points = [(0.0, 1.0), (50.0, 0.5), (100.0, 0.25)];
        let red = Color::from_rgba8(255, 0, 0, 255);
        let series = [Series {
            name: "train",
            points: &points,
            color: red,
        }];
        let chart = line_chart("loss", "step", &series).unwrap();
        assert_eq!((chart.width(), chart.height()), (WIDTH, HEIGHT));
        let reddish = chart
            .pixels()
            .iter()
            .filter(|p| p.red() > 200 && p.green() < 60)
            .count();
        assert!(reddish > 300, "{reddish} red pixels");
        // Anti-aliased text: the title's row holds many shades between background and text.
        let title_rows = &chart.pixels()[..(WIDTH * 36) as usize];
        let shades: std::collections::BTreeSet<u8> = title_rows.iter().map(|p| p.red()).collect();
        assert!(shades.len() > 30, "{} shades", shades.len());
        // The same input draws the same chart; nothing finite still draws.
        assert_eq!(
            line_chart("loss", "step", &series).unwrap().data(),
            chart.data()
        );
        let empty = [Series {
            name: "nan",
            points: &[(f64::NAN, 1.0)],
            color: red,
        }];
        assert!(line_chart("empty", "x", &empty).is_ok());
    }
}
