//! Prediction pictures (as the paper's figure 3): the agent's raster at twice the size, its
//! ground truth in white, the six predictions coloured by probability with the probability
//! written at each end point. Joint predictions get one picture per pair, one colour per mode.

use super::records::{AgentPrediction, InteractionPrediction, ScenarioOutput};
use crate::data::{Example, build_examples};
use crate::raster::{
    GLYPH_PX, RASTER_BYTES, RASTER_SIZE, RasterError, RasterView, Rasterizer, draw_text,
    encode_png, file_stem, rgb_to_pixmap,
};
use crate::womd::timing::{PREDICTION_POINTS, STEPS_PER_POINT};
use crate::womd::{AgentType, Scenario};
use std::path::{Path, PathBuf};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, PixmapPaint, Stroke, Transform};

/// Pictures are drawn at this multiple of the raster's size.
const SCALE: f32 = 2.0;

#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    #[error(transparent)]
    Raster(#[from] RasterError),
    #[error("{path}")]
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

/// A picture under construction: an example's raster at [`SCALE`] times its size, the raster's
/// world-to-pixel map, and the labels to draw last (on top of every line).
struct Canvas {
    pixmap: Pixmap,
    view: RasterView,
    labels: Vec<((f32, f32), String, Color)>,
}

impl Canvas {
    fn new(example: &Example) -> Result<Self, PictureError> {
        let raster = rgb_to_pixmap(&example.image)?;
        let size = (RASTER_SIZE as f32 * SCALE) as u32;
        let mut pixmap = Pixmap::new(size, size).expect("non-zero size");
        let scale = Transform::from_scale(SCALE, SCALE);
        pixmap.draw_pixmap(0, 0, raster.as_ref(), &PixmapPaint::default(), scale, None);
        Ok(Self {
            pixmap,
            view: RasterView::new(example.sample.frame, example.sample.agent_type),
            labels: Vec::new(),
        })
    }

    fn to_pixel(&self, p: [f64; 2]) -> (f32, f32) {
        let [c, r] = self.view.world_to_pixel(p[0], p[1]);
        (c * SCALE, r * SCALE)
    }

    /// Global points to pixels.
    fn pixels(&self, points: &[[f32; 2]]) -> Vec<(f32, f32)> {
        points
            .iter()
            .map(|p| self.to_pixel([p[0] as f64, p[1] as f64]))
            .collect()
    }

    fn stroke(&mut self, points: &[(f32, f32)], color: Color, width: f32) {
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
        self.pixmap
            .stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }

    /// A dot with `text` beside it at the end of `points`, drawn by [`finish`](Self::finish).
    fn label_end(&mut self, points: &[(f32, f32)], text: String, color: Color) {
        if let Some(&end) = points.last() {
            self.labels.push((end, text, color));
        }
    }

    fn finish(mut self, title: &str) -> Pixmap {
        for ((x, y), text, color) in std::mem::take(&mut self.labels) {
            dot(&mut self.pixmap, x, y, color);
            draw_text(
                &mut self.pixmap,
                x as i32 + 4,
                y as i32 - GLYPH_PX as i32 / 2,
                &text,
                1,
                color.to_color_u8(),
            );
        }
        draw_text(&mut self.pixmap, 4, 4, title, 1, Color::WHITE.to_color_u8());
        self.pixmap
    }
}

/// One picture of one agent's predictions over its raster.
pub fn draw_prediction(
    example: &Example,
    prediction: &AgentPrediction,
) -> Result<Pixmap, PictureError> {
    let mut canvas = Canvas::new(example)?;
    let s = &example.sample;
    let truth: Vec<(f32, f32)> = s
        .future
        .iter()
        .zip(s.future_mask)
        .filter(|(_, valid)| *valid)
        .map(|(p, _)| canvas.to_pixel(s.frame.to_global(*p)))
        .collect();
    canvas.stroke(&truth, Color::WHITE, 3.0);
    // Least likely first, so the likeliest is drawn on top.
    let mut order: Vec<usize> = (0..prediction.trajectories.len()).collect();
    order.sort_by(|&a, &b| prediction.probabilities[a].total_cmp(&prediction.probabilities[b]));
    for k in order {
        let points = canvas.pixels(&prediction.trajectories[k]);
        let color = probability_color(prediction.probabilities[k]);
        canvas.stroke(&points, color, 2.0);
        canvas.label_end(
            &points,
            format!("{:.2}", prediction.probabilities[k]),
            color,
        );
    }
    let title = format!("{} {} {}", s.scenario_id, s.track_id, s.agent_type.name());
    Ok(canvas.finish(&title))
}

/// One colour per joint mode, by rank (most probable first).
const MODE_COLORS: [(u8, u8, u8); 6] = [
    (255, 64, 64),
    (255, 170, 0),
    (255, 255, 64),
    (64, 220, 64),
    (64, 200, 255),
    (220, 96, 255),
];

/// One picture of a joint prediction over the first agent's raster: both agents' ground truth
/// in white, and each joint mode's two trajectories in that mode's colour, with its
/// probability at both ends.
pub fn draw_joint_prediction(
    example: &Example,
    scenario: &Scenario,
    prediction: &InteractionPrediction,
) -> Result<Pixmap, PictureError> {
    let mut canvas = Canvas::new(example)?;
    let now = scenario.current_time_index;
    for id in &prediction.track_ids {
        let Some(track) = scenario.tracks.iter().find(|t| t.id == *id) else {
            continue;
        };
        let truth: Vec<(f32, f32)> = (1..=PREDICTION_POINTS)
            .filter_map(|k| track.states.get(now + k * STEPS_PER_POINT))
            .filter(|s| s.valid)
            .map(|s| canvas.to_pixel([s.x, s.y]))
            .collect();
        canvas.stroke(&truth, Color::WHITE, 3.0);
    }
    let mut order: Vec<usize> = (0..prediction.trajectories.len()).collect();
    order.sort_by(|&a, &b| prediction.probabilities[b].total_cmp(&prediction.probabilities[a]));
    // Least likely first, so the likeliest is drawn on top.
    for (rank, &k) in order.iter().enumerate().rev() {
        let (r, g, b) = MODE_COLORS[rank % MODE_COLORS.len()];
        let color = Color::from_rgba8(r, g, b, 255);
        for trajectory in &prediction.trajectories[k] {
            let points = canvas.pixels(trajectory);
            canvas.stroke(&points, color, 2.0);
            canvas.label_end(
                &points,
                format!("{:.2}", prediction.probabilities[k]),
                color,
            );
        }
    }
    let ids: Vec<String> = prediction.track_ids.iter().map(i32::to_string).collect();
    Ok(canvas.finish(&format!("{} {} joint", scenario.id, ids.join("+"))))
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

/// The example of `track_id` with its raster: the predictor's, or one drawn now into `built`
/// (baselines and models without the image encoder come without a raster). `None` if the
/// track has no features.
fn example_with_raster<'a>(
    scenario: &Scenario,
    output: &'a ScenarioOutput,
    built: &'a mut Vec<Example>,
    track_id: i32,
    agent_type: AgentType,
) -> Option<&'a Example> {
    let of_track = |e: &&Example| e.sample.track_id == track_id;
    if let Some(example) = output
        .examples
        .iter()
        .filter(of_track)
        // Models without the image encoder come without a raster, small models with a pooled
        // one: a picture needs the full one.
        .find(|e| e.image.len() == RASTER_BYTES)
    {
        return Some(example);
    }
    if !built.iter().any(|e| e.sample.track_id == track_id) {
        let mut rasterizer = Rasterizer::new();
        built.extend(build_examples(scenario, Some(agent_type), Some(&mut rasterizer)).0);
    }
    built.iter().find(of_track)
}

