//! The per-thread [`Rasterizer`]: draws one agent's raster from a [`SceneGeometry`] and its
//! [`AgentSample`], reusing one Pixmap and one PathBuilder for every raster.
//!
//! Cost is driven by the number of edges the anti-aliased filler sorts, not by pixels
//! (`/work/shared/spec/raster_notes.md`): every layer is culled by bounding box, points are
//! transformed here rather than by tiny-skia (which would clone each path), each layer is one
//! path and one fill or stroke, and thin lines are 1 px so tiny-skia takes its hairline path.
//! However crowded the scene, one raster draws at most [`MAX_RASTER_POINTS`] points (the target
//! is always drawn), so a crafted file cannot make one raster take seconds.

use super::RasterError;
use super::geometry::{AgentShape, SceneGeometry, Shape};
use super::view::{RASTER_BYTES, RASTER_SIZE, RasterView};
use crate::features::AgentSample;
use crate::features::polyline::{Bounds, usable_point};
use crate::womd::{AgentType, SignalColor};
use tiny_skia::{Color, ColorU8, FillRule, Paint, Path, PathBuilder, Pixmap, Stroke, Transform};

/// Paints an RGB raster (any size) in the background colour only: a scene without anything in it.
pub fn blank(rgb: &mut [u8]) {
    let background = palette::BACKGROUND;
    for pixel in rgb.chunks_exact_mut(3) {
        pixel.copy_from_slice(&[background.red(), background.green(), background.blue()]);
    }
}

/// The colours of the paper's rasters (section III-B).
pub mod palette {
    use tiny_skia::ColorU8;

    const fn rgb(r: u8, g: u8, b: u8) -> ColorU8 {
        ColorU8::from_rgba(r, g, b, 255)
    }

    pub const BACKGROUND: ColorU8 = rgb(0, 0, 0);
    pub const LANE: ColorU8 = rgb(100, 100, 100);
    /// Darker than pedestrians, so that those crossing stay visible.
    pub const CROSSWALK: ColorU8 = rgb(20, 40, 170);
    pub const SPEED_BUMP: ColorU8 = rgb(255, 140, 0);
    pub const ROAD_EDGE: ColorU8 = rgb(255, 255, 0);
    pub const WHITE_LINE: ColorU8 = rgb(255, 255, 255);
    pub const YELLOW_LINE: ColorU8 = rgb(255, 255, 150);
    pub const CENTRELINE: ColorU8 = rgb(0, 255, 255);
    pub const LIGHT_RED: ColorU8 = rgb(255, 0, 0);
    pub const LIGHT_YELLOW: ColorU8 = rgb(255, 255, 0);
    pub const LIGHT_GREEN: ColorU8 = rgb(0, 255, 0);
    pub const STOP_SIGN: ColorU8 = rgb(255, 0, 0);
    pub const TARGET: ColorU8 = rgb(255, 0, 0);
    pub const VEHICLE: ColorU8 = rgb(255, 0, 255);
    pub const PEDESTRIAN: ColorU8 = rgb(0, 110, 255);
    pub const CYCLIST: ColorU8 = rgb(0, 255, 0);
    pub const OTHER_AGENT: ColorU8 = rgb(200, 200, 200);
}

/// Boxes are at least this wide and long (pixels), so that a pedestrian is visible at 3 px/m.
const MIN_BOX_PX: f64 = 2.0;
/// Thin lines: tiny-skia's cheap hairline path.
const LINE_PX: f32 = 1.0;
const CENTRELINE_PX: f32 = 2.0;
const TRAFFIC_LIGHT_RADIUS_PX: f32 = 4.0;
const STOP_SIGN_RADIUS_PX: f32 = 3.5;
/// Culling margin around the image (pixels): the widest stroke or circle.
const CULL_MARGIN_PX: f64 = 5.0;
/// Points one raster draws at most, all layers (a real WOMD raster draws a few thousand);
/// shapes past it are left out, bottom layers first served.
pub const MAX_RASTER_POINTS: usize = 200_000;
/// Points a circle counts for in that budget.
const CIRCLE_POINTS: usize = 4;

