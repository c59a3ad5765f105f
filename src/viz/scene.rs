//! One step of a scenario drawn in its own (world) frame, cropped to where its agents are: the
//! map (drawn once per scenario), the signals and agents of the step, the tracks to predict with
//! their history and ground truth, the predicted modes from the current step on, a clock, a scale
//! bar and a legend.

use super::VizError;
use super::inputs::Group;
use super::text::{draw_label, text_width};
use crate::womd::timing::{STEP_SECONDS, STEPS_PER_POINT};
use crate::womd::{AgentType, MapPoint, ObjectState, Scenario, SignalColor, Track};
use tiny_skia::{
    ColorU8, FillRule, LineCap, LineJoin, Paint, Path, PathBuilder, Pixmap, Stroke, StrokeDash,
    Transform,
};

/// Metres of map kept around the agents.
const MARGIN_M: f64 = 8.0;
/// The narrowest crop, in metres, so that a lone agent is not drawn a screen wide.
const MIN_EXTENT_M: f64 = 40.0;
const LANE_WIDTH_M: f32 = 3.7;
const BIKE_LANE_WIDTH_M: f32 = 1.6;
/// Groups whose modes the legend lists.
const LEGEND_GROUPS: usize = 4;

/// A colour whose channels sit at the centres of the animation palette's 5-bit buckets, so that
/// a GIF or APNG keeps it exactly (see [`super::encode`]).
const fn key(r: u8, g: u8, b: u8) -> ColorU8 {
    ColorU8::from_rgba((r & !7) | 4, (g & !7) | 4, (b & !7) | 4, 255)
}

/// The colours of the animations and of the HTML viewer (which reads them as CSS).
pub mod palette {
    use super::key;
    use tiny_skia::ColorU8;

    pub const BACKGROUND: ColorU8 = key(20, 20, 28);
    pub const ROAD: ColorU8 = key(44, 46, 56);
    pub const CENTRELINE: ColorU8 = key(92, 100, 116);
    pub const WHITE_LINE: ColorU8 = key(220, 220, 220);
    pub const YELLOW_LINE: ColorU8 = key(228, 196, 60);
    pub const ROAD_EDGE: ColorU8 = key(172, 172, 188);
    pub const CROSSWALK: ColorU8 = key(124, 124, 140);
    pub const SPEED_BUMP: ColorU8 = key(252, 140, 4);
    pub const STOP_SIGN: ColorU8 = key(220, 28, 36);
    pub const LIGHT_RED: ColorU8 = key(252, 52, 52);
    pub const LIGHT_YELLOW: ColorU8 = key(252, 220, 4);
    pub const LIGHT_GREEN: ColorU8 = key(52, 228, 92);
    pub const LIGHT_UNKNOWN: ColorU8 = key(132, 132, 132);
    pub const VEHICLE: ColorU8 = key(76, 148, 252);
    pub const PEDESTRIAN: ColorU8 = key(252, 164, 60);
    pub const CYCLIST: ColorU8 = key(92, 220, 124);
    pub const OTHER: ColorU8 = key(180, 180, 188);
    pub const TRUTH: ColorU8 = key(252, 252, 252);
    pub const TEXT: ColorU8 = key(236, 236, 236);
    /// One colour per mode, by rank (most probable first); both agents of a joint mode share it.
    pub const MODES: [ColorU8; 6] = [
        key(252, 60, 92),
        key(252, 180, 4),
        key(220, 252, 60),
        key(60, 236, 236),
        key(172, 108, 252),
        key(252, 108, 220),
    ];

    /// Every key colour, for the animation palette.
    pub const ALL: [ColorU8; 25] = [
        BACKGROUND,
        ROAD,
        CENTRELINE,
        WHITE_LINE,
        YELLOW_LINE,
        ROAD_EDGE,
        CROSSWALK,
        SPEED_BUMP,
        STOP_SIGN,
        LIGHT_RED,
        LIGHT_YELLOW,
        LIGHT_GREEN,
        LIGHT_UNKNOWN,
        VEHICLE,
        PEDESTRIAN,
        CYCLIST,
        OTHER,
        TRUTH,
        TEXT,
        MODES[0],
        MODES[1],
        MODES[2],
        MODES[3],
        MODES[4],
        MODES[5],
    ];
}