/// Writes `<dir>/<scenario>_<track>.png` for every prediction of the scenario, the scenario id
/// encoded by [`file_stem`] so that no id writes outside `dir`.
pub fn draw_scenario(
    dir: &Path,
    scenario: &Scenario,
    output: &ScenarioOutput,
) -> Result<Vec<PathBuf>, PictureError> {
    create_dir(dir)?;
    let mut built: Vec<Example> = Vec::new();
    let mut written = Vec::new();
    for prediction in &output.predictions {
        let Some(example) = example_with_raster(
            scenario,
            output,
            &mut built,
            prediction.track_id,
            prediction.agent_type,
        ) else {
            continue;
        };
        let path = dir.join(format!(
            "{}_{}.png",
            file_stem(&scenario.id),
            prediction.track_id
        ));
        save_picture(&draw_prediction(example, prediction)?, &path)?;
        written.push(path);
    }
    Ok(written)
}

/// Writes `<dir>/<scenario>_joint_<a>_<b>.png` (the id encoded by [`file_stem`]) for a joint
/// prediction, over the raster of its
/// first agent (or the second's, if the first has none); `None` if neither has one.
pub fn draw_joint_scenario(
    dir: &Path,
    scenario: &Scenario,
    output: &ScenarioOutput,
    prediction: &InteractionPrediction,
) -> Result<Option<PathBuf>, PictureError> {
    create_dir(dir)?;
    let mut built: Vec<Example> = Vec::new();
    let agents = prediction.track_ids.iter().zip(&prediction.agent_types);
    for (&track_id, &agent_type) in agents {
        if let Some(example) =
            example_with_raster(scenario, output, &mut built, track_id, agent_type)
        {
            let ids: Vec<String> = prediction.track_ids.iter().map(i32::to_string).collect();
            let stem = file_stem(&scenario.id);
            let path = dir.join(format!("{stem}_joint_{}.png", ids.join("_")));
            save_picture(
                &draw_joint_prediction(example, scenario, prediction)?,
                &path,
            )?;
            return Ok(Some(path));
        }
    }
    Ok(None)
}

/// Writes a picture as the other outputs are written ([`crate::files::write_atomically`]), so that
/// a `predict --png` stopped by a signal or a crash leaves no half-written picture.
fn save_picture(pixmap: &Pixmap, path: &Path) -> Result<(), PictureError> {
    let bytes = encode_png(pixmap)?;
    crate::files::write_atomically(path, &bytes).map_err(|source| PictureError::Io {
        path: path.to_owned(),
        source,
    })
}

fn create_dir(dir: &Path) -> Result<(), PictureError> {
    std::fs::create_dir_all(dir).map_err(|source| PictureError::Io {
        path: dir.to_owned(),
        source,
    })
}