/// The colour an agent of a type is drawn in (the target is always [`palette::TARGET`]).
pub fn agent_color(agent_type: AgentType) -> ColorU8 {
    match agent_type {
        AgentType::Vehicle => palette::VEHICLE,
        AgentType::Pedestrian => palette::PEDESTRIAN,
        AgentType::Cyclist => palette::CYCLIST,
        AgentType::Other | AgentType::Unset => palette::OTHER_AGENT,
    }
}

/// Draws rasters; keep one per thread, it reuses its buffers.
pub struct Rasterizer {
    pixmap: Pixmap,
    builder: PathBuilder,
    /// Points the raster being drawn may still draw.
    points_left: usize,
}

impl Default for Rasterizer {
    fn default() -> Self {
        Self::new()
    }
}

impl Rasterizer {
    pub fn new() -> Self {
        Self {
            pixmap: Pixmap::new(RASTER_SIZE, RASTER_SIZE)
                .expect("a 240x240 pixmap is a valid size"),
            builder: PathBuilder::new(),
            points_left: MAX_RASTER_POINTS,
        }
    }

    /// Points the last raster drew (of [`MAX_RASTER_POINTS`]).
    #[cfg(test)]
    pub(crate) fn points_drawn(&self) -> usize {
        MAX_RASTER_POINTS - self.points_left
    }

    /// Takes `points` from the raster's budget; `false` (and nothing taken) if it cannot.
    fn spend(&mut self, points: usize) -> bool {
        let fits = points <= self.points_left;
        if fits {
            self.points_left -= points;
        }
        fits
    }

    /// The last raster drawn, for drawing more on it (predictions, text).
    pub fn pixmap(&self) -> &Pixmap {
        &self.pixmap
    }

    pub fn pixmap_mut(&mut self) -> &mut Pixmap {
        &mut self.pixmap
    }

    /// Draws the sample's raster and copies it as RGB into `rgb` ([`RASTER_BYTES`] long).
    pub fn render(
        &mut self,
        scene: &SceneGeometry,
        sample: &AgentSample,
        rgb: &mut [u8],
    ) -> Result<RasterView, RasterError> {
        if rgb.len() != RASTER_BYTES {
            return Err(RasterError::BufferSize {
                expected: RASTER_BYTES,
                actual: rgb.len(),
            });
        }
        let view = self.draw(scene, sample)?;
        super::copy_rgb(&self.pixmap, rgb)?;
        Ok(view)
    }