/// The fill of an agent's box.
pub fn agent_color(agent_type: AgentType) -> ColorU8 {
    match agent_type {
        AgentType::Vehicle => palette::VEHICLE,
        AgentType::Pedestrian => palette::PEDESTRIAN,
        AgentType::Cyclist => palette::CYCLIST,
        AgentType::Other | AgentType::Unset => palette::OTHER,
    }
}

/// The world-to-pixel map of a frame: x to the right, y up, `scale` pixels a metre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldView {
    pub x0: f64,
    pub y0: f64,
    pub scale: f64,
    pub width: u32,
    pub height: u32,
}

impl WorldView {
    /// The view of a `width` x `height` frame that holds `points` with a margin, centred on them.
    pub fn fit(points: impl Iterator<Item = [f64; 2]>, width: u32, height: u32) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        if !lo[0].is_finite() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let aspect = width as f64 / height as f64;
        let extent_x = ((hi[0] - lo[0]) + 2.0 * MARGIN_M)
            .max(((hi[1] - lo[1]) + 2.0 * MARGIN_M) * aspect)
            .max(MIN_EXTENT_M);
        let scale = width as f64 / extent_x;
        let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        Self {
            x0: cx - extent_x / 2.0,
            y0: cy - height as f64 / scale / 2.0,
            scale,
            width,
            height,
        }
    }

    /// The view of `scenario` cropped to its agents' valid states and to the predictions of
    /// `groups`.
    pub fn of_scenario<'g>(
        scenario: &Scenario,
        groups: impl Iterator<Item = &'g Group>,
        width: u32,
        height: u32,
    ) -> Self {
        let states = scenario.tracks.iter().flat_map(|t| &t.states);
        let agents = states
            .filter(|s| s.valid && s.is_finite())
            .map(|s| [s.x, s.y]);
        let predicted = groups
            .flat_map(|g| &g.modes)
            .flat_map(|m| &m.paths)
            .flat_map(|(_, points)| points)
            .map(|p| [p[0] as f64, p[1] as f64]);
        Self::fit(
            agents.chain(predicted).collect::<Vec<_>>().into_iter(),
            width,
            height,
        )
    }

    pub fn to_pixel(&self, x: f64, y: f64) -> (f32, f32) {
        (
            ((x - self.x0) * self.scale) as f32,
            (self.height as f64 - (y - self.y0) * self.scale) as f32,
        )
    }

    fn metres(&self, m: f32) -> f32 {
        m * self.scale as f32
    }
}

fn paint(color: ColorU8, alpha: f32) -> Paint<'static> {
    let mut paint = Paint::default();
    let a = (color.alpha() as f32 * alpha.clamp(0.0, 1.0)).round() as u8;
    paint.set_color_rgba8(color.red(), color.green(), color.blue(), a);
    paint.anti_alias = true;
    paint
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Default::default()
    }
}

fn polyline(points: impl IntoIterator<Item = (f32, f32)>, close: bool) -> Option<Path> {
    let mut path = PathBuilder::new();
    for (i, (x, y)) in points.into_iter().enumerate() {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        if i == 0 || path.is_empty() {
            path.move_to(x, y)
        } else {
            path.line_to(x, y)
        }
    }
    if close {
        path.close();
    }
    path.finish()
}

/// A scenario ready to draw step by step: its view and its map, drawn once.
pub struct Scene<'a> {
    scenario: &'a Scenario,
    view: WorldView,
    map: Pixmap,
    font: f32,
}

/// What one panel of a frame shows: a title (the method) and its predictions of the scenario.
pub struct Panel<'a> {
    pub title: &'a str,
    pub groups: &'a [Group],
}

fn valid(state: Option<&ObjectState>) -> Option<&ObjectState> {
    state.filter(|s| s.valid && s.is_finite())
}

impl<'a> Scene<'a> {
    /// The scene of `scenario` in `width` x `height` frames, cropped to its agents' valid states
    /// and to the predictions of `groups`.
    pub fn new(
        scenario: &'a Scenario,
        width: u32,
        height: u32,
        groups: &[&Group],
    ) -> Result<Self, VizError> {
        let view = WorldView::of_scenario(scenario, groups.iter().copied(), width, height);
        let mut map = Pixmap::new(width, height).ok_or(VizError::FrameSize { width, height })?;
        let font = (width as f32 / 55.0).clamp(10.0, 20.0);
        draw_map(&mut map, scenario, &view);
        Ok(Self {
            scenario,
            view,
            map,
            font,
        })
    }

    pub fn view(&self) -> WorldView {
        self.view
    }

    /// Steps to draw: every step of the scenario.
    pub fn num_steps(&self) -> usize {
        self.scenario.num_steps()
    }

