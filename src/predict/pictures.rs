//! Prediction pictures (as the paper's figure 3): the agent's raster at twice the size, its
//! ground truth in white, the six predictions coloured by probability with the probability
//! written at each end point.

use super::predictor::ScenarioOutput;
use super::records::AgentPrediction;
use crate::data::{Example, build_examples};
use crate::raster::{
    GLYPH_PX, RASTER_SIZE, RasterError, RasterView, Rasterizer, draw_text, file_stem,
    rgb_to_pixmap, save_pixmap_png,
};
use crate::womd::Scenario;
use std::path::{Path, PathBuf};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, PixmapPaint, Stroke, Transform};

/// Pictures are drawn at this multiple of the raster's size.
const SCALE: f32 = 2.0;

#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    #[error(transparent)]
    Raster(#[from] RasterError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Blue (unlikely) through yellow to red (likely).
fn probability_color(p: f32) -> Color {
    let p = p.clamp(0.0, 1.0);
    let (r, g, b) = if p < 0.5 {
        (2.0 * p, 2.0 * p, 1.0 - 2.0 * p)
    } else {
        (1.0, 2.0 - 2.0 * p, 0.0)
    };
    Color::from_rgba(r, g, b, 1.0).expect("in range")
}

/// One picture of one agent's predictions over its raster.
pub fn draw_prediction(
    example: &Example,
    prediction: &AgentPrediction,
) -> Result<Pixmap, PictureError> {
    let raster = rgb_to_pixmap(&example.image)?;
    let size = (RASTER_SIZE as f32 * SCALE) as u32;
    let mut pixmap = Pixmap::new(size, size).expect("non-zero size");
    let scale = Transform::from_scale(SCALE, SCALE);
    pixmap.draw_pixmap(0, 0, raster.as_ref(), &PixmapPaint::default(), scale, None);
    let view = RasterView::new(example.sample.frame, example.sample.agent_type);
    let to_pixel = |p: [f64; 2]| {
        let [c, r] = view.world_to_pixel(p[0], p[1]);
        (c * SCALE, r * SCALE)
    };
    let mut stroke_polyline = |points: &[(f32, f32)], color: Color, width: f32| {
        let mut path = PathBuilder::new();
        for (i, &(x, y)) in points.iter().enumerate() {
            if i == 0 {
                path.move_to(x, y)
            } else {
                path.line_to(x, y)
            }
        }
        let Some(path) = path.finish() else { return };
        let mut paint = Paint::default();
        paint.set_color(color);
        paint.anti_alias = true;
        let stroke = Stroke {
            width,
            ..Default::default()
        };
        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    };

    let s = &example.sample;
    let truth: Vec<(f32, f32)> = s
        .future
        .iter()
        .zip(s.future_mask)
        .filter(|(_, valid)| *valid)
        .map(|(p, _)| to_pixel(s.frame.to_global(*p)))
        .collect();
    stroke_polyline(&truth, Color::WHITE, 3.0);
    // Least likely first, so the likeliest is drawn on top.
    let mut order: Vec<usize> = (0..prediction.trajectories.len()).collect();
    order.sort_by(|&a, &b| prediction.probabilities[a].total_cmp(&prediction.probabilities[b]));
    let mut labels = Vec::new();
    for k in order {
        let points: Vec<(f32, f32)> = prediction.trajectories[k]
            .iter()
            .map(|p| to_pixel([p[0] as f64, p[1] as f64]))
            .collect();
        let color = probability_color(prediction.probabilities[k]);
        stroke_polyline(&points, color, 2.0);
        if let Some(&end) = points.last() {
            labels.push((end, format!("{:.2}", prediction.probabilities[k]), color));
        }
    }
    for ((x, y), text, color) in labels {
        dot(&mut pixmap, x, y, color);
        draw_text(
            &mut pixmap,
            x as i32 + 4,
            y as i32 - GLYPH_PX as i32 / 2,
            &text,
            1,
            color.to_color_u8(),
        );
    }
    let title = format!("{} {} {}", s.scenario_id, s.track_id, s.agent_type.name());
    draw_text(&mut pixmap, 4, 4, &title, 1, Color::WHITE.to_color_u8());
    Ok(pixmap)
}

fn dot(pixmap: &mut Pixmap, x: f32, y: f32, color: Color) {
    if let Some(path) = PathBuilder::from_circle(x, y, 3.0) {
        let mut paint = Paint::default();
        paint.set_color(color);
        pixmap.fill_path(
            &path,
            &paint,
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

/// Writes `<dir>/<scenario>_<track>.png` for every prediction of the scenario, the scenario id
/// encoded by [`file_stem`] so that no id writes outside `dir`.
pub fn draw_scenario(
    dir: &Path,
    scenario: &Scenario,
    output: &ScenarioOutput,
) -> Result<Vec<PathBuf>, PictureError> {
    std::fs::create_dir_all(dir).map_err(|source| PictureError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let mut built: Vec<Example> = Vec::new();
    let mut written = Vec::new();
    for prediction in &output.predictions {
        let find = |examples: &[Example]| {
            examples
                .iter()
                .position(|e| e.sample.track_id == prediction.track_id)
        };
        let drawn = find(&output.examples).filter(|&i| !output.examples[i].image.is_empty());
        let example = match drawn {
            Some(i) => &output.examples[i],
            None => {
                // Baselines and models without the image encoder come without a raster: draw
                // one for the picture.
                if find(&built).is_none() {
                    let mut rasterizer = Rasterizer::new();
                    let agent_type = Some(prediction.agent_type);
                    built.extend(build_examples(scenario, agent_type, Some(&mut rasterizer)).0);
                }
                match find(&built) {
                    Some(i) => &built[i],
                    None => continue,
                }
            }
        };
        let path = dir.join(format!(
            "{}_{}.png",
            file_stem(&scenario.id),
            prediction.track_id
        ));
        save_pixmap_png(&draw_prediction(example, prediction)?, &path)?;
        written.push(path);
    }
    Ok(written)
}