    /// Draws the sample's raster into the pixmap (see [`Self::pixmap`]); returns its view.
    pub fn draw(
        &mut self,
        scene: &SceneGeometry,
        sample: &AgentSample,
    ) -> Result<RasterView, RasterError> {
        if sample.scenario_id != scene.scenario_id {
            return Err(RasterError::ScenarioMismatch {
                sample: sample.scenario_id.clone(),
                scene: scene.scenario_id.clone(),
            });
        }
        let frame = sample.frame;
        if !(usable_point(frame.x, frame.y) && frame.heading.is_finite()) {
            return Err(RasterError::NonFiniteFrame);
        }
        let target = scene
            .agent(sample.track_index)
            .ok_or(RasterError::TargetNotInScene(sample.track_index))?;
        let view = RasterView::new(frame, sample.agent_type);

        // Bottom to top: area fills, markings, the target's centrelines, other agents, signals
        // (small, so they go over agents queued on them), and the target over everything.
        self.points_left = MAX_RASTER_POINTS;
        self.pixmap.fill(opaque(palette::BACKGROUND));
        self.fill_shapes(&scene.lanes, &view, palette::LANE);
        self.fill_shapes(&scene.crosswalks, &view, palette::CROSSWALK);
        self.fill_shapes(&scene.speed_bumps, &view, palette::SPEED_BUMP);
        self.stroke_shapes(&scene.white_lines, &view, palette::WHITE_LINE);
        self.stroke_shapes(&scene.yellow_lines, &view, palette::YELLOW_LINE);
        self.stroke_shapes(&scene.road_edges, &view, palette::ROAD_EDGE);
        self.stroke_centrelines(sample, &view);
        for color in [
            palette::OTHER_AGENT,
            palette::VEHICLE,
            palette::CYCLIST,
            palette::PEDESTRIAN,
        ] {
            let others = scene
                .agents
                .iter()
                .filter(|a| {
                    agent_color(a.agent_type) == color && a.track_index != sample.track_index
                })
                .filter(|a| view.may_show(&a.bounds, CULL_MARGIN_PX));
            let others: Vec<&AgentShape> =
                others.filter(|a| self.spend(a.tail.len() + 4)).collect();
            self.draw_agents(others.into_iter(), &view, color);
        }
        for (signal, color) in [
            (SignalColor::Red, palette::LIGHT_RED),
            (SignalColor::Yellow, palette::LIGHT_YELLOW),
            (SignalColor::Green, palette::LIGHT_GREEN),
        ] {
            let lights = scene
                .traffic_lights
                .iter()
                .filter(|(_, c)| *c == signal)
                .map(|(p, _)| p);
            self.fill_circles(lights, &view, TRAFFIC_LIGHT_RADIUS_PX, color);
        }
        self.fill_circles(
            scene.stop_signs.iter(),
            &view,
            STOP_SIGN_RADIUS_PX,
            palette::STOP_SIGN,
        );
        self.draw_agents(std::iter::once(target), &view, palette::TARGET);
        Ok(view)
    }

    /// The recycled builder, empty.
    fn builder(&mut self) -> PathBuilder {
        let mut builder = std::mem::take(&mut self.builder);
        builder.clear();
        builder
    }

    /// Hands the built path to `paint` (when there is one) and recycles its storage.
    fn finish(&mut self, builder: PathBuilder, paint: impl FnOnce(&mut Pixmap, &Path)) {
        if builder.len() < 2 {
            self.builder = builder;
            return;
        }
        match builder.finish() {
            Some(path) => {
                paint(&mut self.pixmap, &path);
                self.builder = path.clear();
            }
            None => self.builder = PathBuilder::new(),
        }
    }

    fn fill_shapes(&mut self, shapes: &[Shape], view: &RasterView, color: ColorU8) {
        let mut builder = self.builder();
        for shape in shapes
            .iter()
            .filter(|s| view.may_show(&s.bounds, CULL_MARGIN_PX))
        {
            if !self.spend(shape.points.len()) {
                continue;
            }
            push_polyline(
                &mut builder,
                shape.points.iter().map(|p| view.world_to_pixel(p[0], p[1])),
            );
            builder.close();
        }
        self.finish(builder, |pixmap, path| fill(pixmap, path, color));
    }

    fn stroke_shapes(&mut self, shapes: &[Shape], view: &RasterView, color: ColorU8) {
        let mut builder = self.builder();
        for shape in shapes
            .iter()
            .filter(|s| view.may_show(&s.bounds, CULL_MARGIN_PX))
        {
            if !self.spend(shape.points.len()) {
                continue;
            }
            push_polyline(
                &mut builder,
                shape.points.iter().map(|p| view.world_to_pixel(p[0], p[1])),
            );
        }
        self.finish(builder, |pixmap, path| stroke(pixmap, path, color, LINE_PX));
    }

    fn stroke_centrelines(&mut self, sample: &AgentSample, view: &RasterView) {
        let mut builder = self.builder();
        for (path, _) in sample
            .paths
            .iter()
            .zip(sample.path_mask)
            .filter(|(_, valid)| *valid)
        {
            let pixels = path
                .iter()
                .map(|p| view.local_to_pixel([p[0] as f64, p[1] as f64]));
            push_polyline(
                &mut builder,
                pixels.filter(|p| p[0].is_finite() && p[1].is_finite()),
            );
        }
        self.finish(builder, |pixmap, path| {
            stroke(pixmap, path, palette::CENTRELINE, CENTRELINE_PX)
        });
    }