    /// What every frame of `panel` shares: the map, the scale bar and the legend (drawn once, the
    /// text being the costly part).
    pub fn background(&self, panel: &Panel) -> Pixmap {
        let mut background = self.map.clone();
        let h = background.height() as f32;
        self.draw_scale_bar(&mut background, 8.0, h - 10.0);
        self.draw_legend(&mut background, panel);
        background
    }

    /// Draws `step` with `panel`'s predictions into `out`, over the panel's
    /// [`background`](Self::background).
    pub fn draw(&self, step: usize, panel: &Panel, background: &Pixmap, out: &mut Pixmap) {
        out.data_mut().copy_from_slice(background.data());
        let s = self.scenario;
        let v = &self.view;
        let now = s.current_time_index;
        let id = Transform::identity();
        // Signals of the step, at their stop points.
        for signal in s.signals.get(step).into_iter().flatten() {
            let color = match signal.state.color() {
                SignalColor::Red => palette::LIGHT_RED,
                SignalColor::Yellow => palette::LIGHT_YELLOW,
                SignalColor::Green => palette::LIGHT_GREEN,
                SignalColor::Unknown => palette::LIGHT_UNKNOWN,
            };
            let (x, y) = v.to_pixel(signal.stop_point.x, signal.stop_point.y);
            if let Some(circle) = PathBuilder::from_circle(x, y, v.metres(1.0).max(3.5)) {
                out.fill_path(&circle, &paint(color, 1.0), FillRule::Winding, id, None);
                let outline = paint(palette::BACKGROUND, 1.0);
                out.stroke_path(&circle, &outline, &stroke(1.0), id, None);
            }
        }
        let predicted: Vec<&Track> = s.predicted_tracks().map(|(_, t)| t).collect();
        // History, then ground truth from the current step on, of the tracks to predict.
        for track in &predicted {
            let trail = |from: usize, to: usize| {
                polyline(
                    (from..=to.min(track.states.len().saturating_sub(1)))
                        .filter_map(|i| valid(track.states.get(i)))
                        .map(|st| v.to_pixel(st.x, st.y)),
                    false,
                )
            };
            if let Some(path) = trail(0, step.min(now)) {
                let color = agent_color(track.agent_type);
                out.stroke_path(&path, &paint(color, 0.7), &stroke(2.0), id, None);
            }
            if step > now
                && let Some(path) = trail(now, step)
            {
                out.stroke_path(&path, &paint(palette::TRUTH, 0.9), &stroke(2.0), id, None);
            }
        }
        if step >= now {
            for group in panel.groups {
                self.draw_group(out, group, step);
            }
        }
        for (i, track) in s.tracks.iter().enumerate() {
            if let Some(state) = valid(track.states.get(step)) {
                let marked = predicted.iter().any(|t| t.id == track.id);
                self.draw_agent(out, track.agent_type, state, marked);
                let label = if marked {
                    Some(track.id.to_string())
                } else if i == s.sdc_track_index {
                    Some("AV".to_string())
                } else {
                    None
                };
                if let Some(label) = label {
                    let (x, y) = v.to_pixel(state.x, state.y);
                    let r = v.metres(state.length.max(state.width) / 2.0).max(3.0);
                    let size = self.font * 0.8;
                    draw_label(out, x + r + 2.0, y - r, &label, size, palette::TEXT);
                }
            }
        }
        self.draw_clock(out, step, panel);
    }

    /// A group's modes up to `step`: each mode's whole path faint, the part travelled so far
    /// bold with a dot where the mode is now; opacity by probability, colour by rank.
    fn draw_group(&self, out: &mut Pixmap, group: &Group, step: usize) {
        let s = self.scenario;
        let now = s.current_time_index;
        let top = group.modes.first().map_or(1.0, |m| m.probability).max(1e-6);
        let id = Transform::identity();
        for (rank, mode) in group.modes.iter().enumerate().rev() {
            let color = palette::MODES[rank % palette::MODES.len()];
            let alpha = 0.3 + 0.7 * (mode.probability / top).clamp(0.0, 1.0);
            for (track_id, points) in &mode.paths {
                let start = s
                    .tracks
                    .iter()
                    .find(|t| t.id == *track_id)
                    .and_then(|t| valid(t.states.get(now)))
                    .map(|st| [st.x as f32, st.y as f32]);
                // (step, point) from the current step on.
                let timed: Vec<(usize, [f32; 2])> = start
                    .map(|p| (now, p))
                    .into_iter()
                    .chain(
                        points
                            .iter()
                            .enumerate()
                            .map(|(k, &p)| (now + (k + 1) * STEPS_PER_POINT, p)),
                    )
                    .collect();
                let px = |p: [f32; 2]| self.view.to_pixel(p[0] as f64, p[1] as f64);
                if let Some(path) = polyline(timed.iter().map(|&(_, p)| px(p)), false) {
                    out.stroke_path(&path, &paint(color, alpha * 0.35), &stroke(1.0), id, None);
                }
                let mut travelled: Vec<(f32, f32)> = timed
                    .iter()
                    .take_while(|(t, _)| *t <= step)
                    .map(|&(_, p)| px(p))
                    .collect();
                if let Some(here) = interpolate(&timed, step) {
                    travelled.push(px(here));
                }
                if let Some(path) = polyline(travelled.iter().copied(), false) {
                    out.stroke_path(&path, &paint(color, alpha), &stroke(2.5), id, None);
                }
                if let Some(&(x, y)) = travelled.last()
                    && let Some(dot) = PathBuilder::from_circle(x, y, 3.0)
                {
                    out.fill_path(&dot, &paint(color, alpha), FillRule::Winding, id, None);
                }
            }
        }
    }

    fn draw_agent(&self, out: &mut Pixmap, agent_type: AgentType, s: &ObjectState, marked: bool) {
        let v = &self.view;
        let (x, y) = v.to_pixel(s.x, s.y);
        // At least a few pixels, so that a pedestrian in a wide crop is still seen.
        let half_l = v.metres(s.length.max(0.3) / 2.0).max(3.5);
        let half_w = v.metres(s.width.max(0.3) / 2.0).max(3.0);
        // Pixel y points down: the heading turns the other way.
        let (sin, cos) = (-s.heading).sin_cos();
        let corner = |l: f32, w: f32| (x + l * cos - w * sin, y + l * sin + w * cos);
        let corners = [
            corner(half_l, half_w),
            corner(half_l, -half_w),
            corner(-half_l, -half_w),
            corner(-half_l, half_w),
        ];
        let id = Transform::identity();
        if let Some(body) = polyline(corners, true) {
            out.fill_path(
                &body,
                &paint(agent_color(agent_type), 1.0),
                FillRule::Winding,
                id,
                None,
            );
            let (color, width) = if marked {
                (palette::TRUTH, 2.0)
            } else {
                (palette::BACKGROUND, 1.0)
            };
            out.stroke_path(&body, &paint(color, 1.0), &stroke(width), id, None);
        }
        // The heading: a dark wedge in the front half, clear of the box's centre.
        let nose = [
            corner(half_l, 0.0),
            corner(half_l * 0.35, half_w * 0.6),
            corner(half_l * 0.35, -half_w * 0.6),
        ];
        if let Some(wedge) = polyline(nose, true) {
            out.fill_path(
                &wedge,
                &paint(palette::BACKGROUND, 0.75),
                FillRule::Winding,
                id,
                None,
            );
        }
    }

    /// The title, and the time and step of the frame, top left.
    fn draw_clock(&self, out: &mut Pixmap, step: usize, panel: &Panel) {
        let s = self.scenario;
        let f = self.font;
        let line = f * 1.5;
        let last = self.num_steps().saturating_sub(1);
        let t = s
            .timestamps
            .get(step)
            .copied()
            .unwrap_or(step as f64 * STEP_SECONDS);
        let phase = if step <= s.current_time_index {
            "history".to_string()
        } else {
            let after = step - s.current_time_index;
            format!("+{:.1} s predicted", after as f64 * STEP_SECONDS)
        };
        draw_label(out, 8.0, 8.0 + f, panel.title, f * 1.1, palette::TEXT);
        let clock = format!("t = {t:.1} s   step {step}/{last}   {phase}");
        draw_label(out, 8.0, 8.0 + f + line, &clock, f, palette::TEXT);
    }