    /// Tails (thin), then boxes, in one colour.
    fn draw_agents<'a>(
        &mut self,
        agents: impl Iterator<Item = &'a AgentShape> + Clone,
        view: &RasterView,
        color: ColorU8,
    ) {
        let mut builder = self.builder();
        for agent in agents.clone() {
            push_polyline(
                &mut builder,
                agent.tail.iter().map(|p| view.world_to_pixel(p[0], p[1])),
            );
        }
        self.finish(builder, |pixmap, path| stroke(pixmap, path, color, LINE_PX));
        let mut builder = self.builder();
        for agent in agents {
            push_polyline(&mut builder, box_corners(agent, view).into_iter());
            builder.close();
        }
        self.finish(builder, |pixmap, path| fill(pixmap, path, color));
    }

    fn fill_circles<'a>(
        &mut self,
        centres: impl Iterator<Item = &'a [f64; 2]>,
        view: &RasterView,
        radius: f32,
        color: ColorU8,
    ) {
        let mut builder = self.builder();
        let visible: Vec<&[f64; 2]> = centres
            .filter(|c| view.may_show(&Bounds::around(**c, 0.0), CULL_MARGIN_PX))
            .filter(|_| self.spend(CIRCLE_POINTS))
            .collect();
        for c in visible {
            let [x, y] = view.world_to_pixel(c[0], c[1]);
            builder.push_circle(x, y, radius);
        }
        self.finish(builder, |pixmap, path| fill(pixmap, path, color));
    }
}

/// Adds an open sub-path through the pixels (nothing for fewer than two).
fn push_polyline(builder: &mut PathBuilder, mut pixels: impl Iterator<Item = [f32; 2]>) {
    let Some(first) = pixels.next() else { return };
    let Some(second) = pixels.next() else { return };
    builder.move_to(first[0], first[1]);
    builder.line_to(second[0], second[1]);
    for p in pixels {
        builder.line_to(p[0], p[1]);
    }
}

/// The agent's box in pixels, counter-clockwise on screen like every filled shape.
fn box_corners(agent: &AgentShape, view: &RasterView) -> [[f32; 2]; 4] {
    let ppm = view.pixels_per_metre();
    let half_length = (agent.length * ppm).max(MIN_BOX_PX) / 2.0;
    let half_width = (agent.width * ppm).max(MIN_BOX_PX) / 2.0;
    let [cx, cy] = view.world_to_pixel(agent.center[0], agent.center[1]);
    // On screen the agent frame's y points down the rows: heading h is (cos h, -sin h).
    let (sin, cos) = (agent.heading - view.frame().heading).sin_cos();
    let forward = [cos * half_length, -sin * half_length];
    let left = [-sin * half_width, -cos * half_width];
    [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)].map(|(f, l)| {
        [
            cx + (f * forward[0] + l * left[0]) as f32,
            cy + (f * forward[1] + l * left[1]) as f32,
        ]
    })
}

/// The paint colour of a palette entry.
pub(super) fn opaque(color: ColorU8) -> Color {
    Color::from_rgba8(color.red(), color.green(), color.blue(), 255)
}

fn paint(color: ColorU8) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(opaque(color));
    paint.anti_alias = true;
    paint
}

fn fill(pixmap: &mut Pixmap, path: &Path, color: ColorU8) {
    pixmap.fill_path(
        path,
        &paint(color),
        FillRule::Winding,
        Transform::identity(),
        None,
    );
}

fn stroke(pixmap: &mut Pixmap, path: &Path, color: ColorU8, width: f32) {
    let stroke = Stroke {
        width,
        ..Stroke::default()
    };
    pixmap.stroke_path(path, &paint(color), &stroke, Transform::identity(), None);
}