    /// The legend, bottom right: the agent types, then a row per group (the first few) with each
    /// mode's probability in the mode's colour.
    fn draw_legend(&self, out: &mut Pixmap, panel: &Panel) {
        let f = self.font;
        let (w, h) = (out.width() as f32, out.height() as f32);
        let swatch = |color: ColorU8, text: &str| (Some(color), text.to_string());
        let mut rows: Vec<Vec<(Option<ColorU8>, String)>> = vec![
            vec![
                swatch(palette::VEHICLE, "vehicle"),
                swatch(palette::PEDESTRIAN, "pedestrian"),
                swatch(palette::CYCLIST, "cyclist"),
            ],
            vec![
                swatch(palette::OTHER, "other"),
                swatch(palette::TRUTH, "ground truth"),
            ],
        ];
        if !panel.groups.is_empty() {
            rows.push(vec![(None, "modes by rank, opacity by probability".into())]);
        }
        for group in panel.groups.iter().take(LEGEND_GROUPS) {
            let ids: Vec<String> = group.track_ids().iter().map(i32::to_string).collect();
            let kind = if group.joint { "joint " } else { "" };
            let mut row = vec![(None, format!("{kind}{}", ids.join("+")))];
            let modes = group.modes.iter().zip(palette::MODES);
            row.extend(modes.map(|(m, c)| swatch(c, &format!("{:.2}", m.probability))));
            rows.push(row);
        }
        let size = f * 0.85;
        let gap = size * 0.6;
        let item_width = |(color, text): &(Option<ColorU8>, String)| {
            text_width(text, size) + if color.is_some() { size * 1.1 } else { 0.0 }
        };
        let row_width = |row: &[(Option<ColorU8>, String)]| {
            row.iter().map(item_width).sum::<f32>() + gap * row.len() as f32
        };
        let widest = rows.iter().map(|r| row_width(r)).fold(0.0, f32::max);
        let line_height = size * 1.45;
        let left = w - 8.0 - widest;
        let top = h - 8.0 - rows.len() as f32 * line_height;
        for (i, row) in rows.iter().enumerate() {
            let y = top + i as f32 * line_height + size;
            let mut x = left;
            for item in row {
                let (color, text) = item;
                let text_x = if let Some(color) = color {
                    if let Some(r) =
                        tiny_skia::Rect::from_xywh(x, y - size * 0.8, size * 0.8, size * 0.8)
                    {
                        out.fill_rect(r, &paint(*color, 1.0), Transform::identity(), None);
                    }
                    x + size * 1.1
                } else {
                    x
                };
                draw_label(out, text_x, y, text, size, palette::TEXT);
                x += item_width(item) + gap;
            }
        }
    }

    /// A bar of a round length (1, 2 or 5 times a power of ten metres), about a fifth of the
    /// frame wide, with its length written above it.
    fn draw_scale_bar(&self, out: &mut Pixmap, x: f32, y: f32) {
        let target = self.view.width as f64 / self.view.scale / 5.0;
        let power = 10f64.powf(target.log10().floor());
        let metres = [5.0, 2.0, 1.0]
            .into_iter()
            .map(|m| m * power)
            .find(|m| *m <= target)
            .unwrap_or(power);
        let length = (metres * self.view.scale) as f32;
        let id = Transform::identity();
        let bar = polyline(
            [(x, y - 6.0), (x, y), (x + length, y), (x + length, y - 6.0)],
            false,
        );
        if let Some(bar) = bar {
            out.stroke_path(
                &bar,
                &paint(palette::BACKGROUND, 1.0),
                &stroke(4.0),
                id,
                None,
            );
            out.stroke_path(&bar, &paint(palette::TEXT, 1.0), &stroke(2.0), id, None);
        }
        let text = format!("{metres} m");
        draw_label(
            out,
            x + 2.0,
            y - 10.0,
            &text,
            self.font * 0.85,
            palette::TEXT,
        );
    }
}

/// The point of a timed path at `step`, linearly between its points; `None` before its start.
fn interpolate(timed: &[(usize, [f32; 2])], step: usize) -> Option<[f32; 2]> {
    let after = timed.iter().position(|(t, _)| *t > step)?;
    if after == 0 {
        return None;
    }
    let ((t0, a), (t1, b)) = (timed[after - 1], timed[after]);
    let u = (step - t0) as f32 / (t1 - t0) as f32;
    Some([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])])
}

/// The map: road surface under the lanes, crosswalks, speed bumps and driveways, lane centres,
/// road lines (dashed where broken), road edges and stop signs.
fn draw_map(pixmap: &mut Pixmap, scenario: &Scenario, v: &WorldView) {
    pixmap.fill(tiny_skia::Color::from_rgba8(
        palette::BACKGROUND.red(),
        palette::BACKGROUND.green(),
        palette::BACKGROUND.blue(),
        255,
    ));
    let id = Transform::identity();
    let map = &scenario.map;
    let pixels = |points: &[MapPoint]| -> Vec<(f32, f32)> {
        points.iter().map(|p| v.to_pixel(p.x, p.y)).collect()
    };
    for lane in &map.lanes {
        let width = match lane.lane_type {
            crate::womd::LaneType::BikeLane => BIKE_LANE_WIDTH_M,
            _ => LANE_WIDTH_M,
        };
        if let Some(path) = polyline(pixels(&lane.polyline), false) {
            let surface = stroke(v.metres(width));
            pixmap.stroke_path(&path, &paint(palette::ROAD, 1.0), &surface, id, None);
        }
    }
    let polygons = [
        (&map.driveways, palette::ROAD, 1.0),
        (&map.crosswalks, palette::CROSSWALK, 0.55),
        (&map.speed_bumps, palette::SPEED_BUMP, 0.7),
    ];
    for (features, color, alpha) in polygons {
        for polygon in features {
            if let Some(path) = polyline(pixels(&polygon.polygon), true) {
                pixmap.fill_path(&path, &paint(color, alpha), FillRule::Winding, id, None);
                pixmap.stroke_path(&path, &paint(color, 1.0), &stroke(1.0), id, None);
            }
        }
    }
    for lane in &map.lanes {
        if let Some(path) = polyline(pixels(&lane.polyline), false) {
            pixmap.stroke_path(
                &path,
                &paint(palette::CENTRELINE, 1.0),
                &stroke(1.0),
                id,
                None,
            );
        }
    }
    for line in &map.road_lines {
        let Some(path) = polyline(pixels(&line.polyline), false) else {
            continue;
        };
        let color = if line.line_type.is_yellow() {
            palette::YELLOW_LINE
        } else {
            palette::WHITE_LINE
        };
        let mut s = stroke(1.5);
        if line.line_type.is_broken() {
            let dash = v.metres(3.0).max(2.0);
            s.dash = StrokeDash::new(vec![dash, dash], 0.0);
            s.line_cap = LineCap::Butt;
        }
        pixmap.stroke_path(&path, &paint(color, 1.0), &s, id, None);
    }
    for edge in &map.road_edges {
        if let Some(path) = polyline(pixels(&edge.polyline), false) {
            pixmap.stroke_path(
                &path,
                &paint(palette::ROAD_EDGE, 1.0),
                &stroke(2.0),
                id,
                None,
            );
        }
    }
    for sign in &map.stop_signs {
        let (x, y) = v.to_pixel(sign.position.x, sign.position.y);
        let r = v.metres(1.2).max(4.0);
        let octagon = (0..8).map(|k| {
            let a = std::f32::consts::PI / 8.0 * (2 * k + 1) as f32;
            (x + r * a.cos(), y + r * a.sin())
        });
        if let Some(path) = polyline(octagon, true) {
            pixmap.fill_path(
                &path,
                &paint(palette::STOP_SIGN, 1.0),
                FillRule::Winding,
                id,
                None,
            );
            pixmap.stroke_path(&path, &paint(palette::TRUTH, 1.0), &stroke(1.0), id, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_fits_the_points_with_y_up() {
        let v = WorldView::fit([[0.0, 0.0], [100.0, 50.0]].into_iter(), 200, 200);
        let (x0, y0) = v.to_pixel(0.0, 0.0);
        let (x1, y1) = v.to_pixel(100.0, 50.0);
        assert!(x0 > 0.0 && x1 < 200.0 && x1 > x0);
        assert!(y1 < y0, "north is up");
        assert!((v.scale - 200.0 / (100.0 + 2.0 * MARGIN_M)).abs() < 1e-9);
        // Nothing finite: a default view, no panic.
        let empty = WorldView::fit(std::iter::once([f64::NAN, 1.0]), 64, 64);
        assert!(empty.scale.is_finite());
    }

    #[test]
    fn a_mode_is_interpolated_between_its_points() {
        let timed = [(10, [0.0, 0.0]), (15, [5.0, 10.0])];
        assert_eq!(interpolate(&timed, 12), Some([2.0, 4.0]));
        assert_eq!(interpolate(&timed, 9), None);
        assert_eq!(
            interpolate(&timed, 15),
            None,
            "past the end: the last point is drawn"
        );
    }

    #[test]
    fn key_colours_sit_at_bucket_centres() {
        for c in palette::ALL {
            assert!([c.red(), c.green(), c.blue()].iter().all(|v| v % 8 == 4));
        }
    }
}
